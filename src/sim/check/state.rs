//! One configuration: the shapes' world geometry there ([`StateGeom`], by forward
//! kinematics), the bounds on a pair's distance (bounding spheres and capsules from below,
//! inner capsules from above) and its exact distance (closed forms, meshes, the inside of a
//! closed mesh), and the exact clearances of the whole arm ([`ExactChecker::check_state`]).

use super::checker::{ExactChecker, Other, Pair};
use super::collision_model::lowest_z;
use super::refine::Pending;
use crate::math::{DOF, Iso3, Joints, Vec3, to_glam};
use crate::robot::KinematicsData;
use crate::robot::kinematics::{forward_kinematics, forward_kinematics_upto};
use crate::robot::model::ShapeKind;
use crate::sim::exact_distance::{
    AxisCylinder, Solid, cylinder_box_distance, cylinder_pair_distance, inside_closed_mesh,
    mesh_distance, mesh_mesh_distance, segment_segment_distance,
};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Distance between two segments (m).
fn segment_distance(a: &[Vec3; 2], b: &[Vec3; 2]) -> f64 {
    segment_segment_distance(&a.map(|p| to_glam(&p)), &b.map(|p| to_glam(&p)))
}

/// The smallest mesh bound [`ExactChecker::free_distance`] trusts without the triangles (m):
/// below it the exact distance is cheaper than the bisection a tiny bound would need.
const FREE_BOUND_FLOOR: f64 = 1e-3;

thread_local! {
    /// The placed nodes of [`ExactChecker::cover_clears`]'s sphere-tree queries (reused).
    static PLACED: std::cell::RefCell<crate::sphere_tree::PlacedNodes> =
        std::cell::RefCell::default();
}

/// Scratch per evaluated state: world poses of the shapes.
#[derive(Clone)]
pub(super) struct StateGeom {
    /// World pose of each shape.
    pub(super) x: Vec<Iso3>,
    /// World centre of each shape's bounding sphere.
    pub(super) c: Vec<Vec3>,
    /// Distance of each shape's bounding sphere from each joint axis (plus its radius).
    pub(super) rho: Vec<[f64; DOF]>,
    /// World end points of each shape's bounding capsule.
    pub(super) seg: Vec<[Vec3; 2]>,
    /// World end points of each shape's inner capsule.
    pub(super) inner: Vec<[Vec3; 2]>,
    /// Lowest world z of each shape (exact).
    pub(super) low: Vec<f64>,
}

impl StateGeom {
    pub(super) fn new(n: usize) -> Self {
        StateGeom {
            x: vec![Iso3::identity(); n],
            c: vec![Vec3::zeros(); n],
            rho: vec![[0.0; DOF]; n],
            seg: vec![[Vec3::zeros(); 2]; n],
            inner: vec![[Vec3::zeros(); 2]; n],
            low: vec![0.0; n],
        }
    }
}

/// Reusable buffers of [`ExactChecker::check_state`].
#[derive(Clone)]
pub struct CheckScratch {
    kin: KinematicsData,
    g: StateGeom,
    order: Vec<(f64, usize)>,
    /// [`ExactChecker::clearance_within`]'s pairs, nearest-looking first (its bounds, pair).
    heap: BinaryHeap<Reverse<Pending>>,
}

/// The clearances of one configuration ([`ExactChecker::check_state`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateClearance {
    /// Any contact (obstacle, floor, self).
    pub collision: bool,
    /// Smallest distance to the obstacles (m; 0 in contact; infinity without obstacles).
    pub min_clearance_m: f64,
    /// Smallest distance of the moving links to the floor (m).
    pub min_floor_clearance_m: f64,
    /// Smallest distance between checked link pairs (m).
    pub min_self_clearance_m: f64,
    /// Exact distance queries made.
    pub exact_queries: usize,
}

impl std::fmt::Debug for CheckScratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CheckScratch")
    }
}

impl CheckScratch {
    /// The kinematics of the configuration last checked.
    pub fn kinematics(&self) -> &KinematicsData {
        &self.kin
    }
}

impl ExactChecker {
    /// World poses of every shape at `q`, with their lowest points and axis distances.
    pub(super) fn geom(&self, q: &Joints, kin: &mut KinematicsData, out: &mut StateGeom) {
        self.all_shapes_geom(q, kin, out, true, true);
    }

    /// [`Self::geom`] as one state's own queries read it: the lowest points only when the
    /// floor is checked, not the axis distances (which only feed the motion bounds).
    fn state_geom(&self, q: &Joints, kin: &mut KinematicsData, out: &mut StateGeom) {
        self.all_shapes_geom(q, kin, out, self.opts.floor, false);
    }

    /// Every shape's [`Self::shape_geom`] at `q`.
    fn all_shapes_geom(
        &self,
        q: &Joints,
        kin: &mut KinematicsData,
        out: &mut StateGeom,
        low: bool,
        rho: bool,
    ) {
        forward_kinematics(&self.robot.robot, kin, q);
        for i in 0..self.robot.shapes.len() {
            self.shape_geom(kin, out, i, low, rho);
        }
    }

