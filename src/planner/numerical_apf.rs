//! APF by numerical gradient: Chen et al. 2023, Eq. 18-19 (their reference 23), a baseline.
//!
//! The improved APF's loop (Algorithm 1: the same clamps, the same step-size rule of Eq. 12,
//! the same joint-limit handling, the same stopping rules; see
//! [`improved_apf`](super::improved_apf)), but the gradient of the potential is taken by
//! central differences instead of the analytic `J^T (p - c) / |p - c|` of Eq. 14:
//!
//! `dU/dtheta_i = (U(q + eps e_i) - U(q - eps e_i)) / (2 eps)`,
//!
//! `2n` (12) evaluations of the potential per cycle (the code of [`field::potential`], with
//! `U_att` and `U_rep` kept apart so that their gradients can be clamped separately as
//! Algorithm 1 clamps `F_att` and `F_rep`). The paper writes the difference step as the
//! iteration step `h`; here it is `fd_step`, small, so that the numerical gradient follows
//! the same field as the analytic one.
//!
//! Differences from the improved APF, on purpose:
//! - no virtual obstacle (the simplest faithful baseline): a stall (forces cancelling, Eq. 15,
//!   or no progress in `stall_window` cycles) ends the plan as `LocalMinimum` (`JointLimit`
//!   with a joint at its limit);
//! - no per-point clamp of the repulsion (a numerical gradient of the total potential cannot
//!   tell the points apart); the total `|F_rep|` is clamped to `f_rep_max` as in Algorithm 1;
//! - the distance `d(q, q_obs)` of the step rule and the "a repulsion acts" test of the stall
//!   rule come from the 12 evaluations around `q` (their mean nearest distance; any active
//!   term), not from an evaluation at `q` itself, so the count stays at exactly `2n`.
//!
//! Configurations `q +- eps e_i` may lie up to `eps` outside the joint limits: they are only
//! evaluated, never added to the path. Units: rad, m, `k` in m^2.

use super::common::{ProgressWatch, limited_step, step_size};
use super::field::{self, FieldParams, FieldScratch, clamp_norm};
use super::improved_apf::{ImprovedApfParams, check_endpoints, stall_status};
use super::params::{CheckParams, non_negative, positive, positive_or_inf};
use super::{PlanOutcome, PlanStats, PlanStatus, Planner, Problem};
use crate::math::{DOF, Joints};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Parameters of [`NumericalApf`]: `[planner.numerical-apf]`. All optional; SI units. The
/// defaults of the keys shared with `[planner.improved-apf]` are the improved APF's.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct NumericalApfParams {
    /// Central-difference step `eps`, rad.
    pub fd_step: f64,
    /// Attractive gain `mu` (Eq. 4).
    pub mu: f64,
    /// Repulsive gain `k` (Eq. 5), m^2.
    pub k: f64,
    /// Influence distance `d0` (Eq. 5), m.
    pub d0: f64,
    /// Floor on distances in the repulsive terms, m.
    pub d_min: f64,
    /// Fade the repulsion out within this joint-space distance of the goal, rad (0: off).
    pub goal_fade: f64,
    /// Clamp on |F_att|, rad.
    pub f_att_max: f64,
    /// Clamp on the total |F_rep|, rad.
    pub f_rep_max: f64,
    /// `e1` of Eq. 12: the base step size.
    pub step_base: f64,
    /// `e2` of Eq. 12, 1/rad.
    pub step_goal: f64,
    /// `e3` of Eq. 12, 1/m.
    pub step_obstacle: f64,
    /// Goal tolerance on |q - q_goal|, rad.
    pub goal_tolerance: f64,
    /// Local-minimum threshold, relative: `|F_att + F_rep| < local_min_ratio * |F_att|`.
    pub local_min_ratio: f64,
    /// Cycles without `stall_progress` toward the goal that count as a local minimum.
    pub stall_window: usize,
    /// Progress toward the goal that resets the stall window, rad.
    pub stall_progress: f64,
    /// Solution 3: scale down a joint's repulsive step that would pass its limit.
    pub joint_limit_scaling: bool,
    /// Cycle cap.
    pub max_iterations: usize,
}

impl Default for NumericalApfParams {
    fn default() -> Self {
        let f = ImprovedApfParams::default();
        NumericalApfParams {
            fd_step: 1e-6,
            mu: f.mu,
            k: f.k,
            d0: f.d0,
            d_min: f.d_min,
            goal_fade: f.goal_fade,
            f_att_max: f.f_att_max,
            f_rep_max: f.f_rep_max,
            step_base: f.step_base,
            step_goal: f.step_goal,
            step_obstacle: f.step_obstacle,
            goal_tolerance: f.goal_tolerance,
            local_min_ratio: f.local_min_ratio,
            stall_window: f.stall_window,
            stall_progress: f.stall_progress,
            joint_limit_scaling: f.joint_limit_scaling,
            max_iterations: f.max_iterations,
        }
    }
}

impl CheckParams for NumericalApfParams {
    fn check(&self) -> Result<(), (String, String)> {
        positive("fd_step", self.fd_step)?;
        super::params::check_field(&self.field())?;
        positive_or_inf("f_att_max", self.f_att_max)?;
        positive_or_inf("f_rep_max", self.f_rep_max)?;
        positive("step_base", self.step_base)?;
        non_negative("step_goal", self.step_goal)?;
        non_negative("step_obstacle", self.step_obstacle)?;
        positive("goal_tolerance", self.goal_tolerance)?;
        non_negative("local_min_ratio", self.local_min_ratio)?;
        non_negative("stall_progress", self.stall_progress)?;
        if self.stall_window == 0 {
            return Err(("stall_window".into(), "must be >= 1".into()));
        }
        if self.max_iterations == 0 {
            return Err(("max_iterations".into(), "must be >= 1".into()));
        }
        Ok(())
    }
}

