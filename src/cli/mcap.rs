//! Writing a run (plan, and execution if any) to an MCAP file for Foxglove: shared by
//! `plan --mcap`, `reproduce --mcap` and `study --mcap`.

use super::study::McapMode;
use crate::error::Result;
use crate::planner::{PlanOutcome, Planner, Problem};
use crate::planning_model::PlanningModel;
use crate::record::{
    Contact, DEFAULT_PLANNER_DT_S, EventLevel, EventTime, Recorder, RecorderOptions,
};
use crate::scenario::Scenario;
use crate::sim::check::Verdict;
use crate::sim::execute::Execution;
use crate::study::trial::{Outcome, StudyContext, TrialRun};
use std::path::Path;

/// Decimation of `/tf` during execution (every state still goes to `/joint_states`).
pub const TF_DECIMATION: usize = 4;

/// One run to record.
pub struct Run<'a> {
    /// The scenario (its obstacles are the ones drawn).
    pub scenario: &'a Scenario,
    /// The planning model used.
    pub model: &'a PlanningModel,
    /// The planner.
    pub planner: &'a dyn Planner,
    /// The seed of the plan.
    pub seed: u64,
    /// The trial index, in a study.
    pub trial: Option<u64>,
    /// The plan (with diagnostics for the iteration plots and force arrows).
    pub plan: &'a PlanOutcome,
    /// The execution and its verdict, if executed.
    pub executed: Option<(&'a Execution, &'a Verdict)>,
}

/// Write `run` to `path` (atomically: a temp file, renamed when complete).
pub fn record_run(path: &Path, run: &Run) -> Result<()> {
    let mut rec = Recorder::create(path, RecorderOptions::default())?;
    write_run(&mut rec, run)?;
    rec.finish()
}

/// Log `run` into `rec` (setup, plan, execution, contacts, events); the caller finishes it.
pub fn write_run(rec: &mut Recorder, run: &Run) -> Result<()> {
    rec.log_setup(
        run.scenario,
        run.model,
        run.planner.name(),
        &run.planner.params_json(),
        run.seed,
        run.trial,
    )?;
    rec.log_plan(
        run.model,
        &run.plan.path,
        run.plan.diagnostics.as_deref(),
        DEFAULT_PLANNER_DT_S,
    )?;
    rec.log_plan_outcome(run.plan.status, run.plan.message.as_deref())?;
    if let Some((x, v)) = run.executed {
        let states: Vec<_> = x.states.iter().map(|s| (s.t, s.q, s.qd)).collect();
        rec.log_executed_states(run.model, &states, TF_DECIMATION)?;
        let contacts: Vec<Contact> = v
            .contacts
            .iter()
            .map(|c| Contact {
                t: c.t,
                point: c.point.into(),
                normal: c.normal.into(),
                depth: c.depth_m,
                link: c.link.clone(),
                obstacle: c.obstacle.clone(),
            })
            .collect();
        rec.log_contacts(&contacts)?;
        let end = x.duration_s;
        let (level, text) = match &v.first_contact {
            Some(c) => (
                EventLevel::Error,
                format!(
                    "executed with a collision: {} touched {} at t = {:.3} s",
                    c.link, c.obstacle, c.t
                ),
            ),
            None => (
                EventLevel::Info,
                format!(
                    "executed without contact; min clearance {:.1} mm",
                    v.min_clearance_m.min(1e9) * 1e3
                ),
            ),
        };
        rec.log_event(EventTime::Execution(end), level, &text)?;
    }
    Ok(())
}

/// Re-run the selected (trial, planner) pairs of a finished trial with diagnostics and write
/// `DIR/mcap/trial-<index>-<planner>.mcap`. Failures to write are reported on stderr and do
/// not stop the study.
pub fn log_trial(ctx: &StudyContext, dir: &Path, run: &TrialRun, mode: McapMode) {
    let dir = dir.join("mcap");
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("warning: cannot create {}: {e}", dir.display());
        return;
    }
    let Some(start) = run.trial.start else { return };
    let scenario = Scenario {
        obstacles: run.trial.obstacles.clone(),
        ..ctx.scenario.clone()
    };
    let model = PlanningModel::with_obstacles(&scenario, &run.trial.obstacles);
    for (pi, (planner, rec)) in ctx.planners.iter().zip(&run.records).enumerate() {
        let wanted = match mode {
            McapMode::None => false,
            McapMode::Failures => {
                rec.outcome != Outcome::Success && rec.outcome != Outcome::Invalid
            }
            McapMode::All => rec.outcome != Outcome::Invalid,
        };
        if !wanted {
            continue;
        }
        let seed = crate::study::trial::planner_seed(ctx.seed, run.trial.index, pi);
        let plan = planner.plan(&Problem {
            model: &model,
            start,
            goal: run.trial.goal,
            seed,
            diagnostics: true,
        });
        let executed = if plan.status == crate::planner::PlanStatus::Reached {
            match crate::cli::plan::execute_and_check_with(
                &scenario,
                &plan.path,
                &ctx.execution,
                ctx.collision.clone(),
            ) {
                Ok(x) => Some(x),
                Err(e) => {
                    eprintln!("warning: trial {} {}: {e}", run.trial.index, planner.name());
                    None
                }
            }
        } else {
            None
        };
        let path = dir.join(format!("trial-{}-{}.mcap", run.trial.index, planner.name()));
        let r = Run {
            scenario: &scenario,
            model: &model,
            planner: planner.as_ref(),
            seed,
            trial: Some(run.trial.index),
            plan: &plan,
            executed: executed.as_ref().map(|(x, v)| (x, v)),
        };
        if let Err(e) = record_run(&path, &r) {
            eprintln!("warning: {e}");
        }
    }
}
