//! Planners: one trait, one problem type, one outcome type (OMPL's `PlannerStatus` shape).
//!
//! A planning failure is an outcome ([`PlanStatus`]), not an error. Every planner reports the
//! same [`PlanStats`]; the field-evaluation count is what the paper's speed claim is about.

pub mod cartesian_apf;
pub mod common;
pub mod field;
pub mod genetic;
pub mod improved_apf;
pub mod nearest;
pub mod numerical_apf;
pub mod params;
pub mod registry;
pub mod rrt_connect;
pub mod sampling_apf;
pub mod validity;

use crate::math::Joints;
use crate::planning_model::PlanningModel;
use serde::Serialize;
use std::time::Duration;

/// How a plan ended.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize, PartialOrd, Ord,
)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// The goal was reached within tolerance.
    Reached,
    /// Stalled where attraction and repulsion cancel (and the virtual obstacle did not help).
    LocalMinimum,
    /// The iteration cap was hit.
    IterationLimit,
    /// Stalled against a joint limit.
    JointLimit,
    /// The Jacobian became singular (Cartesian APF).
    Singular,
    /// The start lies outside the joint limits or inside an envelope.
    InvalidStart,
    /// The goal lies outside the joint limits or inside an envelope.
    InvalidGoal,
    /// A time budget ran out.
    Timeout,
    /// A non-finite number appeared.
    NumericalError,
    /// The arm entered an obstacle envelope (a planner that does not repel the whole arm:
    /// the Cartesian APF repels the tool only).
    Collision,
}

impl PlanStatus {
    /// Lower-case name, as in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            PlanStatus::Reached => "reached",
            PlanStatus::LocalMinimum => "local_minimum",
            PlanStatus::IterationLimit => "iteration_limit",
            PlanStatus::JointLimit => "joint_limit",
            PlanStatus::Singular => "singular",
            PlanStatus::InvalidStart => "invalid_start",
            PlanStatus::InvalidGoal => "invalid_goal",
            PlanStatus::Timeout => "timeout",
            PlanStatus::NumericalError => "numerical_error",
            PlanStatus::Collision => "collision",
        }
    }
}

impl std::fmt::Display for PlanStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A planning problem: the planning model, start and goal, a seed for randomized planners.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    /// What the planner sees.
    pub model: &'a PlanningModel,
    /// Start configuration (rad).
    pub start: Joints,
    /// Goal configuration (rad).
    pub goal: Joints,
    /// Seed of the planner's random stream (ignored by deterministic planners).
    pub seed: u64,
    /// Collect per-iteration diagnostics (costs nothing when false).
    pub diagnostics: bool,
    /// The plan's time budget: a planner still planning when it runs out ends with
    /// [`PlanStatus::Timeout`] (and the path so far). `None`: no budget. With a budget the
    /// result depends on the machine's speed, not only on the seed.
    pub time_limit: Option<Duration>,
    /// The plan is to be executed kinematically (the trajectory itself, no tracking error):
    /// the exact validity checkers then default to no world margin, the margin they keep
    /// for the physics tracking error ([`validity::Checker::default_margin_for`]).
    pub kinematic: bool,
}

impl<'a> Problem<'a> {
    /// The problem from `start` to `goal` in `model`: seed 0, no diagnostics, no time budget
    /// (set the fields that differ: `Problem { seed, ..Problem::new(m, a, b) }`).
    pub fn new(model: &'a PlanningModel, start: Joints, goal: Joints) -> Problem<'a> {
        Problem {
            model,
            start,
            goal,
            seed: 0,
            diagnostics: false,
            time_limit: None,
            kinematic: false,
        }
    }

    /// When the budget of a plan started at `t0` runs out.
    pub fn deadline(&self, t0: std::time::Instant) -> Option<std::time::Instant> {
        self.time_limit.map(|d| t0 + d)
    }
}

/// "the time budget of X s ran out after N iterations": the message of a timeout.
pub fn timeout_message(problem: &Problem, iterations: usize) -> String {
    format!(
        "the time budget of {} s ran out after {iterations} iterations",
        problem.time_limit.map_or(0.0, |d| d.as_secs_f64())
    )
}

/// A budget watch for a planner's loop: `expired()` reads the clock only every
/// `2^shift` calls (a clock read costs about as much as a tenth of an APF iteration).
#[derive(Debug, Clone, Copy)]
pub struct Deadline {
    at: Option<std::time::Instant>,
    calls: u32,
    mask: u32,
}

impl Deadline {
    /// The budget of `problem` for a plan started at `t0`, read every `2^shift` calls.
    pub fn new(problem: &Problem, t0: std::time::Instant, shift: u32) -> Deadline {
        Deadline {
            at: problem.deadline(t0),
            calls: 0,
            mask: (1u32 << shift.min(31)) - 1,
        }
    }

