//! Exact collision checks of an executed motion (parry3d-f64), against the true geometry:
//! every link collision shape against every obstacle, the floor (z = 0) and every
//! non-adjacent link, at every executed state and, certified, between consecutive states.
//!
//! **Continuous check.** Between two states the motion is taken as the straight joint-space
//! interpolation. A point of a link shape moves by at most
//! `m = sum_j |dq_j| R_j` where `R_j` bounds the distance of any point of the shape from the
//! axis of joint `j` over all configurations (the lengths of the chain from joint `j` to the
//! link plus the shape's extent). When a pair's distance at one end exceeds its motion bound
//! (for a self pair, the sum of both shapes' bounds), no contact can happen in between;
//! otherwise the interval is bisected until every piece is certified or a contact is found
//! (pieces shorter than [`CheckOptions::tolerance`] of motion count as touching when their
//! distance is below it). So no contact between samples goes unseen.
//!
//! **Culling.** Every shape and obstacle has a bounding sphere; a pair whose bounding spheres
//! are farther apart than both the best clearance so far and the motion bound needs no exact
//! query.
//!
//! **Meshes are hollow in parry**: a link entirely inside a closed mesh has a positive distance
//! to its surface. Mesh obstacles are built with oriented triangles and a link whose bounding
//! centre lies inside the solid is a collision (with depth at least its distance to the
//! surface).
//!
//! Units: metres, seconds.

use crate::math::{DOF, Iso3, Joints, Vec3, from_glam, to_glam, to_pose};
use crate::robot::kinematics::forward_kinematics;
use crate::robot::model::{LinkJoint, ShapeKind};
use crate::robot::{KinematicsData, RobotModel};
use crate::scene::{Obstacle, ObstacleShape, link_shape_to_parry};
use parry3d_f64::shape::{HalfSpace, SharedShape};
use rand::{RngExt, SeedableRng};
use serde::Serialize;
use std::sync::Arc;

/// One collision shape of the robot, ready for parry.
#[derive(Clone)]
pub struct LinkShape {
    /// Link index in the model.
    pub link: usize,
    /// Readable name (`link3/forearm`).
    pub name: String,
    /// The parry shape.
    pub shape: SharedShape,
    /// Pose of the parry shape in the link frame.
    pub x_ls: Iso3,
    /// Centre of the shape's bounding sphere in the link frame.
    pub bound_center: Vec3,
    /// Radius of the bounding sphere.
    pub bound_radius: f64,
    /// A capsule holding the shape: segment end points in the link frame, and radius.
    pub capsule: ([Vec3; 2], f64),
    /// The primitive and its pose in the link frame (URDF conventions), for the exact
    /// floor distance.
    pub kind: (ShapeKind, Iso3),
    /// `reach[j]`: bound on the distance of any point of the shape from joint `j`'s axis.
    pub reach: [f64; DOF],
    /// Number of joints that move it.
    pub joints: usize,
}

/// The robot's side of the exact check: shapes, allowed self pairs, motion bounds. Built
/// once per robot and shared.
#[derive(Clone)]
pub struct RobotCollisionModel {
    /// The robot.
    pub robot: Arc<RobotModel>,
    /// Every link collision shape.
    pub shapes: Vec<LinkShape>,
    /// Pairs of shape indices checked for self-collision: links neither adjacent nor always
    /// in contact (found by sampling 500 seeded configurations, as MoveIt's setup assistant does).
    pub self_pairs: Vec<(usize, usize)>,
}

