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
use crate::robot::model::LinkJoint;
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
    is_mesh: bool,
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

/// Scratch per evaluated state: world poses of the shapes.
struct StateGeom {
    x: Vec<Iso3>,
    c: Vec<Vec3>,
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
            geoms.push(ObstacleGeom {
                name: o.name.clone(),
                shape,
                pose,
                bound_center: c,
                bound_radius: r,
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
            out.c[i] = (x_wl * nalgebra::Point3::from(s.bound_center)).coords;
        }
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
    fn lower_bound(&self, g: &StateGeom, a: usize, other: Other) -> f64 {
        let sa = &self.robot.shapes[a];
        match other {
            Other::Obstacle(o) => {
                let ob = &self.obstacles[o];
                (g.c[a] - ob.bound_center).norm() - sa.bound_radius - ob.bound_radius
            }
            Other::Floor => g.c[a].z - sa.bound_radius,
            Other::Shape(b) => {
                (g.c[a] - g.c[b]).norm() - sa.bound_radius - self.robot.shapes[b].bound_radius
            }
        }
    }

    /// Exact signed-ish distance of a pair (m): > 0 apart; 0 touching or overlapping; for a
    /// link inside a mesh, minus its distance to the surface.
    fn exact(&self, g: &StateGeom, a: usize, other: Other) -> f64 {
        let sa = &self.robot.shapes[a];
        let (sb, xb, mesh) = match other {
            Other::Obstacle(o) => (
                &self.obstacles[o].shape,
                self.obstacles[o].pose,
                self.obstacles[o].is_mesh,
            ),
            Other::Floor => (&self.floor, Iso3::identity(), false),
            Other::Shape(b) => (&self.robot.shapes[b].shape, g.x[b], false),
        };
        let d = crate::scene::shape_distance(&sa.shape, &g.x[a], sb, &xb);
        if mesh && d > 0.0 && sb.as_ref().contains_point(&to_pose(&xb), to_glam(&g.c[a])) {
            return -d;
        }
        d
    }

    fn motion(&self, a: usize, other: Other, dq: &Joints) -> f64 {
        let m = self.robot.motion_bound(a, dq);
        match other {
            Other::Shape(b) => m + self.robot.motion_bound(b, dq),
            _ => m,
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
    pub fn check(&self, states: &[(f64, Joints)]) -> Verdict {
        let rm = &self.robot;
        let n = rm.shapes.len();
        let mut kin = KinematicsData::new(&rm.robot);
        let mut ga = StateGeom {
            x: vec![Iso3::identity(); n],
            c: vec![Vec3::zeros(); n],
        };
        let mut gb = StateGeom {
            x: vec![Iso3::identity(); n],
            c: vec![Vec3::zeros(); n],
        };
        let mut gm = StateGeom {
            x: vec![Iso3::identity(); n],
            c: vec![Vec3::zeros(); n],
        };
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
        // Pairs currently in contact (to report each contact interval once).
        let mut in_contact = vec![false; pairs.len()];
        // Distance of each pair at the current state (lower bound if culled).
        let mut dist = vec![f64::INFINITY; pairs.len()];
        if states.is_empty() {
            return v;
        }
        self.geom(&states[0].1, &mut kin, &mut ga);
        for k in 0..states.len() {
            let (t, q) = states[k];
            let next = states.get(k + 1);
            let dq = next.map_or(Joints::zeros(), |(_, qn)| qn - q);
            // Distances at state k.
            for (p, &(a, other)) in pairs.iter().enumerate() {
                let lb = self.lower_bound(&ga, a, other);
                let best = match other {
                    Other::Obstacle(_) => v.min_clearance_m,
                    Other::Floor => v.min_floor_clearance_m,
                    Other::Shape(_) => v.min_self_clearance_m,
                };
                let m = self.motion(a, other, &dq);
                if lb > m && lb > best {
                    dist[p] = lb;
                    continue;
                }
                let d = self.exact(&ga, a, other);
                v.exact_queries += 1;
                dist[p] = d;
                self.record(&mut v, &ga, t, a, other, d, &mut in_contact[p]);
            }
            let Some(&(tn, qn)) = next else { break };
            self.geom(&qn, &mut kin, &mut gb);
            // Certify the interval [k, k+1] for every pair that the end-point bound does not clear.
            for (p, &(a, other)) in pairs.iter().enumerate() {
                let m = self.motion(a, other, &dq);
                if dist[p] > m {
                    continue;
                }
                if dist[p] <= 0.0 && in_contact[p] {
                    continue; // already in contact at k; the interval is being reported
                }
                self.bisect(
                    &mut v,
                    &mut kin,
                    &mut gm,
                    (t, &q, dist[p]),
                    (tn, &qn),
                    a,
                    other,
                    &mut in_contact[p],
                    0,
                );
            }
            std::mem::swap(&mut ga, &mut gb);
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
        in_contact: &mut bool,
        depth: usize,
    ) {
        let (ta, qa, da) = a;
        let (tb, qb) = b;
        let dq = qb - qa;
        let m = self.motion(s, other, &dq);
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
            in_contact,
            depth + 1,
        );
    }
}
