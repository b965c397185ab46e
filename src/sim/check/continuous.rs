//! The certified continuous check of a motion ([`ExactChecker::check_motion`], and its forms
//! for states, strided states and a trajectory): at every sample each pair's distance bound
//! (carried from its last exact distance or from the bounding volumes) against the motion
//! bound of the interval to the next sample ([`PairRho`]), and bisection of the intervals it
//! does not certify (see the module documentation of `sim::check`).

use super::checker::{ExactChecker, Other, Pair};
use super::motion::{Motion, PiecewiseLinear, TrajectoryMotion};
use super::refine::{Pending, StoredGeom};
use super::state::StateGeom;
use super::verdict::{ContactLog, Observed, Verdict};
use crate::math::{DOF, Joints};
use crate::robot::KinematicsData;
use crate::trajectory::Trajectory;

/// Bounds of a pair over an interval: `rho_bar` of shape `a` and of shape `b` (zeros but for
/// self pairs), the first joint counted for each, and the joint each shape ignores
/// ([`LinkShape::symmetric_about_own_joint`]).
///
/// [`LinkShape::symmetric_about_own_joint`]: super::LinkShape::symmetric_about_own_joint
#[derive(Debug, Clone, Copy, PartialEq)]
struct PairRho {
    rho_a: [f64; DOF],
    rho_b: [f64; DOF],
    from_a: usize,
    from_b: usize,
    skip_a: Option<usize>,
    skip_b: Option<usize>,
}

impl ExactChecker {
    /// For the interval starting at `g` with joint excursions `exc` (see
    /// [`Motion::excursion`]): bounds `rho_bar[j]` on the distance of shape `s`'s points from
    /// joint `j`'s axis over every configuration of the interval (the distance at the start
    /// plus what the joints after `j` can move the shape, by the configuration-free reach:
    /// moving joints before `j` carries axis and shape together). Any sub-interval with
    /// excursions `exc'` then moves every point of the shape by at most
    /// `sum_j exc'_j rho_bar[j]` (integrate the point's speed along the straight joint-space
    /// segment from the sub-interval's start to any of its configurations; the segment stays
    /// in the box of the interval's excursions, where `rho_bar` holds).
    fn shape_excursion(&self, s: usize, exc: &Joints) -> Joints {
        let mut e = *exc;
        if let Some(j) = self.robot.shapes[s].symmetric_about_own_joint {
            e[j] = 0.0;
        }
        e
    }

    fn interval_rho(&self, g: &StateGeom, s: usize, exc: &Joints) -> [f64; DOF] {
        let sh = &self.robot.shapes[s];
        let mut out = [0.0; DOF];
        let mut tail = 0.0;
        for j in (0..sh.joints).rev() {
            out[j] = g.rho[s][j] + tail;
            tail += exc[j] * sh.reach[j];
        }
        out
    }

    /// Displacement bound of shape `s` between two states' poses (m): centre motion plus
    /// radius times the rotation change.
    fn pose_displacement(&self, a: &StateGeom, b: &StateGeom, s: usize) -> f64 {
        let r = self.robot.shapes[s].bound_radius;
        (b.c[s] - a.c[s]).norm() + r * (b.x[s].rotation.matrix() - a.x[s].rotation.matrix()).norm()
    }

    /// Motion bound of a pair over a (sub-)interval with joint excursions `exc`, given the
    /// interval's `rho_bar` of both shapes: for a self pair only the joints from `from` on,
    /// which move the shapes relative to each other (their distance is the same in the frame
    /// of the link both hang from, where the joints before `from` move neither).
    fn motion(rho: &PairRho, exc: &Joints) -> f64 {
        let m = |r: &[f64; DOF], from: usize, skip: Option<usize>| -> f64 {
            (from..DOF)
                .filter(|&j| Some(j) != skip)
                .map(|j| exc[j] * r[j])
                .sum()
        };
        m(&rho.rho_a, rho.from_a, rho.skip_a) + m(&rho.rho_b, rho.from_b, rho.skip_b)
    }

    /// Check an executed motion given as `(t, q)` samples, moving in a straight line in
    /// joint space from each to the next ([`PiecewiseLinear`]).
    pub fn check(&self, states: &[(f64, Joints)]) -> Verdict {
        self.check_motion(states, &PiecewiseLinear::new(states))
    }

    /// Check dense `states` (e.g. every physics step) at every `stride`-th one and the last:
    /// the continuous check covers the states in between exactly, along the same
    /// piecewise-linear motion as [`Self::check`] (the excursion of a coarse interval is the
    /// largest over the states inside it). So the verdict on contact is the same as
    /// `check(states)`'s; the minimum clearances are taken over the checked states (and the
    /// bisection points) only. `stride` 0 counts as 1.
    pub fn check_strided(&self, states: &[(f64, Joints)], stride: usize) -> Verdict {
        let stride = stride.max(1);
        if stride == 1 || states.len() < 3 {
            return self.check(states);
        }
        let mut samples: Vec<(f64, Joints)> = states.iter().step_by(stride).copied().collect();
        if !(states.len() - 1).is_multiple_of(stride) {
            samples.push(states[states.len() - 1]);
        }
        self.check_motion(&samples, &PiecewiseLinear::new(states))
    }

