//! Time parameterization of a joint-space path: from a planner's waypoints to positions,
//! velocities and accelerations over time, for PD joint motors to track.
//!
//! # Method
//!
//! The blended path of Kunz and Stilman ("Time-optimal trajectory generation for path
//! following with bounded acceleration and velocity", RSS 2012; the method behind MoveIt's
//! time-optimal trajectory generation), with a simpler speed profile along it:
//!
//! 1. **Geometry.** Consecutive duplicate waypoints (closer than [`DUPLICATE_TOLERANCE`]) are
//!    dropped. The polyline through the rest is followed exactly, except at each interior
//!    waypoint, where the corner is cut by a circular arc in joint space tangent to both
//!    segments. The arc starts and ends at distance
//!    `l = min(L_in / 2, L_out / 2, delta / tan(alpha / 4))` from the waypoint (`alpha` the
//!    turning angle between the segments, `L` their lengths, `delta` =
//!    [`Limits::max_deviation`]) and has radius `r = l / tan(alpha / 2)`. Its point nearest
//!    the waypoint is `l tan(alpha / 4) <= delta` from it.
//! 2. **Speed limits along the path.** The path parameter `s` is arc length in joint space
//!    (rad, Euclidean). On a segment of unit direction `u` the joint velocities are
//!    `u sdot` and the accelerations `u sddot`, so `sdot <= f min_i v_i / |u_i|` (`f` the
//!    velocity scale) and `|sddot| <= min_i a_i / |u_i|`. On an arc the joint acceleration
//!    is `t sddot + n sdot^2 / r` (`t`, `n` the unit tangent and normal); the arc gets the
//!    speed limit of its tangents and of a centripetal acceleration within
//!    [`ARC_CENTRIPETAL_SHARE`] of `a_i`, and the rest of `a_i` for `sddot`. Every bound uses
//!    the largest `|t_i|`, `|n_i|` over the arc, so a piece (segment or arc) has one speed
//!    limit and one path acceleration limit.
//! 3. **Profile.** A forward and a backward pass over the junctions between pieces
//!    (`v_out^2 <= v_in^2 + 2 A L`) give each junction the largest speed from which the
//!    neighbours can still be reached, with rest at both ends (and at a waypoint where the
//!    path reverses, or at every corner when `delta = 0`). Each piece then accelerates at its
//!    limit, cruises at its speed limit if it reaches it, and decelerates: a trapezoid (or a
//!    triangle) in `sdot`, with no grid.
//!
//! # Guarantees
//!
//! - Position and velocity are continuous (an arc is tangent to its segments, and the speed is
//!   continuous). The acceleration is piecewise continuous and bounded.
//! - Every joint keeps within `f v_i` and `a_i` (up to floating-point rounding).
//! - **Deviation:** every point of the trajectory is within `delta` of the polyline through
//!   the waypoints; away from the arcs it lies on the polyline. At a corner the trajectory
//!   passes within `l tan(alpha / 4) <= delta` of the waypoint (equal to `delta` when the
//!   segments are long enough, `l < L / 2`); the arc's distance from the polyline is at most
//!   `r (1 - cos(alpha / 2))`, smaller still. The arc lies in the plane of the two segments,
//!   inside the corner. [`Trajectory::max_deviation`] reports the largest distance from a
//!   corner waypoint to its arc.
//! - It starts at the first waypoint and ends at the last, at rest.
//!
//! It is not time-optimal: arcs share their acceleration budget in a fixed ratio, and each
//! piece has one speed and one acceleration limit, its worst case. Building is `O(n)` with no
//! grid (about 16 us for 100 waypoints in the test profile) and `sample` is `O(log n)`
//! (about 80 ns).
//!
//! A nearly straight corner (turning angle below [`STRAIGHT_ANGLE`]) gets no arc; its
//! velocity jumps by at most `STRAIGHT_ANGLE` times the speed.
//!
//! Units: radians, seconds.

use crate::math::{DOF, Joints};

/// Default acceleration limit of every joint (rad/s^2), used by [`Limits::new`].
pub const DEFAULT_ACCELERATION: f64 = 2.0;

/// Default [`Limits::max_deviation`] (rad, Euclidean norm in joint space). In Cartesian space
/// the tool leaves the polyline's path by at most (to first order) this times the largest
/// singular value of the tool's positional Jacobian (m/rad).
pub const DEFAULT_MAX_DEVIATION: f64 = 0.005;

/// Consecutive waypoints closer than this (rad, Euclidean) count as one.
pub const DUPLICATE_TOLERANCE: f64 = 1e-9;

/// Corners turning by less than this (rad) are treated as straight (no blend arc).
pub const STRAIGHT_ANGLE: f64 = 1e-9;

/// Corners turning by more than `pi` minus this (rad) are reversals: the trajectory stops
/// at the waypoint.
pub const REVERSAL_ANGLE: f64 = 1e-6;

/// Share of each joint's acceleration limit given to the centripetal acceleration on a
/// blend arc; the rest is for speeding up and slowing down along it.
pub const ARC_CENTRIPETAL_SHARE: f64 = 0.5;

/// The largest number of samples [`Trajectory::sample_uniform`] returns.
pub const MAX_UNIFORM_SAMPLES: usize = 10_000_000;

/// Kinematic limits and blending tolerance of a time parameterization.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Velocity limit of each joint (rad/s), e.g. [`crate::robot::RobotModel::velocity_limits`].
    pub velocity: Joints,
    /// Acceleration limit of each joint (rad/s^2).
    pub acceleration: Joints,
    /// Factor on the velocity limits (not on the acceleration limits), in `(0, 1]`.
    pub velocity_scale: f64,
    /// The largest distance (rad, Euclidean in joint space) a corner blend may keep from
    /// the polyline through the waypoints; `0` follows the polyline exactly, stopping at
    /// every corner.
    pub max_deviation: f64,
}

impl Limits {
    /// Limits with the given velocity limits (rad/s), [`DEFAULT_ACCELERATION`] on every
    /// joint, velocity scale 1 and [`DEFAULT_MAX_DEVIATION`].
    pub fn new(velocity: Joints) -> Limits {
        Limits {
            velocity,
            acceleration: Joints::repeat(DEFAULT_ACCELERATION),
            velocity_scale: 1.0,
            max_deviation: DEFAULT_MAX_DEVIATION,
        }
    }

    /// Check that every limit is finite and positive, the scale in `(0, 1]` and the
    /// deviation finite and `>= 0`.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        for (what, v) in [
            ("velocity limit", &self.velocity),
            ("acceleration limit", &self.acceleration),
        ] {
            if let Some(joint) = (0..DOF).find(|&i| !(v[i].is_finite() && v[i] > 0.0)) {
                return Err(TrajectoryError::BadJointLimit {
                    what,
                    joint,
                    value: v[joint],
                });
            }
        }
        if !(self.velocity_scale > 0.0 && self.velocity_scale <= 1.0) {
            return Err(TrajectoryError::BadVelocityScale(self.velocity_scale));
        }
        if !(self.max_deviation.is_finite() && self.max_deviation >= 0.0) {
            return Err(TrajectoryError::BadDeviation(self.max_deviation));
        }
        Ok(())
    }
}

