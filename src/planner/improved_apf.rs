//! The improved artificial potential field in joint space: Chen et al. 2023, Algorithm 1.
//!
//! Each cycle evaluates the field once ([`field::evaluate`]): the attraction in joint space,
//! and the repulsion of every arm point by each obstacle's nearest envelope sphere and the
//! sphere adjacent to it, through the analytic gradient `J^T (p - c) / |p - c|` (Eq. 14).
//! Then:
//!
//! 1. clamps (Solution 2 and Alg. 1 line 7): `|F_att| <= f_att_max`; each point's repulsion
//!    and the total `|F_rep| <= f_rep_max`;
//! 2. local minimum (Eq. 15): not at the goal, a repulsive force acting and the forces
//!    cancelling, `|F_att + F_rep| < local_min_ratio * |F_att|` (relative, so that the
//!    shrinking attraction near the goal is not taken for a stall), or no progress toward the goal by
//!    `stall_progress` within `stall_window` cycles. Then the virtual obstacle (Eq. 16-17) at
//!    the centre of the sphere enveloping each obstacle switches on for `virtual_hold`
//!    cycles, with `k_v = virtual_k_factor * k` and `d0_v = virtual_d0_factor * d0`; after
//!    `max_virtual` activations the plan ends as a local minimum;
//! 3. step (Eq. 11-12): `q += lambda * F` with
//!    `lambda = step_base + step_goal * |q - q_goal| + step_obstacle * d(q, q_obs)`,
//!    `d(q, q_obs)` the nearest point-sphere distance capped at `d0`;
//! 4. joint limits (Solution 3): where a step would take a joint past its limit, the
//!    repulsive part of that joint's step is scaled down (a per-joint `k`); the result is
//!    clamped to the limits, so the path never leaves them;
//! 5. stop when `|q - q_goal| <= goal_tolerance` (Alg. 1 line 3) or after `max_iterations`.
//!
//! The paper overloads e1, e2, e3 (step-size gains, goal tolerance, local-minimum threshold
//! and force clamp); here each has its own name. Units: rad for joint-space quantities,
//! metres for distances, `k` in m^2.

use super::common::{
    ProgressWatch, check_endpoints, conclude, limited_step, stall_status, step_size,
};
use super::field::{self, FieldParams, FieldScratch, clamp_norm};
use super::registry::Registered;
use super::{IterationDiag, PlanOutcome, PlanStats, PlanStatus, Planner, Problem};
use crate::error::Result;
use crate::math::Joints;
use crate::params::{
    CheckParams, CheckResult, FromTable, at_least_one, iteration_cap, non_negative, parse_layered,
    positive, positive_or_inf,
};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// The parameters of Algorithm 1's loop (`descend`) that the improved APF and the
/// numerical-gradient baseline share: the potential, the clamps, the step-size rule, the
/// stopping rules. Keys of `[planner.improved-apf]` and `[planner.numerical-apf]`; SI units.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default)]
pub struct DescentParams {
    /// The potential: `mu`, `k`, `d0`, `d_min`, `goal_fade`.
    #[serde(flatten)]
    pub field: FieldParams,
    /// Clamp on |F_att| (Solution 2), rad.
    pub f_att_max: f64,
    /// Clamp on each point's |F_rep| and on the total (Alg. 1 line 7 and Solution 2), rad.
    pub f_rep_max: f64,
    /// `e1` of Eq. 12: the base step size.
    pub step_base: f64,
    /// `e2` of Eq. 12: step growth per radian of distance to the goal, 1/rad.
    pub step_goal: f64,
    /// `e3` of Eq. 12: step growth per metre of clearance (capped at d0), 1/m.
    pub step_obstacle: f64,
    /// Goal tolerance on |q - q_goal| (Alg. 1's first e1), rad.
    pub goal_tolerance: f64,
    /// Local-minimum threshold (Alg. 1's e2, Eq. 15), relative: the forces cancel when
    /// `|F_att + F_rep| < local_min_ratio * |F_att|`.
    pub local_min_ratio: f64,
    /// Cycles without `stall_progress` toward the goal that also count as a local minimum.
    pub stall_window: usize,
    /// Progress toward the goal that resets the stall window, rad.
    pub stall_progress: f64,
    /// Scale down the repulsive step of a joint that it would push past its limit (Solution 3).
    pub joint_limit_scaling: bool,
    /// Cycle cap.
    pub max_iterations: usize,
}

