//! The convex hull of a mesh as a support map whose support function climbs the hull's
//! vertex graph, for the exact checker's hull bounds (one GJK query bounds a mesh pair's
//! distance from below).
//!
//! parry's `ConvexPolyhedron` answers a support query by scanning every vertex, and GJK asks
//! one per iteration on each side: the Robotiq FT 300 sensor of the MotionBenchMaker UR5 has
//! 4,042 hull vertices, its gripper base 781, so scans dominated the planner's time. A linear
//! function over a convex polytope has no local maximum on the vertex graph other than the
//! global one (every vertex's edges span a cone holding the polytope), so walking to a better
//! neighbour until none is better finds the support vertex exactly; starting from the support
//! vertex of a nearby direction (a cube map of 384 directions, looked up in constant time),
//! the walk is a step or two.

use crate::math::{Iso3, to_pose};
use parry3d_f64::math::Vector;
use parry3d_f64::shape::SupportMap;

/// A convex hull with a hill-climbing support function (coordinates in the frame of the
/// points it was built from).
#[derive(Debug, Clone)]
pub struct ConvexHull {
    points: Vec<Vector>,
    /// Neighbours of vertex `i`: `neighbours[first[i]..first[i + 1]]`.
    first: Vec<u32>,
    neighbours: Vec<u32>,
    /// Where a walk starts: for each cell of a cube map of directions ([`CELLS`] by
    /// [`CELLS`] on each face of the cube), the support vertex of the cell's centre.
    starts: Vec<u32>,
}

impl ConvexHull {
    /// The hull of `points`; none when they span no volume (a flat or degenerate set), where
    /// parry's hull fails or has no interior.
    pub fn of_points(points: &[Vector]) -> Option<Self> {
        let (vertices, faces) = parry3d_f64::transformation::try_convex_hull(points).ok()?;
        if vertices.len() < 4 || faces.len() < 4 {
            return None;
        }
        // volume (six times, from the first vertex): zero for a flat hull
        let o = vertices[0];
        let volume: f64 = faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| vertices[i as usize] - o);
                a.dot(b.cross(c))
            })
            .sum();
        let (lo, hi) = vertices.iter().fold(
            (
                Vector::splat(f64::INFINITY),
                Vector::splat(f64::NEG_INFINITY),
            ),
            |(lo, hi), v| (lo.min(*v), hi.max(*v)),
        );
        let diagonal = (hi - lo).length();
        if volume.abs() <= 1e-12 * diagonal.powi(3) || volume.is_nan() {
            return None;
        }
        let n = vertices.len();
        let mut adjacent: Vec<Vec<u32>> = vec![Vec::new(); n];
        for f in &faces {
            for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
                adjacent[a as usize].push(b);
                adjacent[b as usize].push(a);
            }
        }
        let mut first = Vec::with_capacity(n + 1);
        let mut neighbours = Vec::new();
        for mut list in adjacent {
            list.sort_unstable();
            list.dedup();
            first.push(neighbours.len() as u32);
            neighbours.extend(list);
        }
        first.push(neighbours.len() as u32);
        let scan = |d: Vector| {
            (0..n)
                .max_by(|&i, &j| vertices[i].dot(d).total_cmp(&vertices[j].dot(d)))
                .unwrap_or(0) as u32
        };
        let mut starts = Vec::with_capacity(6 * CELLS * CELLS);
        for face in 0..6 {
            for i in 0..CELLS {
                for j in 0..CELLS {
                    let centre = |k: usize| -1.0 + (2 * k + 1) as f64 / CELLS as f64;
                    starts.push(scan(cube_direction(face, centre(i), centre(j))));
                }
            }
        }
        Some(ConvexHull {
            points: vertices,
            first,
            neighbours,
            starts,
        })
    }

    /// The hull's vertices.
    pub fn vertices(&self) -> &[Vector] {
        &self.points
    }

    /// The index of a vertex farthest along `dir` (any length).
    pub fn support_index(&self, dir: Vector) -> usize {
        let mut at = self.starts[cube_cell(dir)] as usize;
        let mut best = self.points[at].dot(dir);
        loop {
            let mut moved = false;
            let (lo, hi) = (self.first[at] as usize, self.first[at + 1] as usize);
            for &nb in &self.neighbours[lo..hi] {
                let v = self.points[nb as usize].dot(dir);
                if v > best {
                    best = v;
                    at = nb as usize;
                    moved = true;
                }
            }
            if !moved {
                return at;
            }
        }
    }
}

/// Cells along each edge of a face of the cube map of [`ConvexHull`]'s start vertices.
const CELLS: usize = 8;

/// The direction through the point `(u, v)` (each in `[-1, 1]`) of face `face` of the cube:
/// faces `0, 1, 2` are `+x, +y, +z`, `3, 4, 5` their opposites; `u, v` run along the next two
/// axes in cyclic order.
fn cube_direction(face: usize, u: f64, v: f64) -> Vector {
    let axis = face % 3;
    let sign = if face < 3 { 1.0 } else { -1.0 };
    let mut d = Vector::ZERO;
    d[axis] = sign;
    d[(axis + 1) % 3] = u;
    d[(axis + 2) % 3] = v;
    d
}