/// Why a trajectory could not be built or sampled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// The path has no waypoints.
    #[error("the path has no waypoints")]
    EmptyPath,
    /// A waypoint has a NaN or infinite joint value.
    #[error("waypoint {index} has a non-finite joint value")]
    NonFiniteWaypoint {
        /// Index of the waypoint in the path.
        index: usize,
    },
    /// A velocity or acceleration limit is not finite and positive.
    #[error("{what} of joint {} must be finite and > 0, got {value}", joint + 1)]
    BadJointLimit {
        /// `"velocity limit"` or `"acceleration limit"`.
        what: &'static str,
        /// The joint (0-based; the message counts from 1).
        joint: usize,
        /// The offending value.
        value: f64,
    },
    /// The velocity scale is not in `(0, 1]`.
    #[error("velocity scale must be in (0, 1], got {0}")]
    BadVelocityScale(f64),
    /// The maximum deviation is negative or not finite.
    #[error("maximum deviation must be finite and >= 0, got {0} rad")]
    BadDeviation(f64),
    /// The sampling step is not finite and positive.
    #[error("sampling step must be finite and > 0, got {0} s")]
    BadSampleStep(f64),
    /// Sampling would give more than [`MAX_UNIFORM_SAMPLES`] samples.
    #[error("sampling {duration} s every {dt} s gives more than {MAX_UNIFORM_SAMPLES} samples")]
    TooManySamples {
        /// The trajectory's duration (s).
        duration: f64,
        /// The requested step (s).
        dt: f64,
    },
}

/// The geometry of one piece of the path, parameterized by arc length `sigma` from its start.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Shape {
    /// `start + sigma dir` (`dir` unit).
    Line { start: Joints, dir: Joints },
    /// `start + r sin(phi) u + r (1 - cos(phi)) w`, `phi = sigma / r`: a circular arc of
    /// radius `r` leaving `start` along `u` and turning towards `w` (`u`, `w` orthonormal).
    Arc {
        start: Joints,
        u: Joints,
        w: Joints,
        radius: f64,
    },
}

impl Shape {
    /// Position, unit tangent, and curvature vector (second derivative in `sigma`).
    fn eval(&self, sigma: f64) -> (Joints, Joints, Joints) {
        match *self {
            Shape::Line { start, dir } => (start + dir * sigma, dir, Joints::zeros()),
            Shape::Arc {
                start,
                u,
                w,
                radius,
            } => {
                let phi = sigma / radius;
                let (sin, cos) = phi.sin_cos();
                let q = Self::arc_point(&start, &u, &w, radius, phi, sin);
                let t = u * cos + w * sin;
                let n = (w * cos - u * sin) / radius;
                (q, t, n)
            }
        }
    }

    /// The position of [`Self::eval`] alone (the same value, bit for bit, without the
    /// tangent's cosine).
    fn position(&self, sigma: f64) -> Joints {
        match *self {
            Shape::Line { start, dir } => start + dir * sigma,
            Shape::Arc {
                start,
                u,
                w,
                radius,
            } => {
                let phi = sigma / radius;
                Self::arc_point(&start, &u, &w, radius, phi, phi.sin())
            }
        }
    }

    /// The arc's point at angle `phi` (`sin` = `sin(phi)`): `r (1 - cos phi)` as
    /// `2 r sin^2(phi / 2)`, which keeps its digits at small angles.
    fn arc_point(start: &Joints, u: &Joints, w: &Joints, r: f64, phi: f64, sin: f64) -> Joints {
        let half = (0.5 * phi).sin();
        start + u * (r * sin) + w * (2.0 * r * half * half)
    }
}

/// One piece of the path with its speed profile: accelerate from `v0` to `vp` at `accel`,
/// cruise at `vp`, decelerate to the end speed.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    shape: Shape,
    /// Length along the path (rad).
    length: f64,
    /// Start time (s).
    t0: f64,
    /// Speed at the start (rad/s).
    v0: f64,
    /// Peak (cruise) speed (rad/s).
    vp: f64,
    /// Path acceleration magnitude (rad/s^2).
    accel: f64,
    /// Durations of the three phases (s).
    t_acc: f64,
    t_cruise: f64,
    t_dec: f64,
    /// Path length covered when accelerating and when cruising (rad).
    d_acc: f64,
    d_cruise: f64,
}

impl Piece {
    fn duration(&self) -> f64 {
        self.t_acc + self.t_cruise + self.t_dec
    }

    /// Path position, speed and acceleration at `tau` seconds into the piece.
    fn profile(&self, tau: f64) -> (f64, f64, f64) {
        let a = self.accel;
        let (s, v, acc) = if tau < self.t_acc {
            (self.v0 * tau + 0.5 * a * tau * tau, self.v0 + a * tau, a)
        } else if tau < self.t_acc + self.t_cruise {
            (self.d_acc + self.vp * (tau - self.t_acc), self.vp, 0.0)
        } else {
            let td = (tau - self.t_acc - self.t_cruise).clamp(0.0, self.t_dec);
            let s = self.d_acc + self.d_cruise + self.vp * td - 0.5 * a * td * td;
            (s, (self.vp - a * td).max(0.0), -a)
        };
        (s.clamp(0.0, self.length), v, acc)
    }

    fn sample(&self, t: f64) -> (Joints, Joints, Joints) {
        let (s, v, a) = self.profile(t - self.t0);
        let (q, tangent, curvature) = self.shape.eval(s);
        (q, tangent * v, tangent * a + curvature * (v * v))
    }

    /// The position of [`Self::sample`] alone.
    fn position(&self, t: f64) -> Joints {
        self.shape.position(self.profile(t - self.t0).0)
    }
}

/// Where a time falls on a [`Trajectory`].
enum At<'a> {
    /// Inside this piece, at this time.
    Inside(&'a Piece, f64),
    /// At or before the start: the first waypoint, leaving along this piece.
    Start(&'a Piece),
    /// At rest at the last waypoint (at or after the end, or no pieces).
    Rest,
}

/// A time-parameterized joint path: see the [module documentation](self) for the method.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pieces: Vec<Piece>,
    first: Joints,
    last: Joints,
    duration: f64,
    path_length: f64,
    max_deviation: f64,
    /// The acceleration limits it was built under (rad/s^2).
    acceleration: Joints,
    /// Bound on the sum of the velocity jumps at the corners treated as straight (rad/s).
    velocity_jumps: f64,
}

/// A blend at an interior waypoint.
#[derive(Debug, Clone, Copy)]
enum Corner {
    /// Collinear: no arc, no stop.
    Straight,
    /// Stop at the waypoint (reversal, or no blending allowed).
    Stop,
    /// An arc from `l` before to `l` after the waypoint.
    Arc {
        l: f64,
        radius: f64,
        angle: f64,
        w: Joints,
        cos: f64,
        sin: f64,
    },
}

