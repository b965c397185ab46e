//! The robot's side of the exact check ([`RobotCollisionModel`]): every link collision shape
//! ready for parry ([`LinkShape`]) with its bounding volumes and reach about each joint, the
//! self pairs worth checking (found by sampling), which shapes are solids of revolution about
//! a joint's axis ([`revolves_about`], left out of the motion bounds); and the bounding
//! volumes of a primitive: a capsule holding it, a capsule inside it, its lowest point.

use crate::convex_hull::ConvexHull;
use crate::math::{DOF, Iso3, Joints, Vec3};
use crate::robot::kinematics::forward_kinematics;
use crate::robot::model::ShapeKind;
use crate::robot::{KinematicsData, RobotModel};
use crate::scene::link_shape_to_parry;
use crate::sphere_tree::SphereTree;
use parry3d_f64::shape::SharedShape;
use rand::{RngExt, SeedableRng};
use std::sync::{Arc, OnceLock};

/// One collision shape of the robot, ready for parry.
#[derive(Clone)]
pub struct LinkShape {
    /// Link index in the model.
    pub link: usize,
    /// Readable name (`link3/forearm`).
    pub name: String,
    /// The parry shape.
    pub shape: SharedShape,
    /// A mesh's convex hull (in the frame of `shape`): distances to it bound the mesh's from
    /// below, at the cost of one GJK query instead of a walk over the triangles.
    pub hull: Option<Arc<ConvexHull>>,
    /// A mesh's covering spheres (frame of `shape`, [`CHECK_COVER_TOLERANCE`]) in a sphere
    /// tree, built when first asked for ([`LinkShape::cover`]) and shared by clones.
    cover: Arc<OnceLock<Option<SphereTree>>>,
    /// Pose of the parry shape in the link frame.
    pub x_ls: Iso3,
    /// Centre of the shape's bounding sphere in the link frame.
    pub bound_center: Vec3,
    /// Radius of the bounding sphere.
    pub bound_radius: f64,
    /// A capsule holding the shape: segment end points in the link frame, and radius.
    pub capsule: ([Vec3; 2], f64),
    /// A capsule inside the shape (link frame), for upper bounds on distances.
    pub inner: ([Vec3; 2], f64),
    /// The primitive and its pose in the link frame (URDF conventions), for the exact
    /// floor distance.
    pub kind: (ShapeKind, Iso3),
    /// `reach[j]`: bound on the distance of any point of the shape from joint `j`'s axis.
    pub reach: [f64; DOF],
    /// Number of joints that move it.
    pub joints: usize,
    /// The shape is a solid of revolution (cylinder, capsule, sphere) about the axis of the
    /// last joint that moves it: that joint turns it onto itself, so its rotation changes no
    /// distance (`Some(joints - 1)`).
    pub symmetric_about_own_joint: Option<usize>,
}

/// Tolerance of the covering spheres the exact checker bounds mesh distances with (m): the
/// union holds the mesh, so its distance bounds the mesh's from below, and a pair whose
/// spheres are farther than what a query needs is decided without the triangles.
pub const CHECK_COVER_TOLERANCE: f64 = 0.01;

impl LinkShape {
    /// The covering spheres of a mesh shape in a tree (none for primitives).
    pub fn cover(&self) -> Option<&SphereTree> {
        self.cover
            .get_or_init(|| match &self.kind.0 {
                ShapeKind::Mesh(m) => {
                    let spheres = m.cover(CHECK_COVER_TOLERANCE);
                    Some(SphereTree::new(&spheres, 0..spheres.len()))
                }
                _ => None,
            })
            .as_ref()
    }

    /// The shape as a convex support map holding it, for GJK lower bounds: a mesh's hull, a
    /// primitive itself; none for a flat mesh.
    pub fn convex(&self) -> Option<&dyn parry3d_f64::shape::SupportMap> {
        match &self.hull {
            Some(h) => Some(h.as_ref()),
            None => self.shape.as_support_map(),
        }
    }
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
    /// Build from a model, with the sampled self pairs.
    pub fn new(robot: Arc<RobotModel>) -> Self {
        let mut m = Self::shapes_only(robot);
        m.self_pairs = m.allowed_self_pairs(500);
        m
    }