impl RobotCollisionModel {
    /// Build from a model.
    pub fn new(robot: Arc<RobotModel>) -> Self {
        // Chain length from each joint's origin to each link's origin, as a bound over all
        // configurations: sum of the origin offsets along the chain.
        let mut shapes = Vec::new();
        for (li, link) in robot.links.iter().enumerate() {
            for c in &link.collision {
                let (shape, x_ls) = link_shape_to_parry(&c.kind, &c.x_ls);
                let bound_center = c.x_ls.translation.vector;
                let capsule = bounding_capsule(&c.kind, &c.x_ls);
                let bound_radius = c.kind.bounding_radius();
                let mut reach = [0.0; DOF];
                for (j, r) in reach.iter_mut().enumerate().take(link.num_ancestor_joints) {
                    // Walk from the link up to joint j's child link, summing offsets.
                    let mut len = bound_center.norm() + bound_radius;
                    let mut cur = li;
                    while cur != robot.joints[j].child_link {
                        let l = &robot.links[cur];
                        len += l.x_pj.translation.vector.norm();
                        cur = match l.parent {
                            Some(p) => p,
                            None => break,
                        };
                    }
                    *r = len;
                }
                shapes.push(LinkShape {
                    link: li,
                    name: format!("{}/{}", link.name, c.name),
                    shape,
                    x_ls,
                    bound_center,
                    bound_radius,
                    capsule,
                    kind: (c.kind.clone(), c.x_ls),
                    reach,
                    joints: link.num_ancestor_joints,
                });
            }
        }
        let mut m = RobotCollisionModel {
            robot,
            shapes,
            self_pairs: Vec::new(),
        };
        m.self_pairs = m.allowed_self_pairs(500);
        m
    }

    fn adjacent(&self, a: usize, b: usize) -> bool {
        let r = &self.robot;
        a == b || r.links[a].parent == Some(b) || r.links[b].parent == Some(a)
    }

    fn allowed_self_pairs(&self, samples: usize) -> Vec<(usize, usize)> {
        let mut candidates = Vec::new();
        for i in 0..self.shapes.len() {
            for j in i + 1..self.shapes.len() {
                let (a, b) = (self.shapes[i].link, self.shapes[j].link);
                if !self.adjacent(a, b) {
                    candidates.push((i, j));
                }
            }
        }
        let mut hits = vec![0usize; candidates.len()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5e1f);
        let mut kin = KinematicsData::new(&self.robot);
        let (lo, hi) = (self.robot.lower_limits(), self.robot.upper_limits());
        for _ in 0..samples {
            let q = Joints::from_fn(|i, _| rng.random_range(lo[i]..hi[i]));
            forward_kinematics(&self.robot, &mut kin, &q);
            for (k, &(i, j)) in candidates.iter().enumerate() {
                let (si, sj) = (&self.shapes[i], &self.shapes[j]);
                let xi = kin.x_wl[si.link] * si.x_ls;
                let xj = kin.x_wl[sj.link] * sj.x_ls;
                if crate::scene::shape_distance(&si.shape, &xi, &sj.shape, &xj) <= 0.0 {
                    hits[k] += 1;
                }
            }
        }
        candidates
            .into_iter()
            .zip(hits)
            .filter(|(_, h)| (*h as f64) < 0.95 * samples as f64)
            .map(|(p, _)| p)
            .collect()
    }

    /// Motion bound of shape `s` for the joint change `dq` (m).
    #[inline]
    pub fn motion_bound(&self, s: usize, dq: &Joints) -> f64 {
        let sh = &self.shapes[s];
        (0..sh.joints).map(|j| dq[j].abs() * sh.reach[j]).sum()
    }
}

/// A true obstacle ready for parry.
#[derive(Clone)]
struct ObstacleGeom {
    name: String,
    shape: SharedShape,
    pose: Iso3,
    bound_center: Vec3,
    bound_radius: f64,
    /// A capsule holding the obstacle (world): segment end points and radius.
    capsule: ([Vec3; 2], f64),
    is_mesh: bool,
    /// Axis-aligned bounds (for the inside test of meshes).
    aabb: (Vec3, Vec3),
}

/// A capsule (segment and radius) that holds a primitive placed at `x` (URDF conventions:
/// cylinders and capsules along z).
pub fn bounding_capsule(kind: &ShapeKind, x: &Iso3) -> ([Vec3; 2], f64) {
    let at = |v: Vec3| (x * nalgebra::Point3::from(v)).coords;
    match *kind {
        ShapeKind::Cylinder { radius, length } | ShapeKind::Capsule { radius, length } => (
            [
                at(Vec3::new(0.0, 0.0, -0.5 * length)),
                at(Vec3::new(0.0, 0.0, 0.5 * length)),
            ],
            radius,
        ),
        ShapeKind::Sphere { radius } => ([at(Vec3::zeros()), at(Vec3::zeros())], radius),
        ShapeKind::Box { half_extents: h } => box_capsule(&h, x),
    }
}