impl Trajectory {
    /// Time-parameterize the path through `path`'s waypoints (rad) under `limits`.
    ///
    /// A path with a single distinct waypoint gives a trajectory of duration 0 resting there.
    /// Errors: an empty path, a non-finite waypoint, invalid limits.
    pub fn new(path: &[Joints], limits: &Limits) -> Result<Trajectory, TrajectoryError> {
        limits.validate()?;
        if path.is_empty() {
            return Err(TrajectoryError::EmptyPath);
        }
        if let Some(index) = path.iter().position(|q| !q.iter().all(|x| x.is_finite())) {
            return Err(TrajectoryError::NonFiniteWaypoint { index });
        }
        let pts = distinct_waypoints(path);
        let first = path[0];
        let last = path[path.len() - 1];
        let m = pts.len();
        if m < 2 {
            return Ok(Trajectory {
                pieces: Vec::new(),
                first,
                last,
                duration: 0.0,
                path_length: 0.0,
                max_deviation: 0.0,
                acceleration: limits.acceleration,
                velocity_jumps: 0.0,
            });
        }

        // segments: unit directions and lengths
        let mut dirs = Vec::with_capacity(m - 1);
        let mut lens = Vec::with_capacity(m - 1);
        for k in 0..m - 1 {
            let d = pts[k + 1] - pts[k];
            let len = d.norm();
            lens.push(len);
            dirs.push(d / len);
        }

        // corners at the interior waypoints 1..m-1 (index k - 1 in `corners`)
        let delta = limits.max_deviation;
        let mut max_deviation: f64 = 0.0;
        // |u_out - u_in| summed over the corners taken as straight: the velocity jumps there
        // are at most the path speed times this.
        let mut straight_turns = 0.0;
        let corners: Vec<Corner> = (1..m - 1)
            .map(|k| {
                let corner = corner(&dirs[k - 1], &dirs[k], lens[k - 1], lens[k], delta);
                match corner {
                    Corner::Arc { l, angle, .. } => {
                        max_deviation = max_deviation.max(l * (0.25 * angle).tan());
                    }
                    Corner::Straight => straight_turns += (dirs[k] - dirs[k - 1]).norm(),
                    Corner::Stop => {}
                }
                corner
            })
            .collect();

        let vmax = limits.velocity * limits.velocity_scale;
        let amax = limits.acceleration;
        let mut pieces: Vec<Piece> = Vec::with_capacity(2 * m);
        // caps[j]: speed cap at the start of piece j, and at the end of the path
        let mut caps: Vec<f64> = Vec::with_capacity(2 * m + 1);
        let mut limits_of: Vec<(f64, f64)> = Vec::with_capacity(2 * m);
        let mut stop_next = true; // the path starts at rest
        let mut push = |shape: Shape, length: f64, (v, a): (f64, f64), stop: bool| {
            let cap = if stop {
                0.0
            } else {
                limits_of.last().map_or(0.0, |&(vp, _)| v.min(vp))
            };
            caps.push(cap);
            limits_of.push((v, a));
            pieces.push(blank_piece(shape, length));
        };
        for k in 0..m - 1 {
            let l_in = match k.checked_sub(1).and_then(|i| corners.get(i)) {
                Some(Corner::Arc { l, .. }) => *l,
                _ => 0.0,
            };
            let l_out = match corners.get(k) {
                Some(Corner::Arc { l, .. }) => *l,
                _ => 0.0,
            };
            let line_len = lens[k] - l_in - l_out;
            if line_len > 0.0 {
                let dir = dirs[k];
                push(
                    Shape::Line {
                        start: pts[k] + dir * l_in,
                        dir,
                    },
                    line_len,
                    line_limits(&dir, &vmax, &amax),
                    stop_next,
                );
                stop_next = false;
            }
            match corners.get(k) {
                Some(Corner::Stop) => stop_next = true,
                Some(&Corner::Arc {
                    l,
                    radius,
                    angle,
                    w,
                    cos,
                    sin,
                }) => {
                    let u = dirs[k];
                    push(
                        Shape::Arc {
                            start: pts[k + 1] - u * l,
                            u,
                            w,
                            radius,
                        },
                        radius * angle,
                        arc_limits(&u, &w, cos, sin, radius, &vmax, &amax),
                        stop_next,
                    );
                    stop_next = false;
                }
                Some(Corner::Straight) | None => {}
            }
        }
        caps.push(0.0); // the path ends at rest

        // forward and backward passes over the junction speeds
        let n = pieces.len();
        let mut speed = caps;
        for j in 0..n {
            let reach = (speed[j] * speed[j] + 2.0 * limits_of[j].1 * pieces[j].length).sqrt();
            speed[j + 1] = speed[j + 1].min(reach);
        }
        for j in (0..n).rev() {
            let reach =
                (speed[j + 1] * speed[j + 1] + 2.0 * limits_of[j].1 * pieces[j].length).sqrt();
            speed[j] = speed[j].min(reach);
        }

        // the profile of each piece
        let mut t = 0.0;
        let mut path_length = 0.0;
        for (j, piece) in pieces.iter_mut().enumerate() {
            let (v_lim, a) = limits_of[j];
            let (v0, v1, len) = (speed[j], speed[j + 1], piece.length);
            let vp = v_lim
                .min((a * len + 0.5 * (v0 * v0 + v1 * v1)).sqrt())
                .max(v0.max(v1));
            let d_acc = ((vp * vp - v0 * v0) / (2.0 * a)).min(len);
            let d_dec = ((vp * vp - v1 * v1) / (2.0 * a)).min(len - d_acc);
            let d_cruise = (len - d_acc - d_dec).max(0.0);
            piece.t0 = t;
            piece.v0 = v0;
            piece.vp = vp;
            piece.accel = a;
            piece.t_acc = (vp - v0) / a;
            piece.t_dec = (vp - v1) / a;
            piece.t_cruise = if d_cruise > 0.0 && vp > 0.0 {
                d_cruise / vp
            } else {
                0.0
            };
            piece.d_acc = d_acc;
            piece.d_cruise = d_cruise;
            t += piece.duration();
            path_length += len;
        }

        let top_speed = pieces.iter().map(|p| p.vp).fold(0.0, f64::max);
        Ok(Trajectory {
            pieces,
            first,
            last,
            duration: t,
            path_length,
            max_deviation,
            acceleration: amax,
            velocity_jumps: top_speed * straight_turns,
        })
    }

    /// The duration (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The length of the time-parameterized path (rad, Euclidean in joint space): the
    /// polyline's length with the corners cut.
    pub fn path_length(&self) -> f64 {
        self.path_length
    }

    /// The largest distance (rad) between a corner waypoint and the blended path, at most
    /// [`Limits::max_deviation`]; 0 when no corner is blended. Every point of the trajectory
    /// is at most this far from the polyline through the waypoints.
    pub fn max_deviation(&self) -> f64 {
        self.max_deviation
    }