    /// Check the trajectory `traj` followed exactly from `t = 0` to `t_end` (it rests after
    /// its duration): samples every `dt` seconds and at the end of the trajectory and at
    /// `t_end`, certified in between along the trajectory itself ([`TrajectoryMotion`]).
    /// A contact anywhere on the trajectory is found whatever `dt`; the minimum clearances are
    /// taken over the samples (and the bisection points) only.
    pub fn check_trajectory(&self, traj: &Trajectory, dt: f64, t_end: f64) -> Verdict {
        let t_traj = traj.duration();
        let dt = if dt.is_finite() && dt > 0.0 {
            dt
        } else {
            t_traj.max(1e-3)
        };
        let n = (t_traj / dt).ceil().min(1e7) as usize;
        let mut samples: Vec<(f64, Joints)> = Vec::with_capacity(n + 2);
        for i in 0..n {
            let t = i as f64 * dt;
            if t < t_traj {
                samples.push((t, traj.position(t)));
            }
        }
        if samples.is_empty() || t_traj > 0.0 {
            samples.push((t_traj, traj.position(t_traj)));
        }
        if t_end > t_traj {
            samples.push((t_end, traj.position(t_end)));
        }
        self.check_motion(&samples, &TrajectoryMotion::new(traj))
    }

    /// Check a motion at its `samples` (time-ordered `(t, q(t))`, on the motion), and,
    /// certified, between consecutive samples along `motion` (see the module documentation:
    /// the motion bounds use [`Motion::excursion`] and bisection evaluates
    /// [`Motion::at`]).
    ///
    /// Each pair keeps a lower bound on its distance: the last exact distance minus the motion
    /// bounds accumulated since (and never below the bounding-volume bound). An exact query is
    /// made only when that bound no longer certifies the next interval; the minimum clearances
    /// are then refined best-first over the samples where a bound lies below them.
    pub fn check_motion<M: Motion + ?Sized>(
        &self,
        samples: &[(f64, Joints)],
        motion: &M,
    ) -> Verdict {
        self.check_motion_with(samples, motion, false)
    }

    /// Whether the straight joint-space motion `a -> b` is free of contact, certified as
    /// [`Self::check`] certifies it, without the clearances a verdict reports: a distance is
    /// computed only as far as the certification needs it (a mesh pair farther than its
    /// motion bound gets that bound), and the minimum clearances are not refined. What a
    /// planner's motion validity needs.
    pub fn motion_is_free(&self, a: &Joints, b: &Joints) -> bool {
        let states = [(0.0, *a), (1.0, *b)];
        !self
            .check_motion_with(&states, &PiecewiseLinear::new(&states), true)
            .collision
    }