/// The lowest world z of a primitive placed at `x` (URDF conventions), exactly.
pub fn lowest_z(kind: &ShapeKind, x: &Iso3) -> f64 {
    let c = x.translation.vector.z;
    let m = x.rotation.matrix();
    match *kind {
        ShapeKind::Cylinder { radius, length } => {
            let az = m[(2, 2)];
            c - 0.5 * length * az.abs() - radius * (1.0 - az * az).max(0.0).sqrt()
        }
        ShapeKind::Capsule { radius, length } => c - 0.5 * length * m[(2, 2)].abs() - radius,
        ShapeKind::Sphere { radius } => c - radius,
        ShapeKind::Box { half_extents: h } => {
            c - (0..3).map(|i| h[i] * m[(2, i)].abs()).sum::<f64>()
        }
    }
}

/// A capsule along a box's longest axis that holds it.
fn box_capsule(h: &Vec3, x: &Iso3) -> ([Vec3; 2], f64) {
    let i = h.imax();
    let mut e = Vec3::zeros();
    e[i] = h[i];
    let r = match i {
        0 => h.y.hypot(h.z),
        1 => h.x.hypot(h.z),
        _ => h.x.hypot(h.y),
    };
    let at = |v: Vec3| (x * nalgebra::Point3::from(v)).coords;
    ([at(-e), at(e)], r)
}

/// Distance between two segments (m).
fn segment_distance(a: &[Vec3; 2], b: &[Vec3; 2]) -> f64 {
    use parry3d_f64::shape::Segment;
    let sa = Segment::new(to_glam(&a[0]), to_glam(&a[1]));
    let sb = Segment::new(to_glam(&b[0]), to_glam(&b[1]));
    parry3d_f64::query::details::distance_segment_segment(
        &parry3d_f64::math::Pose::IDENTITY,
        &sa,
        &sb,
    )
}

/// What a pair is between.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Other {
    Obstacle(usize),
    Floor,
    Shape(usize),
}

/// A contact found by the checker.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactReport {
    /// Time (s).
    pub t: f64,
    /// The robot shape (`link/shape`).
    pub link: String,
    /// The obstacle name, `floor`, or the other robot shape.
    pub obstacle: String,
    /// Penetration depth (m, >= 0; a lower bound inside meshes).
    pub depth_m: f64,
    /// Contact point on the robot (world, m).
    pub point: [f64; 3],
    /// Contact normal (world, from the robot outward).
    pub normal: [f64; 3],
}

/// Where a minimum clearance was met.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClearanceAt {
    /// Time (s).
    pub t: f64,
    /// The robot shape.
    pub link: String,
    /// The obstacle, `floor` or the other robot shape.
    pub obstacle: String,
}

/// The verdict on an executed motion.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Any contact with an obstacle, the floor or itself.
    pub collision: bool,
    /// The first contact in time.
    pub first_contact: Option<ContactReport>,
    /// Every contact interval's first contact, per pair (for logs), in time order.
    pub contacts: Vec<ContactReport>,
    /// Smallest distance between the links and the obstacles (m; 0 in contact; infinity
    /// without obstacles).
    pub min_clearance_m: f64,
    /// When and between what it was met.
    pub min_clearance_at: Option<ClearanceAt>,
    /// Smallest distance between the moving links and the floor (m).
    pub min_floor_clearance_m: f64,
    /// Smallest distance between non-adjacent links (m).
    pub min_self_clearance_m: f64,
    /// Where that was.
    pub min_self_clearance_at: Option<ClearanceAt>,
    /// States checked.
    pub states: usize,
    /// Exact distance queries made.
    pub exact_queries: usize,
    /// Extra states examined by the continuous check's bisection.
    pub subdivisions: usize,
}

