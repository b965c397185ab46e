//! Exact distances of the links' collision shapes (parry3d-f64) to triangle meshes, balls and
//! each other, in closed form where the shapes allow it, faster and more precise than parry's
//! GJK (which against a cylinder's flat end can stop 2e-3 above the distance): cylinders
//! ([`AxisCylinder`]) and capsules against triangles, with tangent-plane bounds that prune a
//! mesh's BVH ([`mesh_distance`]); cylinders against boxes ([`cylinder_box_distance`]), balls,
//! and each other where the nearest points are on their sides ([`cylinder_pair_distance`]);
//! and an inside test for closed meshes (a parry `TriMesh` is hollow). GJK serves what is left
//! (box-shaped links, the ends of two cylinders). Algorithms only: no I/O. Units: metres.

use crate::math::{Iso3, Vec3, to_glam, to_pose};
use crate::robot::model::ShapeKind;

type V = parry3d_f64::math::Vector;

/// A box's faces (x-, x+, y-, y+, z-, z+), each its 4 corners in order around it; corner `k`
/// is at `(+-x, +-y, +-z)` with the sign of x from bit 1 of `k`, of y from bit 2, of z from
/// bit 4 (set: plus).
pub const BOX_FACES: [[usize; 4]; 6] = [
    [0, 2, 6, 4],
    [1, 3, 7, 5],
    [0, 1, 5, 4],
    [2, 3, 7, 6],
    [0, 1, 3, 2],
    [4, 5, 7, 6],
];

