//! Forward kinematics and Jacobians (pinocchio's *Data* side of the model/data split).
//!
//! [`forward_kinematics`] writes every link pose into a reusable [`KinematicsData`]: no
//! allocation per call. Jacobians read the joint origins and axes it leaves behind, so call
//! it first for the configuration of interest.

use crate::math::{DOF, Iso3, Jacobian3, Jacobian6, Joints, Rot3, Vec3};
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

/// `R * RotZ(q)` without building `RotZ`.
#[inline(always)]
fn mul_rot_z(r: &Rot3, (s, c): (f64, f64)) -> Rot3 {
    let m = r.matrix();
    let c0 = m.column(0) * c + m.column(1) * s;
    let c1 = m.column(1) * c - m.column(0) * s;
    Rot3::from_matrix_unchecked(crate::math::Mat3::from_columns(&[
        c0,
        c1,
        m.column(2).into(),
    ]))
}

/// Forward kinematics of every link frame at `q` into `data`.
pub fn forward_kinematics(model: &RobotModel, data: &mut KinematicsData, q: &Joints) {
    data.x_wl[0] = Iso3::identity();
    for (i, link) in model.links.iter().enumerate().skip(1) {
        let parent = link.parent.unwrap_or(0);
        let x_wj = data.x_wl[parent] * link.x_pj;
        data.x_wl[i] = match link.joint {
            LinkJoint::Revolute(j) => {
                let axis = &model.joints[j].axis;
                data.joint_origin[j] = x_wj.translation.vector;
                data.joint_axis[j] = x_wj.rotation * axis;
                let rot = if axis.x == 0.0 && axis.y == 0.0 && axis.z == 1.0 {
                    mul_rot_z(&x_wj.rotation, q[j].sin_cos())
                } else {
                    x_wj.rotation * crate::math::rot_about(axis, q[j])
                };
                Iso3::from_parts(x_wj.translation, rot)
            }
            LinkJoint::Fixed | LinkJoint::Root => x_wj,
        };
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