impl Default for DescentParams {
    fn default() -> Self {
        DescentParams {
            field: FieldParams::default(),
            f_att_max: 0.1,
            f_rep_max: 0.1,
            step_base: 0.5,
            step_goal: 0.5,
            step_obstacle: 0.5,
            goal_tolerance: 1e-3,
            local_min_ratio: 0.05,
            stall_window: 50,
            stall_progress: 1e-3,
            joint_limit_scaling: true,
            max_iterations: 2000,
        }
    }
}

impl CheckParams for DescentParams {
    fn check(&self) -> CheckResult {
        self.field.check()?;
        positive_or_inf("f_att_max", self.f_att_max)?;
        positive_or_inf("f_rep_max", self.f_rep_max)?;
        positive("step_base", self.step_base)?;
        non_negative("step_goal", self.step_goal)?;
        non_negative("step_obstacle", self.step_obstacle)?;
        positive("goal_tolerance", self.goal_tolerance)?;
        non_negative("local_min_ratio", self.local_min_ratio)?;
        non_negative("stall_progress", self.stall_progress)?;
        at_least_one("stall_window", self.stall_window)?;
        iteration_cap("max_iterations", self.max_iterations)
    }
}

impl FromTable for DescentParams {
    fn from_table(file: &Path, prefix: &str, table: Option<&toml::Table>) -> Result<Self> {
        parse_layered(file, prefix, table, |d: &mut DescentParams, f| d.field = f)
    }
}

/// Parameters of [`ImprovedApf`]: `[planner.improved-apf]`, the loop's ([`DescentParams`])
/// and the virtual obstacle's. All optional; SI units.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default)]
pub struct ImprovedApfParams {
    /// The loop: potential, clamps, step size, stopping rules.
    #[serde(flatten)]
    pub descent: DescentParams,
    /// Use the virtual obstacle of Section 3.3.
    pub virtual_obstacle: bool,
    /// `k_v / k` (the paper: 1 to 1000).
    pub virtual_k_factor: f64,
    /// `d0_v / d0` (the paper: 1.5 to 3).
    pub virtual_d0_factor: f64,
    /// Cycles the virtual obstacle stays on once switched on.
    pub virtual_hold: usize,
    /// Activations of the virtual obstacle before giving up.
    pub max_virtual: usize,
}

impl Default for ImprovedApfParams {
    fn default() -> Self {
        ImprovedApfParams {
            descent: DescentParams::default(),
            virtual_obstacle: true,
            virtual_k_factor: 100.0,
            virtual_d0_factor: 3.0,
            virtual_hold: 30,
            max_virtual: 10,
        }
    }
}

impl CheckParams for ImprovedApfParams {
    fn check(&self) -> CheckResult {
        self.descent.check()?;
        positive("virtual_k_factor", self.virtual_k_factor)?;
        positive("virtual_d0_factor", self.virtual_d0_factor)
    }
}

impl FromTable for ImprovedApfParams {
    fn from_table(file: &Path, prefix: &str, table: Option<&toml::Table>) -> Result<Self> {
        parse_layered(file, prefix, table, |p: &mut ImprovedApfParams, d| {
            p.descent = d
        })
    }
}

impl ImprovedApfParams {
    /// The potential's own parameters.
    pub fn field(&self) -> FieldParams {
        self.descent.field
    }

    /// The virtual obstacle as [`descend`] takes it (`None` when switched off).
    fn virtual_obstacle(&self) -> Option<VirtualObstacle> {
        self.virtual_obstacle.then_some(VirtualObstacle {
            k_factor: self.virtual_k_factor,
            d0_factor: self.virtual_d0_factor,
            hold: self.virtual_hold,
            max: self.max_virtual,
        })
    }
}

/// The virtual obstacle of Section 3.3, as [`descend`] takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct VirtualObstacle {
    /// `k_v / k`.
    k_factor: f64,
    /// `d0_v / d0`.
    d0_factor: f64,
    /// Cycles it stays on once switched on.
    hold: usize,
    /// Activations before giving up.
    max: usize,
}

