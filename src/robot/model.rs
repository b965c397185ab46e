//! `RobotModel`: the immutable description of a serial arm (pinocchio's *Model*).
//!
//! Built once from the URDF ([`crate::robot::urdf`]); never changes during planning. Scratch
//! state for kinematics lives in [`crate::robot::KinematicsData`].

use crate::math::{DOF, Iso3, Vec3};
use std::path::PathBuf;

/// A collision primitive of a link, in the link frame.
#[derive(Debug, Clone, PartialEq)]
pub enum ShapeKind {
    /// A cylinder along the shape frame's z axis, centred at its origin (URDF convention).
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length along z (m).
        length: f64,
    },
    /// A capsule along z: a cylinder of `length` with hemispherical caps.
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length of the cylindrical part (m).
        length: f64,
    },
    /// A box centred at the shape frame's origin.
    Box {
        /// Half extents along x, y, z (m).
        half_extents: Vec3,
    },
    /// A sphere centred at the shape frame's origin.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A triangle mesh in the shape frame, scaled (see [`crate::robot::link_mesh`]).
    Mesh(std::sync::Arc<crate::robot::link_mesh::LinkMesh>),
}

/// The signed-permutation structure of a rotation, if it has one (entries within 1e-12 of
/// 0 or +-1).
pub fn signed_permutation(r: &crate::math::Rot3) -> Option<[(usize, f64); 3]> {
    let m = r.matrix();
    let mut out = [(0usize, 0.0f64); 3];
    for (j, slot) in out.iter_mut().enumerate() {
        let mut found = None;
        for i in 0..3 {
            let v = m[(i, j)];
            if (v.abs() - 1.0).abs() < 1e-12 {
                if found.is_some() {
                    return None;
                }
                found = Some((i, v.signum()));
            } else if v.abs() > 1e-12 {
                return None;
            }
        }
        *slot = found?;
    }
    Some(out)
}

impl ShapeKind {
    /// The radius of the smallest sphere about the shape origin that holds the shape (m).
    pub fn bounding_radius(&self) -> f64 {
        match *self {
            ShapeKind::Cylinder { radius, length } => radius.hypot(0.5 * length),
            ShapeKind::Capsule { radius, length } => 0.5 * length + radius,
            ShapeKind::Box { half_extents } => half_extents.norm(),
            ShapeKind::Sphere { radius } => radius,
            ShapeKind::Mesh(ref m) => m.center.norm() + m.radius,
        }
    }

    /// A sphere holding the shape: its centre in the shape frame and its radius (m).
    pub fn bounding_sphere(&self) -> (Vec3, f64) {
        match self {
            ShapeKind::Mesh(m) => (m.center, m.radius),
            _ => (Vec3::zeros(), self.bounding_radius()),
        }
    }

    /// The lateral thickness of the shape: the radius of a cylinder, capsule or sphere, the
    /// second-largest half extent of a box or of a mesh's bounding box (m). Used as the
    /// default joint thickness `r2`.
    pub fn thickness(&self) -> f64 {
        match *self {
            ShapeKind::Cylinder { radius, .. }
            | ShapeKind::Capsule { radius, .. }
            | ShapeKind::Sphere { radius } => radius,
            ShapeKind::Box { half_extents } => second_largest(&half_extents),
            ShapeKind::Mesh(ref m) => second_largest(&(0.5 * (m.aabb.1 - m.aabb.0))),
        }
    }
}

/// The middle one of the three components of `h`.
fn second_largest(h: &Vec3) -> f64 {
    let mut h = [h.x, h.y, h.z];
    h.sort_by(f64::total_cmp);
    h[1]
}

/// One collision shape fixed to a link.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionShape {
    /// The URDF `<collision name>` or `<link>#<index>`.
    pub name: String,
    /// The primitive.
    pub kind: ShapeKind,
    /// Pose of the shape frame S in the link frame L.
    pub x_ls: Iso3,
}

/// How a link hangs from its parent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkJoint {
    /// The root link (the world frame of the model).
    Root,
    /// Moved by revolute joint number `j` (0-based, chain order).
    Revolute(usize),
    /// Rigidly fixed to its parent.
    Fixed,
}

/// Mass properties of a link (estimates for the ROCR6: see the URDF header).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the link frame (m).
    pub com: Vec3,
    /// Pose of the inertia frame in the link frame.
    pub x_li: Iso3,
    /// Inertia tensor about the centre of mass in the inertia frame: ixx, iyy, izz, ixy, ixz, iyz (kg m^2).
    pub inertia: [f64; 6],
}

