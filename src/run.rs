//! One run: plan -> execute -> check, the unit every job repeats (`plan`, each planner of
//! `reproduce`, each (trial, planner) of a study).
//!
//! A [`Judge`] holds what judges a plan and stays the same across the runs of a scenario: the
//! execution settings (its `[execution]` table, parsed once) and the robot's collision model
//! (built once: its self pairs come from sampling configurations). For each world (a
//! scenario's obstacles, or a trial's jittered ones) the judge gives an exact checker
//! ([`Judge::checker`]); [`plan_execute_check`] then plans with a planner, executes a reached
//! plan (physics or kinematic) and checks the executed motion exactly, into a [`Run`].
//!
//! [`ExecutionReport`] is the one serialization of an executed and checked plan: `plan
//! --json` prints it, a study's trial records and the reproduction's results are built from
//! it. Nothing here does I/O.

use crate::error::Result;
use crate::math::Joints;
use crate::metrics::{PathMetrics, path_metrics};
use crate::planner::{PlanOutcome, PlanStatus, Planner, Problem};
use crate::planning_model::ModelKind;
use crate::robot::RobotModel;
use crate::scenario::Scenario;
use crate::scene::Obstacle;
use crate::sim::check::{
    CheckOptions, ClearanceAt, ContactReport, ExactChecker, Penetration, RobotCollisionModel,
    Verdict,
};
use crate::sim::execute::{
    ExecError, Execution, ExecutionSettings, Mode, check_execution, execute,
};
use serde::Serialize;
use std::sync::Arc;

/// What judges a plan: how it is executed, and the robot's collision model for the exact
/// check. Built once per scenario; shared by the runs (and threads) of a study.
#[derive(Clone)]
pub struct Judge {
    /// The execution settings (the scenario's `[execution]`, the mode possibly overridden).
    pub settings: ExecutionSettings,
    /// The robot's collision shapes and self pairs.
    pub collision: Arc<RobotCollisionModel>,
}

impl Judge {
    /// The judge of `scenario`: its `[execution]` table parsed and checked, `mode` (when
    /// given) overriding the table's, with the scenario's robot collision model.
    pub fn new(scenario: &Scenario, mode: Option<Mode>) -> Result<Judge> {
        let mut settings =
            ExecutionSettings::from_table(&scenario.file, scenario.execution.as_ref())?;
        if let Some(m) = mode {
            settings.mode = m;
        }
        Ok(Judge {
            settings,
            collision: scenario.collision.clone(),
        })
    }

    /// The robot.
    pub fn robot(&self) -> &RobotModel {
        &self.collision.robot
    }

    /// The exact checker of the world with `obstacles` (and the floor, and the arm itself).
    pub fn checker(&self, obstacles: &[Obstacle]) -> std::result::Result<ExactChecker, String> {
        ExactChecker::new(
            self.collision.clone(),
            obstacles,
            CheckOptions {
                tolerance: self.settings.contact_tolerance,
                ..Default::default()
            },
        )
    }

    /// Execute `path` among `obstacles` and check the executed motion with `checker` (built
    /// by [`Judge::checker`] for the same obstacles).
    pub fn execute_and_check(
        &self,
        checker: &ExactChecker,
        obstacles: &[Obstacle],
        path: &[Joints],
    ) -> std::result::Result<Executed, ExecError> {
        let execution = execute(self.robot(), obstacles, path, &self.settings)?;
        let verdict = check_execution(checker, &execution, &self.settings);
        Ok(Executed { execution, verdict })
    }
}

/// An executed plan and the exact checker's verdict on it.
#[derive(Debug, Clone)]
pub struct Executed {
    /// The executed motion.
    pub execution: Execution,
    /// What the exact check found along it.
    pub verdict: Verdict,
}

/// `Some(v)` for a finite `v`; `None` (JSON `null`) for an infinity, e.g. a clearance without
/// obstacles.
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// "`link` touched `obstacle` at t = ... s": how a contact is named in messages and logs.
pub fn touched(c: &ContactReport) -> String {
    format!("{} touched {} at t = {:.3} s", c.link, c.obstacle, c.t)
}

/// An executed and checked plan as it is written out (`plan --json`'s `executed`), and what
/// the trial records and the reproduction's results take from. SI units; `None` where a
/// clearance is infinite (nothing of that kind to be near).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExecutionReport {
    /// `physics` or `kinematic`.
    pub mode: &'static str,
    /// Any contact with an obstacle, the floor or the arm itself.
    pub collision: bool,
    /// The first contact in time.
    pub first_contact: Option<ContactReport>,
    /// Every contact interval (one per pair and interval: first touch, last observed contact,
    /// deepest observed point), in time order.
    pub contacts: Vec<ContactReport>,
    /// The deepest observed penetration over the motion (m, when, which pair).
    pub max_penetration: Option<Penetration>,
    /// Time in contact, summed over the contact intervals (from each first touch to its last
    /// observed contact), s.
    pub contact_time_s: f64,
    /// Pieces of the motion the continuous check could not certify (0 unless the motion
    /// jumps; see `Verdict::uncertified_pieces`).
    pub uncertified_pieces: usize,
    /// The first such piece, [start, end] s.
    pub first_uncertified: Option<[f64; 2]>,
    /// Smallest distance between the link geometry and the true obstacles, m.
    pub min_clearance_m: Option<f64>,
    /// When and between what it was met.
    pub min_clearance_at: Option<ClearanceAt>,
    /// A certified lower bound of the obstacle clearance over the whole motion, m: the true
    /// minimum lies between it and `min_clearance_m` (within the touching tolerance of it).
    pub min_clearance_certified_m: Option<f64>,
    /// Smallest distance between the moving links and the floor, m.
    pub min_floor_clearance_m: Option<f64>,
    /// Smallest distance between non-adjacent links, m.
    pub min_self_clearance_m: Option<f64>,
    /// Largest tracking error, rad (0 in kinematic mode).
    pub max_tracking_error_rad: f64,
    /// Duration of the executed motion (trajectory and settling), s.
    pub duration_s: f64,
    /// Duration of the trajectory, s.
    pub trajectory_duration_s: f64,
    /// States checked.
    pub states_checked: usize,
    /// Exact distance queries made.
    pub exact_queries: usize,
    /// Extra states examined by the continuous check's bisection.
    pub subdivisions: usize,
}

