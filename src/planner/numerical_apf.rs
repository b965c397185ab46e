//! APF by numerical gradient: Chen et al. 2023, Eq. 18-19 (their reference 23), a baseline.
//!
//! The improved APF's loop itself (its `descend`, Algorithm 1: the same clamps, the same
//! step-size rule of Eq. 12, the same joint-limit handling, the same stopping rules; see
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

use super::field::{self, FieldParams, FieldScratch};
use super::improved_apf::{CycleField, ImprovedApfParams, descend};
use super::registry::Registered;
use super::{PlanOutcome, Planner, Problem};
use crate::math::{DOF, Joints};
use crate::params::{
    CheckParams, CheckResult, at_least_one, non_negative, positive, positive_or_inf,
};
use serde::{Deserialize, Serialize};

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
    fn check(&self) -> CheckResult {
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
        at_least_one("stall_window", self.stall_window)?;
        at_least_one("max_iterations", self.max_iterations)?;
        Ok(())
    }
}

/// The numerical-gradient APF planner.
#[derive(Debug, Clone, Default)]
pub struct NumericalApf {
    /// Its parameters.
    pub params: NumericalApfParams,
}

impl Registered for NumericalApf {
    const NAME: &'static str = "numerical-apf";
    type Params = NumericalApfParams;

    fn with_params(params: NumericalApfParams) -> Self {
        NumericalApf { params }
    }
}

impl NumericalApfParams {
    /// The potential's own parameters.
    pub fn field(&self) -> FieldParams {
        self.descent().field()
    }

    /// The loop's parameters: the improved APF's, with these values and no virtual obstacle.
    fn descent(&self) -> ImprovedApfParams {
        ImprovedApfParams {
            mu: self.mu,
            k: self.k,
            d0: self.d0,
            d_min: self.d_min,
            goal_fade: self.goal_fade,
            f_att_max: self.f_att_max,
            f_rep_max: self.f_rep_max,
            step_base: self.step_base,
            step_goal: self.step_goal,
            step_obstacle: self.step_obstacle,
            goal_tolerance: self.goal_tolerance,
            local_min_ratio: self.local_min_ratio,
            stall_window: self.stall_window,
            stall_progress: self.stall_progress,
            virtual_obstacle: false,
            joint_limit_scaling: self.joint_limit_scaling,
            max_iterations: self.max_iterations,
            ..ImprovedApfParams::default()
        }
    }
}

/// The central-difference gradient at `q`, from `2n` potential evaluations: `-grad U_att`
/// and `-grad U_rep`, the mean nearest point-sphere distance over the evaluations (m, if
/// there are obstacles), and whether any had a repulsive term inside the influence distance.
fn numerical_gradient(
    problem: &Problem,
    fp: &FieldParams,
    eps: f64,
    q: &Joints,
    scratch: &mut FieldScratch,
) -> CycleField {
    let (m, goal) = (problem.model, &problem.goal);
    let mut g = CycleField {
        f_att: Joints::zeros(),
        f_rep: Joints::zeros(),
        active: false,
        nearest: None,
        evaluations: 2 * DOF,
        eval: None,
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
        Self::NAME
    }

    fn params_json(&self) -> serde_json::Value {
        serde_json::to_value(self.params).unwrap_or_default()
    }

    fn plan(&self, problem: &Problem) -> PlanOutcome {
        let p = &self.params;
        let fp = p.field();
        descend(problem, &p.descent(), false, |q, scratch| {
            numerical_gradient(problem, &fp, p.fd_step, q, scratch)
        })
    }
}
