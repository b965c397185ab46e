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
    /// The scenario file (TOML). Not with --from-study.
    #[arg(required_unless_present = "from_study")]
    pub scenario: Option<PathBuf>,
    /// The planner: a built-in one (improved-apf, cartesian-apf, sampling-apf, numerical-apf,
    /// genetic, rrt-connect) or a configuration of the scenario's `[planners.<name>]`
    /// [default: improved-apf; with --from-study, the study's first planner].
    #[arg(long)]
    pub planner: Option<String>,
    /// Replay one trial of the study in DIR from its record (not from the random stream):
    /// the same start, goal, obstacle placements and planner seed, planned, executed and
    /// checked as in the study; reports whether every field of the new record equals the
    /// old (timing apart; exit 1 if not).
    #[arg(long, value_name = "DIR", requires = "trial", conflicts_with_all = ["scenario", "seed", "repeat", "execute", "kinematic", "diagnostics"])]
    pub from_study: Option<PathBuf>,
    /// With --from-study: the trial index.
    #[arg(long, requires = "from_study")]
    pub trial: Option<u64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Plan N times and report the median and 95th percentile of the plan time.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub repeat: u32,
    /// With --json: include per-iteration diagnostics (U_att, U_rep, forces, lambda, ...).
    #[arg(long, requires = "json")]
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
    /// With --execute --json (or --from-study --json): include every executed state [t, q1..q6].
    #[arg(long, requires = "json")]
    pub states: bool,
    /// Write the run (plan, iterations, forces, execution, contacts) to this MCAP file for
    /// Foxglove (assets/foxglove-layout.json).
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
}

/// Run `plan`.
pub fn run(a: PlanArgs) -> Result<Exit> {
    if let Some(dir) = &a.from_study {
        return replay(&a, dir);
    }
    if a.trial.is_some() {
        // (clap's `requires` lets it pass beside a scenario, which --from-study conflicts with)
        return Err(super::usage("--trial needs --from-study DIR"));
    }
    if a.states && !a.execute {
        return Err(super::usage("--states needs --execute (or --from-study)"));
    }
    let file = a
        .scenario
        .as_ref()
        .ok_or_else(|| super::usage("a scenario file is needed"))?;
    let scenario = Scenario::load(file)?;
    let name = a.planner.as_deref().unwrap_or("improved-apf");
    let planner =
        planner::from_scenario(name, &scenario).map_err(|e| planner_flag("--planner", e))?;
    let model = PlanningModel::for_planner(&scenario, &scenario.obstacles, planner.as_ref());
    // the start and the goal must be clear in the true geometry, whatever the model says
    // (bad input, as an unreachable pose is: exit 2, naming the file and the key)
    if let Some((which, c)) = endpoint_contacts(&scenario)?.into_iter().next() {
        return Err(apf_arm::Error::input(
            file,
            which,
            format!(
                "the {which} is in collision in the true geometry: {} touches {} ({:.1} mm deep)",
                c.link,
                c.obstacle,
                c.depth_m * 1e3
            ),
        ));
    }
    let mut problem = Problem {
        seed: a.seed,
        diagnostics: a.diagnostics || a.mcap.is_some(),
        ..Problem::new(&model, scenario.start.q, scenario.goal.q)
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
    // (the plan's margins follow the execution it is for)
    problem.kinematic = judge
        .as_ref()
        .is_some_and(|j| j.settings.mode == Mode::Kinematic);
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
        if let Some(ck) = &checker {
            // the checker's rules, so that a reader can check the same pairs
            v["checker"] = json!({
                "contact_tolerance_m": ck.tolerance(),
                "floor": true,
                "self_pairs": ck.self_pairs(),
            });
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

/// `plan --from-study DIR --trial N`: rebuild the trial from its record, run it as the study
/// did, and compare the records.
fn replay(a: &PlanArgs, dir: &std::path::Path) -> Result<Exit> {
    use apf_arm::study::replay;
    use apf_arm::study::trial::McapMode;
    let trial = a
        .trial
        .ok_or_else(|| super::usage("--from-study needs --trial N"))?;
    let mode = if a.mcap.is_some() || a.states {
        McapMode::All
    } else {
        McapMode::None
    };
    let r = replay::replay(dir, trial, a.planner.as_deref(), mode)?;
    let new = r
        .run
        .records
        .first()
        .ok_or_else(|| Error::Internal("no record".into()))?;
    if let Some(file) = &a.mcap {
        let run = r.run.runs.first().and_then(|x| x.as_ref());
        let model = run.and_then(|x| r.run.models.iter().find(|m| m.kind == x.model));
        match (run, model) {
            (Some(run), Some(model)) => {
                let scenario = Scenario {
                    obstacles: r.run.trial.obstacles.clone(),
                    ..r.context.scenario.clone()
                };
                let scene = RunScene {
                    scenario: &scenario,
                    model,
                    trial: Some(trial),
                };
                write_run(file, scene, run)?;
                eprintln!("wrote {}", file.display());
            }
            _ => eprintln!("--mcap: the trial was not planned (invalid): nothing to log"),
        }
    }
    let identical = r.differences.is_empty();
    if a.json {
        let states = match (a.states, r.run.runs.first().and_then(|x| x.as_ref())) {
            (true, Some(run)) => run.executed().map(|x| {
                x.execution
                    .states
                    .iter()
                    .map(|s| {
                        let mut v = vec![s.t];
                        v.extend(s.q.iter());
                        v
                    })
                    .collect::<Vec<_>>()
            }),
            _ => None,
        };
        let differences: Vec<_> = r
            .differences
            .iter()
            .map(|(k, a, b)| json!({"field": k, "recorded": a, "replayed": b}))
            .collect();
        print_json(&json!({
            "study": dir.display().to_string(),
            "trial": trial,
            "planner": new.planner,
            "identical": identical,
            "differences": differences,
            "record": new,
            "recorded": r.recorded,
            "states": states,
        }))?;
    } else {
        println!(
            "replayed trial {trial} of {}, planner {} ({} execution), rebuilt from its record",
            dir.display(),
            new.planner,
            r.context.judge.settings.mode.as_str()
        );
        println!(
            "outcome           {} (recorded {})",
            new.outcome.as_str(),
            r.recorded.outcome.as_str()
        );
        if let Some(m) = &new.message {
            println!("message           {m}");
        }
        let mm = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{:.6} mm", v * 1e3));
        println!(
            "min clearance     {} (recorded {})",
            mm(new.min_clearance_m),
            mm(r.recorded.min_clearance_m)
        );
        if identical {
            println!("reproduces the record: every field identical (plan time apart)");
        } else {
            println!(
                "DIFFERS from the record in {} field(s):",
                r.differences.len()
            );
            for (k, a, b) in &r.differences {
                println!("  {k}: recorded {a}, replayed {b}");
            }
        }
    }
    Ok(if identical { Exit::Ok } else { Exit::Failed })
}
