//! The robot: its immutable model (from the URDF), kinematics and inverse kinematics.

pub mod dh;
pub mod ik;
pub mod kinematics;
pub mod model;
pub mod srdf;
pub mod urdf;

pub use kinematics::KinematicsData;
pub use model::RobotModel;