    /// The budget has run out (always `false` without one).
    #[inline]
    pub fn expired(&mut self) -> bool {
        let Some(at) = self.at else { return false };
        self.calls = self.calls.wrapping_add(1);
        self.calls & self.mask == 0 && std::time::Instant::now() >= at
    }
}

/// Counters every planner reports.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PlanStats {
    /// Iterations (cycles, generations, tree extensions).
    pub iterations: usize,
    /// Field evaluations (APF) or validity checks (GA, RRT).
    pub field_evaluations: usize,
    /// Wall time of the plan call.
    #[serde(serialize_with = "ser_secs")]
    pub wall_time: Duration,
    /// Worst Jacobian condition number met (Cartesian APF only).
    pub worst_condition: Option<f64>,
    /// How many times the virtual obstacle was switched on (improved APF only).
    pub virtual_activations: usize,
}

fn ser_secs<S: serde::Serializer>(d: &Duration, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(d.as_secs_f64())
}

/// Diagnostics of one iteration (collected only when [`Problem::diagnostics`] is set).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IterationDiag {
    /// Iteration number (0-based).
    pub iteration: usize,
    /// Attractive potential.
    pub u_att: f64,
    /// Repulsive potential.
    pub u_rep: f64,
    /// |F_att| after its clamp.
    pub f_att: f64,
    /// |F_rep| after its clamp.
    pub f_rep: f64,
    /// |F_rep_vir| (0 when the virtual obstacle is off).
    pub f_vir: f64,
    /// |F_total|.
    pub f_total: f64,
    /// Step size lambda (Eq. 12).
    pub lambda: f64,
    /// Joint-space distance to the goal (rad).
    pub goal_distance: f64,
    /// Nearest point-sphere distance (m), if there are obstacles.
    pub nearest_distance: Option<f64>,
    /// Which arm point is nearest.
    pub nearest_point: Option<usize>,
    /// Which sphere is nearest.
    pub nearest_sphere: Option<usize>,
    /// Which obstacle that sphere belongs to.
    pub nearest_obstacle: Option<usize>,
    /// The virtual obstacle is on this iteration.
    pub virtual_on: bool,
    /// Configuration at the start of the iteration (rad).
    pub q: Vec<f64>,
    /// Cartesian repulsive force on each arm point (for force arrows).
    pub point_forces: Vec<[f64; 3]>,
}

/// What a planner returns.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOutcome {
    /// How it ended.
    pub status: PlanStatus,
    /// The joint path from the start (first) to the last state reached (last); within the
    /// joint limits.
    pub path: Vec<Joints>,
    /// Counters and time.
    pub stats: PlanStats,
    /// Per-iteration diagnostics, when asked for.
    pub diagnostics: Option<Vec<IterationDiag>>,
    /// Human-readable note on the ending (e.g. which joint hit its limit).
    pub message: Option<String>,
}

impl PlanOutcome {
    /// The outcome of a plan that started at `t0`: its wall time stamped, then
    /// [`PlanOutcome::guard_finite`] applied. Every planner ends through this.
    pub fn finished(
        t0: std::time::Instant,
        status: PlanStatus,
        path: Vec<Joints>,
        mut stats: PlanStats,
        diagnostics: Option<Vec<IterationDiag>>,
        message: Option<String>,
    ) -> PlanOutcome {
        stats.wall_time = t0.elapsed();
        PlanOutcome {
            status,
            path,
            stats,
            diagnostics,
            message,
        }
        .guard_finite()
    }

    /// The numerical guard every planner's result passes through: when a waypoint holds a
    /// NaN or an infinity, the path is cut before it (every waypoint kept is finite) and the
    /// status becomes [`PlanStatus::NumericalError`], whatever the planner said. A finite
    /// outcome is returned unchanged.
    pub fn guard_finite(mut self) -> PlanOutcome {
        let Some(k) = self
            .path
            .iter()
            .position(|q| !crate::math::all_finite(q.as_slice()))
        else {
            return self;
        };
        self.path.truncate(k);
        if self.status != PlanStatus::NumericalError || self.message.is_none() {
            self.message = Some(format!(
                "non-finite configuration at waypoint {k} (the path is cut there)"
            ));
        }
        self.status = PlanStatus::NumericalError;
        self
    }
}