    /// World poses at `q` of the shapes of one pair only (what the pair's queries read: not
    /// the axis distances `rho`, which only the samples' geometry feeds to the motion bounds,
    /// nor the lowest point but for the floor).
    pub(super) fn pair_geom(
        &self,
        q: &Joints,
        kin: &mut KinematicsData,
        out: &mut StateGeom,
        p: &Pair,
    ) {
        let shapes = &self.robot.shapes;
        let last = match p.other {
            Other::Shape(b) => shapes[p.a].link.max(shapes[b].link),
            _ => shapes[p.a].link,
        };
        forward_kinematics_upto(&self.robot.robot, kin, q, last);
        self.shape_geom(kin, out, p.a, p.other == Other::Floor, false);
        if let Other::Shape(b) = p.other {
            self.shape_geom(kin, out, b, false, false);
        }
    }

    /// Shape `i`'s world geometry from `kin` into `out`; with `low`, also its lowest point,
    /// with `rho` its distances from the joint axes (else those entries are left as they were).
    fn shape_geom(
        &self,
        kin: &KinematicsData,
        out: &mut StateGeom,
        i: usize,
        low: bool,
        rho: bool,
    ) {
        let s = &self.robot.shapes[i];
        let x_wl = &kin.x_wl[s.link];
        out.x[i] = x_wl * s.x_ls;
        let c = (x_wl * nalgebra::Point3::from(s.bound_center)).coords;
        out.c[i] = c;
        let (ends, _) = &s.capsule;
        out.seg[i] = [
            (x_wl * nalgebra::Point3::from(ends[0])).coords,
            (x_wl * nalgebra::Point3::from(ends[1])).coords,
        ];
        let (ends, _) = &s.inner;
        out.inner[i] = [
            (x_wl * nalgebra::Point3::from(ends[0])).coords,
            (x_wl * nalgebra::Point3::from(ends[1])).coords,
        ];
        if low {
            out.low[i] = lowest_z(&s.kind.0, &(x_wl * s.kind.1));
        }
        if rho {
            for j in 0..s.joints {
                out.rho[i][j] =
                    kin.joint_axis[j].cross(&(c - kin.joint_origin[j])).norm() + s.bound_radius;
            }
        }
    }

    /// Lower bound on the distance of a pair from bounding spheres alone (the floor's: exact).
    fn sphere_bound(&self, g: &StateGeom, a: usize, other: Other) -> f64 {
        let ra = self.robot.shapes[a].bound_radius;
        match other {
            Other::Obstacle(o) => {
                let ob = &self.obstacles[o];
                (g.c[a] - ob.bound_center).norm() - ra - ob.bound_radius
            }
            Other::Floor => g.low[a],
            Other::Shape(b) => (g.c[a] - g.c[b]).norm() - ra - self.robot.shapes[b].bound_radius,
        }
    }

    /// Lower bound on the distance of a pair: bounding spheres first (cheapest), then, when
    /// those are close, bounding capsules (segment distances; tight for the cylinder links).
    /// Floor: exact support.
    pub(super) fn lower_bound(&self, g: &StateGeom, a: usize, other: Other) -> f64 {
        self.capsule_bound(g, a, other, self.sphere_bound(g, a, other))
    }

    /// [`Self::lower_bound`] given the pair's [`Self::sphere_bound`] `sphere`.
    fn capsule_bound(&self, g: &StateGeom, a: usize, other: Other, sphere: f64) -> f64 {
        if sphere > 0.5 {
            return sphere;
        }
        let ra = self.robot.shapes[a].capsule.1;
        match other {
            Other::Obstacle(o) => {
                let ob = &self.obstacles[o];
                sphere.max(segment_distance(&g.seg[a], &ob.capsule.0) - ra - ob.capsule.1)
            }
            Other::Floor => sphere,
            Other::Shape(b) => sphere
                .max(segment_distance(&g.seg[a], &g.seg[b]) - ra - self.robot.shapes[b].capsule.1),
        }
    }

    /// Lower bound on the distance of a pair with a mesh (m): the larger of its hulls' bound
    /// ([`Self::hull_bound`]) and, when that is below `above`, its covering spheres'
    /// ([`Self::cover_bound`]); minus infinity for a pair without a mesh.
    pub(super) fn mesh_bound(&self, g: &StateGeom, a: usize, other: Other, above: f64) -> f64 {
        let hull = self.hull_bound(g, a, other);
        if hull >= above {
            return hull;
        }
        hull.max(self.cover_bound(g, a, other, above))
    }