impl NumericalApfParams {
    /// The potential's own parameters.
    pub fn field(&self) -> FieldParams {
        FieldParams {
            mu: self.mu,
            k: self.k,
            d0: self.d0,
            d_min: self.d_min,
            goal_fade: self.goal_fade,
        }
    }
}

/// The numerical-gradient APF planner.
#[derive(Debug, Clone, Default)]
pub struct NumericalApf {
    /// Its parameters.
    pub params: NumericalApfParams,
}

/// The central-difference gradient at `q`, from `2n` potential evaluations.
struct NumericalGradient {
    /// `-grad U_att`.
    f_att: Joints,
    /// `-grad U_rep`.
    f_rep: Joints,
    /// Mean nearest point-sphere distance over the evaluations (m), if there are obstacles.
    nearest: Option<f64>,
    /// Some evaluation had a repulsive term inside the influence distance.
    active: bool,
}

fn numerical_gradient(
    problem: &Problem,
    fp: &FieldParams,
    eps: f64,
    q: &Joints,
    scratch: &mut FieldScratch,
) -> NumericalGradient {
    let (m, goal) = (problem.model, &problem.goal);
    let mut g = NumericalGradient {
        f_att: Joints::zeros(),
        f_rep: Joints::zeros(),
        nearest: None,
        active: false,
    };
    let mut near_sum = 0.0;
    let mut near_n = 0usize;
    for i in 0..DOF {
        let mut u = [(0.0, 0.0); 2];
        for (s, sign) in [1.0, -1.0].into_iter().enumerate() {
            let mut qs = *q;
            qs[i] += sign * eps;
            // The potential (field::potential's code), its two parts kept apart.
            let e = field::evaluate(m, fp, &qs, goal, scratch, false, f64::INFINITY);
            u[s] = (e.u_att, e.u_rep);
            g.active |= e.active_terms > 0;
            if let Some(n) = e.nearest {
                near_sum += n.distance;
                near_n += 1;
            }
        }
        g.f_att[i] = -(u[0].0 - u[1].0) / (2.0 * eps);
        g.f_rep[i] = -(u[0].1 - u[1].1) / (2.0 * eps);
    }
    g.nearest = (near_n > 0).then(|| near_sum / near_n as f64);
    g
}

impl Planner for NumericalApf {
    fn name(&self) -> &'static str {
        "numerical-apf"
    }

    fn params_json(&self) -> serde_json::Value {
        serde_json::to_value(self.params).unwrap_or_default()
    }

    fn plan(&self, problem: &Problem) -> PlanOutcome {
        let t0 = Instant::now();
        let p = &self.params;
        let m = problem.model;
        let fp = p.field();
        let mut scratch = FieldScratch::new(m);
        let mut stats = PlanStats::default();
        let mut path = Vec::with_capacity((p.max_iterations + 2).min(4096));
        path.push(problem.start);
        let finish = |status, path, stats, message| {
            PlanOutcome::finished(t0, status, path, stats, None, message)
        };
        if let Some((status, msg)) = check_endpoints(problem, &mut scratch) {
            return finish(status, path, stats, Some(msg));
        }
        let goal = problem.goal;
        let mut q = problem.start;
        let mut watch = ProgressWatch::default();
        let mut status = PlanStatus::IterationLimit;
        let mut message = None;
        for it in 0..p.max_iterations {
            let goal_dist = (q - goal).norm();
            if goal_dist <= p.goal_tolerance {
                status = PlanStatus::Reached;
                break;
            }
            let g = numerical_gradient(problem, &fp, p.fd_step, &q, &mut scratch);
            stats.field_evaluations += 2 * DOF;
            stats.iterations += 1;
            let mut f_att = g.f_att;
            clamp_norm(&mut f_att, p.f_att_max);
            let mut f_rep = g.f_rep;
            clamp_norm(&mut f_rep, p.f_rep_max);
            let f = f_att + f_rep;
            watch.update(it, goal_dist, p.stall_progress);
            if (g.active && f.norm() < p.local_min_ratio * f_att.norm())
                || watch.stalled(it, p.stall_window)
            {
                (status, message) = stall_status(problem, &q, PlanStatus::LocalMinimum);
                break;
            }
            let lambda = step_size(
                p.step_base,
                p.step_goal,
                p.step_obstacle,
                goal_dist,
                g.nearest,
                p.d0,
            );
            let next = limited_step(m, &q, lambda, &f_att, &f_rep, p.joint_limit_scaling);
            if !crate::math::all_finite(next.as_slice()) {
                status = PlanStatus::NumericalError;
                message = Some(format!("non-finite configuration at iteration {it}"));
                break;
            }
            q = next;
            path.push(q);
        }
        if status == PlanStatus::IterationLimit && (q - goal).norm() <= p.goal_tolerance {
            status = PlanStatus::Reached;
        }
        if status == PlanStatus::IterationLimit {
            (status, message) = stall_status(problem, &q, PlanStatus::IterationLimit);
        }
        if status == PlanStatus::Reached && q != goal {
            path.push(goal);
        }
        finish(status, path, stats, message)
    }
}
