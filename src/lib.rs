//! # apf-arm
//!
//! A headless, physics-simulated evaluation environment for real-time obstacle avoidance of
//! industrial robot arms. Its core is the improved artificial potential field (APF) in joint
//! space of Chen, Chen, Ding and Liu (Appl. Sci. 2023, 13, 6973), planning for a 6-DOF ROCR6
//! over sphere envelopes of the obstacles.
//!
//! Units inside the crate: metres, radians, seconds. Millimetres appear only at the edges
//! (scenario files with `units = "mm"`).

pub mod envelope;
pub mod error;
pub mod math;
pub mod mesh;
pub mod metrics;
pub mod output;
pub mod params;
pub mod planner;
pub mod planning_model;
pub mod record;
pub mod reproduce;
pub mod robot;
pub mod run;
pub mod scenario;
pub mod scene;
pub mod sim;
pub mod stats;
pub mod study;
pub mod trajectory;

pub use error::{Error, Result};