/// Settings of the checker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckOptions {
    /// Motion below which a bisection stops, and distance under which it then counts as
    /// touching (m).
    pub tolerance: f64,
    /// Check the floor.
    pub floor: bool,
    /// Check self-collision.
    pub self_collision: bool,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            tolerance: 1e-5,
            floor: true,
            self_collision: true,
        }
    }
}

/// The exact checker for one world (robot + obstacles).
pub struct ExactChecker {
    robot: Arc<RobotCollisionModel>,
    obstacles: Vec<ObstacleGeom>,
    floor: SharedShape,
    opts: CheckOptions,
}

/// Interval bounds of a pair's shapes (the second for self pairs).
type PairRho = ([f64; DOF], Option<[f64; DOF]>);

/// Scratch per evaluated state: world poses of the shapes.
struct StateGeom {
    /// World pose of each shape.
    x: Vec<Iso3>,
    /// World centre of each shape's bounding sphere.
    c: Vec<Vec3>,
    /// Distance of each shape's bounding sphere from each joint axis (plus its radius).
    rho: Vec<[f64; DOF]>,
    /// World end points of each shape's bounding capsule.
    seg: Vec<[Vec3; 2]>,
    /// Lowest world z of each shape (exact).
    low: Vec<f64>,
}

impl StateGeom {
    fn new(n: usize) -> Self {
        StateGeom {
            x: vec![Iso3::identity(); n],
            c: vec![Vec3::zeros(); n],
            rho: vec![[0.0; DOF]; n],
            seg: vec![[Vec3::zeros(); 2]; n],
            low: vec![0.0; n],
        }
    }
}

impl ExactChecker {
    /// A checker for `obstacles` around the robot of `robot`.
    pub fn new(
        robot: Arc<RobotCollisionModel>,
        obstacles: &[Obstacle],
        opts: CheckOptions,
    ) -> Result<Self, String> {
        let mut geoms = Vec::with_capacity(obstacles.len());
        for o in obstacles {
            let (shape, pose) = o.shape.to_parry()?;
            let (lo, hi) = o.shape.aabb();
            let c = 0.5 * (lo + hi);
            let r = match &o.shape {
                ObstacleShape::Ball { radius, .. } => *radius,
                ObstacleShape::Cuboid { half_extents, .. } => half_extents.norm(),
                ObstacleShape::Mesh { mesh, .. } => mesh
                    .vertices
                    .iter()
                    .map(|v| (v - c).norm())
                    .fold(0.0, f64::max),
            };
            let c = match &o.shape {
                ObstacleShape::Ball { center, .. } => *center,
                ObstacleShape::Cuboid { pose, .. } => pose.translation.vector,
                ObstacleShape::Mesh { .. } => c,
            };
            let capsule = match &o.shape {
                ObstacleShape::Cuboid { pose, half_extents } => box_capsule(half_extents, pose),
                _ => ([c, c], r),
            };
            geoms.push(ObstacleGeom {
                name: o.name.clone(),
                shape,
                pose,
                bound_center: c,
                bound_radius: r,
                capsule,
                aabb: (lo, hi),
                is_mesh: matches!(o.shape, ObstacleShape::Mesh { .. }),
            });
        }
        Ok(ExactChecker {
            robot,
            obstacles: geoms,
            floor: SharedShape::new(HalfSpace::new(parry3d_f64::math::Vector::Z)),
            opts,
        })
    }

    fn geom(&self, q: &Joints, kin: &mut KinematicsData, out: &mut StateGeom) {
        let rm = &self.robot;
        forward_kinematics(&rm.robot, kin, q);
        for (i, s) in rm.shapes.iter().enumerate() {
            let x_wl = &kin.x_wl[s.link];
            out.x[i] = x_wl * s.x_ls;
            let c = (x_wl * nalgebra::Point3::from(s.bound_center)).coords;
            out.c[i] = c;
            out.low[i] = lowest_z(&s.kind.0, &(x_wl * s.kind.1));
            let (ends, _) = &s.capsule;
            out.seg[i] = [
                (x_wl * nalgebra::Point3::from(ends[0])).coords,
                (x_wl * nalgebra::Point3::from(ends[1])).coords,
            ];
            for j in 0..s.joints {
                out.rho[i][j] =
                    kin.joint_axis[j].cross(&(c - kin.joint_origin[j])).norm() + s.bound_radius;
            }
        }
    }