/// The cell of the cube map that `dir` passes through (any non-zero length; zero or NaN: 0).
fn cube_cell(dir: Vector) -> usize {
    let a = dir.abs();
    let axis = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    let m = a[axis];
    if m <= 0.0 || m.is_nan() {
        return 0;
    }
    let face = if dir[axis] >= 0.0 { axis } else { axis + 3 };
    let cell = |c: f64| (((c / m + 1.0) * 0.5 * CELLS as f64) as usize).min(CELLS - 1);
    (face * CELLS + cell(dir[(axis + 1) % 3])) * CELLS + cell(dir[(axis + 2) % 3])
}

impl SupportMap for ConvexHull {
    #[inline]
    fn local_support_point(&self, dir: Vector) -> Vector {
        self.points[self.support_index(dir)]
    }
}

/// A lower bound on the distance between two convex shapes given by their support maps,
/// placed at `x_a` and `x_b` (m; 0 when they meet or GJK does not converge): the gap between
/// the shapes along the separating direction GJK ends with (each shape's support along it),
/// which holds whatever GJK's accuracy. GJK's own figure is the distance of a pair of points it
/// found, which against a curved shape (a ball, a cylinder) it can leave well above the truth
/// when it stops for want of progress (2.4e-6 relative seen against a ball).
pub fn support_distance(a: &dyn SupportMap, x_a: &Iso3, b: &dyn SupportMap, x_b: &Iso3) -> f64 {
    use parry3d_f64::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
    let pos12 = to_pose(x_a).inv_mul(&to_pose(x_b));
    let dir = -pos12.translation;
    let dir = if dir.length_squared() > 1e-24 {
        dir.normalize()
    } else {
        Vector::X
    };
    let mut simplex = VoronoiSimplex::new();
    simplex.reset(CsoPoint::from_shapes(&pos12, a, b, dir));
    match gjk::closest_points(&pos12, a, b, f64::MAX, true, &mut simplex) {
        GJKResult::ClosestPoints(pa, pb, n) => {
            // `n` points from `a` to `b` (frame of `a`)
            let gap = b.support_point(&pos12, -n).dot(n) - a.local_support_point(n).dot(n);
            gap.min((pb - pa).length()).max(0.0)
        }
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::shape::ConvexPolyhedron;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The climbing support agrees with a scan of every vertex (parry's `ConvexPolyhedron`),
    /// in value, over random point clouds (round ones with thousands of hull vertices, and
    /// boxes with coplanar faces) and random directions; and the distance through it is the
    /// polyhedron's, to another hull and to a ball, never above it.
    #[test]
    fn climbing_support_is_the_scan_support() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for case in 0..40 {
            let n = if case % 2 == 0 { 3000 } else { 200 };
            let pts: Vec<Vector> = (0..n)
                .map(|_| {
                    let v = Vector::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    );
                    match case % 4 {
                        // a sphere's surface (every point on the hull)
                        0 => v.normalize() * 0.05,
                        // a flattened cloud
                        1 => v * Vector::new(0.3, 0.1, 0.02),
                        // a box's faces: points snapped to one face (coplanar hull faces)
                        2 => {
                            let mut w = v;
                            let k = (case / 4) % 3;
                            w[k] = w[k].signum();
                            w * 0.1
                        }
                        _ => v * 0.2,
                    }
                })
                .collect();
            let hull = ConvexHull::of_points(&pts).expect("a solid cloud");
            let (v, f) = parry3d_f64::transformation::convex_hull(&pts);
            let poly = ConvexPolyhedron::from_convex_mesh(v, &f).expect("a polyhedron");
            for _ in 0..200 {
                let d = Vector::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                let ours = hull.local_support_point(d).dot(d);
                let scan = poly.local_support_point(d).dot(d);
                assert!(
                    (ours - scan).abs() <= 1e-12,
                    "case {case}: {ours} vs {scan}"
                );
            }
            let x_a = Iso3::identity();
            let x_b = Iso3::new(
                nalgebra::Vector3::new(0.5, 0.1, -0.2),
                nalgebra::Vector3::new(0.3, -0.7, 1.1),
            );
            let ours = support_distance(&hull, &x_a, &hull, &x_b);
            let parrys = parry3d_f64::query::distance(&to_pose(&x_a), &poly, &to_pose(&x_b), &poly)
                .unwrap()
                .distance;
            assert!(
                ours <= parrys + 1e-12 && ours >= parrys - 1e-9,
                "case {case}: {ours} vs {parrys}"
            );
            // against a ball (where GJK's own figure can stay above the truth): never above
            // parry's exact distance (the centre's projection), and near it
            let ball = parry3d_f64::shape::Ball::new(0.07);
            let ours = support_distance(&hull, &x_a, &ball, &x_b);
            let exact = parry3d_f64::query::distance(&to_pose(&x_a), &poly, &to_pose(&x_b), &ball)
                .unwrap()
                .distance;
            assert!(
                ours <= exact + 1e-12 && ours >= exact * (1.0 - 1e-4) - 1e-9,
                "case {case}: ball {ours} vs {exact}"
            );
        }
    }

    /// A flat set has no hull.
    #[test]
    fn a_flat_set_has_no_hull() {
        let pts: Vec<Vector> = (0..50)
            .map(|i| Vector::new((i % 7) as f64, (i / 7) as f64, 0.0))
            .collect();
        assert!(ConvexHull::of_points(&pts).is_none());
    }
}