    /// [`Self::check_motion`]; with `free_only`, as [`Self::motion_is_free`] needs it.
    fn check_motion_with<M: Motion + ?Sized>(
        &self,
        samples: &[(f64, Joints)],
        motion: &M,
        free_only: bool,
    ) -> Verdict {
        let rm = &self.robot;
        let n = rm.shapes.len();
        let mut kin = KinematicsData::new(&rm.robot);
        let (mut ga, mut gb, mut gm) = (StateGeom::new(n), StateGeom::new(n), StateGeom::new(n));
        let pairs = &self.pairs;
        let np = pairs.len();
        let ns = samples.len();
        let mut v = Verdict {
            collision: false,
            first_contact: None,
            contacts: Vec::new(),
            min_clearance_m: f64::INFINITY,
            min_clearance_at: None,
            min_floor_clearance_m: f64::INFINITY,
            min_self_clearance_m: f64::INFINITY,
            min_self_clearance_at: None,
            states: ns,
            exact_queries: 0,
            subdivisions: 0,
            uncertified_pieces: 0,
            first_uncertified: None,
            min_clearance_certified_m: f64::INFINITY,
            log: ContactLog::default(),
            cert: Certify::new(),
        };
        if samples.is_empty() {
            return v;
        }
        let tol = self.opts.tolerance;
        // Pairs in contact at the current sample (an interval from a sample in contact is not
        // bisected: the contact continues or ends within it, and is reported once).
        let mut in_contact = vec![false; np];
        // Lower bound on each pair's distance at the current state.
        let mut bound = vec![f64::NEG_INFINITY; np];
        // Displacement bound of each pair from the previous state to this one.
        let mut moved = vec![f64::INFINITY; np];
        // States where only a bound is known: (bound, state, pair), refined at the end. Only
        // bounds below the best distance of their kind so far are kept: the best only
        // decreases, so the others could never lower it.
        let mut pending: Vec<(f64, usize, usize)> = Vec::new();
        // Per pair: cumulative displacement bound from state 0 (`cum[p * ns + k]`; the
        // displacement between states e and k is at most their difference), and the exact
        // distances known, `(state, distance)` in state order.
        let mut cum = vec![0.0f64; np * ns];
        // (the floor's at every sample: its bound is its distance)
        let mut known: Vec<Vec<(usize, f64)>> = pairs
            .iter()
            .map(|p| match p.other {
                Other::Floor => Vec::with_capacity(ns),
                _ => Vec::new(),
            })
            .collect();
        // Per shape, for the current interval: `rho_bar`, the motion bound from each joint
        // on (`tail[s][j] = sum_{i >= j} exc_i rho_bar[s][i]`), and the displacement of the
        // poses at its ends.
        let mut rho_bar = vec![[0.0; DOF]; n];
        let mut tail = vec![[0.0; DOF + 1]; n];
        let mut disp = vec![0.0; n];
        let mut stored = StoredGeom::new(n, ns);
        // Per kind (obstacle, floor, self): the smallest upper bound on a distance seen at a
        // sample.
        let mut upper = [f64::INFINITY; 3];
        let category = |o: Other| match o {
            Other::Obstacle(_) => 0,
            Other::Floor => 1,
            Other::Shape(_) => 2,
        };
        self.geom(&samples[0].1, &mut kin, &mut ga);
        for k in 0..ns {
            stored.push(&ga);
            let (t, q) = samples[k];
            let next = samples.get(k + 1);
            let exc = next.map_or(Joints::zeros(), |(tn, qn)| motion.excursion(t, &q, *tn, qn));
            if let Some((_, qn)) = next {
                self.geom(qn, &mut kin, &mut gb);
            }
            for s in 0..n {
                let exc_s = self.shape_excursion(s, &exc);
                rho_bar[s] = self.interval_rho(&ga, s, &exc_s);
                let mut acc = 0.0;
                for j in (0..DOF).rev() {
                    acc += exc_s[j] * rho_bar[s][j];
                    tail[s][j] = acc;
                }
                disp[s] = if next.is_some() {
                    self.pose_displacement(&ga, &gb, s)
                } else {
                    0.0
                };
            }
            for (p, pair) in pairs.iter().enumerate() {
                let (a, other) = (pair.a, pair.other);
                let walk = free_only && self.walks(pair);
                let (m, d_ends) = match other {
                    Other::Shape(b) => (
                        tail[a][pair.from_a] + tail[b][pair.from_b],
                        disp[a] + disp[b],
                    ),
                    _ => (tail[a][pair.from_a], disp[a]),
                };
                let propagated = bound[p] - moved[p];
                // The floor's bound is its exact distance: no pending refinement.
                let lb = if other == Other::Floor {
                    f64::NEG_INFINITY
                } else if propagated > m && propagated > tol {
                    propagated
                } else {
                    let lb = self.lower_bound(&ga, a, other).max(propagated);
                    if lb > m && lb > tol {
                        lb
                    } else {
                        // a mesh pair: its hulls and covering spheres, before any
                        // triangle walk
                        lb.max(self.mesh_bound(&ga, a, other, m + tol))
                    }
                };
                if lb > m && lb > tol {
                    bound[p] = lb;
                    let c = category(other);
                    if lb < self.category_best(&v, other).min(upper[c]) {
                        // A distance at a sample bounds the final minimum from above: keep
                        // the smallest such bound of the kind, and drop what cannot beat it.
                        let ub = self.upper_bound(&ga, a, other);
                        upper[c] = upper[c].min(ub);
                        if lb < upper[c] {
                            pending.push((lb, k, p));
                        } else if ub <= lb {
                            // The pair's bounds meet (e.g. a ball against a cylinder's side,
                            // where both capsules are exact): that is its distance (> tol > 0),
                            // up to rounding.
                            known[p].push((k, ub));
                            self.record(
                                &mut v,
                                &ga,
                                t,
                                a,
                                other,
                                ub,
                                Observed::Sample(&mut in_contact[p]),
                            );
                        }
                    }
                    in_contact[p] = false;
                    v.log_clear_at_sample(a, other, t);
                } else if walk && next.is_some() {
                    // certified below by conservative advancement on the meshes, which
                    // needs no distance here
                    bound[p] = lb;
                } else {
                    let d = if free_only {
                        self.free_distance(&ga, a, other, m + tol)
                    } else {
                        self.exact(&ga, a, other)
                    };
                    v.exact_queries += 1;
                    bound[p] = d;
                    known[p].push((k, d));
                    self.record(
                        &mut v,
                        &ga,
                        t,
                        a,
                        other,
                        d,
                        Observed::Sample(&mut in_contact[p]),
                    );
                }
                let Some(&(tn, qn)) = next else { continue };
                let b = match other {
                    Other::Shape(b) => Some(b),
                    _ => None,
                };
                // (built only where a piece is kept or split: most pairs are certified by
                // their bound alone)
                let rho = || PairRho {
                    rho_a: rho_bar[a],
                    rho_b: b.map_or([0.0; DOF], |b| rho_bar[b]),
                    from_a: pair.from_a,
                    from_b: pair.from_b,
                    skip_a: rm.shapes[a].symmetric_about_own_joint,
                    skip_b: b.and_then(|b| rm.shapes[b].symmetric_about_own_joint),
                };
                if let Other::Obstacle(_) = other {
                    // (the best known upper bound of the obstacle clearance, for the
                    // certified lower bound's bookkeeping)
                    v.cert.ub = v.cert.ub.min(upper[0]).min(v.min_clearance_m);
                }
                // Certify the interval [k, k+1] unless the bound does.
                if walk && bound[p] <= m {
                    self.advance(
                        &mut v,
                        motion,
                        &mut kin,
                        &mut gm,
                        (t, &q),
                        (tn, &qn),
                        pair,
                        &rho(),
                        0,
                    );
                } else if bound[p] > m {
                    if let Other::Obstacle(_) = other {
                        v.cert.piece(
                            Piece {
                                sample: Some(k),
                                ta: t,
                                qa: q,
                                da: bound[p],
                                tb: tn,
                                qb: qn,
                                p,
                                rho: rho(),
                            },
                            bound[p] - m,
                            tol,
                        );
                    }
                } else if bound[p] <= m && !(bound[p] <= 0.0 && in_contact[p]) {
                    self.bisect(
                        &mut v,
                        motion,
                        &mut kin,
                        &mut gm,
                        (t, &q, bound[p]),
                        (tn, &qn),
                        pair,
                        p,
                        &rho(),
                        (0, free_only),
                    );
                } else if let Other::Obstacle(_) = other {
                    // in contact from this sample on: no clearance to certify
                    v.cert.l_min = 0.0;
                }
                if free_only && v.log.any_contact() {
                    // a contact settles it: the motion is not free
                    v.collision = true;
                    return v;
                }
                // The distance changes by at most the motion bound over the interval, and by
                // at most the displacement of the poses at its ends.
                moved[p] = d_ends.min(m);
                cum[p * ns + k + 1] = cum[p * ns + k] + moved[p];
            }
            std::mem::swap(&mut ga, &mut gb);
        }
        // Best-first refinement of the minimum clearances over the bounded states, from a
        // heap keyed by the bound: a popped bound is first tightened from the nearest exact
        // distances of the same pair (minus the displacement in between) and from the
        // bounding volumes; if it is then no longer the smallest it goes back with the new
        // key, and only if it still lies below the best so far is the exact distance computed.
        // Keys only grow, so the order stays best-first; the loop ends when the smallest bound
        // reaches the largest best.
        if free_only {
            pending.clear();
        }
        pending.retain(|e| e.0 < upper[category(pairs[e.2].other)]);
        let mut heap: std::collections::BinaryHeap<std::cmp::Reverse<Pending>> = pending
            .into_iter()
            .map(|(lb, k, p)| std::cmp::Reverse(Pending(lb, k, p)))
            .collect();
        let refine_self = self.opts.self_collision;
        while let Some(std::cmp::Reverse(Pending(lb, k, p))) = heap.pop() {
            let worst_best = if refine_self {
                v.min_clearance_m.max(v.min_self_clearance_m)
            } else {
                v.min_clearance_m
            };
            if lb >= worst_best {
                break;
            }
            let next = heap.peek().map_or(f64::INFINITY, |e| e.0.0);
            if let Some(t) = self.refine(
                &mut v,
                samples,
                &stored,
                &mut kin,
                &mut gm,
                &cum,
                &mut known,
                (lb, k, p),
                next,
            ) {
                heap.push(std::cmp::Reverse(Pending(t, k, p)));
            }
        }
        if !free_only {
            self.certify_clearance(&mut v, motion, (&stored, &known), &mut kin, &mut gm);
        }
        v.contacts = std::mem::take(&mut v.log).intervals();
        v.first_contact = v.contacts.first().cloned();
        v.collision = !v.contacts.is_empty();
        v
    }