    /// For the interval starting at `g` with joint change `dq`: bounds `rho_bar[j]` on the
    /// distance of shape `s`'s points from joint `j`'s axis over the whole interval (the
    /// distance at the start plus what the joints after `j` can move the shape, by the
    /// configuration-free reach). Any sub-interval with change `dq'` then moves every point
    /// of the shape by at most `sum_j |dq'_j| rho_bar[j]`.
    fn interval_rho(&self, g: &StateGeom, s: usize, dq: &Joints) -> [f64; DOF] {
        let sh = &self.robot.shapes[s];
        let mut out = [0.0; DOF];
        let mut tail = 0.0;
        for j in (0..sh.joints).rev() {
            out[j] = g.rho[s][j] + tail;
            tail += dq[j].abs() * sh.reach[j];
        }
        out
    }

    /// Displacement bound of shape `s` between two states' poses (m): centre motion plus
    /// radius times the rotation change.
    fn pose_displacement(&self, a: &StateGeom, b: &StateGeom, s: usize) -> f64 {
        let r = self.robot.shapes[s].bound_radius;
        (b.c[s] - a.c[s]).norm() + r * (b.x[s].rotation.matrix() - a.x[s].rotation.matrix()).norm()
    }

    /// The list of pairs to check.
    fn pairs(&self) -> Vec<(usize, Other)> {
        let rm = &self.robot;
        let mut v = Vec::new();
        for (i, s) in rm.shapes.iter().enumerate() {
            let moving = s.joints > 0;
            if !moving {
                continue; // the base: fixed, checked against obstacles once by the scenario
            }
            for o in 0..self.obstacles.len() {
                v.push((i, Other::Obstacle(o)));
            }
            if self.opts.floor && rm.robot.links[s.link].joint != LinkJoint::Root {
                v.push((i, Other::Floor));
            }
        }
        if self.opts.self_collision {
            for &(a, b) in &rm.self_pairs {
                v.push((a, Other::Shape(b)));
            }
        }
        v
    }

    /// Lower bound on the distance of a pair from bounding spheres (floor: exact support).
    /// Lower bound on the distance of a pair: bounding spheres first (cheapest), then, when
    /// those are close, bounding capsules (segment distances; tight for the cylinder links).
    fn lower_bound(&self, g: &StateGeom, a: usize, other: Other) -> f64 {
        let sa = &self.robot.shapes[a];
        let ra = sa.capsule.1;
        match other {
            Other::Obstacle(o) => {
                let ob = &self.obstacles[o];
                let sphere = (g.c[a] - ob.bound_center).norm() - sa.bound_radius - ob.bound_radius;
                if sphere > 0.5 {
                    return sphere;
                }
                sphere.max(segment_distance(&g.seg[a], &ob.capsule.0) - ra - ob.capsule.1)
            }
            Other::Floor => g.low[a],
            Other::Shape(b) => {
                let sb = &self.robot.shapes[b];
                let sphere = (g.c[a] - g.c[b]).norm() - sa.bound_radius - sb.bound_radius;
                if sphere > 0.5 {
                    return sphere;
                }
                sphere.max(segment_distance(&g.seg[a], &g.seg[b]) - ra - sb.capsule.1)
            }
        }
    }