/// The improved APF planner.
#[derive(Debug, Clone, Default)]
pub struct ImprovedApf {
    /// Its parameters.
    pub params: ImprovedApfParams,
}

impl Registered for ImprovedApf {
    const NAME: &'static str = "improved-apf";
    type Params = ImprovedApfParams;

    fn with_params(params: ImprovedApfParams) -> Self {
        ImprovedApf { params }
    }
}

/// One iteration's diagnostics record.
#[allow(clippy::too_many_arguments)]
fn diag(
    it: usize,
    eval: &field::FieldEval,
    f_att: &Joints,
    f_rep: &Joints,
    f_vir: &Joints,
    lambda: f64,
    goal_dist: f64,
    virtual_on: bool,
    q: &Joints,
    scratch: &FieldScratch,
) -> IterationDiag {
    IterationDiag {
        iteration: it,
        u_att: eval.u_att,
        u_rep: eval.u_rep,
        f_att: f_att.norm(),
        f_rep: f_rep.norm(),
        f_vir: f_vir.norm(),
        f_total: (f_att + f_rep + f_vir).norm(),
        lambda,
        goal_distance: goal_dist,
        nearest_distance: eval.nearest.map(|n| n.distance),
        nearest_point: eval.nearest.map(|n| n.point),
        nearest_sphere: eval.nearest.and_then(|n| n.sphere),
        nearest_obstacle: eval.nearest.map(|n| n.obstacle),
        virtual_on,
        q: q.as_slice().to_vec(),
        point_forces: scratch
            .point_force
            .iter()
            .map(|v| [v.x, v.y, v.z])
            .collect(),
    }
}

/// One cycle's field at `q`, as Algorithm 1's loop ([`descend`]) takes it.
pub(super) struct CycleField {
    /// `F_att`, before the loop's clamp.
    pub f_att: Joints,
    /// `F_rep`, before the loop's clamp of the total (each point's clamped already where the
    /// source can tell the points apart).
    pub f_rep: Joints,
    /// A repulsive term acts (the condition of Eq. 15).
    pub active: bool,
    /// The nearest point-sphere distance for the step rule (m), if there are obstacles.
    pub nearest: Option<f64>,
    /// Potential evaluations it took.
    pub evaluations: usize,
    /// The evaluation at `q` itself, for the diagnostics (an analytic source's).
    pub eval: Option<field::FieldEval>,
}