    /// Certify or refine the interval from `a` (distance bound known) to `b` for one pair,
    /// along `motion`: split at the midpoint until the motion bound of a piece lies below the
    /// distance at its start (clear), the piece is shorter than the tolerance (touching if
    /// the start is within it), or the depth limit is reached with neither (uncertified,
    /// counted in the verdict).
    #[allow(clippy::too_many_arguments)]
    fn bisect<M: Motion + ?Sized>(
        &self,
        v: &mut Verdict,
        motion: &M,
        kin: &mut KinematicsData,
        gm: &mut StateGeom,
        a: (f64, &Joints, f64),
        b: (f64, &Joints),
        pair: &Pair,
        p: usize,
        rho: &PairRho,
        (depth, free_only): (usize, bool),
    ) {
        if free_only && v.log.any_contact() {
            // a contact settles a freedom check
            return;
        }
        let (ta, qa, da) = a;
        let (tb, qb) = b;
        let m = Self::motion(rho, &motion.excursion(ta, qa, tb, qb));
        let obstacle = matches!(pair.other, Other::Obstacle(_));
        if da > m {
            if obstacle {
                let piece = Piece {
                    sample: None,
                    ta,
                    qa: *qa,
                    da,
                    tb,
                    qb: *qb,
                    p,
                    rho: *rho,
                };
                v.cert.piece(piece, da - m, self.opts.tolerance);
            }
            return;
        }
        if obstacle && (m < self.opts.tolerance || depth >= MAX_BISECTION_DEPTH) {
            // a leaf or an uncertified piece: its bound is what it is
            v.cert.l_min = v.cert.l_min.min((da - m).max(0.0));
        }
        let (s, other) = (pair.a, pair.other);
        let tm = 0.5 * (ta + tb);
        let qm = motion.at(tm);
        if m < self.opts.tolerance {
            // Too short to split further: touching if the distance is within the tolerance.
            if da <= self.opts.tolerance {
                self.pair_geom(&qm, kin, gm, pair);
                let d = self.exact(gm, s, other).min(0.0);
                v.subdivisions += 1;
                self.record(v, gm, tm, s, other, d, Observed::Interior);
            }
            return;
        }
        if depth >= MAX_BISECTION_DEPTH {
            if da <= self.opts.tolerance {
                // touching at the piece's start: a contact, decided
                self.pair_geom(qa, kin, gm, pair);
                let d = self.exact(gm, s, other).min(0.0);
                self.record(v, gm, ta, s, other, d, Observed::Interior);
            } else {
                v.uncertified_pieces += 1;
                if v.first_uncertified.is_none_or(|f| ta < f[0]) {
                    v.first_uncertified = Some([ta, tb]);
                }
            }
            return;
        }
        // (for a freedom check only: no more than the halves' certification needs)
        let below = if free_only {
            m + self.opts.tolerance
        } else {
            f64::INFINITY
        };
        let dm = self.interior_distance(v, kin, gm, pair, (tm, &qm), below, free_only);
        // Left half first (an earlier first contact); when the midpoint is in contact the
        // right half needs no search (the contact interval is reported from the midpoint on).
        self.bisect(
            v,
            motion,
            kin,
            gm,
            (ta, qa, da),
            (tm, &qm),
            pair,
            p,
            rho,
            (depth + 1, free_only),
        );
        if dm > 0.0 {
            self.bisect(
                v,
                motion,
                kin,
                gm,
                (tm, &qm, dm),
                (tb, qb),
                pair,
                p,
                rho,
                (depth + 1, free_only),
            );
        }
    }
}

