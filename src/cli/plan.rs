//! `apf-arm plan SCENARIO`: plan once (or N times for timing) and report the metrics.

use super::{Exit, planner_flag, print_json};
use apf_arm::error::{Error, Result};
use apf_arm::math::fmt_vec;
use apf_arm::planner::{self, PlanOutcome, Problem};
use apf_arm::planning_model::PlanningModel;
use apf_arm::record::run::{RunScene, write_run};
use apf_arm::run::{
    Executed, Judge, JudgedWorld, RunExecution, endpoint_contacts, execute_plan, finite, touched,
};
use apf_arm::scenario::Scenario;
use apf_arm::sim::execute::Mode;
use apf_arm::stats::percentile;
use clap::Args;
use serde_json::json;
use std::path::PathBuf;

/// `plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// The planner: a built-in one (improved-apf, cartesian-apf, sampling-apf, numerical-apf,
    /// genetic, rrt-connect) or a configuration of the scenario's `[planners.<name>]`.
    #[arg(long, default_value = "improved-apf")]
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
pub fn run(a: PlanArgs) -> Result<Exit> {
    let scenario = Scenario::load(&a.scenario)?;
    let planner =
        planner::from_scenario(&a.planner, &scenario).map_err(|e| planner_flag("--planner", e))?;
    let model = PlanningModel::for_planner(&scenario, &scenario.obstacles, planner.as_ref());
    // the start and the goal must be clear in the true geometry, whatever the model says
    if let Some((which, c)) = endpoint_contacts(&scenario)?.into_iter().next() {
        eprintln!(
            "error: the {which} is in collision in the true geometry: {} touches {} ({:.1} mm deep)",
            c.link,
            c.obstacle,
            c.depth_m * 1e3
        );
        return Ok(Exit::Failed);
    }
    let problem = Problem {
        model: &model,
        start: scenario.start.q,
        goal: scenario.goal.q,
        seed: a.seed,
        diagnostics: a.diagnostics || a.mcap.is_some(),
        time_limit: None,
    };
    // --execute: the judge (execution settings, collision model) and the world's checker
    // are ready before planning, so that bad input fails before any work is done
    let judge = match a.execute {
        true => Some(Judge::new(
            &scenario,
            a.kinematic.then_some(Mode::Kinematic),
        )?),
        false => None,
    };
    let checker = match &judge {
        Some(j) => Some(j.checker(&scenario.obstacles).map_err(Error::Internal)?),
        None => None,
    };
    let world = judge
        .as_ref()
        .zip(checker.as_ref())
        .map(|(judge, checker)| JudgedWorld {
            judge,
            checker,
            obstacles: &scenario.obstacles,
        });
    let mut times = Vec::with_capacity(a.repeat as usize);
    let mut first: Option<PlanOutcome> = None;
    for _ in 0..a.repeat {
        let o = planner.plan(&problem);
        times.push(o.stats.wall_time.as_secs_f64());
        first.get_or_insert(o);
    }
    let o = first.ok_or_else(|| Error::Internal("no plan was run".into()))?;
    let run = execute_plan(planner.as_ref(), &problem, o, world);
    if a.execute && run.plan.status != planner::PlanStatus::Reached {
        eprintln!(
            "not executed: the plan did not reach its goal ({})",
            run.plan.status
        );
    }
    let executed = match &run.execution {
        RunExecution::Executed(x) => Some(x.as_ref()),
        RunExecution::Failed(e) => return Err(Error::Internal(e.to_string())),
        RunExecution::NotExecuted => None,
    };
    let (o, m) = (&run.plan, &run.metrics);
    let med = percentile(&times, 50.0).unwrap_or(0.0);
    let p95 = percentile(&times, 95.0).unwrap_or(0.0);
    if let Some(file) = &a.mcap {
        let scene = RunScene {
            scenario: &scenario,
            model: &model,
            trial: None,
        };
        write_run(file, scene, &run)?;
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
            "min_clearance_m": finite(m.min_clearance_m),
            "max_joint_step_rad": m.max_joint_step_rad,
            "waypoints": m.waypoints,
            "start": scenario.start.q.as_slice(),
            "goal": scenario.goal.q.as_slice(),
            "params": planner.params_json(),
            "path": path,
        });
        if let (true, Some(d)) = (a.diagnostics, &o.diagnostics) {
            v["diagnostics"] = serde_json::to_value(d)?;
        }
        if let Some(x) = executed {
            v["executed"] = executed_json(x, a.states)?;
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
        if let Some(Executed {
            execution: x,
            verdict: v,
        }) = executed
        {
            println!(
                "executed          {} ({} states, {:.2} s, tracking error {:.4} rad)",
                x.mode.as_str(),
                x.states.len(),
                x.duration_s,
                x.max_tracking_error_rad
            );
            match (&v.first_contact, v.max_penetration()) {
                (Some(c), Some(p)) => println!(
                    "collision         YES: {}; {} contact interval(s), {:.3} s in contact, deepest {:.1} mm ({} in {} at t = {:.3} s)",
                    touched(c),
                    v.contacts.len(),
                    v.contact_time_s(),
                    p.depth_m * 1e3,
                    p.link,
                    p.obstacle,
                    p.t
                ),
                _ => println!(
                    "collision         none (exact check of the real link geometry, continuous)"
                ),
            }
            if v.uncertified_pieces > 0 {
                println!(
                    "uncertified       {} piece(s) of the motion could not be certified clear (first at t = {:.4} s)",
                    v.uncertified_pieces,
                    v.first_uncertified.map_or(0.0, |f| f[0])
                );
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
    if executed.is_some_and(|x| x.verdict.collision) {
        return Ok(Exit::Failed);
    }
    Ok(if o.status == planner::PlanStatus::Reached {
        Exit::Ok
    } else {
        Exit::Failed
    })
}

/// The `"executed"` object of the JSON output: the run's [`apf_arm::run::ExecutionReport`], with every
/// executed state `[t, q1..q6]` when `states` is set.
fn executed_json(x: &Executed, states: bool) -> Result<serde_json::Value> {
    let mut e = serde_json::to_value(x.report())?;
    if states {
        let st: Vec<Vec<f64>> = x
            .execution
            .states
            .iter()
            .map(|s| std::iter::once(s.t).chain(s.q.iter().copied()).collect())
            .collect();
        e["states"] = json!(st);
    }
    Ok(e)
}
