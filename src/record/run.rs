//! Writing one [`Run`] (its plan with the per-iteration diagnostics, and its execution and
//! verdict if any) to an MCAP file: what `plan --mcap`, `reproduce --mcap` and
//! `study --mcap` write, each from the run it reports.

use super::{Contact, DEFAULT_PLANNER_DT_S, EventLevel, EventTime, Recorder, RecorderOptions};
use crate::error::Result;
use crate::planning_model::PlanningModel;
use crate::run::{Run, touched};
use crate::scenario::Scenario;
use std::path::Path;

/// Decimation of `/tf` during execution (every state still goes to `/joint_states`).
pub const TF_DECIMATION: usize = 4;

/// What a run was planned in: the scenario (whose obstacles are the ones drawn: a trial's
/// jittered ones in a study) and the planning model, and the trial index in a study.
#[derive(Clone, Copy)]
pub struct RunScene<'a> {
    /// The scenario, with the obstacles of the run.
    pub scenario: &'a Scenario,
    /// The planning model of the run.
    pub model: &'a PlanningModel,
    /// The trial index, in a study.
    pub trial: Option<u64>,
}

/// Write `run` to `path` (atomically: a temp file, renamed when complete).
pub fn write_run(path: &Path, scene: RunScene, run: &Run) -> Result<()> {
    let mut rec = Recorder::create(path, RecorderOptions::default())?;
    log_run(&mut rec, scene, run)?;
    rec.finish()
}

/// Log `run` into `rec` (setup, plan, execution, contacts, events); the caller finishes it.
pub fn log_run(rec: &mut Recorder, scene: RunScene, run: &Run) -> Result<()> {
    rec.log_setup(
        scene.scenario,
        scene.model,
        &run.planner,
        &run.params,
        run.seed,
        scene.trial,
    )?;
    rec.log_plan(
        scene.model,
        &run.plan.path,
        run.plan.diagnostics.as_deref(),
        DEFAULT_PLANNER_DT_S,
    )?;
    rec.log_plan_outcome(run.plan.status, run.plan.message.as_deref())?;
    if let Some(x) = run.executed() {
        let (x, v) = (&x.execution, &x.verdict);
        let states: Vec<_> = x.states.iter().map(|s| (s.t, s.q, s.qd)).collect();
        rec.log_executed_states(scene.model, &states, TF_DECIMATION)?;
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
        let (level, text) = match &v.first_contact {
            Some(c) => (
                EventLevel::Error,
                format!("executed with a collision: {}", touched(c)),
            ),
            None => (
                EventLevel::Info,
                format!(
                    "executed without contact; min clearance {:.1} mm",
                    v.min_clearance_m.min(1e9) * 1e3
                ),
            ),
        };
        rec.log_event(EventTime::Execution(x.duration_s), level, &text)?;
    }
    Ok(())
}