impl ExactChecker {
    /// Whether the freedom check certifies `pair` by conservative advancement on its meshes
    /// ([`Self::advance`]): a self pair of two mesh links. (Their distance is surfaces only,
    /// as the walk's.)
    fn walks(&self, pair: &Pair) -> bool {
        self.mesh_pair(pair).is_some()
    }

    /// The other shape of a self pair of two mesh links, and both meshes.
    #[allow(clippy::type_complexity)]
    fn mesh_pair(
        &self,
        pair: &Pair,
    ) -> Option<(
        usize,
        (&parry3d_f64::shape::TriMesh, &parry3d_f64::shape::TriMesh),
    )> {
        let Other::Shape(b) = pair.other else {
            return None;
        };
        let mesh = |s: usize| self.robot.shapes[s].shape.as_trimesh();
        Some((b, mesh(pair.a).zip(mesh(b))?))
    }

    /// Certify the piece from `a` to `b` of a self pair of two mesh links free of contact:
    /// by conservative advancement on the two meshes' BVHs at the piece's start
    /// ([`meshes_stay_apart`], with [`Self::part_motion`] for each pair of parts), else by
    /// its two halves in turn, down to pieces whose motion bound is below the tolerance: a
    /// piece that short not certified is a contact (some pair of triangles at its start lies
    /// within the tolerance). No distance is computed but at such a piece: the freedom check
    /// needs none. The walk replaces the distance at the start and the bound of the fastest
    /// point by the bound of each part (the distance of its ball from each joint's axis),
    /// which for the UR5's base and upper arm, a few millimetres apart where the arm turns
    /// on the base, is several times smaller than the upper arm's reach.
    ///
    /// [`meshes_stay_apart`]: crate::sim::exact_distance::meshes_stay_apart
    #[allow(clippy::too_many_arguments)]
    fn advance<M: Motion + ?Sized>(
        &self,
        v: &mut Verdict,
        motion: &M,
        kin: &mut KinematicsData,
        gm: &mut StateGeom,
        a: (f64, &Joints),
        b: (f64, &Joints),
        pair: &Pair,
        rho: &PairRho,
        depth: usize,
    ) {
        let ((ta, qa), (tb, qb)) = (a, b);
        let Some((sb, (ma, mb))) = self.mesh_pair(pair) else {
            // not a pair of meshes ([`Self::walks`] lets none through): never certified here
            v.uncertified_pieces += 1;
            return;
        };
        let exc = motion.excursion(ta, qa, tb, qb);
        let m = Self::motion(rho, &exc);
        self.pair_geom(qa, kin, gm, pair);
        let moves = |ca: &crate::math::Vec3, ra: f64, cb: &crate::math::Vec3, rb: f64| {
            self.part_motion(kin, pair, &exc, (ca, ra), (cb, rb)).min(m)
        };
        if crate::sim::exact_distance::meshes_stay_apart(ma, &gm.x[pair.a], mb, &gm.x[sb], &moves) {
            return;
        }
        let tol = self.opts.tolerance;
        if m < tol || depth >= MAX_BISECTION_DEPTH {
            let d = self.exact(gm, pair.a, pair.other);
            v.exact_queries += 1;
            if d <= tol {
                self.record(
                    v,
                    gm,
                    ta,
                    pair.a,
                    pair.other,
                    d.min(0.0),
                    Observed::Interior,
                );
            } else {
                v.uncertified_pieces += 1;
                if v.first_uncertified.is_none_or(|f| ta < f[0]) {
                    v.first_uncertified = Some([ta, tb]);
                }
            }
            return;
        }
        let tm = 0.5 * (ta + tb);
        let qm = motion.at(tm);
        v.subdivisions += 1;
        self.advance(
            v,
            motion,
            kin,
            gm,
            (ta, qa),
            (tm, &qm),
            pair,
            rho,
            depth + 1,
        );
        if !v.log.any_contact() {
            self.advance(
                v,
                motion,
                kin,
                gm,
                (tm, &qm),
                (tb, qb),
                pair,
                rho,
                depth + 1,
            );
        }
    }

