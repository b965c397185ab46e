//! Metrics of a joint path, the same for every planner.
//!
//! - joint angle increment (the paper's Tables 3 and 6): total joint travel
//!   `sum_s sum_i |q_i(s) - q_i(s-1)|`, rad;
//! - tool path length: length of the polyline through the tool positions, m;
//! - minimum clearance in the planning model: the smallest point-sphere distance
//!   (`|p - c| - r1 - r2`) along the path, each segment sampled at
//!   [`CLEARANCE_RESOLUTION`] rad of the largest joint move, m;
//! - largest joint step between consecutive waypoints (max over joints), rad.

use crate::math::Joints;
use crate::planner::field::{FieldScratch, clearance};
use crate::planning_model::PlanningModel;
use crate::robot::kinematics::forward_kinematics;
use serde::Serialize;

/// Sampling resolution of the clearance along a segment (rad of the largest joint move).
pub const CLEARANCE_RESOLUTION: f64 = 0.01;

/// Metrics of one path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PathMetrics {
    /// Total joint travel, rad.
    pub joint_increment_rad: f64,
    /// Tool path length, m.
    pub ee_path_length_m: f64,
    /// Minimum clearance in the planning model, m (infinite without obstacles).
    pub min_clearance_m: f64,
    /// Largest joint step between waypoints, rad.
    pub max_joint_step_rad: f64,
    /// Number of waypoints.
    pub waypoints: usize,
}

/// Compute the metrics of `path` (empty or single-point paths give zeros).
pub fn path_metrics(model: &PlanningModel, path: &[Joints]) -> PathMetrics {
    let mut scratch = FieldScratch::new(model);
    let mut inc = 0.0;
    let mut len = 0.0;
    let mut max_step: f64 = 0.0;
    let mut min_c = f64::INFINITY;
    let tool = model.robot.tool_link;
    let mut prev_tool: Option<crate::math::Vec3> = None;
    for (k, q) in path.iter().enumerate() {
        forward_kinematics(&model.robot, &mut scratch.kin, q);
        let p = scratch.kin.x_wl[tool].translation.vector;
        if let Some(pp) = prev_tool {
            len += (p - pp).norm();
        }
        prev_tool = Some(p);
        if k == 0 {
            min_c = min_c.min(clearance(model, q, &mut scratch));
            continue;
        }
        let d = q - path[k - 1];
        inc += d.abs().sum();
        let step = d.amax();
        max_step = max_step.max(step);
        let n = (step / CLEARANCE_RESOLUTION).ceil().max(1.0) as usize;
        for s in 1..=n {
            let qs = path[k - 1] + d * (s as f64 / n as f64);
            min_c = min_c.min(clearance(model, &qs, &mut scratch));
        }
    }
    PathMetrics {
        joint_increment_rad: inc,
        ee_path_length_m: len,
        min_clearance_m: min_c,
        max_joint_step_rad: max_step,
        waypoints: path.len(),
    }
}
