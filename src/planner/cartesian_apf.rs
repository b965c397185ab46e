//! APF in Cartesian space: Chen et al. 2023, Algorithm 2 (their reference 20), a baseline.
//!
//! Each cycle evaluates one Cartesian field on the tool (the `tool0` frame):
//!
//! - attraction toward the goal's tool position `x_g` (forward kinematics of `q_goal`):
//!   `v_att = mu (x_g - x)`, `|v_att| <= v_att_max`;
//! - repulsion of the tool point from the envelope spheres in the paper's Eq. 5/10 form, from
//!   each obstacle's nearest sphere and the sphere adjacent to it (the joint-space field's
//!   rule): `d = |x - c| - r1 - r2`, `v_rep = k (1/d - 1/d0) (1/d^2) (x - c) / |x - c|` for
//!   `d <= d0` (distances floored at `d_min`), `|v_rep| <= v_rep_max`;
//! - orientation held toward the goal's tool orientation `R_g`: `w = k_rot * axis-angle of
//!   R_g R^T` (world frame), `|w| <= w_max`.
//!
//! The tool twist `V = [v_att + v_rep; w]` (m/s, rad/s) is mapped to joint rates with the
//! inverse of the 6 x 6 geometric Jacobian ([`tool_jacobian`]): `q += h J^-1 V`, the joint
//! step's norm capped at `max_step`, clamped to the joint limits. Only the tool is repelled
//! (Algorithm 2 maps forces on the end-effector): the rest of the arm is not kept off the
//! obstacles, which is this baseline's known weakness next to the joint-space field.
//!
//! Stopping:
//! - `Collision` when an arm point (the tool or any other) is inside an envelope sphere at a
//!   waypoint (checked on the kinematics of the cycle's evaluation; only the tool is
//!   repelled, so the rest of the arm can run into an obstacle);
//! - `Singular` when the Jacobian's condition number (largest over smallest singular value)
//!   passes `condition_bound`; [`PlanStats::worst_condition`] records the worst one met;
//! - `Reached` when the tool is within `position_tolerance` and `orientation_tolerance` of the
//!   goal pose and `|q - q_goal| <= branch_tolerance` (the goal configuration is appended);
//!   at the goal pose on another IK branch the plan ends as `LocalMinimum` with a message;
//! - `LocalMinimum` (or `JointLimit`) when attraction and repulsion cancel
//!   (`|v_att + v_rep| < local_min_ratio |v_att|` with a repulsion acting) or the tool gets no
//!   `stall_progress` closer to `x_g` in `stall_window` cycles;
//! - `IterationLimit` after `max_iterations` cycles.
//!
//! Counting: one Cartesian field evaluation per cycle (`field_evaluations == iterations`).
//! Units: m, rad, s; `mu`, `k_rot` in 1/s, `k` in m^3/s, `h` in s.