/// Algorithm 1's loop with the parameters `p` (the module's steps 1-5), each cycle's field
/// from `field_at`; per-iteration diagnostics with `diagnostics` (from the cycles that carry
/// their evaluation). The virtual obstacle's force comes from the scratch of the last
/// evaluation at `q`.
pub(super) fn descend(
    problem: &Problem,
    p: &DescentParams,
    virtual_obstacle: Option<VirtualObstacle>,
    diagnostics: bool,
    mut field_at: impl FnMut(&Joints, &mut FieldScratch) -> CycleField,
) -> PlanOutcome {
    let t0 = Instant::now();
    let m = problem.model;
    let mut scratch = FieldScratch::new(m);
    let mut stats = PlanStats::default();
    let mut path = Vec::with_capacity((p.max_iterations + 2).min(4096));
    path.push(problem.start);
    let mut diags = diagnostics.then(Vec::new);
    let finish = |status, path, stats, diags, message| {
        PlanOutcome::finished(t0, status, path, stats, diags, message)
    };
    if let Some((status, msg)) = check_endpoints(problem, &mut scratch) {
        return finish(status, path, stats, diags, Some(msg));
    }
    let goal = problem.goal;
    let mut q = problem.start;
    let mut watch = ProgressWatch::default();
    let mut virtual_left = 0usize;
    let (k, d0, d_min) = (p.field.k, p.field.d0, p.field.d_min);
    let mut status = PlanStatus::IterationLimit;
    let mut message = None;
    let mut budget = super::Deadline::new(problem, t0, 4);
    for it in 0..p.max_iterations {
        let goal_dist = (q - goal).norm();
        if goal_dist <= p.goal_tolerance {
            status = PlanStatus::Reached;
            break;
        }
        if budget.expired() {
            status = PlanStatus::Timeout;
            message = Some(super::timeout_message(problem, it));
            break;
        }
        let cycle = field_at(&q, &mut scratch);
        stats.field_evaluations += cycle.evaluations;
        stats.iterations += 1;
        let mut f_att = cycle.f_att;
        clamp_norm(&mut f_att, p.f_att_max);
        let mut f_rep = cycle.f_rep;
        clamp_norm(&mut f_rep, p.f_rep_max);
        let f = f_att + f_rep;
        watch.update(it, goal_dist, p.stall_progress);
        let stalled = (cycle.active && f.norm() < p.local_min_ratio * f_att.norm())
            || watch.stalled(it, p.stall_window);
        let mut record = |f_vir: &Joints, lambda, virtual_on, scratch: &FieldScratch| {
            if let (Some(d), Some(eval)) = (diags.as_mut(), cycle.eval.as_ref()) {
                d.push(diag(
                    it, eval, &f_att, &f_rep, f_vir, lambda, goal_dist, virtual_on, &q, scratch,
                ));
            }
        };
        if virtual_left == 0 && stalled {
            if let Some(v) = virtual_obstacle
                && stats.virtual_activations < v.max
                && !m.obstacles.is_empty()
            {
                virtual_left = v.hold.max(1);
                stats.virtual_activations += 1;
                watch.reset(it, goal_dist);
            } else {
                record(&Joints::zeros(), 0.0, false, &scratch);
                (status, message) = stall_status(problem, &q, PlanStatus::LocalMinimum);
                break;
            }
        }
        let mut f_vir = Joints::zeros();
        let virtual_on = virtual_left > 0;
        if let (true, Some(v)) = (virtual_on, virtual_obstacle) {
            let (k_v, d0_v) = (k * v.k_factor, d0 * v.d0_factor);
            f_vir = field::virtual_force(m, &mut scratch, k_v, d0_v, d_min, p.f_rep_max);
            clamp_norm(&mut f_vir, p.f_rep_max);
            virtual_left -= 1;
        }
        let lambda = step_size(
            p.step_base,
            p.step_goal,
            p.step_obstacle,
            goal_dist,
            cycle.nearest,
            d0,
        );
        let push = f_rep + f_vir;
        let next = limited_step(m, &q, lambda, &f_att, &push, p.joint_limit_scaling);
        if !crate::math::all_finite(next.as_slice()) {
            status = PlanStatus::NumericalError;
            message = Some(format!("non-finite configuration at iteration {it}"));
            break;
        }
        record(&f_vir, lambda, virtual_on, &scratch);
        q = next;
        path.push(q);
    }
    let (status, message) = conclude(problem, &q, p.goal_tolerance, (status, message), &mut path);
    finish(status, path, stats, diags, message)
}

impl Planner for ImprovedApf {
    fn name(&self) -> &str {
        Self::NAME
    }

    fn params_json(&self) -> serde_json::Value {
        serde_json::to_value(self.params).unwrap_or_default()
    }

    /// One analytic field evaluation per cycle ([`field::evaluate`], each point's repulsion
    /// clamped to `f_rep_max`).
    fn plan(&self, problem: &Problem) -> PlanOutcome {
        let p = &self.params;
        let fp = p.field();
        let f_rep_max = p.descent.f_rep_max;
        let virtual_obstacle = p.virtual_obstacle();
        descend(
            problem,
            &p.descent,
            virtual_obstacle,
            problem.diagnostics,
            |q, scratch| {
                // the diagnostics report the nearest pair at any distance; the step needs it
                // within d0 only
                let e = if problem.diagnostics {
                    field::evaluate(
                        problem.model,
                        &fp,
                        q,
                        &problem.goal,
                        scratch,
                        true,
                        f_rep_max,
                    )
                } else {
                    field::evaluate_for_step(
                        problem.model,
                        &fp,
                        q,
                        &problem.goal,
                        scratch,
                        f_rep_max,
                    )
                };
                CycleField {
                    f_att: e.f_att,
                    f_rep: e.f_rep,
                    active: e.active_terms > 0,
                    nearest: e.nearest.map(|n| n.distance),
                    evaluations: 1,
                    eval: problem.diagnostics.then_some(e),
                }
            },
        )
    }
}
