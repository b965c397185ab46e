//! Inverse kinematics of the tool pose: closed-form for UR-like arms (the ROCR6, the UR5),
//! numerical for any other 6-DOF serial arm ([`IkSolver::new`] picks).
//!
//! **Numerical.** Damped least squares on the 6-D pose error (position in m, rotation as the
//! axis-angle vector of `R_target R^T` in rad), from the reference and from
//! [`NUMERICAL_RESTARTS`] seeded random configurations within the limits (the same seeds
//! every call), each run clamped to the limits; a run converges when the position error is
//! below 1e-9 m and the rotation error below 1e-9 rad. Every distinct converged solution is
//! reported (wrapped angles within 1e-6 rad are one); the one nearest to the reference is
//! picked. A pose the runs cannot reach gives [`IkFailure::NoConvergence`].
//!
//! **Closed form.**
//! Geometry required (read from the URDF through [`mdh_from_model`]): modified D-H twists
//! `alpha = [0, pi/2, 0, 0, -pi/2, -pi/2]`, `a[0] = a[1] = a[4] = a[5] = 0` — joint 1
//! vertical, joints 2-4 parallel, an offset wrist. Any link lengths and angle offsets.
//!
//! Up to 8 branches: shoulder left/right (joint 1), wrist flip (joint 5), elbow up/down
//! (joint 3). Each is wrapped to `(-pi, pi]`; with joint limits inside `(-pi, pi)` (the ROCR6)
//! every branch has one representative. Solutions are filtered by the joint limits and the
//! one nearest to a reference configuration is picked (paper 3.4, Solution 1).
//!
//! At a wrist singularity (`sin(theta5) = 0`) joints 4 and 6 turn about the same axis and
//! only their sum is fixed; joint 6 is then taken from the reference (or 0).

use crate::error::{Error, Result};
use crate::math::{DOF, Iso3, Joints, Rot3, Vec3, wrap_angle};
use crate::robot::dh::{MdhRow, mdh_forward, mdh_from_model, mdh_transform};
use crate::robot::model::RobotModel;
use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt;

/// Why a pose has no inverse-kinematics solution.
#[derive(Debug, Clone, PartialEq)]
pub enum IkFailure {
    /// The wrist centre lies closer to the joint-1 axis than the shoulder offset allows.
    WristNearBaseAxis {
        /// Distance of the wrist centre from the joint-1 axis (m).
        distance: f64,
        /// The shoulder offset `d2 + d3 + d4` (m).
        offset: f64,
    },
    /// The wrist is out of reach of the upper arm and forearm on every branch.
    OutOfReach {
        /// Distance the arm would need to span (m), on the nearest branch.
        needed: f64,
        /// The longest span `|a2| + |a3|` (m).
        max: f64,
    },
    /// Solutions exist, but none lies within the joint limits.
    JointLimits {
        /// How many branches were found before the limit filter.
        branches: usize,
    },
    /// The target pose is not finite.
    NonFinite,
    /// The numerical solver (an arm without the closed form) converged from none of its
    /// starts: the pose is out of reach within the limits, or hard to reach.
    NoConvergence {
        /// Starts tried.
        starts: usize,
        /// The smallest position error reached (m).
        position_error: f64,
    },
}

impl fmt::Display for IkFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IkFailure::WristNearBaseAxis { distance, offset } => write!(
                f,
                "unreachable: the wrist centre is {:.1} mm from the joint-1 axis, closer than the shoulder offset {:.1} mm",
                distance * 1e3,
                offset * 1e3
            ),
            IkFailure::OutOfReach { needed, max } => write!(
                f,
                "unreachable: out of reach (the wrist needs a span of {:.1} mm, the arm reaches {:.1} mm)",
                needed * 1e3,
                max * 1e3
            ),
            IkFailure::JointLimits { branches } => {
                write!(
                    f,
                    "unreachable within the joint limits ({branches} solutions exist outside them)"
                )
            }
            IkFailure::NonFinite => write!(f, "the target pose is not finite"),
            IkFailure::NoConvergence {
                starts,
                position_error,
            } => write!(
                f,
                "unreachable: the numerical IK converged from none of {starts} starts (closest {:.1} mm)",
                position_error * 1e3
            ),
        }
    }
}