use super::common::{check_endpoints, stall_status};
use super::field::{self, FieldScratch};
use super::registry::Registered;
use super::{PlanOutcome, PlanStats, PlanStatus, Planner, Problem};
use crate::math::{Joints, Vec3};
use crate::params::{
    CheckParams, CheckResult, ParamError, at_least_one, iteration_cap, non_negative, positive,
    positive_or_inf,
};
use crate::planning_model::PlanningModel;
use crate::robot::kinematics::{forward_kinematics, tool_jacobian};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Parameters of [`CartesianApf`]: `[planner.cartesian-apf]`. All optional; SI units.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct CartesianApfParams {
    /// Attractive gain on the tool position, 1/s.
    pub mu: f64,
    /// Clamp on |v_att|, m/s.
    pub v_att_max: f64,
    /// Repulsive gain `k` of Eq. 5/10 on the tool, m^3/s.
    pub k: f64,
    /// Influence distance `d0`, m.
    pub d0: f64,
    /// Floor on distances in the repulsive term, m.
    pub d_min: f64,
    /// Influence distance of the floor, m (planning models with a floor only).
    pub floor_d0: f64,
    /// Clamp on |v_rep|, m/s.
    pub v_rep_max: f64,
    /// Thickness `r2` of the tool point, m (absent: that of the planning model's arm point
    /// nearest to the tool origin at the start).
    pub tool_thickness: Option<f64>,
    /// Orientation gain, 1/s.
    pub k_rot: f64,
    /// Clamp on |w|, rad/s.
    pub w_max: f64,
    /// Integration step `h`, s.
    pub h: f64,
    /// Cap on the joint step's norm per cycle, rad.
    pub max_step: f64,
    /// Goal tolerance on the tool position, m.
    pub position_tolerance: f64,
    /// Goal tolerance on the tool orientation, rad.
    pub orientation_tolerance: f64,
    /// At the goal pose, the largest |q - q_goal| still taken as the goal's IK branch, rad.
    pub branch_tolerance: f64,
    /// Bound on the Jacobian's condition number; beyond it the plan ends `Singular`.
    pub condition_bound: f64,
    /// Local-minimum threshold, relative: `|v_att + v_rep| < local_min_ratio |v_att|`.
    pub local_min_ratio: f64,
    /// Cycles without `stall_progress` toward the goal position that count as a stall.
    pub stall_window: usize,
    /// Progress of the tool toward the goal position that resets the stall window, m.
    pub stall_progress: f64,
    /// Cycle cap.
    pub max_iterations: usize,
}

impl Default for CartesianApfParams {
    fn default() -> Self {
        CartesianApfParams {
            mu: 4.0,
            v_att_max: 0.2,
            k: 2e-6,
            d0: 0.1,
            d_min: 1e-3,
            floor_d0: 0.05,
            v_rep_max: 0.2,
            tool_thickness: None,
            k_rot: 4.0,
            w_max: 1.0,
            h: 0.05,
            max_step: 0.1,
            position_tolerance: 1e-3,
            orientation_tolerance: 1e-2,
            branch_tolerance: 0.1,
            condition_bound: 1e3,
            local_min_ratio: 0.05,
            stall_window: 50,
            stall_progress: 1e-3,
            max_iterations: 2000,
        }
    }
}

impl crate::params::Flat for CartesianApfParams {}

impl CheckParams for CartesianApfParams {
    fn check(&self) -> CheckResult {
        positive("mu", self.mu)?;
        positive_or_inf("v_att_max", self.v_att_max)?;
        non_negative("k", self.k)?;
        positive("d0", self.d0)?;
        positive("d_min", self.d_min)?;
        positive("floor_d0", self.floor_d0)?;
        positive_or_inf("v_rep_max", self.v_rep_max)?;
        if let Some(t) = self.tool_thickness {
            non_negative("tool_thickness", t)?;
        }
        non_negative("k_rot", self.k_rot)?;
        positive_or_inf("w_max", self.w_max)?;
        positive("h", self.h)?;
        positive_or_inf("max_step", self.max_step)?;
        positive("position_tolerance", self.position_tolerance)?;
        positive("orientation_tolerance", self.orientation_tolerance)?;
        positive("branch_tolerance", self.branch_tolerance)?;
        positive("condition_bound", self.condition_bound)?;
        if self.condition_bound < 1.0 {
            return Err(ParamError::new(
                "condition_bound",
                format!("must be >= 1, got {}", self.condition_bound),
            ));
        }
        non_negative("local_min_ratio", self.local_min_ratio)?;
        non_negative("stall_progress", self.stall_progress)?;
        if self.d_min >= self.d0 {
            return Err(ParamError::new(
                "d_min",
                format!("must be below d0 ({}), got {}", self.d0, self.d_min),
            ));
        }
        at_least_one("stall_window", self.stall_window)?;
        iteration_cap("max_iterations", self.max_iterations)?;
        Ok(())
    }
}

/// The Cartesian APF planner (Algorithm 2).
#[derive(Debug, Clone, Default)]
pub struct CartesianApf {
    /// Its parameters.
    pub params: CartesianApfParams,
}

impl Registered for CartesianApf {
    const NAME: &'static str = "cartesian-apf";
    type Params = CartesianApfParams;