    /// Lower bound on a pair's distance from the covering spheres of its meshes
    /// ([`LinkShape::cover`]): the smallest distance of a mesh link's sphere to the other
    /// side (its spheres, for a mesh link; else the shape itself), or `above` when none is
    /// nearer (the union of a cover holds its mesh, so the mesh is at least as far). Minus
    /// infinity when no side has a cover (a mesh obstacle is not covered here).
    ///
    /// [`LinkShape::cover`]: super::LinkShape::cover
    fn cover_bound(&self, g: &StateGeom, a: usize, other: Other, above: f64) -> f64 {
        fn point_distance<'s>(
            shape: &'s parry3d_f64::shape::SharedShape,
            x: &Iso3,
        ) -> impl Fn(&Vec3) -> f64 + 's {
            let pose = crate::math::to_pose(x);
            move |p: &Vec3| shape.distance_to_point(&pose, to_glam(p), true)
        }
        let sa = &self.robot.shapes[a];
        let found = match other {
            Other::Floor => return f64::NEG_INFINITY,
            Other::Obstacle(o) => {
                let ob = &self.obstacles[o];
                match sa.cover() {
                    Some(tree) if !ob.is_mesh => tree
                        .min_distance(&g.x[a], &point_distance(&ob.shape, &ob.pose), above)
                        .map(|(_, d)| d),
                    _ => return f64::NEG_INFINITY,
                }
            }
            Other::Shape(b) => {
                let sb = &self.robot.shapes[b];
                match (sa.cover(), sb.cover()) {
                    (Some(ta), Some(tb)) => PLACED.with_borrow_mut(|scratch| {
                        ta.closest_pair(&(g.x[b].inverse() * g.x[a]), tb, above, scratch)
                            .map(|(_, _, d)| d)
                    }),
                    (Some(ta), None) => ta
                        .min_distance(&g.x[a], &point_distance(&sb.shape, &g.x[b]), above)
                        .map(|(_, d)| d),
                    (None, Some(tb)) => tb
                        .min_distance(&g.x[b], &point_distance(&sa.shape, &g.x[a]), above)
                        .map(|(_, d)| d),
                    (None, None) => return f64::NEG_INFINITY,
                }
            }
        };
        found.unwrap_or(above)
    }

    /// A lower bound on a pair's distance that is positive only when the pair is apart and
    /// exact when it is not (m): what certifying a motion free of contact needs. For a pair
    /// with a mesh, the larger of its hull and cover bounds when that exceeds
    /// [`FREE_BOUND_FLOOR`] or reaches `below` (no triangle walk); else, and for every other
    /// pair, [`Self::exact_below`].
    pub(super) fn free_distance(&self, g: &StateGeom, a: usize, other: Other, below: f64) -> f64 {
        let sa = &self.robot.shapes[a];
        let mesh_pair = sa.hull.is_some()
            || sa.cover().is_some()
            || match other {
                Other::Obstacle(o) => self.obstacles[o].hull.is_some(),
                Other::Shape(b) => self.robot.shapes[b].hull.is_some(),
                Other::Floor => false,
            };
        if mesh_pair {
            let lb = self.mesh_bound(g, a, other, below);
            if lb >= below || lb > FREE_BOUND_FLOOR {
                return lb;
            }
        }
        self.exact_below(g, a, other, below)
    }

    /// Lower bound on the distance of a pair with a mesh on either side: the distance
    /// between the convex hulls standing for the meshes (one GJK query; a hull holds its
    /// mesh). Minus infinity for pairs without a mesh (their exact distances are closed forms
    /// or GJK already), for the floor, and for a flat mesh (no hull).
    fn hull_bound(&self, g: &StateGeom, a: usize, other: Other) -> f64 {
        let sa = &self.robot.shapes[a];
        let (convex_b, has_hull_b, xb) = match other {
            Other::Obstacle(o) => {
                let ob = &self.obstacles[o];
                (ob.convex(), ob.hull.is_some(), &ob.pose)
            }
            Other::Floor => return f64::NEG_INFINITY,
            Other::Shape(b) => {
                let s = &self.robot.shapes[b];
                (s.convex(), s.hull.is_some(), &g.x[b])
            }
        };
        if sa.hull.is_none() && !has_hull_b {
            return f64::NEG_INFINITY;
        }
        match (sa.convex(), convex_b) {
            (Some(ha), Some(hb)) => crate::convex_hull::support_distance(ha, &g.x[a], hb, xb),
            _ => f64::NEG_INFINITY,
        }
    }

    /// Upper bound on the distance of a pair (m; >= 0): the distance of capsules inside the
    /// shapes (infinite against a mesh). The floor's is exact.
    pub(super) fn upper_bound(&self, g: &StateGeom, a: usize, other: Other) -> f64 {
        let ra = self.robot.shapes[a].inner.1;
        let d = match other {
            Other::Obstacle(o) => match &self.obstacles[o].inner {
                Some((seg, r)) => segment_distance(&g.inner[a], seg) - ra - r,
                None => f64::INFINITY,
            },
            Other::Floor => g.low[a],
            Other::Shape(b) => {
                segment_distance(&g.inner[a], &g.inner[b]) - ra - self.robot.shapes[b].inner.1
            }
        };
        d.max(0.0)
    }

    /// Exact signed-ish distance of a pair (m): > 0 apart; 0 touching or overlapping; for a
    /// link inside a mesh, minus its distance to the surface.
    pub(super) fn exact(&self, g: &StateGeom, a: usize, other: Other) -> f64 {
        self.exact_below(g, a, other, f64::INFINITY)
    }

    /// Shape `i` at `g` as an [`AxisCylinder`] (world frame), if it is a cylinder.
    fn cylinder(&self, g: &StateGeom, i: usize) -> Option<AxisCylinder> {
        let s = &self.robot.shapes[i];
        match Solid::of(&s.kind.0) {
            Solid::Cylinder => AxisCylinder::new(&g.seg[i].map(|p| to_glam(&p)), s.capsule.1),
            _ => None,
        }
    }

    /// [`Self::exact`], except that a mesh pair no nearer than `below` may get a lower bound
    /// on its distance of at least `below` instead (cheap culling; never for a link inside):
    /// its hulls' bound (with its covering's, [`Self::mesh_bound`], above
    /// [`FREE_BOUND_FLOOR`]) when that reaches `below`, else what the walk of its triangles
    /// leaves.
    pub(super) fn exact_below(&self, g: &StateGeom, a: usize, other: Other, below: f64) -> f64 {
        self.exact_below_from(g, a, other, below, true)
    }

    /// [`Self::exact_below`] for the callers that discard whatever it gives at or above
    /// `below` (a state's clearances; at a `below` of 0 a contact is known already): a
    /// cylinder, capsule or ball link goes straight to its walk of a mesh obstacle's
    /// triangles, whose tree prunes what lies beyond `below` with closed-form bounds for less
    /// than the hulls' GJK query costs. Below `below` the value is the same (the hulls'
    /// bound, a lower bound, is then below it too).
    fn exact_within(&self, g: &StateGeom, a: usize, other: Other, below: f64) -> f64 {
        let solid = matches!(
            Solid::of(&self.robot.shapes[a].kind.0),
            Solid::Cylinder | Solid::Rounded
        );
        let hulls = !(solid && matches!(other, Other::Obstacle(_)));
        self.exact_below_from(g, a, other, below, hulls)
    }

    /// [`Self::exact_below`], the mesh pair's hull bound tried first only with `hulls`.
    fn exact_below_from(
        &self,
        g: &StateGeom,
        a: usize,
        other: Other,
        below: f64,
        hulls: bool,
    ) -> f64 {
        let sa = &self.robot.shapes[a];
        let (sb, xb, may_be_inside) = match other {
            Other::Obstacle(o) => {
                let ob = &self.obstacles[o];
                let c = &g.c[a];
                let inside_box = (0..3).all(|i| c[i] >= ob.aabb.0[i] && c[i] <= ob.aabb.1[i]);
                (&ob.shape, ob.pose, ob.is_mesh && inside_box)
            }
            Other::Floor => return g.low[a].max(0.0),
            Other::Shape(b) => (&self.robot.shapes[b].shape, g.x[b], false),
        };
        let mesh_pair = matches!(sa.kind.0, ShapeKind::Mesh(_)) || sb.as_trimesh().is_some();
        if hulls && mesh_pair && below.is_finite() && !may_be_inside {
            // the hulls first: far enough apart, the triangles need no walk; for a contact
            // test (a cutoff below FREE_BOUND_FLOOR) the hulls only, the walk pruning all but
            // the touching parts at once
            let bound = if below <= FREE_BOUND_FLOOR {
                self.hull_bound(g, a, other)
            } else {
                self.mesh_bound(g, a, other, below)
            };
            if bound >= below {
                return bound;
            }
        }
        if let ShapeKind::Mesh(m) = &sa.kind.0 {
            return self.mesh_link_distance(g, a, m, other, sb, &xb, may_be_inside, below);
        }
        let Some(tri) = sb.as_trimesh() else {
            // closed forms for a cylinder against a ball, a box and another cylinder's side
            if let Some(ca) = self.cylinder(g, a) {
                match other {
                    Other::Obstacle(_) if sb.as_ball().is_some() => {
                        let r = sb.as_ball().map_or(0.0, |b| b.radius);
                        let c = to_glam(&xb.translation.vector);
                        return (ca.distance_and_gradient(c).0 - r).max(0.0);
                    }
                    Other::Obstacle(_) if sb.as_cuboid().is_some() => {
                        let half = sb
                            .as_cuboid()
                            .map_or(Default::default(), |b| b.half_extents);
                        let inv = xb.inverse();
                        let seg =
                            g.seg[a].map(|p| to_glam(&(inv * nalgebra::Point3::from(p)).coords));
                        if let Some(local) = AxisCylinder::new(&seg, ca.r) {
                            return cylinder_box_distance(&local, half);
                        }
                    }
                    Other::Obstacle(o) if sb.as_cylinder().is_some() => {
                        // its bounding capsule is its axis and radius
                        let (axis, r) = &self.obstacles[o].capsule;
                        if let Some(d) = AxisCylinder::new(&axis.map(|p| to_glam(&p)), *r)
                            .and_then(|cb| cylinder_pair_distance(&ca, &cb))
                        {
                            return d;
                        }
                    }
                    Other::Shape(b) => {
                        if let Some(d) = self
                            .cylinder(g, b)
                            .and_then(|cb| cylinder_pair_distance(&ca, &cb))
                        {
                            return d;
                        }
                    }
                    _ => {}
                }
            }
            return crate::scene::shape_distance(&sa.shape, &g.x[a], sb, &xb);
        };
        let distance = |below| {
            mesh_distance(
                tri,
                &xb,
                sa.shape.as_ref(),
                Solid::of(&sa.kind.0),
                &g.x[a],
                &g.seg[a],
                sa.capsule.1,
                below,
            )
        };
        let d = distance(below);
        // Clear of the surface: wholly outside or wholly inside, as its centre is.
        if may_be_inside
            && d > 0.0
            && inside_closed_mesh(
                tri,
                to_glam(&(xb.inverse() * nalgebra::Point3::from(g.c[a])).coords),
            )
        {
            return -(if d < below {
                d
            } else {
                distance(f64::INFINITY)
            });
        }
        d
    }

    /// [`Self::exact`] for a mesh link `a` (its mesh `m`) against `sb` at `xb`: against a
    /// mesh [`crate::sim::exact_distance::mesh_mesh_distance`], else parry's distance between
    /// the triangles and the other shape (a BVH walk); then the inside tests that a surface
    /// distance cannot make: the link inside a closed obstacle mesh
    /// (`may_be_inside`: its centre is in the obstacle's bounds), or an obstacle inside the
    /// link's closed mesh. Self pairs have no inside test (a link cannot reach the inside of
    /// another without crossing its surface first, which the continuous check sees).
    #[allow(clippy::too_many_arguments)]
    fn mesh_link_distance(
        &self,
        g: &StateGeom,
        a: usize,
        m: &crate::robot::link_mesh::LinkMesh,
        other: Other,
        sb: &parry3d_f64::shape::SharedShape,
        xb: &Iso3,
        may_be_inside: bool,
        below: f64,
    ) -> f64 {
        let sa = &self.robot.shapes[a];
        let box_surface = match other {
            Other::Obstacle(o) => self.obstacles[o].box_surface.as_ref(),
            _ => None,
        };
        // the other side as a solid with a closed-form triangle distance (a cylinder by its
        // axis and radius, a ball or capsule by its segment): the link's triangles walked
        // against it ([`mesh_distance`]), not parry's GJK per triangle
        let solid = match other {
            Other::Obstacle(o) if sb.as_cylinder().is_some() => {
                Some((Solid::Cylinder, self.obstacles[o].capsule))
            }
            Other::Obstacle(o) if sb.as_ball().is_some() => {
                Some((Solid::Rounded, self.obstacles[o].capsule))
            }
            Other::Shape(b) => match Solid::of(&self.robot.shapes[b].kind.0) {
                Solid::Other => None,
                solid => Some((solid, (g.seg[b], self.robot.shapes[b].capsule.1))),
            },
            _ => None,
        };
        let d = match (sa.shape.as_trimesh(), sb.as_trimesh(), box_surface, solid) {
            (Some(ta), Some(tb), _, _) => mesh_mesh_distance(ta, &g.x[a], tb, xb, below),
            (Some(ta), None, None, Some((kind, (seg, r)))) => {
                mesh_distance(ta, &g.x[a], sb.as_ref(), kind, xb, &seg, r, below)
            }
            (Some(ta), None, Some((surface, half)), _) => {
                let d = mesh_mesh_distance(ta, &g.x[a], surface, xb, below);
                // clear of the box's surface: inside it (as a vertex of the link is), or out
                let inside = m.data.vertices.first().is_some_and(|v| {
                    let p = xb.inverse() * (g.x[a] * nalgebra::Point3::from(*v));
                    (0..3).all(|i| p[i].abs() <= half[i])
                });
                if d > 0.0 && inside {
                    return 0.0;
                }
                d
            }
            _ => crate::scene::shape_distance(&sa.shape, &g.x[a], sb, xb),
        };
        let Other::Obstacle(o) = other else {
            return d;
        };
        if d <= 0.0 {
            return d;
        }
        let local =
            |x: &Iso3, p: &Vec3| to_glam(&(x.inverse() * nalgebra::Point3::from(*p)).coords);
        // the link inside a closed obstacle mesh: one of its vertices is
        if may_be_inside && let (Some(tri), Some(v)) = (sb.as_trimesh(), m.data.vertices.first()) {
            let v_world = (g.x[a] * nalgebra::Point3::from(*v)).coords;
            if inside_closed_mesh(tri, local(xb, &v_world)) {
                return -d;
            }
        }
        // an obstacle inside the link's closed mesh: its centre is (for a mesh, a vertex)
        let ob = &self.obstacles[o];
        if m.closed && ob.bound_radius <= m.radius {
            let point = match sb.as_trimesh() {
                Some(t) => t
                    .vertices()
                    .first()
                    .map(|v| (xb * nalgebra::Point3::new(v.x, v.y, v.z)).coords),
                None => Some(xb.translation.vector),
            };
            if let (Some(p), Some(tri)) = (point, sa.shape.as_trimesh())
                && inside_closed_mesh(tri, local(&g.x[a], &p))
            {
                return -d;
            }
        }
        d
    }

    /// Buffers for [`Self::check_state`].
    pub fn scratch(&self) -> CheckScratch {
        CheckScratch {
            kin: KinematicsData::new(&self.robot.robot),
            g: StateGeom::new(self.robot.shapes.len()),
            order: Vec::with_capacity(self.pairs.len()),
            heap: BinaryHeap::with_capacity(self.pairs.len()),
        }
    }

    /// The exact clearances of one configuration `q`: every pair (link-obstacle, link-floor,
    /// link-link) whose bounding-volume bound does not already exceed the smallest distance
    /// of its kind is queried exactly (nearest-looking first), so the minima are exact. No
    /// allocation.
    pub fn check_state(&self, q: &Joints, scratch: &mut CheckScratch) -> StateClearance {
        let CheckScratch { kin, g, order, .. } = scratch;
        self.ordered_pairs(q, kin, g, order);
        let mut c = StateClearance {
            collision: false,
            min_clearance_m: f64::INFINITY,
            min_floor_clearance_m: f64::INFINITY,
            min_self_clearance_m: f64::INFINITY,
            exact_queries: 0,
        };
        for &(lb, i) in order.iter() {
            let p = &self.pairs[i];
            let best = match p.other {
                Other::Obstacle(_) => &mut c.min_clearance_m,
                Other::Floor => &mut c.min_floor_clearance_m,
                Other::Shape(_) => &mut c.min_self_clearance_m,
            };
            let culled = |lb: f64| lb > 0.0 && lb >= *best;
            if culled(lb)
                || matches!(p.other, Other::Shape(_))
                    && culled(self.capsule_bound(g, p.a, p.other, lb))
            {
                continue;
            }
            let d = self.exact_within(g, p.a, p.other, *best);
            c.exact_queries += 1;
            *best = best.min(d.max(0.0));
            c.collision |= d <= 0.0;
        }
        c
    }

    /// Whether `q` is in contact (obstacle, floor or self): exactly the verdict of a
    /// one-sample [`Self::check`] (a pair counts as clear when its bounding volumes, or a
    /// mesh's hulls and covering, hold it farther than the tolerance; else by its exact
    /// distance), without the clearances: it stops at the first contact. What a study needs to
    /// reject a start or goal. No allocation.
    pub fn state_in_contact(&self, q: &Joints, scratch: &mut CheckScratch) -> bool {
        let CheckScratch { kin, g, .. } = scratch;
        self.state_geom(q, kin, g);
        let tol = self.opts.tolerance;
        // (the check's clear bound: above the motion bound, 0 at one sample, and the tolerance)
        let clear = tol.max(0.0);
        self.pairs.iter().any(|p| {
            // (the floor's bound is its exact distance, which the check takes as such)
            if p.other != Other::Floor {
                let lb = self.lower_bound(g, p.a, p.other);
                if lb > clear || lb.max(self.mesh_bound(g, p.a, p.other, tol)) > clear {
                    return false;
                }
            }
            self.exact(g, p.a, p.other) <= 0.0
        })
    }

    /// The world geometry at `q`, and the pairs in `order` nearest-looking first (by their
    /// lower bounds; the many self pairs by their spheres, their capsules measured only for
    /// those the spheres do not cull), so that best distances drop early and cull more.
    fn ordered_pairs(
        &self,
        q: &Joints,
        kin: &mut KinematicsData,
        g: &mut StateGeom,
        order: &mut Vec<(f64, usize)>,
    ) {
        self.state_geom(q, kin, g);
        order.clear();
        order.extend(
            self.pairs
                .iter()
                .enumerate()
                .map(|(i, p)| (self.order_bound(g, p), i)),
        );
        order.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
    }

    /// The bound a pair is ordered by in one state's queries: its lower bound; a self pair's
    /// by its spheres alone (its capsules measured only where the spheres do not cull).
    fn order_bound(&self, g: &StateGeom, p: &Pair) -> f64 {
        match p.other {
            Other::Shape(_) => self.sphere_bound(g, p.a, p.other),
            _ => self.lower_bound(g, p.a, p.other),
        }
    }

    /// The clearance of `q` over every pair (obstacles, floor, self), or `cutoff` when it is
    /// at least that (m; just below zero in contact): what a validity check needs, without
    /// the exact minima of [`Self::check_state`]. A self pair counts as `self_credit`
    /// (m, not negative) farther apart than it is: a validity margin that does not apply to
    /// the arm's own links (a contact still counts). Pairs whose bound reaches `cutoff` are not
    /// measured; meshes prune what lies beyond it.
    pub fn clearance_within(
        &self,
        q: &Joints,
        scratch: &mut CheckScratch,
        cutoff: f64,
        self_credit: f64,
    ) -> f64 {
        let CheckScratch { kin, g, heap, .. } = scratch;
        self.state_geom(q, kin, g);
        // nearest-looking first, from a heap: the loop mostly stops after a few pairs, before
        // a sort of them all would have ended
        heap.clear();
        heap.extend(
            self.pairs
                .iter()
                .enumerate()
                .map(|(i, p)| Reverse(Pending(self.order_bound(g, p), 0, i))),
        );
        let mut best = cutoff;
        // (a distance that must be known: contact, whatever the credit)
        const CONTACT: f64 = 1e-9;
        while let Some(Reverse(Pending(lb, _, i))) = heap.pop() {
            let p = &self.pairs[i];
            let credit = if matches!(p.other, Other::Shape(_)) {
                self_credit
            } else {
                0.0
            };
            if lb > 0.0 && lb >= best {
                break; // every later bound is at least as large
            }
            if lb > 0.0 && lb + credit >= best {
                continue;
            }
            if credit > 0.0 || matches!(p.other, Other::Shape(_)) {
                let cb = self.capsule_bound(g, p.a, p.other, lb);
                if cb > 0.0 && cb + credit >= best {
                    continue;
                }
            }
            let d = self.exact_within(g, p.a, p.other, (best - credit).max(CONTACT));
            if d <= 0.0 {
                return -f64::MIN_POSITIVE;
            }
            best = best.min(d + credit);
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Obstacle, ObstacleShape};
    use crate::sim::check::CheckOptions;
    use crate::sim::check::tests::{model, random_q};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use std::sync::Arc;

    /// The inner capsules lie inside their shapes: their distance is never below the exact
    /// one (else the refinement could drop the true minimum).
    #[test]
    fn inner_capsules_bound_distances_from_above() {
        let rm = model();
        let ball = Obstacle {
            name: "ball".into(),
            shape: ObstacleShape::Ball {
                center: Vec3::new(0.3, -0.2, 0.3),
                radius: 0.05,
            },
            envelope: vec![],
            cover: vec![],
            exact: false,
        };
        let ck = ExactChecker::new(rm.clone(), &[ball], CheckOptions::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut kin = KinematicsData::new(&rm.robot);
        let mut g = StateGeom::new(rm.shapes.len());
        let mut tight = 0;
        for _ in 0..300 {
            let q = random_q(&mut rng, &rm.robot);
            ck.geom(&q, &mut kin, &mut g);
            for p in &ck.pairs {
                let d = ck.exact(&g, p.a, p.other).max(0.0);
                let ub = ck.upper_bound(&g, p.a, p.other);
                let lb = ck.lower_bound(&g, p.a, p.other);
                assert!(ub >= d - 1e-7, "{}: ub {ub} < d {d}", rm.shapes[p.a].name);
                assert!(lb <= d + 1e-7, "{}: lb {lb} > d {d}", rm.shapes[p.a].name);
                if ub - d < 1e-3 && d > 0.0 {
                    tight += 1;
                }
            }
        }
        assert!(tight > 100, "the upper bounds are often tight ({tight})");
    }

    /// For a mesh robot (`assets/rocr6-mesh.urdf`) against a box and a ball: the exact
    /// distance is parry's, the hull and cover bounds never exceed it, `free_distance` is a
    /// lower bound and exact wherever it says contact, and `exact_below` is exact below its
    /// cutoff.
    #[test]
    fn mesh_bounds_never_exceed_the_exact_distance() {
        let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/rocr6-mesh.urdf");
        let rm = Arc::new(super::super::RobotCollisionModel::new(Arc::new(
            crate::robot::urdf::load(&urdf).unwrap(),
        )));
        let obstacles = [
            Obstacle {
                name: "board".into(),
                shape: ObstacleShape::Cuboid {
                    pose: Iso3::new(Vec3::new(0.35, 0.0, 0.3), Vec3::new(0.2, 0.3, 0.1)),
                    half_extents: Vec3::new(0.15, 0.2, 0.02),
                },
                envelope: vec![],
                cover: vec![],
                exact: false,
            },
            Obstacle {
                name: "ball".into(),
                shape: ObstacleShape::Ball {
                    center: Vec3::new(-0.2, 0.3, 0.35),
                    radius: 0.06,
                },
                envelope: vec![],
                cover: vec![],
                exact: false,
            },
            Obstacle {
                name: "can".into(),
                shape: ObstacleShape::Cylinder {
                    pose: Iso3::new(Vec3::new(0.1, -0.3, 0.4), Vec3::new(0.4, 0.0, 0.3)),
                    radius: 0.08,
                    length: 0.4,
                },
                envelope: vec![],
                cover: vec![],
                exact: false,
            },
        ];
        let ck = ExactChecker::new(rm.clone(), &obstacles, CheckOptions::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        let mut kin = KinematicsData::new(&rm.robot);
        let mut g = StateGeom::new(rm.shapes.len());
        let (mut trusted, mut near, mut boxed, mut canned) = (0, 0, 0, 0);
        for _ in 0..60 {
            let q = random_q(&mut rng, &rm.robot);
            ck.geom(&q, &mut kin, &mut g);
            for p in &ck.pairs {
                let d = ck.exact(&g, p.a, p.other);
                if let Other::Obstacle(o) = p.other {
                    // the mesh links' distances to the box (its surface's, or 0 inside) and
                    // to the ball are parry's (GJK per triangle, to its tolerance)
                    let ob = &ck.obstacles[o];
                    let parry = crate::scene::shape_distance(
                        &rm.shapes[p.a].shape,
                        &g.x[p.a],
                        &ob.shape,
                        &ob.pose,
                    );
                    if ob.shape.as_cylinder().is_some() {
                        // (the closed form for the cylinder: parry's GJK can stop up to
                        // 2e-3 above the distance against its flat end)
                        assert!(
                            d <= parry + 1e-9 && parry - d <= 2.5e-3 && (d > 0.0) == (parry > 0.0),
                            "{} to the can: {d} vs parry's {parry}",
                            rm.shapes[p.a].name
                        );
                        canned += usize::from(d < 0.05);
                    } else {
                        assert!(
                            (d - parry).abs() <= 1e-6 * parry.max(1e-3),
                            "{} to {}: {d} vs parry's {parry}",
                            rm.shapes[p.a].name,
                            ob.name
                        );
                    }
                    boxed += usize::from(ob.box_surface.is_some() && d < 0.05);
                }
                for below in [0.005, 0.03, 0.2] {
                    let mb = ck.mesh_bound(&g, p.a, p.other, below);
                    assert!(
                        mb <= d.max(0.0) + 1e-9,
                        "{}: bound {mb} > {d}",
                        rm.shapes[p.a].name
                    );
                    let f = ck.free_distance(&g, p.a, p.other, below);
                    assert!(f <= d.max(0.0) + 1e-9, "free {f} > {d}");
                    if f <= FREE_BOUND_FLOOR {
                        assert!((f - ck.exact_below(&g, p.a, p.other, below)).abs() < 1e-12);
                    } else {
                        trusted += 1;
                    }
                    assert_eq!(f <= 0.0, d <= 0.0, "contact is decided exactly");
                    let e = ck.exact_below(&g, p.a, p.other, below);
                    if d < below {
                        assert!((e - d).abs() < 1e-9, "exact below the cutoff: {e} vs {d}");
                        near += 1;
                    } else {
                        assert!(e >= below - 1e-12 && e <= d.max(0.0) + 1e-9);
                    }
                }
            }
        }
        assert!(
            trusted > 100 && near > 100 && boxed > 20 && canned > 10,
            "trusted {trusted}, near {near}, near the box {boxed}, near the can {canned}"
        );
    }

    /// `check_state` gives the same minima as a one-sample `check`.
    #[test]
    fn check_state_agrees_with_a_one_sample_check() {
        let rm = model();
        let ball = Obstacle {
            name: "ball".into(),
            shape: ObstacleShape::Ball {
                center: Vec3::new(0.4, -0.1, 0.35),
                radius: 0.08,
            },
            envelope: vec![],
            cover: vec![],
            exact: false,
        };
        let ck = ExactChecker::new(rm.clone(), &[ball], CheckOptions::default()).unwrap();
        let mut scratch = ck.scratch();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut hits = 0;
        for _ in 0..200 {
            let q = random_q(&mut rng, &rm.robot);
            let a = ck.check_state(&q, &mut scratch);
            let v = ck.check(&[(0.0, q)]);
            assert_eq!(a.collision, v.collision);
            // (where both capsule bounds meet, that value stands for GJK's: last digits)
            let same = |x: f64, y: f64| (x - y).abs() <= 1e-12 || x == y;
            assert!(same(a.min_clearance_m, v.min_clearance_m), "{a:?} {v:?}");
            assert!(same(a.min_floor_clearance_m, v.min_floor_clearance_m));
            assert!(same(a.min_self_clearance_m, v.min_self_clearance_m));
            hits += a.collision as usize;
        }
        assert!(
            hits > 0 && hits < 200,
            "{hits} of 200 random states collide"
        );
    }
}