/// Up to eight solutions, without allocation.
#[derive(Debug, Clone, Copy)]
pub struct Branches {
    q: [Joints; 8],
    n: usize,
}

impl Branches {
    /// The solutions found.
    pub fn as_slice(&self) -> &[Joints] {
        &self.q[..self.n]
    }

    fn push_unique(&mut self, q: Joints) {
        let dup = self.q[..self.n]
            .iter()
            .any(|o| (0..DOF).all(|i| wrap_angle(o[i] - q[i]).abs() < 1e-9));
        if !dup {
            self.q[self.n] = q;
            self.n += 1;
        }
    }
}

/// The result of [`IkSolver::solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct IkResult {
    /// Every solution within the joint limits.
    pub solutions: Vec<Joints>,
    /// The solution nearest to the reference (Euclidean in joint space), if any.
    pub picked: Option<Joints>,
    /// Why there is none, when `solutions` is empty.
    pub failure: Option<IkFailure>,
}

/// A solver built once per model: closed-form where the chain allows, else numerical.
#[derive(Debug, Clone)]
pub struct IkSolver {
    rows: [MdhRow; DOF],
    /// Inverse of the tool pose in the link-6 frame.
    x_t6: Iso3,
    lower: Joints,
    upper: Joints,
    /// The model, when the solver is numerical.
    numerical: Option<Box<RobotModel>>,
}

/// Random starts of the numerical solver besides the reference.
pub const NUMERICAL_RESTARTS: usize = 24;

impl IkSolver {
    /// Build a solver for `model`: closed-form when the chain is UR-like, numerical
    /// otherwise.
    pub fn new(model: &RobotModel) -> Result<Self> {
        match Self::closed_form(model) {
            Ok(s) => Ok(s),
            Err(_) => Ok(Self::numerical(model)),
        }
    }

    /// The numerical solver for `model` (any 6-DOF chain).
    pub fn numerical(model: &RobotModel) -> Self {
        IkSolver {
            rows: [MdhRow::default(); DOF],
            x_t6: Iso3::identity(),
            lower: model.lower_limits(),
            upper: model.upper_limits(),
            numerical: Some(Box::new(model.clone())),
        }
    }

    /// Whether this solver is numerical.
    pub fn is_numerical(&self) -> bool {
        self.numerical.is_some()
    }

    /// The closed-form solver for `model`; fails when the chain is not UR-like.
    pub fn closed_form(model: &RobotModel) -> Result<Self> {
        let rows = mdh_from_model(model)?;
        let want = [0.0, FRAC_PI_2, 0.0, 0.0, -FRAC_PI_2, -FRAC_PI_2];
        let shape_ok = rows
            .iter()
            .zip(want)
            .all(|(r, a)| wrap_angle(r.alpha - a).abs() < 1e-9)
            && [0usize, 1, 4, 5].iter().all(|&i| rows[i].a.abs() < 1e-12)
            && rows[2].a.abs() > 1e-6
            && rows[3].a.abs() > 1e-6;
        if !shape_ok {
            return Err(Error::file(
                &model.urdf_path,
                "inverse kinematics supports UR-like chains only (D-H alpha = [0, pi/2, 0, 0, -pi/2, -pi/2], a1 = a2 = a5 = a6 = 0)",
            ));
        }
        // Pose of the tool in frame 6, through any fixed joints after joint 6.
        let mut x_6t = Iso3::identity();
        let mut l = model.tool_link;
        let link6 = model.joints[DOF - 1].child_link;
        while l != link6 {
            x_6t = model.links[l].x_pj * x_6t;
            l = model.links[l].parent.unwrap_or(link6);
        }
        Ok(IkSolver {
            rows,
            x_t6: x_6t.inverse(),
            lower: model.lower_limits(),
            upper: model.upper_limits(),
            numerical: None,
        })
    }