    fn with_params(params: CartesianApfParams) -> Self {
        CartesianApf { params }
    }
}

/// Scale `v` down to norm `max` if longer.
#[inline]
fn clamp3(v: Vec3, max: f64) -> Vec3 {
    let n = v.norm();
    if n > max && n > 0.0 { v * (max / n) } else { v }
}

/// The rotation vector (axis times angle in `[0, pi]`, rad) of `r`, robust near the identity.
fn rotation_vector(r: &crate::math::Rot3) -> Vec3 {
    let q = crate::math::Quat::from_rotation_matrix(r);
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let s = v.norm();
    if s < 1e-12 {
        // angle ~ 2 s: the vector part doubled.
        2.0 * v
    } else {
        v * (2.0 * s.atan2(w) / s)
    }
}

/// The most negative arm-point clearance and its point, at the configuration of the last
/// forward kinematics in `scratch`, when some point is inside an envelope (m).
fn arm_clearance(model: &PlanningModel, scratch: &FieldScratch) -> Option<(f64, usize)> {
    let mut worst: Option<(f64, usize)> = None;
    for (i, pt) in model.points.iter().enumerate() {
        let p = (scratch.kin.x_wl[pt.link] * nalgebra::Point3::from(pt.p_l)).coords;
        let floor = model.floor.map(|z0| p.z - z0 - pt.radius);
        for c in model
            .spheres
            .iter()
            .map(|s| (p - s.center).norm() - s.radius - pt.radius)
            .chain(floor)
        {
            if c < 0.0 && worst.is_none_or(|w| c < w.0) {
                worst = Some((c, i));
            }
        }
    }
    worst
}

