//! Pieces the planners share: the validity of the endpoints in the planning model and the
//! naming of a stall (every planner); for the gradient-following APF planners in joint space
//! (the improved APF of Algorithm 1, the numerical-gradient and sampling baselines) the
//! step-size rule of Eq. 12, the step with the joint-limit handling of Solution 3, the
//! no-progress stall watch and the ending of the loop.
//!
//! Units: rad for joint-space quantities, metres for distances.

use super::field::{self, FieldScratch};
use super::{PlanStatus, Problem};
use crate::math::{DOF, Joints};
use crate::planning_model::PlanningModel;

/// Step size `lambda` of Eq. 12: `base + goal_gain * goal_dist + obstacle_gain * d_obs`, with
/// `goal_dist = |q - q_goal|` (rad) and `d_obs` the nearest point-sphere distance (m) clamped
/// to `[0, d0]` (`d0` when there is no obstacle).
#[inline]
pub fn step_size(
    base: f64,
    goal_gain: f64,
    obstacle_gain: f64,
    goal_dist: f64,
    nearest: Option<f64>,
    d0: f64,
) -> f64 {
    let d_obs = nearest.map_or(d0, |d| d.clamp(0.0, d0));
    base + goal_gain * goal_dist + obstacle_gain * d_obs
}

/// The next configuration `q + lambda * (f_att + push)`, clamped to the joint limits.
///
/// With `joint_limit_scaling` (Solution 3), where the step would take a joint past a limit,
/// the repulsive part `push` of that joint's step is scaled down (a per-joint `k`) so that
/// the step stops at the limit; the clamp then catches what the attraction alone overshoots.
/// `push` is the repulsion plus, for the improved APF, the virtual obstacle's force.
#[inline]
pub fn limited_step(
    model: &PlanningModel,
    q: &Joints,
    lambda: f64,
    f_att: &Joints,
    push: &Joints,
    joint_limit_scaling: bool,
) -> Joints {
    let mut step = lambda * (f_att + push);
    if joint_limit_scaling {
        for i in 0..DOF {
            let next = q[i] + step[i];
            let bound = if next > model.upper[i] {
                model.upper[i]
            } else if next < model.lower[i] {
                model.lower[i]
            } else {
                continue;
            };
            let rep = lambda * push[i];
            let att = lambda * f_att[i];
            // Reduce this joint's repulsive gain so that the step stops at the limit.
            if rep != 0.0 && (bound - q[i]) * rep > 0.0 {
                let s = ((bound - q[i] - att) / rep).clamp(0.0, 1.0);
                step[i] = att + s * rep;
            }
        }
    }
    Joints::from_fn(|i, _| (q[i] + step[i]).clamp(model.lower[i], model.upper[i]))
}

/// Watches progress toward the goal: a stall is `window` cycles without getting `progress`
/// (same unit as the distances fed in) closer than the best distance so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProgressWatch {
    /// Best distance to the goal so far.
    pub best: f64,
    /// Cycle of the last progress.
    pub last: usize,
}

impl Default for ProgressWatch {
    fn default() -> Self {
        ProgressWatch {
            best: f64::INFINITY,
            last: 0,
        }
    }
}

impl ProgressWatch {
    /// Record the distance `dist` of cycle `it` (progress when it beats the best by more
    /// than `progress`).
    #[inline]
    pub fn update(&mut self, it: usize, dist: f64, progress: f64) {
        if dist < self.best - progress {
            self.best = dist;
            self.last = it;
        }
    }

    /// `true` when cycle `it` is `window` or more cycles after the last progress.
    #[inline]
    pub fn stalled(&self, it: usize, window: usize) -> bool {
        it - self.last >= window
    }

    /// Start a fresh window at cycle `it` from distance `dist`.
    #[inline]
    pub fn reset(&mut self, it: usize, dist: f64) {
        self.best = dist;
        self.last = it;
    }
}

/// Validity of the endpoints in the planning model, shared by the planners.
pub fn check_endpoints(
    problem: &Problem,
    scratch: &mut FieldScratch,
) -> Option<(PlanStatus, String)> {
    let m = problem.model;
    if let Some(bad) = check_limits(problem) {
        return Some(bad);
    }
    let c = field::clearance(m, &problem.start, scratch);
    if c < 0.0 {
        return Some((
            PlanStatus::InvalidStart,
            format!("start inside an envelope sphere ({:.1} mm)", c * 1e3),
        ));
    }
    let c = field::clearance(m, &problem.goal, scratch);
    if c < 0.0 {
        return Some((
            PlanStatus::InvalidGoal,
            format!("goal inside an envelope sphere ({:.1} mm)", c * 1e3),
        ));
    }
    None
}

/// The endpoints are finite and within the joint limits (for planners that check the rest
/// of their validity in the true geometry).
pub fn check_limits(problem: &Problem) -> Option<(PlanStatus, String)> {
    let m = problem.model;
    if !crate::math::all_finite(problem.start.as_slice()) || !m.within_limits(&problem.start) {
        return Some((
            PlanStatus::InvalidStart,
            "start outside the joint limits".into(),
        ));
    }
    if !crate::math::all_finite(problem.goal.as_slice()) || !m.within_limits(&problem.goal) {
        return Some((
            PlanStatus::InvalidGoal,
            "goal outside the joint limits".into(),
        ));
    }
    None
}

/// The joint (if any) sitting at a limit.
pub fn joint_at_limit(problem: &Problem, q: &Joints) -> Option<usize> {
    let m = problem.model;
    (0..DOF).find(|&i| (q[i] - m.lower[i]).abs() < 1e-9 || (q[i] - m.upper[i]).abs() < 1e-9)
}

/// Turn a stall into `LocalMinimum` or, when a joint sits at its limit, `JointLimit`.
pub fn stall_status(
    problem: &Problem,
    q: &Joints,
    what: PlanStatus,
) -> (PlanStatus, Option<String>) {
    match joint_at_limit(problem, q) {
        Some(j) => (
            PlanStatus::JointLimit,
            Some(format!(
                "stalled with {} at its limit",
                problem.model.robot.joints[j].name
            )),
        ),
        None => (what, None),
    }
}

/// The end of a loop that stopped at `q` with `ended` (status, message), ending `path`:
/// within `tolerance` of the goal counts as reached even after the last cycle; an iteration
/// limit with a joint at its limit is `JointLimit`; a reached path ends exactly at the goal.
pub fn conclude(
    problem: &Problem,
    q: &Joints,
    tolerance: f64,
    ended: (PlanStatus, Option<String>),
    path: &mut Vec<Joints>,
) -> (PlanStatus, Option<String>) {
    let goal = problem.goal;
    let (mut status, mut message) = ended;
    if status == PlanStatus::IterationLimit && (q - goal).norm() <= tolerance {
        status = PlanStatus::Reached;
    }
    if status == PlanStatus::IterationLimit {
        (status, message) = stall_status(problem, q, PlanStatus::IterationLimit);
    }
    if status == PlanStatus::Reached && *q != goal {
        path.push(goal);
    }
    (status, message)
}
