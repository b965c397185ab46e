//! The robot: its immutable model (from the URDF, with its link meshes and SRDF), kinematics
//! and inverse kinematics.

pub mod dh;
pub mod ik;
pub mod kinematics;
pub mod link_mesh;
pub mod model;
pub mod srdf;
pub mod urdf;

pub use kinematics::KinematicsData;
pub use model::RobotModel;