    /// The acceleration limits the trajectory keeps (rad/s^2, per joint).
    pub fn acceleration_limits(&self) -> Joints {
        self.acceleration
    }

    /// Per joint, how far the trajectory can stray from its chord over any window of `h`
    /// seconds (rad): for `t0 <= t <= t0 + h`,
    /// `|q_j(t) - q_j(t0) - (t - t0) / h (q_j(t0 + h) - q_j(t0))| <= chord_slack(h)[j]`,
    /// and so `|q_j(t) - q_j(t0)| <= |q_j(t0 + h) - q_j(t0)| + chord_slack(h)[j]`.
    ///
    /// Why: the position is continuous, the velocity too except at the corners taken as
    /// straight (turning by less than [`STRAIGHT_ANGLE`]: jumps whose sum is at most
    /// `J` = the top path speed times the summed direction changes there), and the
    /// acceleration is piecewise continuous with `|q_j''| <= a_j` (see the module's
    /// guarantees; clamping to the ends only adds rest, where `q'' = 0`). The interpolation
    /// error `e` of the chord vanishes at both ends of the window; where `e` is smooth,
    /// `|e''| = |q''| <= a_j`, so `|e(t)| <= a_j (t - t0)(t0 + h - t) / 2 <= a_j h^2 / 8`; a
    /// velocity jump `dv` inside the window adds a kink worth at most `|dv| h / 4`. The
    /// result is `a_j h^2 / 8 + J h / 4`, with `a_j` raised by a relative `1e-6` and
    /// `1e-12` rad added for floating-point rounding. Outside `[0, duration]` the
    /// trajectory rests, so the bound holds for any `t0`.
    pub fn chord_slack(&self, h: f64) -> Joints {
        let h = h.abs();
        let kink = self.velocity_jumps * h / 4.0 + 1e-12;
        self.acceleration
            .map(|a| a * (1.0 + 1e-6) * h * h / 8.0 + kink)
    }

    /// Number of pieces (segments and blend arcs) of the path.
    pub fn num_pieces(&self) -> usize {
        self.pieces.len()
    }

    /// Position (rad), velocity (rad/s) and acceleration (rad/s^2) at time `t` (s), with `t`
    /// clamped to `[0, duration]` (NaN reads as 0). At `t = 0` the position is the first
    /// waypoint; at `t >= duration` the last waypoint, at rest (zero velocity and
    /// acceleration). Where the acceleration switches, the value after the switch is
    /// returned. `O(log n)` in the number of pieces.
    pub fn sample(&self, t: f64) -> (Joints, Joints, Joints) {
        match self.locate(t) {
            At::Inside(piece, t) => piece.sample(t),
            At::Start(piece) => {
                let (_, v, a) = piece.sample(0.0);
                (self.first, v, a)
            }
            At::Rest => (self.last, Joints::zeros(), Joints::zeros()),
        }
    }

    /// The position of [`Self::sample`] alone, bit for bit (what a check of the motion
    /// reads, at about half the cost).
    pub fn position(&self, t: f64) -> Joints {
        match self.locate(t) {
            At::Inside(piece, t) => piece.position(t),
            At::Start(_) => self.first,
            At::Rest => self.last,
        }
    }

    /// Where time `t` falls (NaN read as 0), for [`Self::sample`] and [`Self::position`].
    fn locate(&self, t: f64) -> At<'_> {
        let t = if t.is_nan() { 0.0 } else { t };
        if t >= self.duration {
            return At::Rest;
        }
        let j = self.pieces.partition_point(|p| p.t0 <= t).saturating_sub(1);
        match self.pieces.get(j) {
            Some(piece) if t > 0.0 => At::Inside(piece, t),
            Some(piece) => At::Start(piece),
            None => At::Rest,
        }
    }

    /// Samples `(t, position, velocity)` at `t = 0, dt, 2 dt, ...` up to the duration, and
    /// one at the duration itself when it is not a multiple of `dt`: the last sample is the
    /// last waypoint at rest. A trajectory of duration 0 gives one sample.
    ///
    /// Errors: `dt` not finite and positive, or more than [`MAX_UNIFORM_SAMPLES`] samples.
    pub fn sample_uniform(&self, dt: f64) -> Result<Vec<(f64, Joints, Joints)>, TrajectoryError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(TrajectoryError::BadSampleStep(dt));
        }
        let steps = (self.duration / dt).floor();
        if steps >= (MAX_UNIFORM_SAMPLES - 1) as f64 {
            return Err(TrajectoryError::TooManySamples {
                duration: self.duration,
                dt,
            });
        }
        let steps = steps as usize;
        let mut out = Vec::with_capacity(steps + 2);
        let mut j = 0;
        for k in 0..=steps {
            let t = k as f64 * dt;
            if t >= self.duration {
                break;
            }
            if k == 0 {
                let (q, v, _) = self.sample(0.0);
                out.push((0.0, q, v));
                continue;
            }
            while j + 1 < self.pieces.len() && self.pieces[j + 1].t0 <= t {
                j += 1;
            }
            let (q, v, _) = self.pieces[j].sample(t);
            out.push((t, q, v));
        }
        out.push((self.duration, self.last, Joints::zeros()));
        Ok(out)
    }
}

/// The waypoints without consecutive duplicates; the last one is the path's last waypoint.
/// Every remaining segment is longer than [`DUPLICATE_TOLERANCE`].
fn distinct_waypoints(path: &[Joints]) -> Vec<Joints> {
    let mut pts: Vec<Joints> = Vec::with_capacity(path.len());
    pts.push(path[0]);
    for q in &path[1..] {
        if let Some(prev) = pts.last()
            && (q - prev).norm() > DUPLICATE_TOLERANCE
        {
            pts.push(*q);
        }
    }
    // The last kept point is within the tolerance of the path's last waypoint: end exactly
    // there, dropping kept points that this brings within the tolerance (never the first).
    let last = path[path.len() - 1];
    if let Some(end) = pts.last_mut() {
        *end = last;
    }
    while pts.len() >= 2 && (pts[pts.len() - 1] - pts[pts.len() - 2]).norm() <= DUPLICATE_TOLERANCE
    {
        if pts.len() == 2 {
            pts.truncate(1);
            pts[0] = path[0];
        } else {
            let n = pts.len();
            pts.remove(n - 2);
        }
    }
    pts
}

