//! `apf-arm plan SCENARIO`: plan once (or N times for timing) and report the metrics.

use super::{Outcome, fmt_vec, print_json};
use crate::error::{Error, Result};
use crate::metrics::path_metrics;
use crate::planner::{self, PlanOutcome, Problem};
use crate::planning_model::PlanningModel;
use crate::scenario::Scenario;
use crate::sim::check::{CheckOptions, ExactChecker, RobotCollisionModel, Verdict};
use crate::sim::execute::{Execution, ExecutionSettings, Mode, check_execution, execute};
use crate::stats::percentile;
use clap::Args;
use serde_json::json;
use std::path::PathBuf;

/// `plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// The planner.
    #[arg(long, default_value = "improved-apf", value_parser = clap::builder::PossibleValuesParser::new(planner::AVAILABLE))]
    pub planner: String,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Plan N times and report the median and 95th percentile of the plan time.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub repeat: u32,
    /// Include per-iteration diagnostics in the JSON (U_att, U_rep, forces, lambda, ...).
    #[arg(long)]
    pub diagnostics: bool,
    /// Seed of the planner's random stream (randomized planners only).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Execute the plan (physics by default) and check it exactly against the true geometry.
    #[arg(long)]
    pub execute: bool,
    /// With --execute: kinematic execution (the trajectory itself, no dynamics).
    #[arg(long, requires = "execute")]
    pub kinematic: bool,
    /// With --execute --json: include every executed state [t, q1..q6].
    #[arg(long, requires = "execute")]
    pub states: bool,
    /// Write the run (plan, iterations, forces, execution, contacts) to this MCAP file for
    /// Foxglove (assets/foxglove-layout.json).
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
}

/// Run `plan`.
pub fn run(a: PlanArgs) -> Result<Outcome> {
    let scenario = Scenario::load(&a.scenario)?;
    let model = PlanningModel::from_scenario(&scenario);
    let planner = planner::from_scenario(&a.planner, &scenario)?;
    let problem = Problem {
        model: &model,
        start: scenario.start.q,
        goal: scenario.goal.q,
        seed: a.seed,
        diagnostics: a.diagnostics || a.mcap.is_some(),
    };
    let mut times = Vec::with_capacity(a.repeat as usize);
    let mut outcome: Option<PlanOutcome> = None;
    for _ in 0..a.repeat {
        let o = planner.plan(&problem);
        times.push(o.stats.wall_time.as_secs_f64());
        if outcome.is_none() {
            outcome = Some(o);
        }
    }
    let o = outcome.ok_or_else(|| Error::runtime("no plan was run"))?;
    let med = percentile(&times, 50.0).unwrap_or(0.0);
    let p95 = percentile(&times, 95.0).unwrap_or(0.0);
    let m = path_metrics(&model, &o.path);
    let executed = if a.execute && o.status == planner::PlanStatus::Reached {
        Some(execute_and_check(&scenario, &o.path, a.kinematic)?)
    } else {
        if a.execute {
            eprintln!(
                "not executed: the plan did not reach its goal ({})",
                o.status
            );
        }
        None
    };
    if let Some(file) = &a.mcap {
        let run = super::mcap::Run {
            scenario: &scenario,
            model: &model,
            planner: planner.as_ref(),
            seed: a.seed,
            trial: None,
            plan: &o,
            executed: executed.as_ref().map(|(x, v)| (x, v)),
        };
        super::mcap::record_run(file, &run)?;
        eprintln!("wrote {}", file.display());
    }
    if a.json {
        let path: Vec<&[f64]> = o.path.iter().map(|q| q.as_slice()).collect();
        let mut v = json!({
            "scenario": scenario.name,
            "planner": planner.name(),
            "status": o.status.as_str(),
            "message": o.message,
            "iterations": o.stats.iterations,
            "field_evaluations": o.stats.field_evaluations,
            "virtual_activations": o.stats.virtual_activations,
            "plan_time_s": med,
            "plan_time_p95_s": p95,
            "repeats": a.repeat,
            "joint_increment_rad": m.joint_increment_rad,
            "ee_path_length_m": m.ee_path_length_m,
            "min_clearance_m": finite_or_null(m.min_clearance_m),
            "max_joint_step_rad": m.max_joint_step_rad,
            "waypoints": m.waypoints,
            "start": scenario.start.q.as_slice(),
            "goal": scenario.goal.q.as_slice(),
            "params": planner.params_json(),
            "path": path,
        });
        if let (true, Some(d)) = (a.diagnostics, &o.diagnostics) {
            v["diagnostics"] =
                serde_json::to_value(d).map_err(|e| Error::runtime(format!("JSON: {e}")))?;
        }
        if let Some(x) = &executed {
            v["executed"] = executed_json(x, a.states);
        }
        print_json(&v)?;
    } else {
        println!("scenario {}  planner {}", scenario.name, planner.name());
        println!(
            "status            {}{}",
            o.status,
            o.message
                .as_ref()
                .map(|m| format!(" ({m})"))
                .unwrap_or_default()
        );
        println!("iterations        {}", o.stats.iterations);
        println!("field evaluations {}", o.stats.field_evaluations);
        if o.stats.virtual_activations > 0 {
            println!(
                "virtual obstacle  {} activation(s)",
                o.stats.virtual_activations
            );
        }
        if a.repeat > 1 {
            println!(
                "plan time         {:.1} us median, {:.1} us p95 over {} runs",
                med * 1e6,
                p95 * 1e6,
                a.repeat
            );
        } else {
            println!(
                "plan time         {:.1} us (one run; --repeat N for a median)",
                med * 1e6
            );
        }
        println!(
            "joint increment   {:.4} rad (total joint travel)",
            m.joint_increment_rad
        );
        println!("tool path length  {:.1} mm", m.ee_path_length_m * 1e3);
        println!(
            "min clearance     {:.1} mm (planning model: arm points to envelope spheres)",
            m.min_clearance_m * 1e3
        );
        println!("largest step      {:.4} rad", m.max_joint_step_rad);
        println!(
            "start             {}",
            fmt_vec(scenario.start.q.as_slice(), 4)
        );
        println!(
            "goal              {}",
            fmt_vec(scenario.goal.q.as_slice(), 4)
        );
        if let Some((x, v)) = &executed {
            println!(
                "executed          {} ({} states, {:.2} s, tracking error {:.4} rad)",
                x.mode.as_str(),
                x.states.len(),
                x.duration_s,
                x.max_tracking_error_rad
            );
            match &v.first_contact {
                Some(c) => println!(
                    "collision         YES: {} touched {} at t = {:.3} s, {:.1} mm deep",
                    c.link,
                    c.obstacle,
                    c.t,
                    c.depth_m * 1e3
                ),
                None => println!(
                    "collision         none (exact check of the real link geometry, continuous)"
                ),
            }
            if let Some(at) = &v.min_clearance_at {
                println!(
                    "clearance         {:.1} mm to obstacles ({} to {} at t = {:.3} s)",
                    v.min_clearance_m * 1e3,
                    at.link,
                    at.obstacle,
                    at.t
                );
            }
            println!(
                "floor / self      {:.1} mm / {:.1} mm",
                v.min_floor_clearance_m * 1e3,
                v.min_self_clearance_m * 1e3
            );
        }
    }
    if executed.as_ref().is_some_and(|(_, v)| v.collision) {
        return Ok(Outcome::Failed);
    }
    Ok(if o.status == planner::PlanStatus::Reached {
        Outcome::Ok
    } else {
        Outcome::Failed
    })
}