    /// Exact signed-ish distance of a pair (m): > 0 apart; 0 touching or overlapping; for a
    /// link inside a mesh, minus its distance to the surface.
    fn exact(&self, g: &StateGeom, a: usize, other: Other) -> f64 {
        let sa = &self.robot.shapes[a];
        let (sb, xb, mesh) = match other {
            Other::Obstacle(o) => {
                let ob = &self.obstacles[o];
                let c = &g.c[a];
                let inside_box = (0..3).all(|i| c[i] >= ob.aabb.0[i] && c[i] <= ob.aabb.1[i]);
                (&ob.shape, ob.pose, ob.is_mesh && inside_box)
            }
            Other::Floor => return g.low[a].max(0.0),
            Other::Shape(b) => (&self.robot.shapes[b].shape, g.x[b], false),
        };
        let d = crate::scene::shape_distance(&sa.shape, &g.x[a], sb, &xb);
        if mesh && d > 0.0 && sb.as_ref().contains_point(&to_pose(&xb), to_glam(&g.c[a])) {
            return -d;
        }
        d
    }

    /// Motion bound of a pair over a (sub-)interval with joint change `dq`, given the
    /// interval's `rho_bar` of both shapes.
    fn motion(rho: &PairRho, dq: &Joints) -> f64 {
        let m = |r: &[f64; DOF]| -> f64 { (0..DOF).map(|j| dq[j].abs() * r[j]).sum() };
        m(&rho.0) + rho.1.as_ref().map_or(0.0, m)
    }

    fn pair_rho(&self, g: &StateGeom, a: usize, other: Other, dq: &Joints) -> PairRho {
        (
            self.interval_rho(g, a, dq),
            match other {
                Other::Shape(b) => Some(self.interval_rho(g, b, dq)),
                _ => None,
            },
        )
    }

    fn pair_displacement(&self, ga: &StateGeom, gb: &StateGeom, a: usize, other: Other) -> f64 {
        self.pose_displacement(ga, gb, a)
            + match other {
                Other::Shape(b) => self.pose_displacement(ga, gb, b),
                _ => 0.0,
            }
    }

    fn other_name(&self, other: Other) -> String {
        match other {
            Other::Obstacle(o) => self.obstacles[o].name.clone(),
            Other::Floor => "floor".into(),
            Other::Shape(b) => self.robot.shapes[b].name.clone(),
        }
    }

    fn contact_report(
        &self,
        g: &StateGeom,
        t: f64,
        a: usize,
        other: Other,
        d: f64,
    ) -> ContactReport {
        let sa = &self.robot.shapes[a];
        let (sb, xb) = match other {
            Other::Obstacle(o) => (&self.obstacles[o].shape, self.obstacles[o].pose),
            Other::Floor => (&self.floor, Iso3::identity()),
            Other::Shape(b) => (&self.robot.shapes[b].shape, g.x[b]),
        };
        let c = parry3d_f64::query::contact(
            &to_pose(&g.x[a]),
            sa.shape.as_ref(),
            &to_pose(&xb),
            sb.as_ref(),
            0.0,
        )
        .ok()
        .flatten();
        let (depth, point, normal) = match c {
            Some(c) => (
                (-c.dist).max(0.0).max(-d),
                from_glam(c.point1),
                from_glam(c.normal1),
            ),
            None => ((-d).max(0.0), g.c[a], Vec3::z()),
        };
        ContactReport {
            t,
            link: sa.name.clone(),
            obstacle: self.other_name(other),
            depth_m: depth,
            point: [point.x, point.y, point.z],
            normal: [normal.x, normal.y, normal.z],
        }
    }

