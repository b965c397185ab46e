//! State and motion validity for the sampling-based and evolutionary baselines (RRT-Connect,
//! the genetic algorithm), in the planning model's spheres (`checker = "model"`) or in the
//! true geometry (`checker = "exact"`).
//!
//! **Model.**
//! A state `q` is valid iff it lies within the joint limits and its clearance is at least
//! `margin` (m): every arm point, grown by its thickness, stays `margin` outside every
//! envelope sphere and above the floor ([`field::clearance`]), and the arm spheres of every
//! self pair of the model stay `margin` apart ([`field::self_clearance`]). A motion `a -> b` (straight line in joint space) is
//! valid iff the states along it are, checked every `resolution` rad of the largest joint
//! move (`ceil(|b - a|_inf / resolution)` states after `a`, `b` included). Every clearance
//! evaluation counts as one validity check ([`ValidityChecker::checks`]), the figure the
//! planners report as `field_evaluations`.
//!
//! **Exact.** The same rules against the true geometry the executed plan is judged in: a
//! state's clearance is the exact checker's ([`ExactChecker::check_state`]: every link shape
//! to every obstacle, the floor and the self pairs; a state in contact has a clearance just
//! below zero), and a motion is valid iff its states every `resolution` rad are clear by
//! `margin` (the arm's self pairs: `self_margin`, default 0) and the certified continuous check ([`ExactChecker::check`]) finds no contact
//! anywhere along it (one more check per motion). The margin between the resolution samples
//! is not certified, contact-freedom is.

use super::field::{self, FieldScratch};
use crate::math::Joints;
use crate::planning_model::PlanningModel;
use crate::sim::check::{CheckScratch, ExactChecker};

/// Which geometry a validity checker checks against: `checker = "model"` or `"exact"` of
/// `[planner.rrt-connect]` and `[planner.genetic]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Checker {
    /// The true geometry, with the exact checker (the default).
    #[default]
    Exact,
    /// The planning model's spheres.
    Model,
}

impl Checker {
    /// The default clearance margin of this checker (m): 10 mm in the true geometry, to keep
    /// the executed motion clear although it tracks the plan only to within a few
    /// milliradians (a 5 mrad tracking error moves a point 2 m of chain away from the joints
    /// by 10 mm); 0 in the model (OMPL's default: the model's spheres already stick out).
    pub fn default_margin(self) -> f64 {
        match self {
            Checker::Exact => 0.01,
            Checker::Model => 0.0,
        }
    }

    /// [`Self::default_margin`] for a plan executed kinematically or not: a kinematic
    /// execution follows the plan exactly, so no tracking error needs a margin (0; MoveIt's,
    /// OMPL's and VAMP's default too); in physics, the default margin.
    pub fn default_margin_for(self, kinematic: bool) -> f64 {
        if kinematic {
            0.0
        } else {
            self.default_margin()
        }
    }

    /// The default distance required between the arm's own links in the true geometry (m):
    /// 0, contact-free (MoveIt's and OMPL's rule). The tracking error that the world margin
    /// absorbs moves a link against the world through the whole chain, but two links against
    /// each other only through the joints between them, near which they sit; and arms are
    /// built with links a few millimetres apart (the UR5's base and upper arm were 11 mm
    /// apart on average over one plan), which a 10 mm self margin would make invalid.
    pub fn default_self_margin(self) -> f64 {
        0.0
    }
}

/// A validity checker with its own scratch buffers and check counter.
#[derive(Debug, Clone)]
pub struct ValidityChecker<'a> {
    model: &'a PlanningModel,
    /// Required clearance, m.
    pub margin: f64,
    /// Required distance between the arm's own links (self pairs) in the true geometry, m
    /// (at most `margin`; default 0: contact-free, see [`Checker::default_self_margin`]).
    pub self_margin: f64,
    /// Motion-check resolution, rad of the largest joint move.
    pub resolution: f64,
    /// Clearance evaluations so far.
    pub checks: usize,
    /// Clearances at or above this are reported as this (m): only what lies below matters
    /// to the caller (a validity margin, a penalty margin), and far parts are skipped.
    /// Default: just above `margin`.
    pub cutoff: f64,
    scratch: FieldScratch,
    exact: Option<(&'a ExactChecker, CheckScratch)>,
}