    /// Bound on the relative displacement over a piece with joint excursions `exc` (from the
    /// state of `kin`, its start) of a part of each shape of a self pair, given by a ball
    /// (world centre, radius) holding it. The joints from the pair's `from` on move the shape
    /// with more joints (`hi`) relative to the other (`lo`), in `lo`'s frame: a point at
    /// distance `r_j` from joint `j`'s axis moves at most `exc_j (r_j + tail_j)` by it
    /// (`tail_j`: what the joints after `j` can carry it off the axis, by the shape's reach;
    /// see [`Self::interval_rho`]). The first of those joints turns `hi` about an axis rigid
    /// with `lo`: seen from `hi`'s side it turns `lo` the other way instead, so that joint
    /// counts the nearer of the two parts to its axis (the distance of two sets is the same
    /// in either frame).
    fn part_motion(
        &self,
        kin: &KinematicsData,
        pair: &Pair,
        exc: &Joints,
        a: (&crate::math::Vec3, f64),
        b: (&crate::math::Vec3, f64),
    ) -> f64 {
        let Other::Shape(sb) = pair.other else {
            return f64::INFINITY;
        };
        let (na, nb) = (
            self.robot.shapes[pair.a].joints,
            self.robot.shapes[sb].joints,
        );
        // `hi` moves relative to `lo` by joints `from..n_hi`
        let ((hi, from, part_hi), part_lo) = if na <= nb {
            ((sb, pair.from_b, b), a)
        } else {
            ((pair.a, pair.from_a, a), b)
        };
        let sh = &self.robot.shapes[hi];
        let exc = self.shape_excursion(hi, exc);
        let dist = |j: usize, (c, r): (&crate::math::Vec3, f64)| {
            kin.joint_axis[j].cross(&(c - kin.joint_origin[j])).norm() + r
        };
        let mut total = 0.0;
        let mut tail = 0.0;
        for j in (from..sh.joints).rev() {
            let own = exc[j] * (dist(j, part_hi) + tail);
            total += if j == from && from == na.min(nb) {
                own.min(exc[j] * dist(j, part_lo))
            } else {
                own
            };
            tail += exc[j] * sh.reach[j];
        }
        total
    }
}

/// A piece of the motion of one obstacle pair with a lower bound `da` on its distance at
/// `ta` and its motion bounds (`rho`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Piece {
    /// The sample the piece starts at, if it does (its geometry is kept).
    sample: Option<usize>,
    ta: f64,
    qa: Joints,
    da: f64,
    tb: f64,
    qb: Joints,
    p: usize,
    rho: PairRho,
}

/// The bookkeeping of the certified lower bound of the obstacle clearance over the motion:
/// every piece's lower bound (its start's distance bound minus its motion bound) enters
/// `l_min`, except those below `ub - tolerance` (`ub`: the best known upper bound of the
/// clearance), which are kept and tightened by bisection at the end.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Certify {
    pub(super) l_min: f64,
    pub(super) ub: f64,
    deferred: Vec<(f64, Piece)>,
}