/// The blend at a waypoint between a segment of direction `u1`, length `len1` and one of
/// direction `u2`, length `len2`.
fn corner(u1: &Joints, u2: &Joints, len1: f64, len2: f64, delta: f64) -> Corner {
    let c = u1.dot(u2).clamp(-1.0, 1.0);
    let perp = u2 - u1 * c;
    let s = perp.norm();
    let angle = s.atan2(c);
    if angle < STRAIGHT_ANGLE {
        return Corner::Straight;
    }
    if angle > std::f64::consts::PI - REVERSAL_ANGLE || delta <= 0.0 {
        return Corner::Stop;
    }
    // tan(alpha / 2) without cancellation, then tan(alpha / 4) by the half-angle formula
    let tan_half = if c >= 0.0 {
        s / (1.0 + c)
    } else {
        (1.0 - c) / s
    };
    let tan_quarter = tan_half / (1.0 + (1.0 + tan_half * tan_half).sqrt());
    let l = (0.5 * len1).min(0.5 * len2).min(delta / tan_quarter);
    let radius = l / tan_half;
    if !(l > 0.0 && radius > 0.0 && radius.is_finite()) {
        return Corner::Stop;
    }
    Corner::Arc {
        l,
        radius,
        angle,
        w: perp / s,
        cos: c,
        sin: s,
    }
}

/// A piece before its profile is computed.
fn blank_piece(shape: Shape, length: f64) -> Piece {
    Piece {
        shape,
        length,
        t0: 0.0,
        v0: 0.0,
        vp: 0.0,
        accel: 1.0,
        t_acc: 0.0,
        t_cruise: 0.0,
        t_dec: 0.0,
        d_acc: 0.0,
        d_cruise: 0.0,
    }
}

/// Speed limit and path acceleration limit of a segment of unit direction `dir`.
fn line_limits(dir: &Joints, vmax: &Joints, amax: &Joints) -> (f64, f64) {
    let mut v = f64::INFINITY;
    let mut a = f64::INFINITY;
    for i in 0..DOF {
        let c = dir[i].abs();
        if c > 0.0 {
            v = v.min(vmax[i] / c);
            a = a.min(amax[i] / c);
        }
    }
    (v, a)
}

/// The largest `|x cos(phi) + y sin(phi)|` over `phi` in `[0, angle]`, `angle` in
/// `(0, pi)` given by its cosine and sine. The function is a sinusoid, so every interior
/// critical point is a peak of height `sqrt(x^2 + y^2)`; there is one in the interval when the
/// derivative changes sign across it.
fn max_abs_sinusoid(x: f64, y: f64, cos: f64, sin: f64) -> f64 {
    let d0 = y;
    let d1 = y * cos - x * sin;
    if d0 * d1 <= 0.0 {
        // components of unit vectors: no overflow, and much faster than `hypot`
        (x * x + y * y).sqrt()
    } else {
        x.abs().max((x * cos + y * sin).abs())
    }
}