    /// Every branch for the tool pose `x_wt`, before the joint-limit filter.
    /// `reference` fixes joint 6 at a wrist singularity.
    pub fn branches(
        &self,
        x_wt: &Iso3,
        reference: Option<&Joints>,
    ) -> std::result::Result<Branches, IkFailure> {
        let m = x_wt.to_homogeneous();
        if !m.iter().all(|v| v.is_finite()) {
            return Err(IkFailure::NonFinite);
        }
        let r = &self.rows;
        let x06 = x_wt * self.x_t6;
        let rm = *x06.rotation.matrix();
        let z6 = rm.column(2).into_owned();
        let p5 = x06.translation.vector - r[5].d * z6;
        let offset = r[1].d + r[2].d + r[3].d;
        let rho = p5.x.hypot(p5.y);
        if rho < offset.abs() - 1e-12 {
            return Err(IkFailure::WristNearBaseAxis {
                distance: rho,
                offset: offset.abs(),
            });
        }
        let psi = p5.y.atan2(p5.x);
        let asn = if rho > 0.0 {
            (offset / rho).clamp(-1.0, 1.0).asin()
        } else {
            0.0
        };
        let (a2, a3) = (r[2].a, r[3].a);
        let mut out = Branches {
            q: [Joints::zeros(); 8],
            n: 0,
        };
        let mut worst_span = f64::INFINITY;
        let rx1_inv = Rot3::from_axis_angle(&Vec3::x_axis(), -r[1].alpha);
        for phi1 in [psi + asn, psi + PI - asn] {
            let (s1, c1) = phi1.sin_cos();
            let z2 = Vec3::new(s1, -c1, 0.0);
            let c5 = (-z6.dot(&z2)).clamp(-1.0, 1.0);
            let u = rm.column(0).dot(&z2);
            let v = rm.column(1).dot(&z2);
            let th1 = phi1 - r[0].offset;
            let x01_inv = mdh_transform(&r[0], th1).inverse();
            for sign5 in [1.0, -1.0] {
                let phi5 = sign5 * c5.acos();
                let s5 = phi5.sin();
                let th5 = phi5 - r[4].offset;
                let th6 = if s5.abs() < 1e-10 {
                    reference.map_or(0.0, |q| q[5])
                } else {
                    let sg = s5.signum();
                    (v * sg).atan2(-u * sg) - r[5].offset
                };
                let x46 = mdh_transform(&r[4], th5) * mdh_transform(&r[5], th6);
                let x14 = x01_inv * x06 * x46.inverse();
                let t = rx1_inv * x14.translation.vector;
                let rot = rx1_inv * x14.rotation;
                let (px, py) = (t.x, t.y);
                let c3 = (px * px + py * py - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
                if c3.abs() > 1.0 + 1e-9 {
                    worst_span = worst_span.min((px * px + py * py).sqrt());
                    continue;
                }
                let c3 = c3.clamp(-1.0, 1.0);
                let phi_sum = rot[(1, 0)].atan2(rot[(0, 0)]);
                for sign3 in [1.0, -1.0] {
                    let phi3 = sign3 * c3.acos();
                    let (s3, cc3) = phi3.sin_cos();
                    let phi2 = py.atan2(px) - (a3 * s3).atan2(a2 + a3 * cc3);
                    let phi4 = phi_sum - phi2 - phi3;
                    let q = Joints::from([
                        wrap_angle(th1),
                        wrap_angle(phi2 - r[1].offset),
                        wrap_angle(phi3 - r[2].offset),
                        wrap_angle(phi4 - r[3].offset),
                        wrap_angle(th5),
                        wrap_angle(th6),
                    ]);
                    out.push_unique(q);
                }
            }
        }
        if out.n == 0 {
            return Err(IkFailure::OutOfReach {
                needed: worst_span,
                max: a2.abs() + a3.abs(),
            });
        }
        Ok(out)
    }

    /// `true` when `q` lies within the joint limits.
    pub fn within_limits(&self, q: &Joints) -> bool {
        (0..DOF).all(|i| q[i] >= self.lower[i] && q[i] <= self.upper[i])
    }

    /// All solutions within the joint limits, and the one nearest to `reference`
    /// (default: the zero configuration).
    pub fn solve(&self, x_wt: &Iso3, reference: Option<&Joints>) -> IkResult {
        if let Some(model) = &self.numerical {
            return self.solve_numerically(model, x_wt, reference);
        }
        match self.branches(x_wt, reference) {
            Err(f) => IkResult {
                solutions: Vec::new(),
                picked: None,
                failure: Some(f),
            },
            Ok(b) => {
                let solutions: Vec<Joints> = b
                    .as_slice()
                    .iter()
                    .copied()
                    .filter(|q| self.within_limits(q))
                    .collect();
                let zero = Joints::zeros();
                let r = reference.unwrap_or(&zero);
                let picked = solutions
                    .iter()
                    .min_by(|a, b| (*a - r).norm_squared().total_cmp(&(*b - r).norm_squared()))
                    .copied();
                let failure = picked
                    .is_none()
                    .then_some(IkFailure::JointLimits { branches: b.n });
                IkResult {
                    solutions,
                    picked,
                    failure,
                }
            }
        }
    }

    fn solve_numerically(
        &self,
        model: &RobotModel,
        x_wt: &Iso3,
        reference: Option<&Joints>,
    ) -> IkResult {
        use crate::robot::kinematics::{KinematicsData, forward_kinematics, tool_jacobian};
        use rand::{RngExt, SeedableRng};
        let fail = |f| IkResult {
            solutions: Vec::new(),
            picked: None,
            failure: Some(f),
        };
        if !crate::math::all_finite(x_wt.to_homogeneous().as_slice()) {
            return fail(IkFailure::NonFinite);
        }
        let zero = Joints::zeros();
        let r = *reference.unwrap_or(&zero);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x1c0ffee);
        let mut starts = vec![r.sup(&self.lower).inf(&self.upper)];
        for _ in 0..NUMERICAL_RESTARTS {
            starts.push(Joints::from_fn(|i, _| {
                rng.random_range(self.lower[i]..=self.upper[i])
            }));
        }
        let mut kin = KinematicsData::new(model);
        let mut solutions: Vec<Joints> = Vec::new();
        let mut closest = f64::INFINITY;
        for q0 in &starts {
            let mut q = *q0;
            for _ in 0..300 {
                forward_kinematics(model, &mut kin, &q);
                let x = kin.x_wl[model.tool_link];
                let ep = x_wt.translation.vector - x.translation.vector;
                let er = (x_wt.rotation * x.rotation.inverse()).scaled_axis();
                closest = closest.min(ep.norm());
                if ep.norm() < 1e-9 && er.norm() < 1e-9 {
                    let dup = solutions
                        .iter()
                        .any(|o| (0..DOF).all(|i| wrap_angle(o[i] - q[i]).abs() < 1e-6));
                    if !dup && self.within_limits(&q) {
                        solutions.push(q);
                    }
                    break;
                }
                let e = nalgebra::Vector6::new(ep.x, ep.y, ep.z, er.x, er.y, er.z);
                let j = tool_jacobian(model, &kin);
                // damping that vanishes with the error: robust far off, quadratic near
                let lambda2 = e.norm_squared().min(1e-4);
                let a = j * j.transpose() + nalgebra::Matrix6::identity() * lambda2;
                let Some(y) = a.lu().solve(&e) else { break };
                let dq = j.transpose() * y;
                // at most 0.5 rad a step, within the limits
                let s = (0.5 / dq.amax().max(1e-300)).min(1.0);
                q = Joints::from_fn(|i, _| (q[i] + s * dq[i]).clamp(self.lower[i], self.upper[i]));
            }
        }
        if solutions.is_empty() {
            return fail(IkFailure::NoConvergence {
                starts: starts.len(),
                position_error: closest,
            });
        }
        let picked = solutions
            .iter()
            .min_by(|a, b| (*a - r).norm_squared().total_cmp(&(*b - r).norm_squared()))
            .copied();
        IkResult {
            solutions,
            picked,
            failure: None,
        }
    }

    /// The tool pose at `q` from the D-H table (an independent check of a solution).
    pub fn tool_pose_dh(&self, q: &Joints) -> Iso3 {
        mdh_forward(&self.rows, q)[DOF - 1] * self.x_t6.inverse()
    }
}

/// The "tool pointing down" orientation: tool z along world -z, tool x along world
/// `(cos yaw, sin yaw, 0)`.
pub fn down_rotation(yaw: f64) -> Rot3 {
    Rot3::from_axis_angle(&Vec3::z_axis(), yaw) * Rot3::from_axis_angle(&Vec3::x_axis(), PI)
}