impl<'a> ValidityChecker<'a> {
    /// A checker for `model` with clearance `margin` (m) and motion `resolution` (rad, > 0).
    pub fn new(model: &'a PlanningModel, margin: f64, resolution: f64) -> Self {
        ValidityChecker {
            model,
            margin,
            self_margin: Checker::Exact.default_self_margin(),
            resolution,
            checks: 0,
            cutoff: margin.max(0.0) + 1e-6,
            scratch: FieldScratch::new(model),
            exact: None,
        }
    }

    /// A checker of `kind` for `model` (the exact one checks against the model's true
    /// world, [`PlanningModel::exact`]); `None` when `kind` is exact and the model holds no
    /// true world.
    pub fn of_kind(
        kind: Checker,
        model: &'a PlanningModel,
        margin: f64,
        resolution: f64,
    ) -> Option<Self> {
        let mut c = Self::new(model, margin, resolution);
        if kind == Checker::Exact {
            let world = model.exact.as_deref()?;
            c.exact = Some((world, world.scratch()));
        }
        Some(c)
    }

    /// The model checked against.
    pub fn model(&self) -> &'a PlanningModel {
        self.model
    }

    /// Clearance of `q` (m; negative inside an envelope, under the floor or with a self pair
    /// overlapping, just below zero in contact in the true geometry; at most
    /// [`Self::cutoff`]); one check.
    #[inline]
    pub fn clearance(&mut self, q: &Joints) -> f64 {
        self.checks += 1;
        if let Some((world, scratch)) = self.exact.as_mut() {
            let credit = (self.margin - self.self_margin).max(0.0);
            return world.clearance_within(q, scratch, self.cutoff, credit);
        }
        field::clearance_within(self.model, q, &mut self.scratch, self.cutoff, true)
    }

    /// World position of the tool origin at the state of the last [`Self::clearance`] call
    /// (m; no new kinematics).
    #[inline]
    pub fn last_tool_position(&self) -> crate::math::Vec3 {
        let kin = match &self.exact {
            Some((_, scratch)) => scratch.kinematics(),
            None => &self.scratch.kin,
        };
        kin.x_wl[self.model.robot.tool_link].translation.vector
    }

    /// The margin is never more than the endpoints' own clearance: a start or goal closer
    /// than it but not touching (a grasp beside a shelf) lowers it to theirs for the whole
    /// plan, as no path can keep more there. A contact, or a joint limit, leaves an endpoint
    /// invalid. Returns the clearances of `start` and `goal` (`None` outside the joint
    /// limits); two checks.
    pub fn fit_margin_to_endpoints(
        &mut self,
        start: &Joints,
        goal: &Joints,
    ) -> (Option<f64>, Option<f64>) {
        let m = self.model;
        let cs = m.within_limits(start).then(|| self.clearance(start));
        let cg = m.within_limits(goal).then(|| self.clearance(goal));
        if let (Some(a), Some(b)) = (cs, cg)
            && a.min(b) > 0.0
        {
            self.margin = self.margin.min(a.min(b));
        }
        (cs, cg)
    }

    /// `true` when `q` is within the joint limits and clear by `margin`; one check for a
    /// state within the limits, none otherwise.
    #[inline]
    pub fn is_valid(&mut self, q: &Joints) -> bool {
        self.model.within_limits(q) && self.clearance(q) >= self.margin
    }

    /// Number of states checked after `a` on the motion `a -> b`: one every
    /// [`Self::state_resolution`].
    #[inline]
    pub fn motion_steps(&self, a: &Joints, b: &Joints) -> usize {
        ((b - a).amax() / self.state_resolution()).ceil().max(1.0) as usize
    }

    /// Spacing of the states checked along a motion (rad of the largest joint move):
    /// `resolution`, except where those states only refuse a motion early: with the exact
    /// checker and no clearance asked (`margin` and `self_margin` 0, contact-free), the
    /// certified continuous check decides alone, and the states are checked at least
    /// [`FILTER_RESOLUTION`] apart (the same answers).
    #[inline]
    pub fn state_resolution(&self) -> f64 {
        if self.exact.is_some() && self.margin <= 0.0 && self.self_margin <= 0.0 {
            self.resolution.max(FILTER_RESOLUTION)
        } else {
            self.resolution
        }
    }

    /// `true` when every state on the straight motion `a -> b` after `a` (to `b` included)
    /// is valid; `a` itself is assumed valid. Stops at the first invalid state. The states
    /// are checked coarse to fine ([`coarse_to_fine`]: `b` first, then the midpoint, the
    /// quarter points, ...), as OMPL's discrete motion validator does: a motion into an
    /// obstacle is refused after a few checks, not after every state up to it; the answer
    /// does not depend on the order.
    pub fn motion_valid(&mut self, a: &Joints, b: &Joints) -> bool {
        let n = self.motion_steps(a, b);
        let d = b - a;
        if !coarse_to_fine(n).all(|s| self.is_valid(&(a + d * (s as f64 / n as f64)))) {
            return false;
        }
        match &self.exact {
            Some((world, _)) => {
                self.checks += 1;
                world.motion_is_free(a, b)
            }
            None => true,
        }
    }
}