/// A link of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// The URDF link name.
    pub name: String,
    /// Index of the parent link in [`RobotModel::links`] (None for the root).
    pub parent: Option<usize>,
    /// How it is attached to the parent.
    pub joint: LinkJoint,
    /// The URDF name of the joint that attaches it (empty for the root).
    pub joint_name: String,
    /// Pose of the joint frame (= this link's frame at q = 0) in the parent link frame.
    pub x_pj: Iso3,
    /// When the rotation of `x_pj` is a signed permutation (as every D-H twist of 0 or
    /// +-pi/2 is): for each column, the row of its one non-zero entry and that entry's sign.
    /// Lets forward kinematics reorder columns instead of multiplying matrices.
    pub x_pj_axes: Option<[(usize, f64); 3]>,
    /// Number of revolute joints between the root and this link (they are joints `0..n`).
    pub num_ancestor_joints: usize,
    /// Collision geometry.
    pub collision: Vec<CollisionShape>,
    /// Mass properties, if the URDF gives them.
    pub inertial: Option<Inertial>,
}

/// A revolute joint of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The URDF joint name.
    pub name: String,
    /// Index of the link it moves.
    pub child_link: usize,
    /// Unit axis in the joint frame.
    pub axis: Vec3,
    /// The axis is exactly +z (the D-H convention; forward kinematics takes a short cut).
    pub axis_is_z: bool,
    /// Lower position limit (rad).
    pub lower: f64,
    /// Upper position limit (rad).
    pub upper: f64,
    /// Velocity limit (rad/s).
    pub velocity: f64,
    /// Effort limit (N m).
    pub effort: f64,
}

/// The immutable robot model.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    /// The URDF robot name.
    pub name: String,
    /// Links in topological order (every parent before its children); `links[0]` is the root.
    pub links: Vec<Link>,
    /// The six revolute joints in chain order.
    pub joints: [Joint; DOF],
    /// Index of the tool link (`tool0` if present, else the last link moved by joint 6).
    pub tool_link: usize,
    /// The URDF text the model was built from (logged to MCAP, handed to the physics world).
    pub urdf_xml: String,
    /// Where the URDF was read from.
    pub urdf_path: PathBuf,
}

impl RobotModel {
    /// Make the link named `name` the tool frame (the link the start and goal poses place,
    /// the Cartesian APF steers and the tool path traces). It must hang from the last
    /// revolute joint's link through fixed joints (or be that link).
    pub fn set_tool(&mut self, name: &str) -> std::result::Result<(), String> {
        let Some(t) = self.links.iter().position(|l| l.name == name) else {
            let names: Vec<&str> = self.links.iter().map(|l| l.name.as_str()).collect();
            return Err(format!(
                "no link {name:?} in the robot (links: {})",
                names.join(", ")
            ));
        };
        if self.links[t].num_ancestor_joints != DOF {
            return Err(format!(
                "link {name:?} must hang (through fixed joints) from the last revolute joint's link"
            ));
        }
        self.tool_link = t;
        Ok(())
    }

    /// Lower joint limits (rad).
    pub fn lower_limits(&self) -> crate::math::Joints {
        crate::math::Joints::from_fn(|i, _| self.joints[i].lower)
    }

    /// Upper joint limits (rad).
    pub fn upper_limits(&self) -> crate::math::Joints {
        crate::math::Joints::from_fn(|i, _| self.joints[i].upper)
    }

    /// Velocity limits (rad/s).
    pub fn velocity_limits(&self) -> crate::math::Joints {
        crate::math::Joints::from_fn(|i, _| self.joints[i].velocity)
    }

    /// `true` when every joint lies within its limits (with `tol` rad of slack).
    pub fn within_limits(&self, q: &crate::math::Joints, tol: f64) -> bool {
        (0..DOF).all(|i| q[i] >= self.joints[i].lower - tol && q[i] <= self.joints[i].upper + tol)
    }

    /// Index of a link by URDF name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// The link moved (directly) by revolute joint `j`.
    pub fn joint_link(&self, j: usize) -> usize {
        self.joints[j].child_link
    }

    /// The default ROCR6 model, from the `assets/rocr6.urdf` shipped with the crate.
    pub fn rocr6() -> crate::Result<RobotModel> {
        crate::robot::urdf::load(std::path::Path::new(crate::robot::urdf::DEFAULT_URDF))
    }
}
