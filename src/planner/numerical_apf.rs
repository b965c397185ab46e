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
use super::improved_apf::{CycleField, DescentParams, descend};
use super::registry::Registered;
use super::{PlanOutcome, Planner, Problem};
use crate::error::Result;
use crate::math::{DOF, Joints};
use crate::params::{CheckParams, CheckResult, FromTable, parse_layered, positive};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Parameters of [`NumericalApf`]: `[planner.numerical-apf]`, its difference step and the
/// loop's ([`DescentParams`], the improved APF's keys and defaults but the virtual
/// obstacle's). All optional; SI units.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default)]
pub struct NumericalApfParams {
    /// Central-difference step `eps`, rad.
    pub fd_step: f64,
    /// The loop: potential, clamps, step size, stopping rules.
    #[serde(flatten)]
    pub descent: DescentParams,
}

impl Default for NumericalApfParams {
    fn default() -> Self {
        NumericalApfParams {
            fd_step: 1e-6,
            descent: DescentParams::default(),
        }
    }
}

impl CheckParams for NumericalApfParams {
    fn check(&self) -> CheckResult {
        positive("fd_step", self.fd_step)?;
        self.descent.check()
    }
}

impl FromTable for NumericalApfParams {
    fn from_table(file: &Path, prefix: &str, table: Option<&toml::Table>) -> Result<Self> {
        parse_layered(file, prefix, table, |p: &mut NumericalApfParams, d| {
            p.descent = d
        })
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
        self.descent.field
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
    fn name(&self) -> &str {
        Self::NAME
    }

    fn params_json(&self) -> serde_json::Value {
        serde_json::to_value(self.params).unwrap_or_default()
    }

    fn plan(&self, problem: &Problem) -> PlanOutcome {
        let p = &self.params;
        let fp = p.field();
        descend(problem, &p.descent, None, false, |q, scratch| {
            numerical_gradient(problem, &fp, p.fd_step, q, scratch)
        })
    }
}