impl Certify {
    pub(super) fn new() -> Certify {
        Certify {
            l_min: f64::INFINITY,
            ub: f64::INFINITY,
            deferred: Vec::new(),
        }
    }

    fn piece(&mut self, piece: Piece, lb: f64, tol: f64) {
        if lb >= self.ub - tol {
            self.l_min = self.l_min.min(lb);
        } else {
            self.deferred.push((lb, piece));
        }
    }
}

impl ExactChecker {
    /// Tighten the deferred pieces until each one's bound lies within the tolerance of the
    /// best clearance (or the piece is shorter than the tolerance), then set
    /// `min_clearance_certified_m`.
    fn certify_clearance<M: Motion + ?Sized>(
        &self,
        v: &mut Verdict,
        motion: &M,
        (stored, known): (&StoredGeom, &[Vec<(usize, f64)>]),
        kin: &mut KinematicsData,
        gm: &mut StateGeom,
    ) {
        let deferred = std::mem::take(&mut v.cert.deferred);
        // in order of the bound (stable: ties in the order deferred), sorting indices rather
        // than the pieces themselves (a few hundred bytes each)
        let mut order: Vec<u32> = (0..deferred.len() as u32).collect();
        order.sort_by(|&a, &b| deferred[a as usize].0.total_cmp(&deferred[b as usize].0));
        for &(lb, piece) in order.iter().map(|&i| &deferred[i as usize]) {
            let tol = self.opts.tolerance;
            let l = if lb >= v.min_clearance_m - tol {
                lb
            } else {
                // the exact distance at the piece's start (its bound may be a bounding
                // volume's), then bisection
                let pair = self.pairs[piece.p];
                // the exact distance at the piece's end, if known (it ends at the next sample)
                let db = piece
                    .sample
                    .and_then(|k| {
                        let kp = &known[piece.p];
                        kp.binary_search_by(|e| e.0.cmp(&(k + 1)))
                            .ok()
                            .map(|i| kp[i].1)
                    })
                    .unwrap_or(f64::NEG_INFINITY);
                if !piece.sample.is_some_and(|k| stored.load(k, gm, &pair)) {
                    self.pair_geom(&piece.qa, kin, gm, &pair);
                }
                let m = Self::motion(
                    &piece.rho,
                    &motion.excursion(piece.ta, &piece.qa, piece.tb, &piece.qb),
                );
                let below = Self::needed_below(v, m, tol);
                let da = self
                    .exact_below(gm, pair.a, pair.other, below)
                    .max(piece.da);
                v.exact_queries += 1;
                self.record(v, gm, piece.ta, pair.a, pair.other, da, Observed::Interior);
                self.tighten(
                    v,
                    motion,
                    kin,
                    gm,
                    (piece.ta, &piece.qa, da),
                    (piece.tb, &piece.qb, db),
                    &pair,
                    &piece.rho,
                    0,
                )
            };
            v.cert.l_min = v.cert.l_min.min(l);
        }
        let has_obstacles = self
            .pairs
            .iter()
            .any(|p| matches!(p.other, Other::Obstacle(_)));
        let touched = v.contacts_with_obstacles();
        v.min_clearance_certified_m = if !has_obstacles {
            f64::INFINITY
        } else if touched {
            0.0
        } else {
            v.cert.l_min.min(v.min_clearance_m).max(0.0)
        };
    }

    /// The distance of `pair` at an interior point `(t, q)` of the motion, counted and
    /// recorded: exact below `below` ([`Self::exact_below`]: a mesh pair no nearer may get a
    /// bound of at least `below`); with `free`, the freedom check's bound
    /// ([`Self::free_distance`]).
    #[allow(clippy::too_many_arguments)]
    fn interior_distance(
        &self,
        v: &mut Verdict,
        kin: &mut KinematicsData,
        gm: &mut StateGeom,
        pair: &Pair,
        (t, q): (f64, &Joints),
        below: f64,
        free: bool,
    ) -> f64 {
        self.pair_geom(q, kin, gm, pair);
        let d = if free {
            self.free_distance(gm, pair.a, pair.other, below)
        } else {
            self.exact_below(gm, pair.a, pair.other, below)
        };
        v.exact_queries += 1;
        v.subdivisions += 1;
        self.record(v, gm, t, pair.a, pair.other, d, Observed::Interior);
        d
    }

    /// How far a distance must be known to certify a piece of motion bound `m` within the
    /// tolerance of the best clearance: up to `min - tol + m`, and never below the best
    /// clearance itself (so a bound returned instead of a distance cannot lower it).
    fn needed_below(v: &Verdict, m: f64, tol: f64) -> f64 {
        (v.min_clearance_m - tol + m).max(v.min_clearance_m)
    }