/// Thickness of the planning model's arm point nearest to the tool origin at `q` (m).
fn default_tool_thickness(model: &PlanningModel, q: &Joints, scratch: &mut FieldScratch) -> f64 {
    forward_kinematics(&model.robot, &mut scratch.kin, q);
    let x = scratch.kin.x_wl[model.robot.tool_link].translation.vector;
    model
        .points
        .iter()
        .map(|pt| {
            let p = (scratch.kin.x_wl[pt.link] * nalgebra::Point3::from(pt.p_l)).coords;
            ((p - x).norm(), pt.radius)
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map_or(0.0, |(_, r)| r)
}

/// The repulsive tool velocity at `x` and whether a sphere is within `d0`.
fn repulsion(model: &PlanningModel, p: &CartesianApfParams, x: &Vec3, r2: f64) -> (Vec3, bool) {
    let mut v = Vec3::zeros();
    let mut active = false;
    let inv_d0 = 1.0 / p.d0;
    for o in 0..model.obstacles.len() {
        if model.obstacles[o].spheres.is_empty() {
            continue;
        }
        let (best, adj) = field::nearest_pair(model, o, x, r2);
        for (j, d, dist_c) in std::iter::once(best).chain(adj) {
            if d > p.d0 {
                continue;
            }
            active = true;
            let (_, gain) = field::repulsive_term(p.k, d, p.d_min, inv_d0);
            v += gain * field::away_from(x, &model.spheres[j].center, dist_c);
        }
    }
    // the floor, straight up, within its own influence distance
    if let Some(z0) = model.floor {
        let d = x.z - z0 - r2;
        if d <= p.floor_d0 {
            active = true;
            let (_, gain) = field::repulsive_term(p.k, d, p.d_min, 1.0 / p.floor_d0);
            v += gain * Vec3::z();
        }
    }
    (v, active)
}

impl Planner for CartesianApf {
    fn name(&self) -> &str {
        Self::NAME
    }

    fn params_json(&self) -> serde_json::Value {
        serde_json::to_value(self.params).unwrap_or_default()
    }

    fn plan(&self, problem: &Problem) -> PlanOutcome {
        let t0 = Instant::now();
        let p = &self.params;
        let m = problem.model;
        let robot = &m.robot;
        let tool = robot.tool_link;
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
        let r2 = p
            .tool_thickness
            .unwrap_or_else(|| default_tool_thickness(m, &problem.start, &mut scratch));
        forward_kinematics(robot, &mut scratch.kin, &goal);
        let x_goal = scratch.kin.x_wl[tool];
        let (xg, rg) = (x_goal.translation.vector, x_goal.rotation);
        let mut q = problem.start;
        let mut watch = super::common::ProgressWatch::default();
        let mut worst: Option<f64> = None;
        let mut status = PlanStatus::IterationLimit;
        let mut message = None;
        let mut budget = super::Deadline::new(problem, t0, 4);
        for it in 0..p.max_iterations {
            if budget.expired() {
                status = PlanStatus::Timeout;
                message = Some(super::timeout_message(problem, it));
                break;
            }
            // The one Cartesian field evaluation of this cycle: kinematics, pose errors,
            // repulsion on the tool, Jacobian.
            forward_kinematics(robot, &mut scratch.kin, &q);
            stats.field_evaluations += 1;
            stats.iterations += 1;
            if let Some((c, point)) = arm_clearance(m, &scratch) {
                status = PlanStatus::Collision;
                message = Some(format!(
                    "{} entered an envelope sphere ({:.1} mm) at iteration {it}",
                    m.points[point].name,
                    c * 1e3
                ));
                break;
            }
            let x_tool = scratch.kin.x_wl[tool];
            let x = x_tool.translation.vector;
            let pos_err = xg - x;
            let rot_err = rotation_vector(&(rg * x_tool.rotation.inverse()));
            if pos_err.norm() <= p.position_tolerance && rot_err.norm() <= p.orientation_tolerance {
                if (q - goal).norm() <= p.branch_tolerance {
                    status = PlanStatus::Reached;
                } else {
                    status = PlanStatus::LocalMinimum;
                    message = Some(format!(
                        "the goal pose was reached on another IK branch (|q - q_goal| = {:.3} rad)",
                        (q - goal).norm()
                    ));
                }
                break;
            }
            let v_att = clamp3(p.mu * pos_err, p.v_att_max);
            let (v_rep, active) = repulsion(m, p, &x, r2);
            let v_rep = clamp3(v_rep, p.v_rep_max);
            let w = clamp3(p.k_rot * rot_err, p.w_max);
            let v = v_att + v_rep;
            watch.update(it, pos_err.norm(), p.stall_progress);
            if (active && v.norm() < p.local_min_ratio * v_att.norm())
                || watch.stalled(it, p.stall_window)
            {
                (status, message) = stall_status(problem, &q, PlanStatus::LocalMinimum);
                break;
            }
            let jac = tool_jacobian(robot, &scratch.kin);
            let sv = jac.singular_values();
            let cond = sv.max() / sv.min();
            let cond = if cond.is_finite() {
                cond
            } else {
                f64::INFINITY
            };
            worst = Some(worst.map_or(cond, |w| w.max(cond)));
            if cond > p.condition_bound {
                status = PlanStatus::Singular;
                message = Some(format!(
                    "Jacobian condition number {cond:.3e} above {:.3e} at iteration {it}",
                    p.condition_bound
                ));
                break;
            }
            let twist = nalgebra::SVector::<f64, 6>::new(v.x, v.y, v.z, w.x, w.y, w.z);
            let Some(qdot) = jac.lu().solve(&twist) else {
                status = PlanStatus::Singular;
                message = Some(format!("singular Jacobian at iteration {it}"));
                break;
            };
            let mut dq: Joints = p.h * qdot;
            field::clamp_norm(&mut dq, p.max_step);
            let next = Joints::from_fn(|i, _| (q[i] + dq[i]).clamp(m.lower[i], m.upper[i]));
            if !crate::math::all_finite(next.as_slice()) {
                status = PlanStatus::NumericalError;
                message = Some(format!("non-finite configuration at iteration {it}"));
                break;
            }
            q = next;
            path.push(q);
        }
        stats.worst_condition = worst;
        if status == PlanStatus::IterationLimit {
            (status, message) = stall_status(problem, &q, PlanStatus::IterationLimit);
        }
        if status == PlanStatus::Reached && q != goal {
            path.push(goal);
        }
        finish(status, path, stats, message)
    }
}
