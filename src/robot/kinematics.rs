//! Forward kinematics and Jacobians (pinocchio's *Data* side of the model/data split).
//!
//! [`forward_kinematics`] writes every link pose into a reusable [`KinematicsData`]: no
//! allocation per call. Jacobians read the joint origins and axes it leaves behind, so call
//! it first for the configuration of interest.

use crate::math::{DOF, Iso3, Jacobian3, Jacobian6, Joints, Mat3, Rot3, Vec3};
use crate::robot::model::{LinkJoint, RobotModel};

/// Scratch state of forward kinematics for one model.
#[derive(Debug, Clone)]
pub struct KinematicsData {
    /// Pose of every link frame in the world (the URDF root), `X_WL`, indexed like
    /// [`RobotModel::links`].
    pub x_wl: Vec<Iso3>,
    /// World position of every revolute joint's origin (m).
    pub joint_origin: [Vec3; DOF],
    /// World direction of every revolute joint's axis (unit).
    pub joint_axis: [Vec3; DOF],
}

impl KinematicsData {
    /// Buffers sized for `model`.
    pub fn new(model: &RobotModel) -> Self {
        KinematicsData {
            x_wl: vec![Iso3::identity(); model.links.len()],
            joint_origin: [Vec3::zeros(); DOF],
            joint_axis: [Vec3::z(); DOF],
        }
    }

    /// Pose of the tool frame in the world (valid after [`forward_kinematics`]).
    pub fn tool_pose(&self, model: &RobotModel) -> &Iso3 {
        &self.x_wl[model.tool_link]
    }
}

/// Forward kinematics of every link frame at `q` into `data`.
pub fn forward_kinematics(model: &RobotModel, data: &mut KinematicsData, q: &Joints) {
    forward_kinematics_upto(model, data, q, model.links.len().saturating_sub(1));
}

/// Forward kinematics of the link frames `0..=last` at `q` into `data` (the links come
/// parents first, so these are every ancestor of `last` and its own frame, with the axes and
/// origins of their joints); the other links' entries are left as they were. What a query
/// about one link or one pair of links needs.
pub fn forward_kinematics_upto(
    model: &RobotModel,
    data: &mut KinematicsData,
    q: &Joints,
    last: usize,
) {
    data.x_wl[0] = Iso3::identity();
    let Some(links) = model.links.get(..=last) else {
        return forward_kinematics_upto(model, data, q, model.links.len().saturating_sub(1));
    };
    // the sines and cosines of the joints moving `last` first: independent of each other,
    // they overlap, where inside the chain of link poses each would wait for the last pose
    let n = links.last().map_or(0, |l| l.num_ancestor_joints);
    let sc: [(f64, f64); DOF] =
        std::array::from_fn(|j| if j < n { q[j].sin_cos() } else { (0.0, 1.0) });
    for (i, link) in links.iter().enumerate().skip(1) {
        let parent = link.parent.unwrap_or(0);
        let x_wp = &data.x_wl[parent];
        let r_wp = x_wp.rotation.matrix();
        let r_wj = match &link.x_pj_axes {
            // A signed permutation (the D-H twists of 0 and +-pi/2): reorder columns.
            Some(p) => Mat3::from_columns(&[
                r_wp.column(p[0].0) * p[0].1,
                r_wp.column(p[1].0) * p[1].1,
                r_wp.column(p[2].0) * p[2].1,
            ]),
            None => r_wp * link.x_pj.rotation.matrix(),
        };
        let t_wj = x_wp.translation.vector + r_wp * link.x_pj.translation.vector;
        let r_wl = match link.joint {
            LinkJoint::Revolute(j) => {
                let joint = &model.joints[j];
                let axis = &joint.axis;
                data.joint_origin[j] = t_wj;
                if joint.axis_is_z {
                    // R * RotZ(q) without building RotZ.
                    // (a joint on another branch than `last`'s: computed here)
                    let (s, c) = if j < n { sc[j] } else { q[j].sin_cos() };
                    let (c0, c1, c2) = (r_wj.column(0), r_wj.column(1), r_wj.column(2));
                    data.joint_axis[j] = c2.into_owned();
                    Mat3::from_columns(&[c0 * c + c1 * s, c1 * c - c0 * s, c2.into_owned()])
                } else {
                    data.joint_axis[j] = r_wj * axis;
                    r_wj * crate::math::rot_about(axis, q[j]).matrix()
                }
            }
            LinkJoint::Fixed | LinkJoint::Root => r_wj,
        };
        data.x_wl[i] = Iso3::from_parts(t_wj.into(), Rot3::from_matrix_unchecked(r_wl));
    }
}

/// The 3 x n positional Jacobian `dp_W/dq` of a point P fixed to link `link`, given by its
/// world position `p_w` at the configuration of the last [`forward_kinematics`] call.
/// Column `j` is `axis_j x (p - origin_j)` for the joints that move the link, zero otherwise.
pub fn point_jacobian(
    model: &RobotModel,
    data: &KinematicsData,
    link: usize,
    p_w: &Vec3,
    out: &mut Jacobian3,
) {
    let n = model.links[link].num_ancestor_joints;
    for j in 0..DOF {
        if j < n {
            let col = data.joint_axis[j].cross(&(p_w - data.joint_origin[j]));
            out.set_column(j, &col);
        } else {
            out.set_column(j, &Vec3::zeros());
        }
    }
}

/// The 6 x n geometric Jacobian of the tool frame (linear velocity of its origin, then
/// angular velocity, both in the world frame).
pub fn tool_jacobian(model: &RobotModel, data: &KinematicsData) -> Jacobian6 {
    let p = data.x_wl[model.tool_link].translation.vector;
    let n = model.links[model.tool_link].num_ancestor_joints;
    let mut jac = Jacobian6::zeros();
    for j in 0..n {
        let z = data.joint_axis[j];
        let v = z.cross(&(p - data.joint_origin[j]));
        jac.fixed_view_mut::<3, 1>(0, j).copy_from(&v);
        jac.fixed_view_mut::<3, 1>(3, j).copy_from(&z);
    }
    jac
}

/// Convenience: the tool pose at `q` (allocates a [`KinematicsData`]; use
/// [`forward_kinematics`] in loops).
pub fn tool_pose(model: &RobotModel, q: &Joints) -> Iso3 {
    let mut d = KinematicsData::new(model);
    forward_kinematics(model, &mut d, q);
    d.x_wl[model.tool_link]
}
