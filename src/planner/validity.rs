//! State and motion validity over the planning model's sphere model, for the sampling-based
//! and evolutionary baselines (RRT-Connect, the genetic algorithm).
//!
//! A state `q` is valid iff it lies within the joint limits and
//! [`field::clearance`]`(q) >= margin` (m): every arm point, grown by its thickness, stays
//! `margin` outside every envelope sphere. A motion `a -> b` (straight line in joint space) is
//! valid iff the states along it are, checked every `resolution` rad of the largest joint
//! move (`ceil(|b - a|_inf / resolution)` states after `a`, `b` included). Every clearance
//! evaluation counts as one validity check ([`ValidityChecker::checks`]), the figure the
//! planners report as `field_evaluations`.

use super::field::{self, FieldScratch};
use crate::math::Joints;
use crate::planning_model::PlanningModel;

/// A validity checker with its own scratch buffers and check counter.
#[derive(Debug, Clone)]
pub struct ValidityChecker<'a> {
    model: &'a PlanningModel,
    /// Required clearance, m.
    pub margin: f64,
    /// Motion-check resolution, rad of the largest joint move.
    pub resolution: f64,
    /// Clearance evaluations so far.
    pub checks: usize,
    scratch: FieldScratch,
}

impl<'a> ValidityChecker<'a> {
    /// A checker for `model` with clearance `margin` (m) and motion `resolution` (rad, > 0).
    pub fn new(model: &'a PlanningModel, margin: f64, resolution: f64) -> Self {
        ValidityChecker {
            model,
            margin,
            resolution,
            checks: 0,
            scratch: FieldScratch::new(model),
        }
    }

    /// The model checked against.
    pub fn model(&self) -> &'a PlanningModel {
        self.model
    }

    /// Clearance of `q` in the sphere model (m; negative inside an envelope); one check.
    #[inline]
    pub fn clearance(&mut self, q: &Joints) -> f64 {
        self.checks += 1;
        field::clearance(self.model, q, &mut self.scratch)
    }

    /// World position of the tool origin at the state of the last [`Self::clearance`] call
    /// (m; no new kinematics).
    #[inline]
    pub fn last_tool_position(&self) -> crate::math::Vec3 {
        self.scratch.kin.x_wl[self.model.robot.tool_link]
            .translation
            .vector
    }

    /// `true` when `q` is within the joint limits and clear by `margin`; one check for a
    /// state within the limits, none otherwise.
    #[inline]
    pub fn is_valid(&mut self, q: &Joints) -> bool {
        self.model.within_limits(q) && self.clearance(q) >= self.margin
    }

    /// Number of states checked after `a` on the motion `a -> b`.
    #[inline]
    pub fn motion_steps(&self, a: &Joints, b: &Joints) -> usize {
        ((b - a).amax() / self.resolution).ceil().max(1.0) as usize
    }

    /// `true` when every state on the straight motion `a -> b` after `a` (to `b` included)
    /// is valid; `a` itself is assumed valid. Stops at the first invalid state.
    pub fn motion_valid(&mut self, a: &Joints, b: &Joints) -> bool {
        let n = self.motion_steps(a, b);
        let d = b - a;
        (1..=n).all(|s| self.is_valid(&(a + d * (s as f64 / n as f64))))
    }
}