    /// The shapes, no self pairs yet.
    fn shapes_only(robot: Arc<RobotModel>) -> Self {
        // Chain length from each joint's origin to each link's origin, as a bound over all
        // configurations: sum of the origin offsets along the chain.
        let mut shapes = Vec::new();
        for (li, link) in robot.links.iter().enumerate() {
            for c in &link.collision {
                let (shape, x_ls) = link_shape_to_parry(&c.kind, &c.x_ls);
                let (centre, bound_radius) = c.kind.bounding_sphere();
                let bound_center = (c.x_ls * nalgebra::Point3::from(centre)).coords;
                let capsule = bounding_capsule(&c.kind, &c.x_ls);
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
                    hull: match &c.kind {
                        ShapeKind::Mesh(m) => m.convex_hull().cloned(),
                        _ => None,
                    },
                    cover: Arc::default(),
                    x_ls,
                    bound_center,
                    bound_radius,
                    capsule,
                    inner: inner_capsule(&c.kind, &c.x_ls),
                    kind: (c.kind.clone(), c.x_ls),
                    reach,
                    joints: link.num_ancestor_joints,
                    symmetric_about_own_joint: None,
                });
            }
        }
        // Solids of revolution about their own last joint's axis (checked at q = 0: the shape
        // and that axis are rigid in the same link frame).
        let mut kin = KinematicsData::new(&robot);
        forward_kinematics(&robot, &mut kin, &Joints::zeros());
        for sh in &mut shapes {
            if let Some(j) = sh.joints.checked_sub(1)
                && revolves_about(&sh.kind.0, &(kin.x_wl[sh.link] * sh.kind.1), &kin, j)
            {
                sh.symmetric_about_own_joint = Some(j);
            }
        }
        RobotCollisionModel {
            robot,
            shapes,
            self_pairs: Vec::new(),
        }
    }

    /// The model with the self pairs of an SRDF: every pair of shapes on different links
    /// except those whose links `disabled` names (link indices; MoveIt's meaning: adjacent
    /// links are checked unless the SRDF disables them).
    pub fn with_disabled_link_pairs(robot: Arc<RobotModel>, disabled: &[(usize, usize)]) -> Self {
        let mut m = Self::shapes_only(robot);
        let off = |a: usize, b: usize| {
            disabled
                .iter()
                .any(|&(x, y)| (x, y) == (a, b) || (y, x) == (a, b))
        };
        for i in 0..m.shapes.len() {
            for j in i + 1..m.shapes.len() {
                let (a, b) = (m.shapes[i].link, m.shapes[j].link);
                if a != b && !off(a, b) {
                    m.self_pairs.push((i, j));
                }
            }
        }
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
                if in_contact(si, &xi, sj, &xj) {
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

/// Whether two shapes at world poses `xa` and `xb` touch: their bounding spheres, then their
/// hulls (meshes) or themselves (primitives) apart say no at once; else the exact test (a
/// mesh pair's walk needs no distance beyond contact).
fn in_contact(a: &LinkShape, xa: &Iso3, b: &LinkShape, xb: &Iso3) -> bool {
    // bounding spheres (centres in the link frame: x times x_ls^-1 takes them to the world)
    let centre =
        |s: &LinkShape, x: &Iso3| x * (s.x_ls.inverse() * nalgebra::Point3::from(s.bound_center));
    if (centre(a, xa) - centre(b, xb)).norm() > a.bound_radius + b.bound_radius {
        return false;
    }
    if let (Some(ha), Some(hb)) = (a.convex(), b.convex())
        && crate::convex_hull::support_distance(ha, xa, hb, xb) > 0.0
    {
        return false;
    }
    match (a.shape.as_trimesh(), b.shape.as_trimesh()) {
        (Some(ta), Some(tb)) => {
            crate::sim::exact_distance::mesh_mesh_distance(ta, xa, tb, xb, 1e-9) <= 0.0
        }
        _ => crate::scene::shape_distance(&a.shape, xa, &b.shape, xb) <= 0.0,
    }
}

/// Whether the primitive `kind` placed at `x` (world, URDF conventions: cylinders and
/// capsules along z) is a solid of revolution about the axis of joint `j` as `kin` has it.
pub(super) fn revolves_about(kind: &ShapeKind, x: &Iso3, kin: &KinematicsData, j: usize) -> bool {
    const EPS: f64 = 1e-9;
    let axis = kin.joint_axis[j];
    let off = x.translation.vector - kin.joint_origin[j];
    let centre_on_axis = off.cross(&axis).norm() <= EPS;
    match kind {
        ShapeKind::Sphere { .. } => centre_on_axis,
        ShapeKind::Cylinder { .. } | ShapeKind::Capsule { .. } => {
            centre_on_axis && (x.rotation * Vec3::z()).cross(&axis).norm() <= EPS
        }
        ShapeKind::Box { .. } | ShapeKind::Mesh(_) => false,
    }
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
        ShapeKind::Mesh(ref m) => {
            // the capsule of the mesh's bounding box
            let c = 0.5 * (m.aabb.0 + m.aabb.1);
            box_capsule(
                &(0.5 * (m.aabb.1 - m.aabb.0)),
                &(x * Iso3::translation(c.x, c.y, c.z)),
            )
        }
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
        // the lowest vertex of the convex hull (the mesh's lowest point)
        ShapeKind::Mesh(ref mesh) => {
            let height = |v: &Vec3| m[(2, 0)] * v.x + m[(2, 1)] * v.y + m[(2, 2)] * v.z;
            let lowest = match mesh.convex_hull() {
                Some(h) => {
                    let down = parry3d_f64::math::Vector::new(-m[(2, 0)], -m[(2, 1)], -m[(2, 2)]);
                    let v = h.vertices()[h.support_index(down)];
                    height(&Vec3::new(v.x, v.y, v.z))
                }
                None => mesh.hull.iter().map(height).fold(f64::INFINITY, f64::min),
            };
            c + lowest
        }
    }
}

/// A capsule (segment and radius) inside a primitive placed at `x` (URDF conventions); for a
/// mesh, a point of it (a vertex, radius 0): what upper bounds on distances need.
pub fn inner_capsule(kind: &ShapeKind, x: &Iso3) -> ([Vec3; 2], f64) {
    let at = |v: Vec3| (x * nalgebra::Point3::from(v)).coords;
    let along = |axis: Vec3, half: f64, r: f64| {
        // the axis, shortened by r at both ends, holds balls of radius r inside the solid
        let e = (half - r).max(0.0);
        ([at(-axis * e), at(axis * e)], r.min(half))
    };
    match *kind {
        ShapeKind::Cylinder { radius, length } => along(Vec3::z(), 0.5 * length, radius),
        ShapeKind::Capsule { radius, length } => (
            [
                at(Vec3::new(0.0, 0.0, -0.5 * length)),
                at(Vec3::new(0.0, 0.0, 0.5 * length)),
            ],
            radius,
        ),
        ShapeKind::Sphere { radius } => ([at(Vec3::zeros()), at(Vec3::zeros())], radius),
        ShapeKind::Box { half_extents: h } => {
            let i = h.imax();
            let r = (0..3)
                .filter(|&k| k != i)
                .map(|k| h[k])
                .fold(f64::INFINITY, f64::min);
            let mut axis = Vec3::zeros();
            axis[i] = 1.0;
            along(axis, h[i], r)
        }
        ShapeKind::Mesh(ref m) => {
            let v = m.data.vertices.first().copied().unwrap_or(m.center);
            ([at(v), at(v)], 0.0)
        }
    }
}

/// A capsule along a box's longest axis that holds it.
pub(super) fn box_capsule(h: &Vec3, x: &Iso3) -> ([Vec3; 2], f64) {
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

impl std::fmt::Debug for RobotCollisionModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "RobotCollisionModel({} shapes, {} self pairs)",
            self.shapes.len(),
            self.self_pairs.len()
        )
    }
}
