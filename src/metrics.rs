//! Metrics of a joint path, the same for every planner.
//!
//! - joint angle increment (the paper's Tables 3 and 6): total joint travel
//!   `sum_s sum_i |q_i(s) - q_i(s-1)|`, rad;
//! - tool path length: length of the polyline through the tool positions, m;
//! - minimum clearance in the planning model: the smallest point-sphere distance
//!   (`|p - c| - r1 - r2`) along the path, each segment sampled at
//!   [`CLEARANCE_RESOLUTION`] rad of the largest joint move, m;
//! - largest joint step between consecutive waypoints (max over joints), rad;
//! - the first state of the path, at the same samples, inside an envelope (or under the
//!   floor) of the planning model, if any: a motion that enters an envelope between
//!   waypoints, which no APF checks while it steps.

use crate::math::Joints;
use crate::planner::field::{FieldScratch, clearance_within};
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
    /// The first sampled state of the path inside the planning model's envelopes or floor
    /// (clearance < 0), if any.
    pub first_envelope_entry: Option<EnvelopeEntry>,
}

/// Where a path first enters an envelope of the planning model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EnvelopeEntry {
    /// The segment: from waypoint `segment` to `segment + 1` (0 with `fraction` 0: the start).
    pub segment: usize,
    /// How far along it (0 to 1).
    pub fraction: f64,
    /// The clearance there, m (< 0).
    pub clearance_m: f64,
}

impl EnvelopeEntry {
    /// Where, for messages: "at the start", "at waypoint k" or "between waypoints k and
    /// k+1 (x % along)", with the depth.
    pub fn describe(&self) -> String {
        let at = if self.fraction <= 0.0 {
            format!("at waypoint {}", self.segment)
        } else if self.fraction >= 1.0 {
            format!("at waypoint {}", self.segment + 1)
        } else {
            format!(
                "between waypoints {} and {} ({:.0} % along)",
                self.segment,
                self.segment + 1,
                self.fraction * 100.0
            )
        };
        format!(
            "{at}, {:.1} mm deep in the planning model",
            -self.clearance_m * 1e3
        )
    }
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
    let mut entry: Option<EnvelopeEntry> = None;
    let mut note = |c: f64, segment: usize, fraction: f64| {
        if c < 0.0 && entry.is_none() {
            entry = Some(EnvelopeEntry {
                segment,
                fraction,
                clearance_m: c,
            });
        }
        c
    };
    for (k, q) in path.iter().enumerate() {
        forward_kinematics(&model.robot, &mut scratch.kin, q);
        let p = scratch.kin.x_wl[tool].translation.vector;
        if let Some(pp) = prev_tool {
            len += (p - pp).norm();
        }
        prev_tool = Some(p);
        if k == 0 {
            min_c = min_c.min(note(
                clearance_within(model, q, &mut scratch, min_c, false),
                0,
                0.0,
            ));
            continue;
        }
        let d = q - path[k - 1];
        inc += d.abs().sum();
        let step = d.amax();
        max_step = max_step.max(step);
        let n = (step / CLEARANCE_RESOLUTION).ceil().max(1.0) as usize;
        for s in 1..=n {
            let f = s as f64 / n as f64;
            let qs = path[k - 1] + d * f;
            // exact below the minimum so far (the only values that can lower it, and, while
            // it is >= 0, every negative one the envelope entry looks for); the minimum
            // itself otherwise, at a fraction of the cost
            let c = clearance_within(model, &qs, &mut scratch, min_c, false);
            min_c = min_c.min(note(c, k - 1, f));
        }
    }
    PathMetrics {
        joint_increment_rad: inc,
        ee_path_length_m: len,
        min_clearance_m: min_c,
        max_joint_step_rad: max_step,
        waypoints: path.len(),
        first_envelope_entry: entry,
    }
}