/// JSON has no infinity: `null` for a non-finite value.
pub fn finite_or_null(v: f64) -> serde_json::Value {
    if v.is_finite() {
        json!(v)
    } else {
        serde_json::Value::Null
    }
}

/// Execute a path of `scenario` and check it exactly (settings from its `[execution]`).
pub fn execute_and_check(
    scenario: &Scenario,
    path: &[crate::math::Joints],
    kinematic: bool,
) -> Result<(Execution, Verdict)> {
    let mut settings = ExecutionSettings::from_table(&scenario.file, scenario.execution.as_ref())?;
    if kinematic {
        settings.mode = Mode::Kinematic;
    }
    let rm = std::sync::Arc::new(RobotCollisionModel::new(scenario.robot.clone()));
    execute_and_check_with(scenario, path, &settings, rm)
}

/// Execute a path among `scenario`'s obstacles with `settings` and check it exactly.
pub fn execute_and_check_with(
    scenario: &Scenario,
    path: &[crate::math::Joints],
    settings: &ExecutionSettings,
    rm: std::sync::Arc<RobotCollisionModel>,
) -> Result<(Execution, Verdict)> {
    let x = execute(&scenario.robot, &scenario.obstacles, path, settings)
        .map_err(|e| Error::runtime(e.to_string()))?;
    let checker = ExactChecker::new(rm, &scenario.obstacles, CheckOptions::default())
        .map_err(Error::runtime)?;
    let v = check_execution(&checker, &x, settings);
    Ok((x, v))
}

/// The `"executed"` object of the JSON output.
pub fn executed_json((x, v): &(Execution, Verdict), states: bool) -> serde_json::Value {
    let mut e = json!({
        "mode": x.mode.as_str(),
        "collision": v.collision,
        "first_contact": v.first_contact.as_ref().map(|c| json!({"t": c.t, "link": c.link, "obstacle": c.obstacle, "depth_m": c.depth_m, "point": c.point, "normal": c.normal})),
        "min_clearance_m": finite_or_null(v.min_clearance_m),
        "min_clearance_at": v.min_clearance_at.as_ref().map(|a| json!({"t": a.t, "link": a.link, "obstacle": a.obstacle})),
        "min_floor_clearance_m": finite_or_null(v.min_floor_clearance_m),
        "min_self_clearance_m": finite_or_null(v.min_self_clearance_m),
        "max_tracking_error_rad": x.max_tracking_error_rad,
        "duration_s": x.duration_s,
        "trajectory_duration_s": x.trajectory_duration_s,
        "states_checked": v.states,
        "exact_queries": v.exact_queries,
        "subdivisions": v.subdivisions,
    });
    if states {
        let st: Vec<Vec<f64>> = x
            .states
            .iter()
            .map(|s| std::iter::once(s.t).chain(s.q.iter().copied()).collect())
            .collect();
        e["states"] = json!(st);
    }
    e
}