    /// Check an executed motion given as `(t, q)` samples.
    ///
    /// Each pair keeps a lower bound on its distance: the last exact distance minus the motion
    /// bounds accumulated since (and never below the bounding-sphere bound). An exact query is
    /// made only when that bound no longer certifies the next interval; the minimum clearances
    /// are then refined best-first over the states where a bound lies below them.
    pub fn check(&self, states: &[(f64, Joints)]) -> Verdict {
        let rm = &self.robot;
        let n = rm.shapes.len();
        let mut kin = KinematicsData::new(&rm.robot);
        let (mut ga, mut gb, mut gm) = (StateGeom::new(n), StateGeom::new(n), StateGeom::new(n));
        let pairs = self.pairs();
        let mut v = Verdict {
            collision: false,
            first_contact: None,
            contacts: Vec::new(),
            min_clearance_m: f64::INFINITY,
            min_clearance_at: None,
            min_floor_clearance_m: f64::INFINITY,
            min_self_clearance_m: f64::INFINITY,
            min_self_clearance_at: None,
            states: states.len(),
            exact_queries: 0,
            subdivisions: 0,
        };
        if states.is_empty() {
            return v;
        }
        // Pairs currently in contact (to report each contact interval once).
        let mut in_contact = vec![false; pairs.len()];
        // Lower bound on each pair's distance at the current state.
        let mut bound = vec![f64::NEG_INFINITY; pairs.len()];
        // Displacement bound of each pair from the previous state to this one.
        let mut moved = vec![f64::INFINITY; pairs.len()];
        // States where only a bound is known: (bound, state, pair), refined at the end.
        let mut pending: Vec<(f64, usize, usize)> = Vec::new();
        // Per pair: cumulative displacement bound from state 0 (so that the displacement
        // between states e and k is at most |cum[k] - cum[e]|), and the exact distances known.
        let mut cum = vec![vec![0.0f64; states.len()]; pairs.len()];
        let mut known: Vec<std::collections::BTreeMap<usize, f64>> =
            vec![Default::default(); pairs.len()];
        self.geom(&states[0].1, &mut kin, &mut ga);
        for k in 0..states.len() {
            let (t, q) = states[k];
            let next = states.get(k + 1);
            let dq = next.map_or(Joints::zeros(), |(_, qn)| qn - q);
            if let Some((_, qn)) = next {
                self.geom(qn, &mut kin, &mut gb);
            }
            for (p, &(a, other)) in pairs.iter().enumerate() {
                let rho = self.pair_rho(&ga, a, other, &dq);
                let m = Self::motion(&rho, &dq);
                let lb = self.lower_bound(&ga, a, other).max(bound[p] - moved[p]);
                if lb > m && lb > self.opts.tolerance {
                    bound[p] = lb;
                    pending.push((lb, k, p));
                } else {
                    let d = self.exact(&ga, a, other);
                    v.exact_queries += 1;
                    bound[p] = d;
                    known[p].insert(k, d);
                    self.record(&mut v, &ga, t, a, other, d, &mut in_contact[p]);
                }
                let Some(&(tn, qn)) = next else { continue };
                // Certify the interval [k, k+1] unless the bound does.
                if bound[p] <= m && !(bound[p] <= 0.0 && in_contact[p]) {
                    self.bisect(
                        &mut v,
                        &mut kin,
                        &mut gm,
                        (t, &q, bound[p]),
                        (tn, &qn),
                        a,
                        other,
                        &rho,
                        &mut in_contact[p],
                        0,
                    );
                }
                moved[p] = self.pair_displacement(&ga, &gb, a, other);
                cum[p][k + 1] = cum[p][k] + moved[p];
            }
            std::mem::swap(&mut ga, &mut gb);
        }
        // Best-first refinement of the minimum clearances over the bounded states: a state's
        // bound is first tightened from the nearest exact distances of the same pair (minus
        // the displacement in between); only if it still lies below the best so far is the
        // exact distance computed.
        pending.sort_by(|x, y| x.0.total_cmp(&y.0));
        let category_best = |v: &Verdict, other: Other| match other {
            Other::Obstacle(_) => v.min_clearance_m,
            Other::Floor => v.min_floor_clearance_m,
            Other::Shape(_) => v.min_self_clearance_m,
        };
        let mut quiet;
        for &(lb, k, p) in &pending {
            let (a, other) = pairs[p];
            let worst_best = pairs
                .iter()
                .map(|&(_, o)| category_best(&v, o))
                .fold(f64::NEG_INFINITY, f64::max);
            if lb >= worst_best {
                break;
            }
            let best = category_best(&v, other);
            if lb >= best {
                continue;
            }
            let before = known[p].range(..k).next_back();
            let after = known[p].range(k + 1..).next();
            let tight = [before, after]
                .into_iter()
                .flatten()
                .map(|(&e, &d)| d - (cum[p][k] - cum[p][e]).abs())
                .fold(lb, f64::max);
            if tight >= best {
                continue;
            }
            self.geom(&states[k].1, &mut kin, &mut gm);
            let d = self.exact(&gm, a, other);
            v.exact_queries += 1;
            known[p].insert(k, d);
            quiet = false;
            self.record(&mut v, &gm, states[k].0, a, other, d, &mut quiet);
        }
        v.contacts.sort_by(|x, y| x.t.total_cmp(&y.t));
        v.first_contact = v.contacts.first().cloned();
        v.collision = !v.contacts.is_empty();
        v
    }