/// Distance from point `p` to the segment `s`.
pub fn point_segment_distance(p: &V, s: &[V; 2]) -> f64 {
    let d = s[1] - s[0];
    let l2 = d.length_squared();
    let t = if l2 > 0.0 {
        ((p - s[0]).dot(d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (s[0] + d * t)).length()
}

/// Distance between a segment and a triangle (m). When they do not cross, a closest pair of
/// points has one on a triangle edge or at a segment end, so the distance is the smallest of
/// the segment's distances to the three edges and its end points' distances to the triangle
/// (each a distance between points of both, so none is below the true one).
pub fn segment_triangle_distance(seg: &[V; 2], tri: &parry3d_f64::shape::Triangle) -> f64 {
    use parry3d_f64::query::PointQuery;
    let n = tri.scaled_normal();
    let (sa, sb) = ((seg[0] - tri.a).dot(n), (seg[1] - tri.a).dot(n));
    if sa * sb <= 0.0 && sa != sb {
        // the segment meets the plane: inside the triangle means crossing it
        let x = seg[0] + (seg[1] - seg[0]) * (sa / (sa - sb));
        if tri.distance_to_local_point(x, true) <= 1e-12 {
            return 0.0;
        }
    }
    let ends = tri
        .distance_to_local_point(seg[0], true)
        .min(tri.distance_to_local_point(seg[1], true));
    [[tri.a, tri.b], [tri.b, tri.c], [tri.c, tri.a]]
        .into_iter()
        .map(|e| segment_segment_distance(seg, &e))
        .fold(ends, f64::min)
}

/// Distance between two segments.
pub fn segment_segment_distance(a: &[V; 2], b: &[V; 2]) -> f64 {
    use parry3d_f64::shape::SegmentPointLocation;
    let (la, lb) = parry3d_f64::query::details::closest_points_segment_segment_with_locations_nD(
        (&a[0], &a[1]),
        (&b[0], &b[1]),
    );
    let at = |l: SegmentPointLocation, s: &[V; 2]| match l {
        SegmentPointLocation::OnVertex(0) => s[0],
        SegmentPointLocation::OnVertex(_) => s[1],
        SegmentPointLocation::OnEdge([u, w]) => s[0] * u + s[1] * w,
    };
    (at(la, a) - at(lb, b)).length()
}

/// A solid cylinder: its axis runs from `a` along the unit vector `u` for `len` (> 0), and its
/// radius is `r`.
#[derive(Debug, Clone, Copy)]
pub struct AxisCylinder {
    pub a: V,
    pub u: V,
    pub len: f64,
    pub r: f64,
}

impl AxisCylinder {
    /// The cylinder of axis `seg` and radius `r` (none for a zero-length axis).
    pub fn new(seg: &[V; 2], r: f64) -> Option<Self> {
        let axis = seg[1] - seg[0];
        let len = axis.length();
        (len > 0.0).then(|| AxisCylinder {
            a: seg[0],
            u: axis / len,
            len,
            r,
        })
    }

    /// The distance from `q` to the cylinder (0 inside) and its gradient: the unit vector from
    /// `q`'s nearest point of the cylinder to `q` (zero inside). In closed form: clamp the
    /// axial coordinate to the axis and the radial distance to the radius.
    pub fn distance_and_gradient(&self, q: V) -> (f64, V) {
        let v = q - self.a;
        let h = v.dot(self.u);
        let w = v - self.u * h;
        // the gap from the nearest point: axially beyond an end, radially beyond the side
        let axial = h - h.clamp(0.0, self.len);
        let rho = w.length();
        // (divided while the distance's square root runs; used only where rho > r > 0)
        let per_rho = 1.0 / rho.max(f64::MIN_POSITIVE);
        let radial = (rho - self.r).max(0.0);
        let d = (axial * axial + radial * radial).sqrt();
        if d == 0.0 {
            return (0.0, V::ZERO);
        }
        let inv = 1.0 / d;
        // radial > 0 implies rho > 0
        let side = if radial > 0.0 {
            radial * per_rho * inv
        } else {
            0.0
        };
        (d, self.u * (axial * inv) + w * side)
    }

    /// A lower bound on the squared distance to the points of the box of centre `c` and half
    /// extents `half`, with one square root and one division. A point's squared distance is
    /// its axial gap squared plus its radial gap squared, so over the box it is at least the
    /// sum of their least values: the axial coordinate spans `c`'s plus or minus
    /// `|u| . half`, which gives the least axial gap exactly; the distance to the axis line
    /// is convex, above its tangent plane at `c`, which gives a least distance to the axis of
    /// `rho - |w| . half / rho` (`w`: `c`'s offset from the axis, `rho = |w|`), less the
    /// radius.
    pub fn box_bound_squared(&self, c: V, half: V) -> f64 {
        let v = c - self.a;
        let h = v.dot(self.u);
        let w = v - self.u * h;
        let e = self.u.abs().dot(half);
        let axial = (h - e - self.len).max(-(h + e)).max(0.0);
        // the distance to the axis is above its tangent plane at c: rho - |w| . half / rho,
        // that is m / rho with m = rho^2 - |w| . half (the root runs while m is summed)
        let q = w.length_squared();
        let rho = q.sqrt().max(f64::MIN_POSITIVE);
        let m = (q - w.abs().dot(half)).max(0.0);
        let radial = (m / rho - self.r).max(0.0);
        axial * axial + radial * radial
    }

    /// The distance and gradient ([`Self::distance_and_gradient`]) at each of `v`.
    pub fn at_points<const N: usize>(&self, v: &[V; N]) -> [(f64, V); N] {
        v.map(|p| self.distance_and_gradient(p))
    }

    /// A lower bound on the distance to the triangle of vertices `v`, given the distance and
    /// gradient at each (`at`): the distance is convex, so above its tangent plane at every
    /// vertex, whose least value over the triangle is at a vertex. When the plane at a vertex
    /// rises toward both others, that vertex is the triangle's nearest point, and its index
    /// comes too (the bound is then the distance).
    pub fn vertex_bound(v: &[V; 3], at: &[(f64, V); 3]) -> (f64, Option<usize>) {
        let mut bound = 0.0_f64;
        let mut nearest = None;
        for k in 0..3 {
            let (phi, g) = at[k];
            let rise = g
                .dot(v[(k + 1) % 3] - v[k])
                .min(g.dot(v[(k + 2) % 3] - v[k]));
            bound = bound.max(phi + rise.min(0.0));
            if rise >= 0.0 && nearest.is_none_or(|n: usize| phi < at[n].0) {
                nearest = Some(k);
            }
        }
        match nearest {
            Some(k) => (at[k].0, Some(k)),
            None => (bound, None),
        }
    }

    /// The cylinder's axis-aligned bounding box: the axis's, grown by `r sqrt(1 - u_i^2)`
    /// along each axis `i` (the end disks' extent).
    pub fn aabb(&self) -> parry3d_f64::bounding_volume::Aabb {
        let b = self.a + self.u * self.len;
        let grow = V::new(
            (1.0 - self.u.x * self.u.x).max(0.0).sqrt(),
            (1.0 - self.u.y * self.u.y).max(0.0).sqrt(),
            (1.0 - self.u.z * self.u.z).max(0.0).sqrt(),
        ) * self.r;
        parry3d_f64::bounding_volume::Aabb::new(self.a.min(b) - grow, self.a.max(b) + grow)
    }

    /// A point of the cylinder farthest along `w` (largest `x . w`).
    fn support(&self, w: V) -> V {
        let wu = w.dot(self.u);
        let end = if wu >= 0.0 {
            self.a + self.u * self.len
        } else {
            self.a
        };
        let perp = w - self.u * wu;
        let l = perp.length();
        if l > 0.0 {
            end + perp * (self.r / l)
        } else {
            end
        }
    }

    /// The least distance to the segment from `p0` (distance `f0`, slope `g0 < 0` along
    /// `p1 - p0`) to `p1` (`f1`, slope `g1 > 0`), and its parameter, unless it is surely no
    /// less than `cutoff` (then `None`). The distance is convex along the segment and
    /// continuously differentiable where positive, so its minimum is where the slope vanishes
    /// and lies above both end tangents: their crossing bounds it from below. False position
    /// (Illinois) on the slope narrows the bracket until the best value found is within
    /// 1e-12 m of that bound, or the bracket is below 1e-10 m long (the value then exceeds the
    /// minimum by less than the slope times the bracket).
    fn edge_minimum(
        &self,
        p0: V,
        p1: V,
        (f0, g0): (f64, f64),
        (f1, g1): (f64, f64),
        cutoff: f64,
    ) -> Option<(f64, f64)> {
        let d = p1 - p0;
        let length = d.length();
        // tangents f0 + g0 s and f1 + g1 (s - 1) cross at s = (f1 - g1 - f0) / (g0 - g1)
        let floor = |(l, fl, gl): (f64, f64, f64), (h, fh, gh): (f64, f64, f64)| {
            let s = ((fh - gh * h) - (fl - gl * l)) / (gl - gh);
            fl + gl * (s - l)
        };
        let (mut lo, mut hi) = ((0.0, f0, g0), (1.0, f1, g1));
        let mut best = if f0 <= f1 { (f0, 0.0) } else { (f1, 1.0) };
        // Illinois: the slopes used for the next guess, halved at a bracket end kept twice
        let (mut glo, mut ghi) = (g0, g1);
        let mut last = 0i8;
        for _ in 0..100 {
            let bound = floor(lo, hi);
            if bound >= cutoff {
                return None;
            }
            if best.0 - bound <= 1e-12 || (hi.0 - lo.0) * length <= 1e-10 {
                break;
            }
            let s = (lo.0 * ghi - hi.0 * glo) / (ghi - glo);
            let s = if s > lo.0 && s < hi.0 {
                s
            } else {
                0.5 * (lo.0 + hi.0)
            };
            let (fs, g) = self.distance_and_gradient(p0 + d * s);
            let gs = g.dot(d);
            if fs < best.0 {
                best = (fs, s);
            }
            if fs == 0.0 || gs == 0.0 {
                break;
            }
            if gs < 0.0 {
                lo = (s, fs, gs);
                glo = gs;
                if last < 0 {
                    ghi *= 0.5;
                }
                last = -1;
            } else {
                hi = (s, fs, gs);
                ghi = gs;
                if last > 0 {
                    glo *= 0.5;
                }
                last = 1;
            }
        }
        Some(best)
    }

    /// Distance to a triangle (m; 0 when they meet), and a point of the triangle at that
    /// distance from the cylinder, unless the triangle is no nearer than `cutoff` (then
    /// possibly a value no less than `cutoff` instead), given the distances and gradients at
    /// its vertices (`at`, [`Self::at_points`]). A vertex whose tangent plane rises toward
    /// both others is the nearest point ([`Self::vertex_bound`]). Otherwise, a closest pair of points has the
    /// triangle's point inside the triangle or on its boundary. Inside: the pair is then
    /// normal to the triangle's plane, which holds the cylinder on one side, and the
    /// cylinder's point nearest to that plane projects into the triangle (or, if it does not,
    /// so does a point of one of its edges, for a face or line of the cylinder parallel to the
    /// plane, found on the edges). When the cylinder crosses the plane, the point where the
    /// segment between its two extreme points crosses it is in both if inside the triangle;
    /// otherwise the crossing region either meets an edge or misses the triangle. Then the
    /// boundary decides: the vertices, and each edge along which the distance falls away from
    /// both ends (`edge_minimum`).
    pub fn triangle_distance(
        &self,
        tri: &parry3d_f64::shape::Triangle,
        at: &[(f64, V); 3],
        cutoff: f64,
    ) -> (f64, V) {
        let v = [tri.a, tri.b, tri.c];
        if let (d, Some(k)) = Self::vertex_bound(&v, at) {
            return (d, v[k]);
        }
        let n = tri.scaled_normal();
        let nl = n.length();
        if nl > 0.0 {
            let nh = n / nl;
            let inside = |x: V| {
                [[tri.a, tri.b], [tri.b, tri.c], [tri.c, tri.a]]
                    .into_iter()
                    .all(|[e0, e1]| (e1 - e0).cross(x - e0).dot(n) >= 0.0)
            };
            let (top, bottom) = (self.support(nh), self.support(-nh));
            let (st, sb) = ((top - tri.a).dot(nh), (bottom - tri.a).dot(nh));
            if sb > 0.0 {
                let x = bottom - nh * sb;
                if inside(x) {
                    return (sb, x);
                }
            } else if st < 0.0 {
                let x = top - nh * st;
                if inside(x) {
                    return (-st, x);
                }
            } else {
                let x = bottom + (top - bottom) * (sb / (sb - st));
                if inside(x) {
                    return (0.0, x);
                }
            }
        }
        let mut best = (0..3)
            .map(|i| (at[i].0, v[i]))
            .fold((f64::INFINITY, tri.a), |b, e| if e.0 < b.0 { e } else { b });
        if best.0 == 0.0 {
            return best;
        }
        for (i, j) in [(0, 1), (1, 2), (2, 0)] {
            let d = v[j] - v[i];
            let (gi, gj) = (at[i].1.dot(d), at[j].1.dot(d));
            if gi >= 0.0 || gj <= 0.0 {
                continue; // least at an end: a vertex
            }
            if let Some((f, s)) =
                self.edge_minimum(v[i], v[j], (at[i].0, gi), (at[j].0, gj), cutoff.min(best.0))
                && f < best.0
            {
                best = (f, v[i] + d * s);
            }
        }
        best
    }
}

/// Distance between two cylinders when a closest pair of points of their axes lies inside
/// both axes (not at an end): the pair is then perpendicular to both axes, so the side points
/// `radius` from each along it are `d - ra - rb` apart (0 if that is not positive: the sides
/// overlap). None otherwise (an end is involved: use GJK).
pub fn cylinder_pair_distance(a: &AxisCylinder, b: &AxisCylinder) -> Option<f64> {
    use parry3d_f64::shape::SegmentPointLocation;
    let (sa, sb) = ([a.a, a.a + a.u * a.len], [b.a, b.a + b.u * b.len]);
    let (la, lb) = parry3d_f64::query::details::closest_points_segment_segment_with_locations_nD(
        (&sa[0], &sa[1]),
        (&sb[0], &sb[1]),
    );
    match (la, lb) {
        (SegmentPointLocation::OnEdge([ua, wa]), SegmentPointLocation::OnEdge([ub, wb]))
            if wa > 0.0 && wa < 1.0 && wb > 0.0 && wb < 1.0 =>
        {
            let d = (sa[0] * ua + sa[1] * wa - (sb[0] * ub + sb[1] * wb)).length();
            Some((d - a.r - b.r).max(0.0))
        }
        _ => None,
    }
}

/// Distance between a cylinder and the solid box of half extents `half` centred at the origin
/// along the axes (the box's frame) (m; 0 when they meet). When they are apart, a nearest
/// point of the box is on its surface, so the distance is the least over the surface's 12
/// triangles ([`AxisCylinder::triangle_distance`]; the corners' distances are shared, and the
/// tangent planes there cull most triangles). When they meet, the cylinder crosses the
/// surface (a triangle at 0), holds the box (its corners at 0), or lies inside it (the start
/// of its axis in the box).
pub fn cylinder_box_distance(c: &AxisCylinder, half: V) -> f64 {
    if c.a.abs().cmple(half).all() {
        return 0.0;
    }
    let sign = |k: usize, bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
    let corners: [V; 8] =
        std::array::from_fn(|k| half * V::new(sign(k, 1), sign(k, 2), sign(k, 4)));
    let at = c.at_points(&corners);
    let mut best = f64::INFINITY;
    for f in BOX_FACES {
        for t in [[f[0], f[1], f[2]], [f[0], f[2], f[3]]] {
            let (v, at) = (t.map(|k| corners[k]), t.map(|k| at[k]));
            if AxisCylinder::vertex_bound(&v, &at).0 >= best {
                continue;
            }
            let tri = parry3d_f64::shape::Triangle::new(v[0], v[1], v[2]);
            best = best.min(c.triangle_distance(&tri, &at, best).0);
            if best == 0.0 {
                return 0.0;
            }
        }
    }
    best
}

/// What a link shape is, for [`mesh_distance`]: how its bounding capsule relates to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Solid {
    /// A capsule or a ball: the shape is its capsule, so the capsule's distance to a triangle
    /// (its segment's, minus the radius) is the shape's.
    Rounded,
    /// A cylinder: the capsule's segment is its axis and its radius the cylinder's
    /// ([`AxisCylinder`]).
    Cylinder,
    /// A box: the capsule holds it, so its distance bounds the shape's from below; parry's
    /// GJK gives the distance.
    Other,
}

impl Solid {
    pub fn of(kind: &ShapeKind) -> Self {
        match kind {
            ShapeKind::Capsule { .. } | ShapeKind::Sphere { .. } => Solid::Rounded,
            ShapeKind::Cylinder { .. } => Solid::Cylinder,
            ShapeKind::Box { .. } | ShapeKind::Mesh(_) => Solid::Other,
        }
    }
}

/// Exact distance between a convex link shape at `x_shape` and a triangle mesh at `x_mesh`
/// (m; 0 when touching): the smallest of its triangle distances, like parry's own query, by a
/// best-first walk of the mesh's BVH, but with tighter bounds than the Minkowski sum of
/// bounding boxes alone (loose for a long tilted link) and closed-form distances:
/// - a node counts when the distance from its bounding sphere to the shape's bounding capsule
///   (`seg_world`, `radius`), and for a cylinder its tangent-plane bound
///   ([`AxisCylinder::box_bound_squared`]), lie below the best distance so far;
/// - so does a triangle, by the cylinder's tangent planes at its vertices
///   ([`AxisCylinder::vertex_bound`]; the vertices' distances are kept for the triangles
///   around them), or by its bounding sphere, then the capsule's distance;
/// - its distance is then the closed form for cylinders ([`AxisCylinder::triangle_distance`])
///   and capsules or balls (the capsule's distance), parry's GJK for boxes.
///
/// Every bound is a lower bound, so no triangle that could be nearest is skipped. With a
/// finite `below`, a shape no nearer than that gets `below` (a lower bound) instead of its
/// distance.
#[allow(clippy::too_many_arguments)]
pub fn mesh_distance(
    mesh: &parry3d_f64::shape::TriMesh,
    x_mesh: &Iso3,
    shape: &dyn parry3d_f64::shape::Shape,
    solid: Solid,
    x_shape: &Iso3,
    seg_world: &[Vec3; 2],
    radius: f64,
    below: f64,
) -> f64 {
    let inv = x_mesh.inverse();
    let pose12 = to_pose(&(inv * x_shape));
    let seg = seg_world.map(|p| to_glam(&(inv * nalgebra::Point3::from(p)).coords));
    let cylinder = match solid {
        Solid::Cylinder => AxisCylinder::new(&seg, radius),
        _ => None,
    };
    let aabb2 = match cylinder {
        Some(c) => c.aabb(),
        None => shape.compute_aabb(&pose12),
    };
    // The walk's costs are squared distances (the same order, fewer square roots). A node's
    // bound is the larger of the boxes' (the Minkowski difference's distance to the origin)
    // and the shape's own, computed without branches so that a node's two children overlap.
    let node_bound = |node: &parry3d_f64::partitioning::BvhNode, _best: f64| {
        let gap = (node.mins() - aabb2.maxs)
            .max(aabb2.mins - node.maxs())
            .max(V::ZERO);
        let boxes = gap.length_squared();
        let centre = node.center();
        let half = 0.5 * (node.maxs() - node.mins());
        let shape = match cylinder {
            Some(c) => c.box_bound_squared(centre, half),
            // above the bounding spheres' distance
            None => (point_segment_distance(&centre, &seg) - half.length() - radius)
                .max(0.0)
                .powi(2),
        };
        boxes.max(shape)
    };
    let gjk = |i: u32| {
        parry3d_f64::query::distance(
            &parry3d_f64::math::Pose::IDENTITY,
            &mesh.triangle(i),
            &pose12,
            shape,
        )
        .map_or(f64::INFINITY, |d| d.distance)
    };
    const VERTEX_CACHE: usize = 32;
    let vertex_cache = [const { std::cell::Cell::new((u32::MAX, 0.0, V::ZERO)) }; VERTEX_CACHE];
    let below_squared = below * below;
    let best = mesh
        .bvh()
        .find_best(below_squared, node_bound, |i, best2: f64| {
            let tri = mesh.triangle(i);
            if let Some(c) = cylinder {
                // the vertices' distances, shared by the triangles around them (a slot taken
                // by another vertex is overwritten: a miss costs time only)
                let vertex = |k: u32| {
                    let slot = &vertex_cache[k as usize % VERTEX_CACHE];
                    let (key, phi, g) = slot.get();
                    if key == k {
                        return (phi, g);
                    }
                    let (phi, g) = c.distance_and_gradient(mesh.vertices()[k as usize]);
                    slot.set((k, phi, g));
                    (phi, g)
                };
                let [ia, ib, ic] = mesh.indices()[i as usize];
                let at = [vertex(ia), vertex(ib), vertex(ic)];
                let bound = AxisCylinder::vertex_bound(&[tri.a, tri.b, tri.c], &at).0;
                return (bound * bound < best2)
                    .then(|| c.triangle_distance(&tri, &at, best2.sqrt()).0.powi(2));
            }
            let centre = (tri.a + tri.b + tri.c) / 3.0;
            let best = best2.sqrt();
            let size = (tri.a - centre)
                .length()
                .max((tri.b - centre).length())
                .max((tri.c - centre).length());
            if point_segment_distance(&centre, &seg) - size - radius >= best {
                return None;
            }
            let capsule = (segment_triangle_distance(&seg, &tri) - radius).max(0.0);
            match solid {
                _ if capsule >= best => None,
                Solid::Rounded => Some(capsule * capsule),
                _ => Some(gjk(i).powi(2)),
            }
        });
    best.map_or(below, |(_, d2)| d2.sqrt())
}

/// Whether the point `p` (mesh frame) lies inside the solid bounded by `mesh`, a closed
/// triangle mesh whose triangles face outwards (parry's [`TriMeshFlags::ORIENTED`]
/// convention), by a ray cast: the first surface crossing of a ray from `p` is an exit when
/// the ray leaves through the triangle's front. A crossing is trusted only through a
/// triangle's interior, away from its edges, and not grazing; otherwise the next of a few
/// fixed directions is tried, and parry's projection test (which settles every case with the
/// mesh's pseudo-normals, at a few times the cost) decides if none serves. A ray that meets
/// nothing leaves from outside.
///
/// [`TriMeshFlags::ORIENTED`]: parry3d_f64::shape::TriMeshFlags::ORIENTED
pub fn inside_closed_mesh(
    mesh: &parry3d_f64::shape::TriMesh,
    p: parry3d_f64::math::Vector,
) -> bool {
    use parry3d_f64::math::Vector;
    use parry3d_f64::query::{PointQuery, Ray, RayCast};
    // unit directions in general position (no axis, no symmetry plane of a lathed part)
    const DIRS: [[f64; 3]; 4] = [
        [
            0.267_261_241_912_424_4,
            0.534_522_483_824_848_8,
            0.801_783_725_737_273_2,
        ],
        [
            -0.620_173_672_946_042_4,
            0.248_069_469_178_417,
            0.744_208_407_535_250_9,
        ],
        [
            0.455_842_305_838_552_3,
            -0.683_763_458_757_828_4,
            0.569_802_882_298_190_3,
        ],
        [
            0.381_000_381_000_571_5,
            0.127_000_127_000_190_5,
            -0.915_000_915_001_372_5,
        ],
    ];
    for d in DIRS {
        let dir = Vector::new(d[0], d[1], d[2]);
        let ray = Ray::new(p, dir);
        let Some(hit) = mesh.cast_local_ray_and_get_normal(&ray, f64::MAX, false) else {
            return false;
        };
        let tri = mesh.triangle(hit.subshape);
        let n = tri.scaled_normal();
        let area2 = n.length();
        if area2 == 0.0 {
            continue;
        }
        let cos = dir.dot(n) / area2;
        let x = ray.point_at(hit.time_of_impact);
        // the hit's distance to each edge, relative to the triangle's size
        let size = (tri.b - tri.a)
            .length()
            .max((tri.c - tri.b).length())
            .max((tri.a - tri.c).length());
        let interior = [[tri.a, tri.b], [tri.b, tri.c], [tri.c, tri.a]]
            .into_iter()
            .all(|[e0, e1]| {
                let e = e1 - e0;
                (e.cross(x - e0)).dot(n) / (area2 * e.length()) > 1e-6 * size
            });
        if interior && cos.abs() > 1e-3 {
            return cos > 0.0;
        }
    }
    mesh.contains_local_point(p)
}

/// Exact distance between two triangle meshes placed at `x_a` and `x_b` (m; 0 when a triangle
/// of one meets one of the other): a simultaneous walk of both BVHs (parry's `leaf_pairs`)
/// that skips a pair of nodes by the gap between `a`'s box and the box holding `b`'s box
/// turned into `a`'s frame, or the same in `b`'s frame, when that is not below the best
/// distance so far, and the
/// closed-form distance of two triangles at the leaves ([`triangle_pair_distance`], after
/// cheap bounds that skip most leaf pairs). The walk starts from an upper bound, so that it
/// prunes from its start: the distance, at the new poses, of the pair of triangles that was
/// nearest when this pair of meshes was last measured on this thread (the checks of one
/// motion or plan ask the same pair at nearby poses again and again); for a pair never
/// measured, points projected from one surface to the other. Surfaces only: a mesh inside the
/// other is not seen here. With a finite `below`, meshes no nearer than that get `below` (a
/// lower bound) instead of their distance, and the walk skips every pair of nodes that far
/// apart.
pub fn mesh_mesh_distance(
    a: &parry3d_f64::shape::TriMesh,
    x_a: &Iso3,
    b: &parry3d_f64::shape::TriMesh,
    x_b: &Iso3,
    below: f64,
) -> f64 {
    use parry3d_f64::partitioning::BvhNode;
    use parry3d_f64::query::PointQuery;
    use parry3d_f64::shape::Triangle;
    let x_ab = x_a.inverse() * x_b;
    let x_ba = x_ab.inverse();
    let to_a = |v: V| to_glam(&(x_ab * nalgebra::Point3::new(v.x, v.y, v.z)).coords);
    let to_b = |v: V| to_glam(&(x_ba * nalgebra::Point3::new(v.x, v.y, v.z)).coords);
    let placed_b = |ib: u32| {
        let t = b.triangle(ib);
        Triangle::new(to_a(t.a), to_a(t.b), to_a(t.c))
    };
    let key = (a as *const _ as usize, b as *const _ as usize);
    let hint = NEAREST_TRIANGLES.with_borrow(|m| m.get(&key).copied());
    let mut upper = f64::INFINITY;
    let mut witness = None;
    match hint {
        Some((ia, ib)) if ia < a.num_triangles() as u32 && ib < b.num_triangles() as u32 => {
            upper = triangle_pair_distance(&a.triangle(ia), &placed_b(ib), f64::INFINITY);
            witness = Some((ia, ib));
        }
        _ => {
            // a point of `a` nearest to `b`'s centre, the point of `b` nearest to it, and
            // back, twice (each a distance between points of the two surfaces)
            let root_b = b.bvh().root_aabb();
            let mut p = to_a((root_b.mins + root_b.maxs) * 0.5);
            for _ in 0..3 {
                let pa = a.project_local_point(p, false).point;
                let pb = b.project_local_point(to_b(pa), false).point;
                p = to_a(pb);
                upper = upper.min((p - pa).length());
            }
        }
    }
    let best = std::cell::Cell::new(below.min(upper));
    let gaps = NodeGap::new(&x_ab);
    let check = |n1: &BvhNode, n2: &BvhNode| gaps.both_below(n1, n2, best.get());
    for (ia, ib) in a.bvh().leaf_pairs(b.bvh(), check) {
        let d = triangle_pair_distance(&a.triangle(ia), &placed_b(ib), best.get());
        if d < best.get() {
            best.set(d);
            witness = Some((ia, ib));
            if d == 0.0 {
                break;
            }
        }
    }
    if let Some(w) = witness {
        NEAREST_TRIANGLES.with_borrow_mut(|m| m.insert(key, w));
    }
    best.get()
}

/// The gap between a node of mesh `a` and a node of mesh `b` (their BVH boxes, each in its
/// mesh's frame) as seen in either frame: the gap between one box and the box holding the
/// other's box turned into its frame. Each is a lower bound on the nodes' distance.
struct NodeGap {
    x_ab: Iso3,
    x_ba: Iso3,
    /// Magnitudes of `b`'s rotation into `a`'s frame and back.
    rabs: nalgebra::Matrix3<f64>,
    rabs_t: nalgebra::Matrix3<f64>,
}

impl NodeGap {
    /// For `b` placed at `x_ab` in `a`'s frame.
    fn new(x_ab: &Iso3) -> NodeGap {
        let rabs = x_ab.rotation.matrix().abs();
        NodeGap {
            x_ab: *x_ab,
            x_ba: x_ab.inverse(),
            rabs,
            rabs_t: rabs.transpose(),
        }
    }

    /// The gap between box `lo1..hi1` and the box holding box `lo2..hi2` of the other frame
    /// carried by `x_12` (rotation magnitudes `r`), squared.
    fn squared(lo1: V, hi1: V, lo2: V, hi2: V, x_12: &Iso3, r: &nalgebra::Matrix3<f64>) -> f64 {
        let c = (lo2 + hi2) * 0.5;
        let c2 = to_glam(&(x_12 * nalgebra::Point3::new(c.x, c.y, c.z)).coords);
        let h = (hi2 - lo2) * 0.5;
        let h2 = V::new(
            r[(0, 0)] * h.x + r[(0, 1)] * h.y + r[(0, 2)] * h.z,
            r[(1, 0)] * h.x + r[(1, 1)] * h.y + r[(1, 2)] * h.z,
            r[(2, 0)] * h.x + r[(2, 1)] * h.y + r[(2, 2)] * h.z,
        );
        (lo1 - (c2 + h2))
            .max((c2 - h2) - hi1)
            .max(V::ZERO)
            .length_squared()
    }

    /// Whether both gaps of node `n1` of `a` and node `n2` of `b` are below `t` (in `a`'s
    /// frame first; `b`'s only when that does not settle it).
    fn both_below(
        &self,
        n1: &parry3d_f64::partitioning::BvhNode,
        n2: &parry3d_f64::partitioning::BvhNode,
        t: f64,
    ) -> bool {
        let t2 = t * t;
        Self::squared(
            n1.mins(),
            n1.maxs(),
            n2.mins(),
            n2.maxs(),
            &self.x_ab,
            &self.rabs,
        ) < t2
            && Self::squared(
                n2.mins(),
                n2.maxs(),
                n1.mins(),
                n1.maxs(),
                &self.x_ba,
                &self.rabs_t,
            ) < t2
    }
}

/// Whether two triangle meshes, at `x_a` and `x_b` at the start of a piece of motion, stay
/// apart over the whole piece, certified by conservative advancement on their BVHs (as C2A
/// does): every pair of nodes (one of each mesh) lies farther apart than `moves` bounds
/// their relative displacement over the piece, or else each pair of triangles under it does
/// (their closed-form distance, [`triangle_pair_distance`]). `moves(ca, ra, cb, rb)` is that
/// bound for the balls of world centres `ca`, `cb` and radii `ra`, `rb` holding a part of
/// each mesh: near parts that move little (the end of an upper arm beside the base it turns
/// on) are certified without the bound of the mesh's fastest point. `false` at the first pair
/// of triangles not certified (the caller splits the piece); surfaces only, as
/// [`mesh_mesh_distance`].
pub fn meshes_stay_apart(
    a: &parry3d_f64::shape::TriMesh,
    x_a: &Iso3,
    b: &parry3d_f64::shape::TriMesh,
    x_b: &Iso3,
    moves: &dyn Fn(&Vec3, f64, &Vec3, f64) -> f64,
) -> bool {
    use parry3d_f64::partitioning::BvhNode;
    use parry3d_f64::shape::Triangle;
    let x_ab = x_a.inverse() * x_b;
    let gaps = NodeGap::new(&x_ab);
    let world = |x: &Iso3, v: V| (x * nalgebra::Point3::new(v.x, v.y, v.z)).coords;
    let ball = |x: &Iso3, lo: V, hi: V| (world(x, (lo + hi) * 0.5), (hi - lo).length() * 0.5);
    let check = |n1: &BvhNode, n2: &BvhNode| {
        let (ca, ra) = ball(x_a, n1.mins(), n1.maxs());
        let (cb, rb) = ball(x_b, n2.mins(), n2.maxs());
        gaps.both_below(n1, n2, moves(&ca, ra, &cb, rb))
    };
    let tri_ball = |x: &Iso3, t: &Triangle| {
        let c = (t.a + t.b + t.c) / 3.0;
        let r = (t.a - c)
            .length()
            .max((t.b - c).length())
            .max((t.c - c).length());
        (world(x, c), r)
    };
    let to_a = |v: V| to_glam(&(x_ab * nalgebra::Point3::new(v.x, v.y, v.z)).coords);
    for (ia, ib) in a.bvh().leaf_pairs(b.bvh(), check) {
        let (ta, tb) = (a.triangle(ia), b.triangle(ib));
        let (ca, ra) = tri_ball(x_a, &ta);
        let (cb, rb) = tri_ball(x_b, &tb);
        let m = moves(&ca, ra, &cb, rb);
        // strictly farther than the motion: ask above a hair more than `m`
        let above = m * (1.0 + 1e-9) + 1e-12;
        let placed = Triangle::new(to_a(tb.a), to_a(tb.b), to_a(tb.c));
        if triangle_pair_distance(&ta, &placed, above) < above {
            return false;
        }
    }
    true
}

thread_local! {
    /// Per pair of meshes (by address), the pair of triangles found nearest when it was last
    /// measured on this thread: [`mesh_mesh_distance`]'s first upper bound. (A stale entry,
    /// of meshes dropped and others allocated at the same addresses, only gives a poorer
    /// start: indices are checked.)
    static NEAREST_TRIANGLES: std::cell::RefCell<std::collections::HashMap<(usize, usize), (u32, u32)>> =
        std::cell::RefCell::new(std::collections::HashMap::new());
}

/// Distance between two triangles (m; 0 when they meet), or a value no less than `above` when
/// they are no nearer than that: the separation of each from the other's plane and of their
/// bounding spheres first (lower bounds, a few dot products); then 0 if an edge of either
/// crosses the other; else a closest pair of points has a vertex of one or lies on an edge of
/// each, so the distance is the least of the 9 edge-edge distances and the 6 vertex-triangle
/// distances ([`point_triangle_distance`]).
pub fn triangle_pair_distance(
    ta: &parry3d_f64::shape::Triangle,
    tb: &parry3d_f64::shape::Triangle,
    above: f64,
) -> f64 {
    let (va, vb) = ([ta.a, ta.b, ta.c], [tb.a, tb.b, tb.c]);
    let (na, nb) = (ta.scaled_normal(), tb.scaled_normal());
    // signed heights of each triangle's vertices over the other's plane (times |n|)
    let ha = vb.map(|v| (v - ta.a).dot(na));
    let hb = va.map(|v| (v - tb.a).dot(nb));
    if above.is_finite() {
        // bounding spheres about the centroids
        let (ca, cb) = ((ta.a + ta.b + ta.c) / 3.0, (tb.a + tb.b + tb.c) / 3.0);
        let ra = va.iter().map(|v| (*v - ca).length()).fold(0.0, f64::max);
        let rb = vb.iter().map(|v| (*v - cb).length()).fold(0.0, f64::max);
        if (ca - cb).length() - ra - rb >= above {
            return above;
        }
        // one triangle wholly on one side of the other's plane, that far
        let plane_gap = |h: &[f64; 3], n: V| {
            let len = n.length();
            if len == 0.0 {
                return 0.0;
            }
            let (lo, hi) = (h[0].min(h[1]).min(h[2]), h[0].max(h[1]).max(h[2]));
            lo.max(-hi).max(0.0) / len
        };
        if plane_gap(&ha, na) >= above || plane_gap(&hb, nb) >= above {
            return above;
        }
    }
    // an edge of one through the other (its plane crossed at a point inside it)
    let crosses = |e: [usize; 2], v: &[V; 3], h: &[f64; 3], t: &[V; 3], n: V| {
        let (s0, s1) = (h[e[0]], h[e[1]]);
        if !(s0 * s1 <= 0.0 && s0 != s1) {
            return false;
        }
        let x = v[e[0]] + (v[e[1]] - v[e[0]]) * (s0 / (s0 - s1));
        (0..3).all(|i| (t[(i + 1) % 3] - t[i]).cross(x - t[i]).dot(n) >= 0.0)
    };
    const EDGES: [[usize; 2]; 3] = [[0, 1], [1, 2], [2, 0]];
    if EDGES
        .iter()
        .any(|&e| crosses(e, &vb, &ha, &va, na) || crosses(e, &va, &hb, &vb, nb))
    {
        return 0.0;
    }
    let mut d = above;
    for ea in EDGES {
        for eb in EDGES {
            d = d.min(segment_segment_distance(
                &[va[ea[0]], va[ea[1]]],
                &[vb[eb[0]], vb[eb[1]]],
            ));
        }
    }
    for v in va {
        d = d.min(point_triangle_distance(v, &vb));
    }
    for v in vb {
        d = d.min(point_triangle_distance(v, &va));
    }
    d
}

/// Distance from `p` to the triangle `t` (m): the closest point by the triangle's Voronoi
/// regions (vertices, edges, face), as in Ericson's Real-Time Collision Detection, 5.1.5.
pub fn point_triangle_distance(p: V, t: &[V; 3]) -> f64 {
    let [a, b, c] = *t;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return ap.length();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return bp.length();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (p - (a + ab * v)).length();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return cp.length();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (p - (a + ac * w)).length();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * w)).length();
    }
    let denom = va + vb + vc;
    if denom.abs() < f64::MIN_POSITIVE {
        // degenerate (collinear) triangle: its edges
        return point_segment_distance(&p, &[a, b])
            .min(point_segment_distance(&p, &[b, c]))
            .min(point_segment_distance(&p, &[c, a]));
    }
    let (v, w) = (vb / denom, vc / denom);
    (p - (a + ab * v + ac * w)).length()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::to_pose;
    use crate::robot::KinematicsData;
    use crate::robot::kinematics::forward_kinematics;
    use crate::sim::check::RobotCollisionModel;
    use parry3d_f64::math::Vector;
    use parry3d_f64::query::PointQuery;
    use parry3d_f64::shape::{Cylinder, Shape, Triangle};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A vector with coordinates uniform in `(-s, s)`.
    fn random_vector(rng: &mut ChaCha8Rng, s: f64) -> Vector {
        Vector::new(
            rng.random_range(-s..s),
            rng.random_range(-s..s),
            rng.random_range(-s..s),
        )
    }

    /// Whether `d` is no farther than parry's GJK distance `gjk`, which is the distance of a
    /// pair of points it found, and near it. GJK stops on a relative gap between its bounds
    /// (`sqrt(10 eps)`, about 5e-8), but against a cylinder's flat end it can stop early:
    /// seen up to 2.3e-3 (relative) above the closed form, e.g. 0.0432123 m against
    /// 0.0432020 m, where sampling the triangle finely found a pair of points at the closed
    /// form's distance.
    fn agrees_with_gjk(d: f64, gjk: f64) -> bool {
        d <= gjk + 1e-10 && d >= gjk * (1.0 - 1e-2) - 1e-10
    }

    /// The closed-form cylinder-triangle distance is the distance of a pair of points (a
    /// point of the triangle at that distance from the cylinder), no farther than parry's GJK
    /// pair and near it, 0 exactly when parry finds them intersecting; with a cutoff it is the
    /// same or no less than the cutoff; a vertex found nearest by its tangent plane is the
    /// witness; and the bounds (the tangent planes at the vertices, the bounding box's) and
    /// the capsule's distance never exceed it; its bounding box is parry's.
    /// Over random cylinders and triangles, near and far, crossing and not: the nearest point
    /// is inside the triangle, on its boundary, or they touch, each often.
    #[test]
    fn cylinder_triangle_distance_is_exact_and_bounded() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut v = |s: f64| random_vector(&mut rng, s);
        let (mut face, mut boundary, mut touching, mut vertex_nearest) = (0, 0, 0, 0);
        for _ in 0..20_000 {
            let (half, radius) = (0.01 + v(0.1).x.abs(), 0.01 + v(0.05).x.abs());
            let axis = v(1.0).normalize();
            let centre = v(0.1);
            let seg = [centre - axis * half, centre + axis * half];
            let tri = Triangle::new(v(0.2), v(0.2), v(0.2));
            // parry's cylinder is along y: turn y onto the axis
            let pose = parry3d_f64::math::Pose::from_parts(
                centre,
                parry3d_f64::math::Rotation::from_rotation_arc(Vector::Y, axis),
            );
            let parry_cylinder = Cylinder::new(half, radius);
            let id = parry3d_f64::math::Pose::IDENTITY;
            let gjk = parry3d_f64::query::distance(&id, &tri, &pose, &parry_cylinder)
                .unwrap()
                .distance;
            let cylinder = AxisCylinder::new(&seg, radius).unwrap();
            let (ours, parrys) = (cylinder.aabb(), parry_cylinder.compute_aabb(&pose));
            assert!(
                (ours.mins - parrys.mins).abs().max_element() <= 1e-12
                    && (ours.maxs - parrys.maxs).abs().max_element() <= 1e-12,
                "{ours:?} vs {parrys:?}"
            );
            let v = [tri.a, tri.b, tri.c];
            let at_vertices = cylinder.at_points(&v);
            let (closed, witness) = cylinder.triangle_distance(&tri, &at_vertices, f64::INFINITY);
            // no nearer than the truth: a point of the triangle at that distance (rounding
            // aside) ...
            let on_triangle = tri.distance_to_local_point(witness, true);
            let at = cylinder.distance_and_gradient(witness).0;
            assert!(
                on_triangle <= 1e-12 && (at - closed).abs() <= 1e-12,
                "{on_triangle} {at} {closed}"
            );
            // ... and no farther than GJK's pair of points
            assert!(
                agrees_with_gjk(closed, gjk),
                "closed form {closed} vs {gjk}"
            );
            let meet = parry3d_f64::query::intersection_test(&id, &tri, &pose, &parry_cylinder)
                .unwrap()
                .intersecting;
            // meeting within rounding: 0 or a few ulps of the shapes' size
            assert!(
                if meet { closed <= 1e-12 } else { closed > 0.0 },
                "closed form {closed}, intersecting {meet}"
            );
            let cutoff = gjk * 0.9 + 0.001;
            let cut = cylinder.triangle_distance(&tri, &at_vertices, cutoff).0;
            assert!(
                cut == closed || (cut >= cutoff && closed >= cutoff - 1e-12),
                "{cut} {closed}"
            );
            let (vertex_bound, nearest) = AxisCylinder::vertex_bound(&v, &at_vertices);
            if let Some(k) = nearest {
                // certified nearest: no point of the triangle (a barycentric grid) is nearer
                vertex_nearest += 1;
                assert!(witness == v[k] && vertex_bound == closed, "vertex {k}");
                for i in 0..=12 {
                    for j in 0..=12 - i {
                        let (s, t) = (i as f64 / 12.0, j as f64 / 12.0);
                        let p = tri.a + (tri.b - tri.a) * s + (tri.c - tri.a) * t;
                        let d = cylinder.distance_and_gradient(p).0;
                        assert!(d >= closed - 1e-12, "vertex {k}: {d} below {closed}");
                    }
                }
            }
            let half_box = (tri.a.max(tri.b).max(tri.c) - tri.a.min(tri.b).min(tri.c)) * 0.5;
            let box_centre = (tri.a.max(tri.b).max(tri.c) + tri.a.min(tri.b).min(tri.c)) * 0.5;
            for (name, bound) in [
                ("vertex tangents", vertex_bound),
                (
                    "box",
                    cylinder.box_bound_squared(box_centre, half_box).sqrt(),
                ),
                ("capsule", segment_triangle_distance(&seg, &tri) - radius),
            ] {
                assert!(
                    bound <= closed + 1e-12,
                    "{name} bound {bound} above {closed}"
                );
            }
            // where the closest point of the triangle lies
            if closed > 0.0 {
                let interior = [[tri.a, tri.b], [tri.b, tri.c], [tri.c, tri.a]]
                    .into_iter()
                    .all(|[e0, e1]| {
                        segment_segment_distance(&[witness, witness], &[e0, e1]) > 1e-9
                    });
                if interior { face += 1 } else { boundary += 1 }
            } else {
                touching += 1;
            }
        }
        assert!(
            face > 1000 && boundary > 5000 && touching > 500 && vertex_nearest > 1000,
            "{face} {boundary} {touching} {vertex_nearest}"
        );
    }

    /// The squared box bound never exceeds the squared distance of any point of the box (its
    /// corners, centre and random points inside), over random cylinders and boxes of every
    /// size, inside, beside and beyond the ends, and it is not vacuous: far boxes get a
    /// bound within their size of the truth.
    #[test]
    fn box_bound_lies_below_every_point_of_the_box() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut positive, mut tight) = (0, 0);
        for _ in 0..20_000 {
            let axis = random_vector(&mut rng, 1.0).normalize();
            let a = random_vector(&mut rng, 0.1);
            let len = rng.random_range(0.01..0.3);
            let r = rng.random_range(0.005..0.08);
            let cylinder = AxisCylinder::new(&[a, a + axis * len], r).unwrap();
            let centre = random_vector(&mut rng, 0.4);
            let half = random_vector(&mut rng, 0.1).abs() * rng.random_range(0.01..1.0);
            let bound = cylinder.box_bound_squared(centre, half);
            let mut least = f64::INFINITY;
            let corners = (0..8).map(|k| {
                let s = |b: usize| if k & b == 0 { -1.0 } else { 1.0 };
                centre + half * Vector::new(s(1), s(2), s(4))
            });
            let inside: Vec<Vector> = (0..16)
                .map(|_| {
                    centre
                        + half
                            * Vector::new(
                                rng.random_range(-1.0..1.0),
                                rng.random_range(-1.0..1.0),
                                rng.random_range(-1.0..1.0),
                            )
                })
                .collect();
            for p in corners.chain([centre]).chain(inside) {
                let d = cylinder.distance_and_gradient(p).0;
                least = least.min(d);
                assert!(
                    bound <= d * d + 1e-12,
                    "bound {bound} above {} at {p:?}",
                    d * d
                );
            }
            if bound > 0.0 {
                positive += 1;
                tight += (bound.sqrt() >= least - 2.0 * half.length()) as usize;
            }
        }
        assert!(positive > 5_000 && tight == positive, "{positive} {tight}");
    }

    /// The cylinder-box distance agrees with parry's GJK (never above it) and is 0 exactly
    /// when parry finds them intersecting, over random cylinders and boxes: apart, crossing,
    /// the cylinder inside the box and the box inside the cylinder, each often.
    #[test]
    fn cylinder_box_distance_agrees_with_gjk() {
        use parry3d_f64::shape::Cuboid;
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let (mut apart, mut meeting, mut inside, mut holding) = (0, 0, 0, 0);
        for i in 0..20_000 {
            let (half, radius): (f64, f64) =
                (rng.random_range(0.005..0.15), rng.random_range(0.005..0.1));
            let axis = random_vector(&mut rng, 1.0).normalize();
            // one case in ten a small box about the cylinder's centre, one a big box about it
            let (half_box, centre) = match i % 10 {
                0 => (
                    Vector::splat(0.3 * half.min(radius)),
                    random_vector(&mut rng, 0.1 * half.min(radius)),
                ),
                1 => (
                    Vector::splat(0.2) + random_vector(&mut rng, 0.1).abs(),
                    random_vector(&mut rng, 0.05),
                ),
                _ => (
                    random_vector(&mut rng, 0.2).abs() + Vector::splat(0.005),
                    random_vector(&mut rng, 0.35),
                ),
            };
            let seg = [centre - axis * half, centre + axis * half];
            let cylinder = AxisCylinder::new(&seg, radius).unwrap();
            let pose = parry3d_f64::math::Pose::from_parts(
                centre,
                parry3d_f64::math::Rotation::from_rotation_arc(Vector::Y, axis),
            );
            let id = parry3d_f64::math::Pose::IDENTITY;
            let (cuboid, parry_cylinder) = (Cuboid::new(half_box), Cylinder::new(half, radius));
            let gjk = parry3d_f64::query::distance(&id, &cuboid, &pose, &parry_cylinder)
                .unwrap()
                .distance;
            let meet = parry3d_f64::query::intersection_test(&id, &cuboid, &pose, &parry_cylinder)
                .unwrap()
                .intersecting;
            let closed = cylinder_box_distance(&cylinder, half_box);
            assert!(
                agrees_with_gjk(closed, gjk),
                "closed form {closed} vs {gjk}"
            );
            assert!(
                if meet { closed <= 1e-12 } else { closed > 0.0 },
                "closed form {closed}, intersecting {meet}"
            );
            let in_box = |p: Vector| p.abs().cmple(half_box).all();
            if !meet {
                apart += 1;
            } else if in_box(seg[0] - Vector::splat(radius))
                && in_box(seg[0] + Vector::splat(radius))
                && in_box(seg[1] - Vector::splat(radius))
                && in_box(seg[1] + Vector::splat(radius))
            {
                inside += 1;
            } else if (0..8).all(|k| {
                let s = |b: usize| if k & b == 0 { -1.0 } else { 1.0 };
                cylinder
                    .distance_and_gradient(half_box * Vector::new(s(1), s(2), s(4)))
                    .0
                    == 0.0
            }) {
                holding += 1;
            } else {
                meeting += 1;
            }
        }
        assert!(
            apart > 5_000 && meeting > 1_000 && inside > 500 && holding > 500,
            "{apart} {meeting} {inside} {holding}"
        );
    }

    /// Where it applies, the closed-form distance of two cylinders agrees with parry's GJK,
    /// and the point-cylinder distance of a ball's centre minus its radius too; over random
    /// pairs, the closed form applying often, touching or not.
    #[test]
    fn cylinder_pairs_and_balls_agree_with_gjk() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut v = |s: f64| random_vector(&mut rng, s);
        let (mut closed, mut touching) = (0, 0);
        for _ in 0..20_000 {
            let mut cylinder = || {
                let (half, radius) = (0.01 + v(0.1).x.abs(), 0.01 + v(0.05).x.abs());
                let axis = v(1.0).normalize();
                let centre = v(0.15);
                let pose = parry3d_f64::math::Pose::from_parts(
                    centre,
                    parry3d_f64::math::Rotation::from_rotation_arc(Vector::Y, axis),
                );
                let ours = AxisCylinder::new(&[centre - axis * half, centre + axis * half], radius);
                (ours.unwrap(), Cylinder::new(half, radius), pose)
            };
            let (a, pa, xa) = cylinder();
            let (b, pb, xb) = cylinder();
            let gjk = parry3d_f64::query::distance(&xa, &pa, &xb, &pb)
                .unwrap()
                .distance;
            if let Some(d) = cylinder_pair_distance(&a, &b) {
                assert!(agrees_with_gjk(d, gjk), "cylinders: {d} vs {gjk}");
                closed += 1;
                touching += (d == 0.0) as usize;
            }
            let (centre, radius) = (v(0.2), 0.01 + v(0.05).x.abs());
            let ball = parry3d_f64::shape::Ball::new(radius);
            let xball = parry3d_f64::math::Pose::from_translation(centre);
            let gjk = parry3d_f64::query::distance(&xa, &pa, &xball, &ball)
                .unwrap()
                .distance;
            let d = (a.distance_and_gradient(centre).0 - radius).max(0.0);
            assert!(agrees_with_gjk(d, gjk), "ball: {d} vs {gjk}");
        }
        assert!(
            closed > 1000 && touching > 300,
            "closed {closed}, touching {touching}"
        );
    }

    /// The ray-cast inside test agrees with parry's projection test (pseudo-normals) on points
    /// in and around the fixture, many of them inside and near its surface.
    #[test]
    fn inside_test_agrees_with_parrys_projection() {
        let s = crate::scenario::Scenario::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/fixture.toml"
        )))
        .unwrap();
        let (shape, _) = s.obstacles[0].shape.to_parry().unwrap();
        let mesh = shape.as_trimesh().unwrap();
        let (lo, hi) = s.obstacles[0].shape.aabb();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut inside, mut near) = (0, 0);
        for _ in 0..20_000 {
            let p = Vector::new(
                rng.random_range(lo.x - 0.01..hi.x + 0.01),
                rng.random_range(lo.y - 0.01..hi.y + 0.01),
                rng.random_range(lo.z - 0.01..hi.z + 0.01),
            );
            let expected = mesh.contains_local_point(p);
            assert_eq!(inside_closed_mesh(mesh, p), expected, "at {p:?}");
            inside += expected as usize;
            near += (mesh.distance_to_local_point(p, false) < 1e-3) as usize;
        }
        assert!(inside > 2000 && near > 200, "inside {inside}, near {near}");
    }

    /// The pruned mesh distance equals the smallest closed-form distance over all triangles,
    /// and agrees with the smallest per-triangle GJK distance, for every link at random
    /// configurations around the fixture.
    #[test]
    fn mesh_distance_is_the_smallest_triangle_distance() {
        let s = crate::scenario::Scenario::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/fixture.toml"
        )))
        .unwrap();
        let rm = RobotCollisionModel::new(s.robot.clone());
        let (mshape, mpose) = s.obstacles[0].shape.to_parry().unwrap();
        let tri = mshape.as_trimesh().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let mut kin = KinematicsData::new(&rm.robot);
        let (lo, hi) = (rm.robot.lower_limits(), rm.robot.upper_limits());
        let (mut near, mut touching) = (0, 0);
        for k in 0..60 {
            // around the task's start, goal and between, with some spread
            let w = k as f64 / 59.0;
            let q = (s.start.q * (1.0 - w) + s.goal.q * w)
                .zip_map(&lo.zip_map(&hi, |l, h| (l, h)), |q, (l, h)| {
                    (q + rng.random_range(-0.3..0.3)).clamp(l, h)
                });
            forward_kinematics(&rm.robot, &mut kin, &q);
            for sh in rm.shapes.iter().filter(|sh| sh.joints > 0) {
                let x = kin.x_wl[sh.link] * sh.x_ls;
                let seg = sh
                    .capsule
                    .0
                    .map(|p| (kin.x_wl[sh.link] * nalgebra::Point3::from(p)).coords);
                let distance = |below| {
                    mesh_distance(
                        tri,
                        &mpose,
                        sh.shape.as_ref(),
                        Solid::of(&sh.kind.0),
                        &x,
                        &seg,
                        sh.capsule.1,
                        below,
                    )
                };
                let (fast, culled) = (distance(f64::INFINITY), distance(0.03));
                assert!(
                    culled == fast || (culled == 0.03 && fast >= 0.03),
                    "{culled} {fast}"
                );
                let p12 = to_pose(&(mpose.inverse() * x));
                let brute = (0..tri.num_triangles() as u32)
                    .map(|i| {
                        parry3d_f64::query::distance(
                            &parry3d_f64::math::Pose::IDENTITY,
                            &tri.triangle(i),
                            &p12,
                            sh.shape.as_ref(),
                        )
                        .unwrap()
                        .distance
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    agrees_with_gjk(fast, brute),
                    "{}: {fast} vs {brute}",
                    sh.name
                );
                // the robot's shapes are cylinders: the same closed form on every triangle
                let local =
                    seg.map(|p| to_glam(&(mpose.inverse() * nalgebra::Point3::from(p)).coords));
                let cylinder = AxisCylinder::new(&local, sh.capsule.1).unwrap();
                let closed = (0..tri.num_triangles() as u32)
                    .map(|i| {
                        let t = tri.triangle(i);
                        let at = cylinder.at_points(&[t.a, t.b, t.c]);
                        cylinder.triangle_distance(&t, &at, f64::INFINITY).0
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    (fast - closed).abs() <= 1e-12,
                    "{}: {fast} vs every triangle's {closed}",
                    sh.name
                );
                near += (brute < 0.05) as usize;
                touching += (brute == 0.0) as usize;
            }
        }
        assert!(
            near > 20 && touching > 0,
            "near {near}, touching {touching}"
        );
    }

    /// Two fixture meshes (640 triangles each) in random relative poses, near and touching:
    /// the walk gives the least of parry's triangle-triangle distances over every pair.
    /// The closed-form triangle pair distance agrees with parry's (GJK, within its
    /// tolerance, never above it), 0 exactly when parry finds them intersecting, and with a
    /// cutoff it is the same or no less than the cutoff; the point-triangle distance is
    /// parry's projection's. Over random pairs: apart, touching, crossing, coplanar.
    #[test]
    fn triangle_pair_distance_is_parrys() {
        use parry3d_f64::query::PointQuery;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let id = parry3d_f64::math::Pose::IDENTITY;
        let (mut crossing, mut apart) = (0, 0);
        for case in 0..20_000 {
            let mut v = |s: f64| random_vector(&mut rng, s);
            let ta = Triangle::new(v(0.1), v(0.1), v(0.1));
            let off = v(0.15);
            let mut tb = Triangle::new(v(0.1) + off, v(0.1) + off, v(0.1) + off);
            if case % 10 == 0 {
                // coplanar with ta
                let n = ta.scaled_normal().normalize();
                for p in [&mut tb.a, &mut tb.b, &mut tb.c] {
                    *p -= n * (*p - ta.a).dot(n);
                }
            }
            let gjk = parry3d_f64::query::distance(&id, &ta, &id, &tb)
                .unwrap()
                .distance;
            let ours = triangle_pair_distance(&ta, &tb, f64::INFINITY);
            assert!(
                ours <= gjk + 1e-9 && ours >= gjk * (1.0 - 1e-6) - 1e-9,
                "case {case}: {ours} vs {gjk}"
            );
            if gjk == 0.0 {
                crossing += 1;
            } else {
                apart += 1;
            }
            for cut in [0.001, 0.02, 0.1] {
                let c = triangle_pair_distance(&ta, &tb, cut);
                if ours < cut {
                    assert!((c - ours).abs() <= 1e-12, "below the cutoff {c} vs {ours}");
                } else {
                    assert!(
                        c >= cut - 1e-12 && c <= ours + 1e-12,
                        "cut {cut}: {c} vs {ours}"
                    );
                }
            }
            let p = v(0.2);
            let pt = point_triangle_distance(p, &[ta.a, ta.b, ta.c]);
            let parry = ta.distance_to_local_point(p, true);
            assert!((pt - parry).abs() <= 1e-12, "point {pt} vs {parry}");
        }
        assert!(
            crossing > 100 && apart > 100,
            "{crossing} crossing, {apart} apart"
        );
    }

    /// The fixture scenario's obstacle mesh (parry shape).
    fn fixture_mesh() -> parry3d_f64::shape::SharedShape {
        let s = crate::scenario::Scenario::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/fixture.toml"
        )))
        .unwrap();
        s.obstacles[0].shape.to_parry().unwrap().0
    }

    /// A random pose: a turn of up to 3 rad about a random axis, an offset within `xy` in x
    /// and y and within `z` in z.
    fn random_pose(rng: &mut ChaCha8Rng, xy: f64, z: (f64, f64)) -> Iso3 {
        let axis = nalgebra::Unit::new_normalize(Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ));
        let off = Vec3::new(
            rng.random_range(-xy..xy),
            rng.random_range(-xy..xy),
            rng.random_range(z.0..z.1),
        );
        Iso3::from_parts(
            off.into(),
            nalgebra::Rotation3::from_axis_angle(&axis, rng.random_range(0.0..3.0)),
        )
    }

    #[test]
    fn mesh_mesh_distance_is_the_smallest_triangle_pair_distance() {
        let mshape = fixture_mesh();
        let tri = mshape.as_trimesh().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut near, mut touching) = (0, 0);
        for _ in 0..12 {
            let xa = Iso3::identity();
            let xb = random_pose(&mut rng, 0.25, (-0.1, 0.3));
            let d = mesh_mesh_distance(tri, &xa, tri, &xb, f64::INFINITY);
            let pb = to_pose(&xb);
            let mut brute = f64::INFINITY;
            for i in 0..tri.num_triangles() as u32 {
                let ta = tri.triangle(i);
                for j in 0..tri.num_triangles() as u32 {
                    let tb = tri.triangle(j);
                    let dd = parry3d_f64::query::distance(
                        &parry3d_f64::math::Pose::IDENTITY,
                        &ta,
                        &pb,
                        &tb,
                    )
                    .unwrap();
                    brute = brute.min(dd.distance);
                }
            }
            assert!((d - brute).abs() < 1e-7, "walk {d} vs every pair {brute}");
            // a `below` under the distance gives it back; above, the distance
            if d > 1e-3 {
                assert_eq!(mesh_mesh_distance(tri, &xa, tri, &xb, 0.5 * d), 0.5 * d);
                assert!((mesh_mesh_distance(tri, &xa, tri, &xb, 2.0 * d) - d).abs() < 1e-12);
                near += 1;
            } else {
                touching += 1;
            }
        }
        assert!(
            near > 2 && touching >= 2,
            "near {near}, touching {touching}"
        );
    }

    /// The conservative-advancement walk: with a constant bound `m` it certifies exactly the
    /// poses where the meshes are farther apart than `m`; with a bound that grows with the
    /// parts' distance from a line (a rotation about it), what it certifies holds at poses
    /// sampled along that rotation.
    #[test]
    fn meshes_stay_apart_only_when_they_do() {
        let mshape = fixture_mesh();
        let tri = mshape.as_trimesh().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let (mut yes, mut no, mut turned) = (0, 0, 0);
        for _ in 0..60 {
            let xa = Iso3::identity();
            let xb = random_pose(&mut rng, 0.3, (-0.1, 0.4));
            let d = mesh_mesh_distance(tri, &xa, tri, &xb, f64::INFINITY);
            for m in [0.3 * d, 0.9 * d, 1.1 * d, 3.0 * d, 0.02] {
                if (m - d).abs() < 1e-9 {
                    continue;
                }
                let apart = meshes_stay_apart(tri, &xa, tri, &xb, &|_, _, _, _| m);
                assert_eq!(apart, d > m, "distance {d}, bound {m}");
                if apart { yes += 1 } else { no += 1 }
            }
            // `b` turned by up to `angle` about a line through `o` along `u`: a point at
            // distance r from the line moves at most angle * r
            let u = nalgebra::Unit::new_normalize(Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ));
            let o = Vec3::new(
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.2..0.2),
                0.0,
            );
            let angle = rng.random_range(0.01..0.5);
            let moves =
                |_: &Vec3, _: f64, cb: &Vec3, rb: f64| angle * (u.cross(&(cb - o)).norm() + rb);
            if meshes_stay_apart(tri, &xa, tri, &xb, &moves) {
                turned += 1;
                for k in 0..=20 {
                    let turn = nalgebra::Rotation3::from_axis_angle(&u, angle * k as f64 / 20.0);
                    let x_turn = Iso3::from_parts(nalgebra::Translation3::from(o - turn * o), turn);
                    let dk = mesh_mesh_distance(tri, &xa, tri, &(x_turn * xb), f64::INFINITY);
                    assert!(dk > 0.0, "certified apart, yet touching at step {k}");
                }
            }
        }
        assert!(
            yes > 20 && no > 20 && turned > 5,
            "{yes} apart, {no} not, {turned} turned"
        );
    }
}
