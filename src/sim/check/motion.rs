//! How the arm moves between the checked samples ([`Motion`]): the straight joint-space
//! interpolation through states ([`PiecewiseLinear`]) or a trajectory followed exactly
//! ([`TrajectoryMotion`]), each with its bound on how far every joint strays within an
//! interval, on which the continuous check rests.

use crate::math::Joints;
use crate::trajectory::Trajectory;

/// How the arm moves between the samples given to [`ExactChecker::check_motion`]: the
/// continuous check evaluates it at bisection points and bounds how far each joint can stray
/// within an interval.
///
/// [`ExactChecker::check_motion`]: super::ExactChecker::check_motion
pub trait Motion {
    /// The configuration at time `t` (s).
    fn at(&self, t: f64) -> Joints;

    /// Per joint, a bound on `|q_j(t) - q_j(ta)|` over every `t` in `[ta, tb]` (rad), given
    /// `qa = q(ta)` and `qb = q(tb)`. The continuous check is exactly as sound as this bound.
    fn excursion(&self, ta: f64, qa: &Joints, tb: f64, qb: &Joints) -> Joints;
}

/// The straight joint-space interpolation through consecutive `(t, q)` states, the motion
/// of [`ExactChecker::check`]. Also the physics world's own model of a step: the integrator
/// moves every joint at one velocity over a step.
///
/// [`ExactChecker::check`]: super::ExactChecker::check
pub struct PiecewiseLinear<'a> {
    states: &'a [(f64, Joints)],
}

impl<'a> PiecewiseLinear<'a> {
    /// The motion through `states` (time-ordered; before the first and after the last the
    /// arm rests there).
    pub fn new(states: &'a [(f64, Joints)]) -> Self {
        PiecewiseLinear { states }
    }
}

impl Motion for PiecewiseLinear<'_> {
    fn at(&self, t: f64) -> Joints {
        let s = self.states;
        let i = s.partition_point(|(ti, _)| *ti <= t);
        match (i.checked_sub(1).map(|j| s[j]), s.get(i)) {
            (Some((t0, q0)), Some(&(t1, q1))) if t1 > t0 => q0 + (q1 - q0) * ((t - t0) / (t1 - t0)),
            (_, Some(&(_, q1))) => q1,
            (Some((_, q0)), None) => q0,
            (None, None) => Joints::zeros(),
        }
    }

    /// Exact: a straight piece is farthest from `qa` at one of its ends, so the largest
    /// excursion is at a state inside the interval or at `tb`.
    fn excursion(&self, ta: f64, qa: &Joints, tb: f64, qb: &Joints) -> Joints {
        let s = self.states;
        let lo = s.partition_point(|(ti, _)| *ti <= ta);
        let hi = s.partition_point(|(ti, _)| *ti < tb);
        let mut e = (qb - qa).abs();
        for (_, q) in &s[lo..hi.max(lo)] {
            e = e.sup(&(q - qa).abs());
        }
        e
    }
}

/// A [`Trajectory`] followed exactly (kinematic execution): bisection samples the trajectory
/// itself, and the excursion over `[ta, tb]` is the chord's `|qb - qa|` plus
/// [`Trajectory::chord_slack`] of the part of the interval inside `[0, duration]` (the
/// trajectory rests outside). Sound by the trajectory's acceleration bound: see
/// [`Trajectory::chord_slack`].
pub struct TrajectoryMotion<'a> {
    traj: &'a Trajectory,
}

impl<'a> TrajectoryMotion<'a> {
    /// Follow `traj`.
    pub fn new(traj: &'a Trajectory) -> Self {
        TrajectoryMotion { traj }
    }
}

impl Motion for TrajectoryMotion<'_> {
    fn at(&self, t: f64) -> Joints {
        self.traj.position(t)
    }

    fn excursion(&self, ta: f64, qa: &Joints, tb: f64, qb: &Joints) -> Joints {
        let h = (tb.min(self.traj.duration()) - ta.max(0.0)).max(0.0);
        let d = (qb - qa).abs();
        if h == 0.0 {
            d
        } else {
            d + self.traj.chord_slack(h)
        }
    }
}