    #[allow(clippy::too_many_arguments)]
    fn record(
        &self,
        v: &mut Verdict,
        g: &StateGeom,
        t: f64,
        a: usize,
        other: Other,
        d: f64,
        in_contact: &mut bool,
    ) {
        let at = || ClearanceAt {
            t,
            link: self.robot.shapes[a].name.clone(),
            obstacle: self.other_name(other),
        };
        let dd = d.max(0.0);
        match other {
            Other::Obstacle(_) => {
                if dd < v.min_clearance_m {
                    v.min_clearance_m = dd;
                    v.min_clearance_at = Some(at());
                }
            }
            Other::Floor => v.min_floor_clearance_m = v.min_floor_clearance_m.min(dd),
            Other::Shape(_) => {
                if dd < v.min_self_clearance_m {
                    v.min_self_clearance_m = dd;
                    v.min_self_clearance_at = Some(at());
                }
            }
        }
        if d <= 0.0 {
            if !*in_contact {
                v.contacts.push(self.contact_report(g, t, a, other, d));
            }
            *in_contact = true;
        } else {
            *in_contact = false;
        }
    }

    /// Certify or refine the interval from `a` (distance known) to `b` for one pair.
    #[allow(clippy::too_many_arguments)]
    fn bisect(
        &self,
        v: &mut Verdict,
        kin: &mut KinematicsData,
        gm: &mut StateGeom,
        a: (f64, &Joints, f64),
        b: (f64, &Joints),
        s: usize,
        other: Other,
        rho: &PairRho,
        in_contact: &mut bool,
        depth: usize,
    ) {
        let (ta, qa, da) = a;
        let (tb, qb) = b;
        let dq = qb - qa;
        let m = Self::motion(rho, &dq);
        if da > m {
            return;
        }
        let tm = 0.5 * (ta + tb);
        let qm = qa + 0.5 * dq;
        if m < self.opts.tolerance || depth > 40 {
            // Too short to split further: touching if the distance is within the tolerance.
            if da <= self.opts.tolerance && !*in_contact {
                self.geom(&qm, kin, gm);
                let d = self.exact(gm, s, other).min(0.0);
                v.subdivisions += 1;
                self.record(v, gm, tm, s, other, d, in_contact);
                *in_contact = false;
            }
            return;
        }
        self.geom(&qm, kin, gm);
        let dm = self.exact(gm, s, other);
        v.exact_queries += 1;
        v.subdivisions += 1;
        let was = *in_contact;
        self.record(v, gm, tm, s, other, dm, in_contact);
        // An interior sample in contact is reported once; the end states report theirs.
        *in_contact = was && dm <= 0.0;
        if dm <= 0.0 {
            // Look for an earlier first contact in the left half.
            self.bisect(
                v,
                kin,
                gm,
                (ta, qa, da),
                (tm, &qm),
                s,
                other,
                rho,
                in_contact,
                depth + 1,
            );
            return;
        }
        self.bisect(
            v,
            kin,
            gm,
            (ta, qa, da),
            (tm, &qm),
            s,
            other,
            rho,
            in_contact,
            depth + 1,
        );
        self.bisect(
            v,
            kin,
            gm,
            (tm, &qm, dm),
            (tb, qb),
            s,
            other,
            rho,
            in_contact,
            depth + 1,
        );
    }
}
