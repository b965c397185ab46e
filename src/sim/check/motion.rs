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

    /// Per joint, a bound on how far the motion strays over `[ta, tb]` from the chord
    /// `qa + f (qb - qa)`, at some `f(t)` in `[0, 1]` for each `t` (rad), given `qa = q(ta)`
    /// and `qb = q(tb)`; `None` where the motion gives none. Every configuration of the
    /// interval then lies within `f |qb - qa| + slack` of `qa` and within
    /// `(1 - f) |qb - qa| + slack` of `qb`: what bounds a distance from both ends of an
    /// interval at once ([`super::continuous`]'s clearance certification).
    fn chord_slack(&self, _ta: f64, _qa: &Joints, _tb: f64, _qb: &Joints) -> Option<Joints> {
        None
    }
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
    /// excursion is at a state inside the interval or at `tb`. (Not for states at one time
    /// at an end of the interval other than `qa` and `qb`: a jump is its own interval, from
    /// its first state to its last, as [`ExactChecker::check`] gets them; a strided check
    /// whose sample falls on a jump's last state would miss the motion to its first. The
    /// physics states never share a time. Counting them instead makes a jump's halves
    /// unsplittable: a bisection of 2^40 pieces.)
    ///
    /// [`ExactChecker::check`]: super::ExactChecker::check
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

    /// Exact, at `f = (t - ta) / (tb - ta)`: the motion and the chord are both linear
    /// between the states, so they lie farthest apart at a state of the interval (its ends
    /// included, where states at one time make a jump). `None` for an interval of no
    /// duration.
    fn chord_slack(&self, ta: f64, qa: &Joints, tb: f64, qb: &Joints) -> Option<Joints> {
        if tb.partial_cmp(&ta) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let s = self.states;
        let lo = s.partition_point(|(ti, _)| *ti < ta);
        let hi = s.partition_point(|(ti, _)| *ti <= tb);
        let d = qb - qa;
        let mut e = Joints::zeros();
        for (t, q) in &s[lo..hi.max(lo)] {
            e = e.sup(&(q - (qa + d * ((t - ta) / (tb - ta)))).abs());
        }
        Some(e)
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

    /// [`Trajectory::chord_slack`] of the part of the interval inside `[0, duration]`, at
    /// `f` the fraction of that part elapsed (the trajectory rests outside it, at `qa`
    /// before and at `qb` after).
    fn chord_slack(&self, ta: f64, _qa: &Joints, tb: f64, _qb: &Joints) -> Option<Joints> {
        let h = (tb.min(self.traj.duration()) - ta.max(0.0)).max(0.0);
        Some(if h == 0.0 {
            Joints::zeros()
        } else {
            self.traj.chord_slack(h)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Limits;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Whether `q` lies within `slack` of the chord from `qa` to `qb` at the fraction `f`
    /// the chord slack promises (up to rounding).
    fn near_chord(q: &Joints, qa: &Joints, qb: &Joints, f: f64, slack: &Joints) -> bool {
        let dev = (q - (qa + (qb - qa) * f)).abs();
        (0..crate::math::DOF).all(|j| dev[j] <= slack[j] + 1e-12)
    }

    /// The straight interpolation's chord slack holds at every time of random intervals
    /// (states at one time, a jump, included), and is reached at a state.
    #[test]
    fn piecewise_linear_chord_slack_holds_and_is_exact() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut t = 0.0;
        let mut states: Vec<(f64, Joints)> = Vec::new();
        for k in 0..40 {
            // a jump: the next state at the same time
            if k % 9 != 5 {
                t += rng.random_range(0.01..0.2);
            }
            states.push((t, Joints::from_fn(|_, _| rng.random_range(-2.0..2.0))));
        }
        let motion = PiecewiseLinear::new(&states);
        let mut reached = 0;
        // random intervals, and intervals ending and starting at each state (at the jumps
        // too, where the motion just before the end is headed to the first of its states)
        let mut intervals: Vec<(f64, f64)> = (0..300)
            .map(|_| {
                let ta = rng.random_range(-0.2..t + 0.2);
                (ta, ta + rng.random_range(0.0..1.5))
            })
            .collect();
        intervals.extend(
            states
                .iter()
                .flat_map(|(ts, _)| [(ts - 0.3, *ts), (*ts, ts + 0.3)]),
        );
        for &(ta, tb) in &intervals {
            let (qa, qb) = (motion.at(ta), motion.at(tb));
            let Some(slack) = motion.chord_slack(ta, &qa, tb, &qb) else {
                panic!("no slack for [{ta}, {tb}]");
            };
            let mut most: f64 = 0.0;
            for i in 0..=400 {
                // (just before the end too)
                let ti = (ta + (tb - ta) * i as f64 / 400.0).min(tb - 1e-9).max(ta);
                let q = motion.at(ti);
                let f = (ti - ta) / (tb - ta);
                assert!(near_chord(&q, &qa, &qb, f, &slack), "[{ta}, {tb}] at {ti}");
                most = most.max(((q - (qa + (qb - qa) * f)).abs() - slack).max());
            }
            // the largest deviation is at a state, which the grid may miss; at the states:
            let at_states = states
                .iter()
                .filter(|(ti, _)| *ti > ta && *ti < tb)
                .map(|(ti, q)| (q - (qa + (qb - qa) * ((ti - ta) / (tb - ta)))).abs())
                .fold(Joints::zeros(), |a, d| a.sup(&d));
            reached += (at_states == slack) as usize;
            assert!(most <= 1e-12);
        }
        assert!(
            reached > 200,
            "the slack is the states' deviation: {reached} of {}",
            intervals.len()
        );
        assert_eq!(
            motion.chord_slack(1.0, &states[3].1, 1.0, &states[3].1),
            None
        );
    }

    /// A trajectory's chord slack holds at every time of random windows (parts before its
    /// start and after its end included), at the fraction of the window's part inside it.
    #[test]
    fn trajectory_chord_slack_holds() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let path: Vec<Joints> = (0..12)
            .map(|_| Joints::from_fn(|_, _| rng.random_range(-1.5..1.5)))
            .collect();
        let limits = Limits {
            max_deviation: 0.2,
            ..Limits::new(Joints::repeat(3.0))
        };
        let traj = Trajectory::new(&path, &limits).unwrap();
        let motion = TrajectoryMotion::new(&traj);
        let d = traj.duration();
        for _ in 0..400 {
            let ta = rng.random_range(-0.5..d + 0.5);
            let tb = ta + rng.random_range(0.0..0.8);
            let (qa, qb) = (motion.at(ta), motion.at(tb));
            let slack = motion.chord_slack(ta, &qa, tb, &qb).unwrap();
            let (a, b) = (ta.max(0.0), tb.min(d));
            for i in 0..=200 {
                let t = ta + (tb - ta) * i as f64 / 200.0;
                let f = if b > a {
                    ((t - a) / (b - a)).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                assert!(
                    near_chord(&motion.at(t), &qa, &qb, f, &slack),
                    "[{ta}, {tb}] at {t}"
                );
            }
        }
    }
}
