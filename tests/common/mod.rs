//! Helpers shared by the integration tests: running the `apf-arm` binary as a user would,
//! and one plan of a scenario executed and checked through the library.
#![allow(dead_code)] // each test crate uses some of them

use std::path::Path;
use std::process::{Command, Output};

/// The `apf-arm` binary, to be run from the crate's root (where `scenarios/` is).
pub fn apf_arm() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_apf-arm"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// Run `apf-arm args` from `dir`.
pub fn run_in(dir: &Path, args: &[&str]) -> Output {
    let mut c = apf_arm();
    c.args(args).current_dir(dir).output().expect("run apf-arm")
}

/// Run `apf-arm args` from the crate's root.
pub fn run(args: &[&str]) -> Output {
    run_in(Path::new(env!("CARGO_MANIFEST_DIR")), args)
}

/// `planner`'s plan of `s`, executed (`mode`, or the scenario's) and checked, as `plan
/// --execute` runs it: its status, the executed run, and the checker that judged it. Panics
/// when the plan did not reach its goal (nothing executed).
pub fn plan_and_execute(
    s: &apf_arm::scenario::Scenario,
    planner: &str,
    mode: Option<apf_arm::sim::execute::Mode>,
) -> (
    apf_arm::planner::PlanStatus,
    apf_arm::run::Executed,
    apf_arm::sim::check::ExactChecker,
) {
    use apf_arm::run::{Judge, JudgedWorld, RunExecution, plan_execute_check};
    let p = apf_arm::planner::from_scenario(planner, s).unwrap();
    let model = apf_arm::planning_model::PlanningModel::for_planner(s, &s.obstacles, p.as_ref());
    let judge = Judge::new(s, mode).unwrap();
    let checker = judge.checker(&s.obstacles).unwrap();
    let problem = apf_arm::planner::Problem::new(&model, s.start.q, s.goal.q);
    let run = plan_execute_check(
        p.as_ref(),
        &problem,
        Some(JudgedWorld {
            judge: &judge,
            checker: &checker,
            obstacles: &s.obstacles,
        }),
    );
    let RunExecution::Executed(x) = run.execution else {
        panic!("{} {planner}: {:?}", s.name, run.plan.status)
    };
    (run.plan.status, *x, checker)
}