impl Executed {
    /// The report of this execution and its verdict.
    pub fn report(&self) -> ExecutionReport {
        let (x, v) = (&self.execution, &self.verdict);
        ExecutionReport {
            mode: x.mode.as_str(),
            collision: v.collision,
            first_contact: v.first_contact.clone(),
            contacts: v.contacts.clone(),
            max_penetration: v.max_penetration(),
            contact_time_s: v.contact_time_s(),
            uncertified_pieces: v.uncertified_pieces,
            first_uncertified: v.first_uncertified,
            min_clearance_m: finite(v.min_clearance_m),
            min_clearance_at: v.min_clearance_at.clone(),
            min_clearance_certified_m: finite(v.min_clearance_certified_m),
            min_floor_clearance_m: finite(v.min_floor_clearance_m),
            min_self_clearance_m: finite(v.min_self_clearance_m),
            max_tracking_error_rad: x.max_tracking_error_rad,
            duration_s: x.duration_s,
            trajectory_duration_s: x.trajectory_duration_s,
            states_checked: v.states,
            exact_queries: v.exact_queries,
            subdivisions: v.subdivisions,
        }
    }
}

/// The endpoints (`start`, `goal`) of `scenario` in contact with an obstacle, the floor or
/// the arm itself in the true geometry, each with its first contact.
pub fn endpoint_contacts(scenario: &Scenario) -> Result<Vec<(&'static str, ContactReport)>> {
    let checker = Judge::new(scenario, None)?
        .checker(&scenario.obstacles)
        .map_err(crate::Error::Internal)?;
    Ok([("start", scenario.start.q), ("goal", scenario.goal.q)]
        .into_iter()
        .filter_map(|(which, q)| checker.check(&[(0.0, q)]).first_contact.map(|c| (which, c)))
        .collect())
}

/// What a run did after planning.
#[derive(Debug, Clone)]
pub enum RunExecution {
    /// Not executed: the plan did not reach its goal, or no execution was asked for.
    NotExecuted,
    /// Executed and checked.
    Executed(Box<Executed>),
    /// The reached plan could not be executed.
    Failed(ExecError),
}

/// One planner's run on one problem: the plan, its metrics in the planning model, and its
/// execution with the exact verdict.
#[derive(Debug, Clone)]
pub struct Run {
    /// The planner's name.
    pub planner: String,
    /// The planner's parameters (for logs).
    pub params: serde_json::Value,
    /// The seed of the planner's random stream.
    pub seed: u64,
    /// The planning model it planned in.
    pub model: ModelKind,
    /// The plan.
    pub plan: PlanOutcome,
    /// Metrics of the planned path in the planning model.
    pub metrics: PathMetrics,
    /// The execution, if any.
    pub execution: RunExecution,
}

impl Run {
    /// The execution and its verdict, when the plan was executed.
    pub fn executed(&self) -> Option<&Executed> {
        match &self.execution {
            RunExecution::Executed(x) => Some(x),
            _ => None,
        }
    }
}

/// The world a run is executed and checked in: the true obstacles and their checker.
#[derive(Clone, Copy)]
pub struct JudgedWorld<'a> {
    /// The judge.
    pub judge: &'a Judge,
    /// The exact checker of `obstacles` (from [`Judge::checker`]).
    pub checker: &'a ExactChecker,
    /// The true obstacles.
    pub obstacles: &'a [Obstacle],
}

/// Plan `problem` with `planner`; when the plan reached its goal and `world` is given,
/// execute it there and check the executed motion exactly.
pub fn plan_execute_check(
    planner: &dyn Planner,
    problem: &Problem,
    world: Option<JudgedWorld>,
) -> Run {
    let plan = planner.plan(problem);
    execute_plan(planner, problem, plan, world)
}

/// The rest of [`plan_execute_check`] for a plan already made by `planner` for `problem`.
pub fn execute_plan(
    planner: &dyn Planner,
    problem: &Problem,
    plan: PlanOutcome,
    world: Option<JudgedWorld>,
) -> Run {
    let metrics = path_metrics(problem.model, &plan.path);
    let mut plan = plan;
    // A reached plan valid in the planning model must be so between its waypoints too: the
    // APFs never check their own steps (nor the last jump to the goal).
    if plan.status == PlanStatus::Reached
        && planner.validity() == crate::planner::validity::Checker::Model
        && let Some(e) = metrics.first_envelope_entry
    {
        plan.status = PlanStatus::Collision;
        plan.message = Some(format!(
            "the planned motion enters an envelope {}",
            e.describe()
        ));
    }
    let execution = match world {
        Some(w) if plan.status == PlanStatus::Reached => {
            match w
                .judge
                .execute_and_check(w.checker, w.obstacles, &plan.path)
            {
                Ok(x) => RunExecution::Executed(Box::new(x)),
                Err(e) => RunExecution::Failed(e),
            }
        }
        _ => RunExecution::NotExecuted,
    };
    Run {
        planner: planner.name().to_string(),
        params: planner.params_json(),
        seed: problem.seed,
        model: problem.model.kind,
        plan,
        metrics,
        execution,
    }
}