    /// The lower bound of a piece's distance after splitting it until each part's bound is
    /// within the tolerance of the best clearance (or the part is shorter than it). A part's
    /// bound is its start's distance `da` less its motion bound, or, with the distance at its
    /// end known too (`db`, finite: every part but the last of a piece whose end's distance
    /// is unknown), the larger [`two_sided_bound`] where the motion has a chord slack.
    #[allow(clippy::too_many_arguments)]
    fn tighten<M: Motion + ?Sized>(
        &self,
        v: &mut Verdict,
        motion: &M,
        kin: &mut KinematicsData,
        gm: &mut StateGeom,
        a: (f64, &Joints, f64),
        b: (f64, &Joints, f64),
        pair: &Pair,
        rho: &PairRho,
        depth: usize,
    ) -> f64 {
        let (ta, qa, da) = a;
        let (tb, qb, db) = b;
        let m = Self::motion(rho, &motion.excursion(ta, qa, tb, qb));
        let mut bound = da - m;
        // with the distance at the end known too, the bound from both ends
        if db.is_finite()
            && let Some(slack) = motion.chord_slack(ta, qa, tb, qb)
        {
            let chord = Self::motion(rho, &(qb - qa).abs());
            bound = bound.max(two_sided_bound(da, db, chord, Self::motion(rho, &slack)));
        }
        let tol = self.opts.tolerance;
        if bound >= v.min_clearance_m - tol || m < tol || depth >= MAX_BISECTION_DEPTH {
            return bound.max(0.0);
        }
        let tm = 0.5 * (ta + tb);
        let qm = motion.at(tm);
        let below = Self::needed_below(v, m, tol);
        let dm = self.interior_distance(v, kin, gm, pair, (tm, &qm), below, false);
        let l = self.tighten(
            v,
            motion,
            kin,
            gm,
            (ta, qa, da),
            (tm, &qm, dm),
            pair,
            rho,
            depth + 1,
        );
        let r = self.tighten(
            v,
            motion,
            kin,
            gm,
            (tm, &qm, dm),
            (tb, qb, db),
            pair,
            rho,
            depth + 1,
        );
        l.min(r).min(dm.max(0.0))
    }
}

/// A lower bound on a pair's distance over a piece of motion from lower bounds on it at both
/// ends, `da` and `db` (m), when each configuration of the piece lies, for some `f` in
/// `[0, 1]`, within motion bound `f chord + slack` of the start and `(1 - f) chord + slack`
/// of the end ([`Motion::chord_slack`]; `chord` and `slack` are the pair's motion bounds of
/// `|qb - qa|` and of the slack): the distance is at least `max(da - f chord, db - (1 - f)
/// chord) - slack` there, and this is its least value over `f`. Near a minimum, where `da`
/// and `db` are about equal, it lies half the chord's bound below them where the bound from
/// the start alone lies a whole one below: the certification splits a piece once less.
fn two_sided_bound(da: f64, db: f64, chord: f64, slack: f64) -> f64 {
    let least = if chord > 0.0 {
        // where the two bounds cross
        let f = (da - db + chord) / (2.0 * chord);
        if f <= 0.0 {
            db - chord
        } else if f >= 1.0 {
            da - chord
        } else {
            0.5 * (da + db - chord)
        }
    } else {
        da.max(db)
    };
    least - slack
}

/// How deep the continuous check splits an interval: 2^-40 of a sample interval (well
/// below a nanosecond for the motions checked here). A piece still not decided there is
/// counted as uncertified.
const MAX_BISECTION_DEPTH: usize = 40;

#[cfg(test)]
mod tests {
    use super::two_sided_bound;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The two-sided bound is the least over `f` of the larger of the two ends' bounds: never
    /// above it at any `f` (sound), and reached at some `f` (tight).
    #[test]
    fn the_two_sided_bound_is_the_least_over_the_chord() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for k in 0..2000 {
            let da = rng.random_range(-0.01..0.1);
            let db = if k % 5 == 0 {
                da
            } else {
                rng.random_range(-0.01..0.1)
            };
            let chord = if k % 7 == 0 {
                0.0
            } else {
                rng.random_range(0.0..0.05)
            };
            let slack = rng.random_range(0.0..0.001);
            let b = two_sided_bound(da, db, chord, slack);
            let at = |f: f64| (da - f * chord).max(db - (1.0 - f) * chord) - slack;
            let least = (0..=10000)
                .map(|i| at(i as f64 / 10000.0))
                .fold(f64::INFINITY, f64::min);
            assert!(
                b <= least + 1e-15,
                "{da} {db} {chord} {slack}: {b} > {least}"
            );
            assert!(b >= least - chord * 1e-4 - 1e-15, "{b} well below {least}");
            // never worse than the bound from the start alone
            assert!(b >= da - chord - slack - 1e-15);
        }
        // about equal ends: half the chord below them, where the start alone gives a whole one
        assert_eq!(two_sided_bound(0.05, 0.05, 0.002, 0.0), 0.049);
    }
}