/// The spacing of the states that only filter motions for the certified continuous check
/// (rad). Measured on 20 MotionBenchMaker cage problems (UR5, kinematic, one thread each,
/// two runs side by side): RRT-Connect planned them in 74.4 s at 0.1 against 91.2 s at 0.02;
/// in 77.6 s at 0.2 against 124.7 s with the end state alone; the same trees each time.
pub const FILTER_RESOLUTION: f64 = 0.1;

/// The indices `1..=n` coarse to fine: `n` first, then every `i` in `1..n` in order of the
/// largest power of two dividing it, largest first (for `n = 8`: 8, 4, 2, 6, 1, 3, 5, 7).
/// Each index once.
pub fn coarse_to_fine(n: usize) -> impl Iterator<Item = usize> {
    let top = if n > 1 { 1usize << (n - 1).ilog2() } else { 0 };
    let strides = std::iter::successors((top > 0).then_some(top), |&s| (s > 1).then_some(s / 2));
    std::iter::once(n)
        .filter(|&n| n >= 1)
        .chain(strides.flat_map(move |s| (s..n).step_by(2 * s)))
}

#[cfg(test)]
mod tests {
    use super::{ValidityChecker, coarse_to_fine};
    use crate::math::Joints;

    /// Endpoints nearer than the margin but clear lower it to theirs; endpoints farther than
    /// it, or one outside the joint limits, leave it.
    #[test]
    fn endpoints_nearer_than_the_margin_lower_it() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let s = crate::scenario::Scenario::load(&dir.join("scenarios/sphere.toml")).unwrap();
        let m = crate::planning_model::PlanningModel::from_scenario(&s);
        let mut c = ValidityChecker::new(&m, 1.0, 0.02);
        let (cs, cg) = c.fit_margin_to_endpoints(&s.start.q, &s.goal.q);
        let (cs, cg) = (cs.unwrap(), cg.unwrap());
        assert!(cs > 0.0 && cg > 0.0 && cs.min(cg) < 1.0, "{cs} {cg}");
        assert_eq!(c.margin, cs.min(cg));
        // far clear of a small margin: unchanged
        let mut c = ValidityChecker::new(&m, 1e-4, 0.02);
        c.fit_margin_to_endpoints(&s.start.q, &s.goal.q);
        assert_eq!(c.margin, 1e-4);
        // outside the joint limits: unchanged, and no clearance
        let mut c = ValidityChecker::new(&m, 1.0, 0.02);
        let out = Joints::from_element(100.0);
        assert_eq!(c.fit_margin_to_endpoints(&s.start.q, &out).1, None);
        assert_eq!(c.margin, 1.0);
    }

    #[test]
    fn coarse_to_fine_visits_each_state_once_end_first() {
        assert_eq!(
            coarse_to_fine(8).collect::<Vec<_>>(),
            [8, 4, 2, 6, 1, 3, 5, 7]
        );
        assert_eq!(coarse_to_fine(1).collect::<Vec<_>>(), [1]);
        assert_eq!(coarse_to_fine(0).count(), 0);
        for n in 1..300 {
            let mut v: Vec<usize> = coarse_to_fine(n).collect();
            assert_eq!(v[0], n);
            v.sort_unstable();
            assert_eq!(v, (1..=n).collect::<Vec<_>>(), "n = {n}");
        }
    }
}