/// A motion planner over the planning model.
pub trait Planner: Send + Sync {
    /// Its name (as in `[planner.<name>]`, `[planners.<name>]` and `--planner`).
    fn name(&self) -> &str;
    /// The planning model it plans in, when it names one (a configuration's `model`);
    /// `None`: the scenario's (`[arm] model`).
    fn model(&self) -> Option<crate::planning_model::ModelKind> {
        None
    }
    /// The geometry its plans are valid in: the planning model's (every APF; RRT-Connect and
    /// the GA with `checker = "model"`), or the true one (`checker = "exact"`, whose motions
    /// the planner certified itself). A reached plan valid in the model is checked along its
    /// segments before execution ([`crate::metrics::PathMetrics::first_envelope_entry`]).
    fn validity(&self) -> validity::Checker {
        validity::Checker::Model
    }
    /// Plan from `problem.start` to `problem.goal`.
    fn plan(&self, problem: &Problem) -> PlanOutcome;
    /// Its parameters, as JSON (for reports and logs).
    fn params_json(&self) -> serde_json::Value;
}

/// The planners this build provides, by name (from [`registry::PLANNERS`]).
pub const AVAILABLE: [&str; registry::PLANNERS.len()] = registry::NAMES;

/// Build the planner `name`: a configuration of the scenario (`[planners.<name>]`: an
/// algorithm with its parameters and a planning model), or a built-in planner with the
/// parameters of the scenario's `[planner.<name>]` table.
pub fn from_scenario(
    name: &str,
    scenario: &crate::scenario::Scenario,
) -> crate::Result<Box<dyn Planner>> {
    match scenario.configs.get(name) {
        Some(c) => Ok(Box::new(Configured {
            name: name.to_string(),
            model: c.model,
            inner: registry::build_named(
                &c.algorithm,
                &scenario.file,
                &format!("planners.{name}"),
                Some(&c.table),
            )?,
        })),
        None => registry::build_named(
            name,
            &scenario.file,
            &format!("planner.{name}"),
            scenario.planners.get(name),
        )
        .map_err(|e| match e {
            crate::Error::UnknownPlanner { name, .. } => crate::Error::UnknownPlanner {
                name,
                available: names(scenario),
            },
            e => e,
        }),
    }
}

/// The planners a scenario can name: the built-in ones, then its configurations.
pub fn names(scenario: &crate::scenario::Scenario) -> Vec<String> {
    AVAILABLE
        .iter()
        .map(|s| s.to_string())
        .chain(scenario.configs.keys().cloned())
        .collect()
}

/// A named configuration of a built-in planner (`[planners.<name>]`).
pub struct Configured {
    /// The configuration's name.
    pub name: String,
    /// Its planning model, if it names one.
    pub model: Option<crate::planning_model::ModelKind>,
    /// The planner, with the configuration's parameters.
    pub inner: Box<dyn Planner>,
}

impl Planner for Configured {
    fn name(&self) -> &str {
        &self.name
    }

    fn model(&self) -> Option<crate::planning_model::ModelKind> {
        self.model
    }

    fn validity(&self) -> validity::Checker {
        self.inner.validity()
    }

    fn plan(&self, problem: &Problem) -> PlanOutcome {
        self.inner.plan(problem)
    }

    fn params_json(&self) -> serde_json::Value {
        let mut v = self.inner.params_json();
        if let Some(o) = v.as_object_mut() {
            o.insert("algorithm".into(), self.inner.name().into());
            if let Some(m) = self.model {
                o.insert("model".into(), m.as_str().into());
            }
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(status: PlanStatus, path: Vec<Joints>) -> PlanOutcome {
        PlanOutcome {
            status,
            path,
            stats: PlanStats::default(),
            diagnostics: None,
            message: None,
        }
    }

    #[test]
    fn guard_cuts_a_non_finite_path_and_reports_numerical_error() {
        let a = Joints::repeat(0.1);
        let b = Joints::repeat(0.2);
        let mut nan = b;
        nan[3] = f64::NAN;
        let mut inf = b;
        inf[0] = f64::NEG_INFINITY;
        for bad in [nan, inf] {
            let o = outcome(PlanStatus::Reached, vec![a, b, bad, a]).guard_finite();
            assert_eq!(o.status, PlanStatus::NumericalError);
            assert_eq!(o.path, vec![a, b]);
            let msg = o.message.unwrap();
            assert!(msg.contains("waypoint 2"), "{msg}");
        }
        // A planner's own numerical message is kept.
        let mut o = outcome(PlanStatus::NumericalError, vec![a, nan]);
        o.message = Some("non-finite configuration at iteration 7".into());
        let o = o.guard_finite();
        assert_eq!(o.path, vec![a]);
        assert_eq!(
            o.message.as_deref(),
            Some("non-finite configuration at iteration 7")
        );
        // A finite outcome passes unchanged, whatever its status.
        for s in [PlanStatus::Reached, PlanStatus::LocalMinimum] {
            let o = outcome(s, vec![a, b]);
            assert_eq!(o.clone().guard_finite(), o);
        }
    }
}