/// Speed limit and path acceleration limit of an arc leaving along `u`, turning towards
/// `w`, through the angle of cosine `cos` and sine `sin`, of radius `radius`.
fn arc_limits(
    u: &Joints,
    w: &Joints,
    cos: f64,
    sin: f64,
    radius: f64,
    vmax: &Joints,
    amax: &Joints,
) -> (f64, f64) {
    let mut v = f64::INFINITY;
    let mut v2_centripetal = f64::INFINITY;
    let mut a = f64::INFINITY;
    for i in 0..DOF {
        // tangent t = u cos(phi) + w sin(phi); normal n = w cos(phi) - u sin(phi)
        let t = max_abs_sinusoid(u[i], w[i], cos, sin);
        let n = max_abs_sinusoid(w[i], -u[i], cos, sin);
        if t > 0.0 {
            v = v.min(vmax[i] / t);
            a = a.min((1.0 - ARC_CENTRIPETAL_SHARE) * amax[i] / t);
        }
        if n > 0.0 {
            // |n_i| sdot^2 / r <= share * a_i
            v2_centripetal = v2_centripetal.min(ARC_CENTRIPETAL_SHARE * amax[i] * radius / n);
        }
    }
    (v.min(v2_centripetal.sqrt()), a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{RngExt, SeedableRng};

    fn j(v: [f64; DOF]) -> Joints {
        Joints::from(v)
    }

    /// ROCR6 velocity limits (rad/s): 180 deg/s on joints 1-3, 225 deg/s on 4-6.
    fn rocr6_limits() -> Limits {
        let v = std::f64::consts::PI;
        Limits::new(j([v, v, v, 1.25 * v, 1.25 * v, 1.25 * v]))
    }

    /// Distance from `q` to the polyline through `pts`.
    fn distance_to_polyline(q: &Joints, pts: &[Joints]) -> f64 {
        if pts.len() == 1 {
            return (q - pts[0]).norm();
        }
        pts.windows(2)
            .map(|w| {
                let d = w[1] - w[0];
                let len2 = d.norm_squared();
                let s = if len2 > 0.0 {
                    ((q - w[0]).dot(&d) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (q - (w[0] + d * s)).norm()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// What every trajectory must satisfy, checked at `n` uniform times plus just before
    /// and after every piece boundary. Returns the largest distance from the polyline.
    fn check(traj: &Trajectory, path: &[Joints], limits: &Limits, n: usize) -> f64 {
        let vmax = limits.velocity * limits.velocity_scale;
        let amax = limits.acceleration;
        let vtol = |i: usize| vmax[i] * (1.0 + 1e-9) + 1e-12;
        let atol = |i: usize| amax[i] * (1.0 + 1e-9) + 1e-9;
        let duration = traj.duration();
        assert!(duration.is_finite() && duration >= 0.0, "{duration}");

        // start and end
        let (q0, v0, _) = traj.sample(0.0);
        assert_eq!(q0, path[0]);
        assert_eq!(v0, Joints::zeros());
        let (q1, v1, a1) = traj.sample(duration);
        assert_eq!(q1, path[path.len() - 1]);
        assert_eq!((v1, a1), (Joints::zeros(), Joints::zeros()));
        assert_eq!(traj.sample(-1.0).0, path[0]);
        assert_eq!(traj.sample(duration + 1.0).0, path[path.len() - 1]);
        assert_eq!(traj.sample(f64::NAN).0, path[0]);
        for t in [-1.0, duration + 1.0, f64::NAN] {
            assert_eq!(traj.position(t), traj.sample(t).0);
        }

        let mut times: Vec<f64> = (0..=n).map(|k| duration * k as f64 / n as f64).collect();
        for p in &traj.pieces {
            for dt in [-1e-9, 0.0, 1e-9] {
                times.push((p.t0 + dt).clamp(0.0, duration));
            }
        }
        times.sort_by(f64::total_cmp);

        let mut worst_deviation: f64 = 0.0;
        let mut prev: Option<(f64, Joints, Joints)> = None;
        for &t in &times {
            let (q, v, a) = traj.sample(t);
            let bits = |q: &Joints| q.map(f64::to_bits);
            assert_eq!(bits(&traj.position(t)), bits(&q), "position at t = {t}");
            assert!(
                q.iter()
                    .chain(v.iter())
                    .chain(a.iter())
                    .all(|x| x.is_finite())
            );
            for i in 0..DOF {
                assert!(
                    v[i].abs() <= vtol(i),
                    "t = {t}: joint {i} velocity {}",
                    v[i]
                );
                assert!(
                    a[i].abs() <= atol(i),
                    "t = {t}: joint {i} acceleration {}",
                    a[i]
                );
            }
            worst_deviation = worst_deviation.max(distance_to_polyline(&q, path));
            // continuity: position and velocity change no faster than the limits allow
            if let Some((tp, qp, vp)) = prev {
                let h = t - tp;
                for i in 0..DOF {
                    let dq = (q[i] - qp[i]).abs();
                    let dv = (v[i] - vp[i]).abs();
                    assert!(dq <= vtol(i) * h + 1e-12, "position jump {dq} at t = {t}");
                    assert!(dv <= atol(i) * h + 1e-7, "velocity jump {dv} at t = {t}");
                }
            }
            prev = Some((t, q, v));
        }
        assert!(
            worst_deviation <= limits.max_deviation + 1e-9,
            "{worst_deviation}"
        );
        assert!(worst_deviation <= traj.max_deviation() + 1e-9);
        assert!(traj.max_deviation() <= limits.max_deviation + 1e-12);
        worst_deviation
    }

    /// The analytic velocity and acceleration are the derivatives of the position.
    fn check_derivatives(traj: &Trajectory, limits: &Limits) {
        let h = 1e-6;
        let amax = limits.acceleration.max();
        let n = 2000;
        for k in 1..n {
            let t = traj.duration() * k as f64 / n as f64;
            let (_, v, a) = traj.sample(t);
            let (qm, vm, _) = traj.sample(t - h);
            let (qp, vp, _) = traj.sample(t + h);
            let fd_v = (qp - qm) / (2.0 * h);
            let fd_a = (vp - vm) / (2.0 * h);
            assert!(
                (fd_v - v).amax() <= 2.0 * amax * h + 1e-8,
                "t = {t}: {fd_v} vs {v}"
            );
            // near an acceleration switch the central difference averages two values
            let near_switch = traj.pieces.iter().any(|p| {
                let ts = [p.t0, p.t0 + p.t_acc, p.t0 + p.t_acc + p.t_cruise];
                ts.iter().any(|s| (t - s).abs() <= 2.0 * h)
            });
            if !near_switch {
                assert!(
                    (fd_a - a).amax() <= 1e-4 * amax.max(1.0),
                    "t = {t}: {fd_a} vs {a}"
                );
            }
        }
    }

    /// A smooth curve sampled in small steps, as the APF planner produces.
    fn apf_like_path(n: usize) -> Vec<Joints> {
        (0..n)
            .map(|k| {
                let s = k as f64 / (n - 1) as f64;
                j([
                    -1.2 * s,
                    -1.0 + 0.4 * (3.0 * s).sin(),
                    -0.7 + 0.3 * s * s,
                    -0.2 + 0.1 * (5.0 * s).cos(),
                    -1.57,
                    0.4 + 1.1 * s,
                ])
            })
            .collect()
    }

    /// Long straight edges with sharp corners, as an RRT produces.
    fn rrt_like_path() -> Vec<Joints> {
        vec![
            j([0.0, -1.0, -0.7, 0.0, -1.57, 0.0]),
            j([1.2, -0.4, -1.5, 0.5, -1.0, 1.0]),
            j([0.3, -1.6, -0.2, -0.8, -2.0, 2.5]),
            j([0.35, -1.55, -0.25, -0.8, -2.0, 2.5]),
            j([-1.5, -0.8, -1.0, 1.2, -0.5, -0.5]),
        ]
    }

    #[test]
    fn two_point_path_has_the_analytic_duration() {
        let limits = rocr6_limits();
        let u = j([1.0, -2.0, 0.5, 0.0, 3.0, -1.0]).normalize();
        // limiting joint: the one with the smallest v_i / |u_i| (and a_i / |u_i|)
        let v = (0..DOF)
            .filter(|&i| u[i] != 0.0)
            .map(|i| limits.velocity[i] / u[i].abs())
            .fold(f64::INFINITY, f64::min);
        let a = (0..DOF)
            .filter(|&i| u[i] != 0.0)
            .map(|i| limits.acceleration[i] / u[i].abs())
            .fold(f64::INFINITY, f64::min);
        let start = j([0.1, 0.2, -0.3, 0.4, -0.5, 0.6]);
        // trapezoid: D >= v^2 / a, T = D / v + v / a
        let d = 20.0;
        assert!(d > v * v / a);
        let traj = Trajectory::new(&[start, start + u * d], &limits).unwrap();
        assert!(
            (traj.duration() - (d / v + v / a)).abs() < 1e-12,
            "{}",
            traj.duration()
        );
        assert!((traj.path_length() - d).abs() < 1e-12);
        let (_, vm, _) = traj.sample(0.5 * traj.duration());
        assert!((vm.norm() - v).abs() < 1e-9, "cruises at the limit");
        // triangle: D < v^2 / a, T = 2 sqrt(D / a)
        let d = 0.1;
        assert!(d < v * v / a);
        let traj = Trajectory::new(&[start, start + u * d], &limits).unwrap();
        assert!((traj.duration() - 2.0 * (d / a).sqrt()).abs() < 1e-12);
        let (qm, vm, _) = traj.sample(0.5 * traj.duration());
        assert!((qm - (start + u * (0.5 * d))).norm() < 1e-12, "symmetric");
        assert!(
            (vm.norm() - (a * d).sqrt()).abs() < 1e-9,
            "peak speed sqrt(a D)"
        );
        // the velocity scale lowers the cruise speed only
        let half = Limits {
            velocity_scale: 0.5,
            ..limits
        };
        let d = 20.0;
        let traj = Trajectory::new(&[start, start + u * d], &half).unwrap();
        let vh = 0.5 * v;
        assert!((traj.duration() - (d / vh + vh / a)).abs() < 1e-12);
        check(&traj, &[start, start + u * d], &half, 2000);
    }

    #[test]
    fn smooth_path_of_small_steps_is_tracked_within_limits() {
        let path = apf_like_path(400);
        let limits = rocr6_limits();
        let traj = Trajectory::new(&path, &limits).unwrap();
        check(&traj, &path, &limits, 20_000);
        check_derivatives(&traj, &limits);
        // the blends reconstruct the curve: no stops in the middle
        let min_mid_speed = (1..100)
            .map(|k| traj.sample(traj.duration() * k as f64 / 100.0).1.norm())
            .fold(f64::INFINITY, f64::min);
        assert!(min_mid_speed > 0.05, "{min_mid_speed}");
        // and it is not much slower than a straight line of the same length would be
        let end = path[0] + Joints::repeat(traj.path_length() / 6f64.sqrt());
        let straight = Trajectory::new(&[path[0], end], &limits).unwrap();
        assert!(traj.duration() < 3.0 * straight.duration());
    }

    #[test]
    fn thousands_of_waypoints() {
        let path = apf_like_path(3000);
        let limits = rocr6_limits();
        let traj = Trajectory::new(&path, &limits).unwrap();
        assert!(traj.num_pieces() > 5000);
        check(&traj, &path, &limits, 3000);
        // finer steps along the same curve give about the same trajectory
        let coarse = Trajectory::new(&apf_like_path(300), &limits).unwrap();
        assert!((traj.duration() / coarse.duration() - 1.0).abs() < 0.05);
        assert!((traj.path_length() / coarse.path_length() - 1.0).abs() < 1e-3);
    }

    #[test]
    fn rrt_path_with_sharp_corners_and_a_short_edge() {
        let path = rrt_like_path();
        for delta in [DEFAULT_MAX_DEVIATION, 0.05, 0.0] {
            let limits = Limits {
                max_deviation: delta,
                ..rocr6_limits()
            };
            let traj = Trajectory::new(&path, &limits).unwrap();
            let dev = check(&traj, &path, &limits, 20_000);
            check_derivatives(&traj, &limits);
            if delta == 0.0 {
                assert!(dev < 1e-12, "on the polyline up to rounding: {dev}");
                assert_eq!(traj.max_deviation(), 0.0);
                // it stops at every waypoint, and passes through it
                let mut stops = 0;
                for p in &traj.pieces {
                    let (q, v, _) = traj.sample(p.t0);
                    if path.iter().any(|w| (q - w).norm() < 1e-12) {
                        assert!(v.norm() < 1e-12);
                        stops += 1;
                    }
                }
                assert_eq!(stops, path.len() - 1);
            } else {
                // long edges: the bound is reached at the sharp corners
                assert!(
                    (traj.max_deviation() - delta).abs() < 1e-12,
                    "{}",
                    traj.max_deviation()
                );
                assert!(dev > 0.1 * delta);
            }
        }
    }

    #[test]
    fn reversal_stops_at_the_waypoint() {
        let a = j([0.0; DOF]);
        let b = j([0.5, 0.2, 0.0, 0.0, 0.0, -0.3]);
        let path = [a, b, a];
        let limits = rocr6_limits();
        let traj = Trajectory::new(&path, &limits).unwrap();
        check(&traj, &path, &limits, 10_000);
        let t_turn = traj.pieces[1].t0;
        let (q, v, _) = traj.sample(t_turn);
        assert!((q - b).norm() < 1e-12 && v.norm() < 1e-12);
        // twice the single-leg duration
        let leg = Trajectory::new(&[a, b], &limits).unwrap();
        assert!((traj.duration() - 2.0 * leg.duration()).abs() < 1e-12);
    }

    #[test]
    fn collinear_waypoints_are_one_straight_move() {
        let a = j([0.0, 0.1, 0.2, 0.3, 0.4, 0.5]);
        let u = j([1.0, 1.0, -1.0, 0.5, 0.0, 0.2]).normalize();
        let path: Vec<Joints> = (0..=50).map(|k| a + u * (0.04 * k as f64)).collect();
        let limits = rocr6_limits();
        let traj = Trajectory::new(&path, &limits).unwrap();
        let single = Trajectory::new(&[path[0], path[50]], &limits).unwrap();
        assert!((traj.duration() - single.duration()).abs() < 1e-9);
        check(&traj, &path, &limits, 5000);
    }

    #[test]
    fn single_point_and_duplicate_waypoints() {
        let limits = rocr6_limits();
        let q = j([0.3, -1.0, 0.5, 0.0, 1.0, -2.0]);
        for path in [vec![q], vec![q, q], vec![q; 100]] {
            let traj = Trajectory::new(&path, &limits).unwrap();
            assert_eq!(traj.duration(), 0.0);
            assert_eq!(traj.num_pieces(), 0);
            assert_eq!(traj.sample(0.0), (q, Joints::zeros(), Joints::zeros()));
            assert_eq!(traj.sample(5.0).0, q);
            let samples = traj.sample_uniform(0.01).unwrap();
            assert_eq!(samples, vec![(0.0, q, Joints::zeros())]);
        }
        // repeated points inside a path change nothing
        let path = rrt_like_path();
        let mut repeated = Vec::new();
        for (k, p) in path.iter().enumerate() {
            for _ in 0..(k % 3 + 1) {
                repeated.push(*p);
            }
        }
        // and a near duplicate of the last point ends the path exactly there
        let mut near_end = path.clone();
        let last = path[path.len() - 1];
        near_end.push(last + Joints::repeat(1e-11));
        let plain = Trajectory::new(&path, &limits).unwrap();
        let rep = Trajectory::new(&repeated, &limits).unwrap();
        assert_eq!(plain.duration(), rep.duration());
        assert_eq!(plain.num_pieces(), rep.num_pieces());
        check(&rep, &repeated, &limits, 5000);
        let near = Trajectory::new(&near_end, &limits).unwrap();
        assert_eq!(near.sample(near.duration()).0, near_end[near_end.len() - 1]);
        assert!((near.duration() - plain.duration()).abs() < 1e-6);
        check(&near, &near_end, &limits, 5000);
        // two points within the tolerance: a single point
        let traj = Trajectory::new(&[q, q + Joints::repeat(1e-12)], &limits).unwrap();
        assert_eq!(traj.duration(), 0.0);
    }

    #[test]
    fn bad_input_is_an_error() {
        let limits = rocr6_limits();
        let q = j([0.0; DOF]);
        assert_eq!(
            Trajectory::new(&[], &limits),
            Err(TrajectoryError::EmptyPath)
        );
        let mut bad = q;
        bad[2] = f64::NAN;
        assert_eq!(
            Trajectory::new(&[q, q, bad], &limits),
            Err(TrajectoryError::NonFiniteWaypoint { index: 2 })
        );
        let mut l = limits;
        l.acceleration[4] = 0.0;
        let e = Trajectory::new(&[q], &l).unwrap_err();
        assert_eq!(
            e.to_string(),
            "acceleration limit of joint 5 must be finite and > 0, got 0"
        );
        let mut l = limits;
        l.velocity[0] = f64::INFINITY;
        assert!(matches!(
            Trajectory::new(&[q], &l),
            Err(TrajectoryError::BadJointLimit { joint: 0, .. })
        ));
        for scale in [0.0, -0.5, 1.5, f64::NAN] {
            let l = Limits {
                velocity_scale: scale,
                ..limits
            };
            assert!(matches!(
                l.validate(),
                Err(TrajectoryError::BadVelocityScale(_))
            ));
        }
        for delta in [-1e-3, f64::NAN, f64::INFINITY] {
            let l = Limits {
                max_deviation: delta,
                ..limits
            };
            assert!(matches!(
                l.validate(),
                Err(TrajectoryError::BadDeviation(_))
            ));
        }
        let traj = Trajectory::new(&rrt_like_path(), &limits).unwrap();
        for dt in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                traj.sample_uniform(dt),
                Err(TrajectoryError::BadSampleStep(_))
            ));
        }
        assert!(matches!(
            traj.sample_uniform(1e-300),
            Err(TrajectoryError::TooManySamples { .. })
        ));
    }

    #[test]
    fn uniform_samples_cover_the_trajectory() {
        let path = rrt_like_path();
        let limits = rocr6_limits();
        let traj = Trajectory::new(&path, &limits).unwrap();
        let dt = 0.001;
        let samples = traj.sample_uniform(dt).unwrap();
        let n = (traj.duration() / dt).floor() as usize;
        assert!(samples.len() == n + 1 || samples.len() == n + 2);
        assert_eq!(samples[0], (0.0, path[0], Joints::zeros()));
        let (t_end, q_end, v_end) = samples[samples.len() - 1];
        assert_eq!(
            (t_end, q_end, v_end),
            (traj.duration(), path[4], Joints::zeros())
        );
        for (k, (t, q, v)) in samples[..samples.len() - 1].iter().enumerate() {
            assert_eq!(*t, k as f64 * dt);
            let (qs, vs, _) = traj.sample(*t);
            assert_eq!((*q, *v), (qs, vs), "same as sample() at t = {t}");
        }
    }

    #[test]
    fn build_time_for_100_waypoints() {
        // Timing only (printed with --nocapture, not asserted): the best of 20 batches, as
        // the machine may be shared.
        let path = apf_like_path(100);
        let limits = rocr6_limits();
        let best_of = |batches: usize, reps: usize, f: &mut dyn FnMut()| {
            (0..batches)
                .map(|_| {
                    let start = std::time::Instant::now();
                    for _ in 0..reps {
                        f();
                    }
                    start.elapsed().as_secs_f64() / reps as f64
                })
                .fold(f64::INFINITY, f64::min)
        };
        let mut total = 0.0;
        let build = best_of(20, 100, &mut || {
            let traj = Trajectory::new(std::hint::black_box(&path), &limits).unwrap();
            total += traj.duration();
        });
        let traj = Trajectory::new(&path, &limits).unwrap();
        let mut k = 0u32;
        let mut acc = 0.0;
        let sample = best_of(20, 10_000, &mut || {
            k = k.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let t = traj.duration() * f64::from(k) / f64::from(u32::MAX);
            acc += traj.sample(std::hint::black_box(t)).0[0];
        });
        assert!(total.is_finite() && acc.is_finite());
        println!(
            "trajectory: 100 waypoints, {} pieces: build {:.1} us, sample {:.0} ns",
            traj.num_pieces(),
            build * 1e6,
            sample * 1e9
        );
    }

    #[test]
    fn random_paths_seeded() {
        // many shapes of path: small steps, long edges, duplicates, reversals
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for case in 0..40 {
            let n = rng.random_range(2..60);
            let mut q = Joints::from_fn(|_, _| rng.random_range(-2.0..2.0));
            let mut path = vec![q];
            for _ in 1..n {
                let step = match rng.random_range(0..4) {
                    0 => 0.0,
                    1 => 1e-3,
                    2 => 0.05,
                    _ => 1.0,
                };
                q += Joints::from_fn(|_, _| rng.random_range(-1.0..1.0)) * step;
                path.push(q);
            }
            let limits = Limits {
                velocity: Joints::from_fn(|_, _| rng.random_range(0.5..4.0)),
                acceleration: Joints::from_fn(|_, _| rng.random_range(0.5..10.0)),
                velocity_scale: rng.random_range(0.1..1.0),
                max_deviation: [0.0, 1e-4, 5e-3, 0.1][case % 4],
            };
            let traj = Trajectory::new(&path, &limits).unwrap();
            check(&traj, &path, &limits, 3000);
        }
    }

    fn arb_path() -> impl Strategy<Value = Vec<Joints>> {
        let point = prop::array::uniform6(-3.0f64..3.0).prop_map(Joints::from);
        let step = (
            prop::array::uniform6(-1.0f64..1.0),
            prop::sample::select(vec![0.0, 1e-6, 1e-3, 0.1, 1.0]),
        )
            .prop_map(|(d, s)| Joints::from(d) * s);
        (point, prop::collection::vec(step, 1..25)).prop_map(|(start, steps)| {
            let mut q = start;
            let mut path = vec![q];
            for s in steps {
                q += s;
                path.push(q);
            }
            path
        })
    }

    fn arb_limits() -> impl Strategy<Value = Limits> {
        (
            prop::array::uniform6(0.1f64..5.0),
            prop::array::uniform6(0.1f64..20.0),
            0.01f64..=1.0,
            prop::sample::select(vec![0.0, 1e-5, 1e-3, 0.005, 0.2]),
        )
            .prop_map(|(v, a, f, d)| Limits {
                velocity: Joints::from(v),
                acceleration: Joints::from(a),
                velocity_scale: f,
                max_deviation: d,
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        #[test]
        fn random_paths_keep_the_limits(path in arb_path(), limits in arb_limits()) {
            let traj = Trajectory::new(&path, &limits).unwrap();
            check(&traj, &path, &limits, 1000);
        }
    }

    /// Largest chord deviation over windows of `h` seconds, as a fraction of `chord_slack`.
    fn worst_chord_ratio(traj: &Trajectory, h: f64) -> f64 {
        let slack = traj.chord_slack(h);
        let mut worst: f64 = 0.0;
        // windows starting every 0.37 h (at most 4000 of them), from before the start to
        // after the end
        let span = traj.duration() + 2.0 * h;
        let step = (0.37 * h).max(span / 4000.0);
        let n = (span / step).ceil() as usize;
        for k in 0..n {
            let t0 = -h + step * k as f64;
            let (qa, _, _) = traj.sample(t0);
            let (qb, _, _) = traj.sample(t0 + h);
            for i in 1..32 {
                let s = i as f64 / 32.0;
                let (q, _, _) = traj.sample(t0 + s * h);
                let e = q - qa - (qb - qa) * s;
                for jn in 0..DOF {
                    worst = worst.max(e[jn].abs() / slack[jn]);
                }
            }
        }
        worst
    }

    #[test]
    fn the_chord_slack_bounds_the_trajectory_between_samples_and_is_tight() {
        let limits = rocr6_limits();
        for path in [apf_like_path(40), rrt_like_path()] {
            let traj = Trajectory::new(&path, &limits).unwrap();
            for h in [0.01, 0.05, 0.2, 0.5] {
                let r = worst_chord_ratio(&traj, h);
                assert!(r <= 1.0, "h = {h}: deviation {r} times the slack");
                // Not vacuous: somewhere the trajectory uses a good part of it (the bound
                // is attained by a window of constant, limit acceleration).
                assert!(r > 0.3, "h = {h}: slack {r} is far from tight");
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn random_trajectories_keep_within_the_chord_slack(
            path in arb_path(),
            limits in arb_limits(),
            h in 0.02f64..1.0,
        ) {
            let traj = Trajectory::new(&path, &limits).unwrap();
            let r = worst_chord_ratio(&traj, h);
            prop_assert!(r <= 1.0, "deviation {} times the slack", r);
        }
    }
}
