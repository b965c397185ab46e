//! Sphere envelopes of obstacles.
//!
//! The planner (Chen et al. 2023, Sec. 3.2) never looks at an obstacle's true shape: it sees
//! spheres. The rule of the paper:
//!
//! - a **complex** obstacle (a mesh, a point cloud) is enveloped by **one** sphere, its minimal
//!   bounding sphere ([`points_envelope`], [`minimal_bounding_sphere`]);
//! - a **regular** obstacle (a cuboid such as the 60 x 60 x 300 mm beam) is enveloped by a
//!   **series** of spheres along its longest axis ([`cuboid_series`]); a ball is its own
//!   envelope ([`ball`]);
//! - each joint is repelled by the sphere nearest to it **and the one adjacent to it**, so a
//!   series is returned ordered along its axis: spheres `i` and `i + 1` are neighbours.
//!
//! Every envelope contains its obstacle completely. Units: metres.

use crate::math::{Iso3, Vec3};
use rand::SeedableRng;
use rand::seq::SliceRandom;

/// A sphere (metres).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sphere {
    /// The centre, in the frame the sphere was built in (the world frame for obstacles).
    /// Serialized as `[x, y, z]`.
    #[serde(with = "vec3_serde")]
    pub center: Vec3,
    /// The radius, `>= 0`.
    pub radius: f64,
}

impl Sphere {
    /// Whether a point lies inside the sphere or on its boundary, up to a tolerance.
    ///
    /// # Arguments
    /// * `p` - the point, in the sphere's frame.
    /// * `tol` - how far outside the boundary (metres) still counts as inside.
    ///
    /// # Returns
    /// `true` when `|p - center| <= radius + tol`.
    pub fn contains(&self, p: &Vec3, tol: f64) -> bool {
        (p - self.center).norm() <= self.radius + tol
    }
}

/// Serde for [`Vec3`] as `[x, y, z]` (the layout nalgebra's own `serde-serialize` uses),
/// so that [`Sphere`] does not need that nalgebra feature.
mod vec3_serde {
    use crate::math::Vec3;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &Vec3, s: S) -> Result<S::Ok, S::Error> {
        [v.x, v.y, v.z].serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec3, D::Error> {
        <[f64; 3]>::deserialize(d).map(Vec3::from)
    }
}

// ---------------------------------------------------------------------------------------------
// Minimal bounding sphere (Welzl)
// ---------------------------------------------------------------------------------------------

/// Seed of the shuffle in [`minimal_bounding_sphere`]: fixed, so results are reproducible.
const SHUFFLE_SEED: u64 = 0x0A9F_E1E5_5EED;

/// Relative tolerance (times the largest coordinate magnitude) of the containment tests inside
/// Welzl's algorithm: points this close outside the current ball do not trigger a rebuild.
const LOOP_TOL_REL: f64 = 1e-12;

/// Relative slack added to a returned radius, so containment survives rounding.
const SLACK_REL: f64 = 1e-12;

/// Below this sine-like measure, 3 points count as collinear and 4 as coplanar.
const DEGENERATE_REL: f64 = 1e-10;

/// The ball that contains nothing (start of Welzl's recursion with no support point).
const EMPTY: Sphere = Sphere {
    center: Vec3::new(0.0, 0.0, 0.0),
    radius: f64::NEG_INFINITY,
};

/// Computes the exact minimal sphere enclosing a set of points (Welzl's algorithm).
///
/// A copy of the points is shuffled with a fixed seed, which makes the expected running time
/// linear and the result deterministic (the same input gives the same output bit for bit).
/// The recursion is bounded: each level adds one support point, and a ball with 4 support
/// points is computed directly, so the depth never exceeds 4.
///
/// Degenerate input is handled: one point (or duplicates of it) gives radius 0; collinear
/// triples and coplanar quadruples of support points fall back to the smallest ball spanned by
/// a subset of them. The returned radius is the largest distance from the centre to an input
/// point, enlarged by a relative `1e-12`, so [`Sphere::contains`] with `tol = 0` holds for
/// every input point.
///
/// # Arguments
/// * `points` - the points (finite coordinates; a non-finite coordinate gives an unspecified,
///   possibly NaN, sphere, but never a panic).
///
/// # Returns
/// The minimal enclosing sphere, or `None` when `points` is empty.
pub fn minimal_bounding_sphere(points: &[Vec3]) -> Option<Sphere> {
    if points.is_empty() {
        return None;
    }
    let mut pts = points.to_vec();
    pts.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(SHUFFLE_SEED));
    let scale = points.iter().map(|p| p.amax()).fold(0.0, f64::max);
    let center = welzl(&pts, &[], LOOP_TOL_REL * scale).center;
    let r = points
        .iter()
        .map(|p| (p - center).norm())
        .fold(0.0, f64::max);
    Some(Sphere {
        center,
        radius: r + SLACK_REL * r,
    })
}

/// The smallest ball enclosing `pts` with every point of `support` (at most 3) on its boundary.
fn welzl(pts: &[Vec3], support: &[Vec3], tol: f64) -> Sphere {
    let mut ball = sphere_through(support);
    for (i, p) in pts.iter().enumerate() {
        if ball.contains(p, tol) {
            continue;
        }
        let mut s = [Vec3::zeros(); 4];
        s[..support.len()].copy_from_slice(support);
        s[support.len()] = *p;
        let s = &s[..=support.len()];
        ball = if s.len() == 4 {
            sphere_through(s)
        } else {
            welzl(&pts[..i], s, tol)
        };
    }
    ball
}

/// The smallest ball with all of `s` (0 to 4 points) on its boundary; for degenerate sets
/// (collinear 3, coplanar 4) the smallest ball containing them. Extra points are ignored.
fn sphere_through(s: &[Vec3]) -> Sphere {
    match *s {
        [] => EMPTY,
        [a] => Sphere {
            center: a,
            radius: 0.0,
        },
        [a, b] => diametral(a, b),
        [a, b, c] => circumcircle(a, b, c),
        [a, b, c, d, ..] => circumsphere(a, b, c, d),
    }
}

/// The ball with segment `ab` as a diameter.
fn diametral(a: Vec3, b: Vec3) -> Sphere {
    let center = (a + b) * 0.5;
    Sphere {
        center,
        radius: (a - center).norm().max((b - center).norm()),
    }
}

/// A ball around `center` just reaching the farthest of `pts`.
fn reaching(center: Vec3, pts: &[Vec3]) -> Sphere {
    let radius = pts.iter().map(|p| (p - center).norm()).fold(0.0, f64::max);
    Sphere { center, radius }
}

/// The smallest ball through 3 points (centre in their plane); collinear points give the
/// diametral ball of the farthest pair.
fn circumcircle(a: Vec3, b: Vec3, c: Vec3) -> Sphere {
    let (u, v) = (b - a, c - a);
    let w = u.cross(&v);
    let (u2, v2, w2) = (u.norm_squared(), v.norm_squared(), w.norm_squared());
    if w2 <= DEGENERATE_REL * DEGENERATE_REL * u2 * v2 {
        return [diametral(a, b), diametral(a, c), diametral(b, c)]
            .into_iter()
            .fold(EMPTY, |m, s| if s.radius > m.radius { s } else { m });
    }
    let center = a + (v * u2 - u * v2).cross(&w) / (2.0 * w2);
    reaching(center, &[a, b, c])
}

/// The sphere through 4 points; nearly coplanar points give the smallest ball containing them.
fn circumsphere(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> Sphere {
    let (u, v, t) = (b - a, c - a, d - a);
    let det = u.dot(&v.cross(&t));
    let pts = [a, b, c, d];
    if det.abs() <= DEGENERATE_REL * u.norm() * v.norm() * t.norm() {
        // The minimal ball of 4 coplanar points is spanned by 2 or 3 of them.
        let pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
            .map(|(i, j)| diametral(pts[i], pts[j]).center);
        let triples = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
            .map(|(i, j, k)| circumcircle(pts[i], pts[j], pts[k]).center);
        return pairs
            .into_iter()
            .chain(triples)
            .map(|c| reaching(c, &pts))
            .fold(
                Sphere {
                    radius: f64::INFINITY,
                    ..EMPTY
                },
                |m, s| {
                    if s.radius < m.radius { s } else { m }
                },
            );
    }
    let x = (v.cross(&t) * u.norm_squared()
        + t.cross(&u) * v.norm_squared()
        + u.cross(&v) * t.norm_squared())
        / (2.0 * det);
    reaching(a + x, &pts)
}

// ---------------------------------------------------------------------------------------------
// Envelopes
// ---------------------------------------------------------------------------------------------

/// The most spheres the automatic count of [`cuboid_series`] gives (for very slender boxes).
pub const MAX_AUTO_COUNT: usize = 64;

/// How [`cuboid_series`] splits a box.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SeriesOptions {
    /// The number of spheres `n`: the longest axis is split into `n` equal slabs, one sphere
    /// per slab. `None` (the default) picks `n = ceil(longest / second-longest extent)`, so the
    /// slabs are roughly cubic, capped at [`MAX_AUTO_COUNT`]. `Some(0)` counts as 1.
    pub count: Option<usize>,
    /// How much each sphere reaches into its neighbours' slabs, as a fraction `f` of the slab
    /// length: sphere `i` covers its slab lengthened by `f` slab lengths, `f / 2` at each end
    /// (so the covered slabs of neighbours overlap by `f` slab lengths; `f = 1` reaches the
    /// neighbours' centres). Default `0`: the spheres just cover the box. Negative or NaN
    /// counts as 0 (the box is always covered).
    pub overlap: f64,
}

/// Envelopes a cuboid ("regular" obstacle) by a series of spheres along its longest axis.
///
/// The longest local axis (ties broken towards x, then y) of length `L` is split into `n` equal
/// slabs of length `s = L / n` (see [`SeriesOptions`] for `n`). Sphere `i` is centred at the
/// centre of slab `i` and its radius is half the diagonal of that slab lengthened to
/// `s * (1 + overlap)`: `r = sqrt((s (1 + overlap) / 2)^2 + b^2 + c^2)`, with `b`, `c` the
/// other two half extents, enlarged by a relative `1e-12` against rounding. As the slabs tile
/// the box, the spheres cover it completely; with `overlap > 0` the end spheres reach past the
/// box ends. No input is rejected; a zero-size box gives zero-radius spheres.
///
/// # Arguments
/// * `pose` - the pose of the box's centre frame in the world, `X_WB`.
/// * `half_extents` - the half sizes along the box's local x, y, z (metres; signs ignored).
/// * `opts` - sphere count and overlap.
///
/// # Returns
/// The `n` spheres in world coordinates, ordered along the longest local axis from its
/// negative to its positive end: spheres `i` and `i + 1` are neighbours.
pub fn cuboid_series(pose: &Iso3, half_extents: &Vec3, opts: &SeriesOptions) -> Vec<Sphere> {
    let h = half_extents.abs();
    let axis = h.imax();
    let (b, c) = (h[(axis + 1) % 3], h[(axis + 2) % 3]);
    let half_len = h[axis];
    let n = match opts.count {
        Some(n) => n.max(1),
        None => auto_count(half_len, b.max(c)),
    };
    let slab = 2.0 * half_len / n as f64;
    let reach = 0.5 * slab * (1.0 + opts.overlap.max(0.0));
    let radius = (reach * reach + b * b + c * c).sqrt();
    let radius = radius + SLACK_REL * radius;
    (0..n)
        .map(|i| {
            let mut local = Vec3::zeros();
            local[axis] = -half_len + (i as f64 + 0.5) * slab;
            Sphere {
                center: pose.transform_point(&local.into()).coords,
                radius,
            }
        })
        .collect()
}

/// Envelopes a cylinder (a "regular" obstacle) by a series of spheres along its axis, the
/// local z axis of `pose` (URDF convention), like [`cuboid_series`] along a box: the axis of
/// length `L` is split into `n` equal slabs of length `s = L / n` (`n` from [`SeriesOptions`];
/// automatic: `ceil(L / (2 radius))`, so the slabs are about as long as wide), and sphere `i`,
/// centred at the centre of slab `i`, holds that slab of the cylinder lengthened to
/// `s * (1 + overlap)`: `r = sqrt((s (1 + overlap) / 2)^2 + radius^2)`, enlarged by a
/// relative `1e-12`. The spheres cover the cylinder; they are ordered along the axis from its
/// negative end (neighbours adjacent).
pub fn cylinder_series(pose: &Iso3, radius: f64, length: f64, opts: &SeriesOptions) -> Vec<Sphere> {
    let half_len = 0.5 * length.abs();
    let n = match opts.count {
        Some(n) => n.max(1),
        None => auto_count(half_len, radius.abs()),
    };
    let slab = 2.0 * half_len / n as f64;
    let reach = 0.5 * slab * (1.0 + opts.overlap.max(0.0));
    let r = reach.hypot(radius);
    let r = r + SLACK_REL * r;
    (0..n)
        .map(|i| Sphere {
            center: pose
                .transform_point(&nalgebra::Point3::new(
                    0.0,
                    0.0,
                    -half_len + (i as f64 + 0.5) * slab,
                ))
                .coords,
            radius: r,
        })
        .collect()
}

/// `ceil(longest / second)` in `1..=MAX_AUTO_COUNT`, forgiving rounding (300 / 60 is 5).
fn auto_count(longest: f64, second: f64) -> usize {
    if longest.is_nan() || longest <= 0.0 {
        return 1;
    }
    // An `as` cast saturates: +inf (second == 0) becomes usize::MAX, NaN becomes 0.
    (((longest / second) - 1e-9).ceil() as usize).clamp(1, MAX_AUTO_COUNT)
}

/// Envelopes a ball: the ball itself.
///
/// # Arguments
/// * `center` - the ball's centre in the world (metres).
/// * `radius` - its radius (metres).
///
/// # Returns
/// A single sphere equal to the ball.
pub fn ball(center: Vec3, radius: f64) -> Vec<Sphere> {
    vec![Sphere { center, radius }]
}

/// Envelopes a "complex" obstacle (a mesh's vertices, a point cloud) by one sphere, its
/// minimal bounding sphere (see [`minimal_bounding_sphere`]).
///
/// # Arguments
/// * `points` - the obstacle's points in the world (metres), e.g. a mesh's vertices.
///
/// # Returns
/// One sphere containing every point, or an empty vector when there are no points.
pub fn points_envelope(points: &[Vec3]) -> Vec<Sphere> {
    minimal_bounding_sphere(points).into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Rot3, iso_from_xyz_rpy};
    use nalgebra::Matrix3;
    use proptest::prelude::*;
    use rand::RngExt;
    use rand_chacha::ChaCha8Rng;

    const TOL: f64 = 1e-12;

    fn rng(seed: u64) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(seed)
    }

    fn rand_vec(r: &mut ChaCha8Rng, lo: f64, hi: f64) -> Vec3 {
        Vec3::new(
            r.random_range(lo..hi),
            r.random_range(lo..hi),
            r.random_range(lo..hi),
        )
    }

    // ----- cuboid series -------------------------------------------------------------------

    /// Test boxes: (name, pose, half extents).
    fn boxes() -> Vec<(String, Iso3, Vec3)> {
        let mut v = vec![
            // The paper's beam, 60 x 60 x 300 mm, standing at z in [0, 0.3].
            (
                "beam".to_string(),
                iso_from_xyz_rpy([0.25, -0.30, 0.15], [0.0, 0.0, 0.0]),
                Vec3::new(0.03, 0.03, 0.15),
            ),
            (
                "plate".to_string(),
                iso_from_xyz_rpy([-0.1, 0.4, 0.02], [0.0, 0.1, 0.3]),
                Vec3::new(0.2, 0.15, 0.005),
            ),
            (
                "cube".to_string(),
                iso_from_xyz_rpy([0.5, 0.5, 0.5], [0.0, 0.0, 0.0]),
                Vec3::new(0.1, 0.1, 0.1),
            ),
        ];
        let mut r = rng(7);
        for k in 0..4 {
            let rpy = [
                r.random_range(-3.1..3.1),
                r.random_range(-1.5..1.5),
                r.random_range(-3.1..3.1),
            ];
            let xyz = rand_vec(&mut r, -1.0, 1.0);
            v.push((
                format!("rotated{k}"),
                iso_from_xyz_rpy([xyz.x, xyz.y, xyz.z], rpy),
                rand_vec(&mut r, 0.01, 0.4),
            ));
        }
        v
    }

    /// The 8 vertices and a `m x m` grid on each of the 6 faces of a box, in the world.
    fn box_surface(pose: &Iso3, h: &Vec3, m: usize) -> Vec<Vec3> {
        let mut pts = Vec::new();
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    pts.push(Vec3::new(sx * h.x, sy * h.y, sz * h.z));
                }
            }
        }
        let t = |i: usize| -1.0 + 2.0 * i as f64 / (m - 1) as f64;
        for axis in 0..3 {
            let (j, k) = ((axis + 1) % 3, (axis + 2) % 3);
            for side in [-1.0, 1.0] {
                for a in 0..m {
                    for b in 0..m {
                        let mut p = Vec3::zeros();
                        p[axis] = side * h[axis];
                        p[j] = t(a) * h[j];
                        p[k] = t(b) * h[k];
                        pts.push(p);
                    }
                }
            }
        }
        pts.iter()
            .map(|p| pose.transform_point(&(*p).into()).coords)
            .collect()
    }

    /// The first point not covered by the union of the spheres.
    fn uncovered(spheres: &[Sphere], pts: &[Vec3], tol: f64) -> Option<Vec3> {
        pts.iter()
            .find(|p| !spheres.iter().any(|s| s.contains(p, tol)))
            .copied()
    }

    #[test]
    fn series_covers_every_box_completely_and_is_ordered() {
        for (name, pose, h) in boxes() {
            let surface = box_surface(&pose, &h, 25);
            let axis = h.imax();
            let dir = pose.rotation * Vec3::ith(axis, 1.0);
            for count in std::iter::once(None).chain((1..=8).map(Some)) {
                for overlap in [0.0, 0.25, 1.0] {
                    let opts = SeriesOptions { count, overlap };
                    let s = cuboid_series(&pose, &h, &opts);
                    let ctx = format!("{name} {opts:?}");
                    if let Some(n) = count {
                        assert_eq!(s.len(), n, "{ctx}");
                    }
                    if let Some(p) = uncovered(&s, &surface, TOL) {
                        panic!("{ctx}: {p:?} not covered");
                    }
                    // The radius slack makes even the exact vertices covered with no tolerance.
                    if let Some(p) = uncovered(&s, &surface[..8], 0.0) {
                        panic!("{ctx}: vertex {p:?} not covered with tol 0");
                    }
                    // Ordered along the axis, equally spaced, centred on the axis line.
                    let slab = 2.0 * h[axis] / s.len() as f64;
                    let centre = pose.translation.vector;
                    for (i, sp) in s.iter().enumerate() {
                        let along = (sp.center - centre).dot(&dir);
                        let expect = -h[axis] + (i as f64 + 0.5) * slab;
                        assert!(
                            (along - expect).abs() < 1e-12,
                            "{ctx}: sphere {i} at {along}"
                        );
                        let off = (sp.center - centre) - dir * along;
                        assert!(off.norm() < 1e-12, "{ctx}: sphere {i} off the axis");
                        assert!(sp.radius.is_finite() && sp.radius >= 0.0, "{ctx}");
                    }
                    for w in s.windows(2) {
                        assert!((w[1].center - w[0].center).dot(&dir) > 0.0, "{ctx}");
                    }
                }
            }
        }
    }

    /// The cylinder series covers the cylinder's surface (its rims, sides and end faces,
    /// densely sampled; a sphere holding a closed convex surface holds the solid too), for
    /// slender, squat and tilted cylinders and every count and overlap, ordered along the
    /// axis; without overlap, shrunk by a millimetre it no longer does.
    #[test]
    fn cylinder_series_covers_the_cylinder_and_is_ordered() {
        let tilted = iso_from_xyz_rpy([0.3, -0.2, 0.4], [0.3, -0.7, 1.1]);
        for (radius, length) in [(0.03, 0.6), (0.1, 0.05), (0.05, 0.1)] {
            let mut surface = Vec::new();
            for i in 0..=24 {
                let z = -0.5 * length + length * i as f64 / 24.0;
                for j in 0..48 {
                    let a = std::f64::consts::TAU * j as f64 / 48.0;
                    for rho in [radius, 0.5 * radius] {
                        let on_end = i == 0 || i == 24;
                        if rho < radius && !on_end {
                            continue;
                        }
                        let p = nalgebra::Point3::new(rho * a.cos(), rho * a.sin(), z);
                        surface.push((tilted * p).coords);
                    }
                }
            }
            let dir = tilted.rotation * Vec3::z();
            for count in std::iter::once(None).chain((1..=6).map(Some)) {
                for overlap in [0.0, 0.5] {
                    let opts = SeriesOptions { count, overlap };
                    let s = cylinder_series(&tilted, radius, length, &opts);
                    let ctx = format!("r {radius} l {length} {opts:?}");
                    if let Some(n) = count {
                        assert_eq!(s.len(), n, "{ctx}");
                    }
                    if let Some(p) = uncovered(&s, &surface, 0.0) {
                        panic!("{ctx}: {p:?} not covered");
                    }
                    for w in s.windows(2) {
                        assert!((w[1].center - w[0].center).dot(&dir) > 0.0, "{ctx}");
                    }
                    let shrunk: Vec<Sphere> = s
                        .iter()
                        .map(|sp| Sphere {
                            radius: sp.radius - 1e-3,
                            ..*sp
                        })
                        .collect();
                    // (just covering without overlap: the rims at the slab ends are on the
                    // spheres)
                    if overlap == 0.0 {
                        assert!(uncovered(&shrunk, &surface, 0.0).is_some(), "{ctx}");
                    }
                }
            }
            let auto = cylinder_series(&tilted, radius, length, &SeriesOptions::default());
            assert_eq!(
                auto.len(),
                ((length / (2.0 * radius)) - 1e-9).ceil().max(1.0) as usize
            );
        }
    }

    #[test]
    fn shrunken_series_leaves_box_uncovered() {
        // The coverage check is not vacuous: the radii are tight (to 1e-9 m) at the vertices.
        for (name, pose, h) in boxes() {
            let surface = box_surface(&pose, &h, 25);
            for count in [None, Some(1), Some(3)] {
                let mut s = cuboid_series(
                    &pose,
                    &h,
                    &SeriesOptions {
                        count,
                        overlap: 0.0,
                    },
                );
                for sp in &mut s {
                    sp.radius -= 1e-9;
                }
                assert!(uncovered(&s, &surface, TOL).is_some(), "{name} {count:?}");
            }
        }
    }

    #[test]
    fn beam_gets_five_spheres_of_52_mm() {
        let pose = iso_from_xyz_rpy([0.25, -0.30, 0.15], [0.0, 0.0, 0.0]);
        let s = cuboid_series(
            &pose,
            &Vec3::new(0.03, 0.03, 0.15),
            &SeriesOptions::default(),
        );
        assert_eq!(s.len(), 5);
        let r = (3.0f64 * 0.03 * 0.03).sqrt();
        for (i, sp) in s.iter().enumerate() {
            assert!((sp.radius - r).abs() < 1e-12, "radius {}", sp.radius);
            let z = 0.03 + 0.06 * i as f64;
            assert!((sp.center - Vec3::new(0.25, -0.30, z)).norm() < 1e-12);
        }
        // Overlap 1: the covered slab doubles, so the radius grows to sqrt(0.06^2 + 2 0.03^2).
        let s = cuboid_series(
            &pose,
            &Vec3::new(0.03, 0.03, 0.15),
            &SeriesOptions {
                count: None,
                overlap: 1.0,
            },
        );
        let r1 = (0.06f64 * 0.06 + 2.0 * 0.03 * 0.03).sqrt();
        assert!((s[0].radius - r1).abs() < 1e-12);
    }

    #[test]
    fn automatic_count_rule() {
        let id = Iso3::identity();
        let count = |h: Vec3| cuboid_series(&id, &h, &SeriesOptions::default()).len();
        assert_eq!(count(Vec3::new(0.1, 0.1, 0.1)), 1); // cube
        assert_eq!(count(Vec3::new(0.2, 0.15, 0.005)), 2); // plate 0.4 x 0.3 x 0.01
        assert_eq!(count(Vec3::new(0.15, 0.03, 0.03)), 5); // beam along x
        assert_eq!(count(Vec3::new(0.03, 0.151, 0.03)), 6); // just over 5
        assert_eq!(count(Vec3::new(0.01, 0.07, 0.01)), 7); // 0.07 / 0.01 rounds to 7.000000000000001
        assert_eq!(count(Vec3::new(1.0, 0.001, 0.0)), MAX_AUTO_COUNT); // capped
    }

    #[test]
    fn degenerate_boxes_never_give_nan() {
        let pose = iso_from_xyz_rpy([1.0, 2.0, 3.0], [0.1, 0.2, 0.3]);
        let s = cuboid_series(&pose, &Vec3::zeros(), &SeriesOptions::default());
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].radius, 0.0);
        assert!((s[0].center - Vec3::new(1.0, 2.0, 3.0)).norm() < 1e-15);
        let z = cuboid_series(
            &pose,
            &Vec3::zeros(),
            &SeriesOptions {
                count: Some(3),
                overlap: 1.0,
            },
        );
        assert!(
            z.iter()
                .all(|s| s.radius == 0.0 && s.center.iter().all(|c| c.is_finite()))
        );
        // A segment (two zero extents), a count of 0, a negative and a NaN overlap.
        let seg = Vec3::new(0.0, 0.5, 0.0);
        for opts in [
            SeriesOptions::default(),
            SeriesOptions {
                count: Some(0),
                overlap: 0.0,
            },
            SeriesOptions {
                count: Some(4),
                overlap: -0.5,
            },
            SeriesOptions {
                count: Some(4),
                overlap: f64::NAN,
            },
        ] {
            let s = cuboid_series(&pose, &seg, &opts);
            assert!(!s.is_empty());
            assert!(
                s.iter()
                    .all(|s| s.radius.is_finite() && s.center.iter().all(|c| c.is_finite()))
            );
            assert!(
                uncovered(&s, &box_surface(&pose, &seg, 25), TOL).is_none(),
                "{opts:?}"
            );
        }
        // Negative half extents are read as their magnitudes.
        let a = cuboid_series(
            &pose,
            &Vec3::new(-0.1, 0.2, -0.3),
            &SeriesOptions::default(),
        );
        let b = cuboid_series(&pose, &Vec3::new(0.1, 0.2, 0.3), &SeriesOptions::default());
        assert_eq!(a, b);
    }

    #[test]
    fn ball_and_points_envelopes() {
        let c = Vec3::new(0.1, 0.2, 0.3);
        assert_eq!(
            ball(c, 0.05),
            vec![Sphere {
                center: c,
                radius: 0.05
            }]
        );
        assert!(points_envelope(&[]).is_empty());
        let pts = [
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.0, 0.5, 0.0),
        ];
        let e = points_envelope(&pts);
        assert_eq!(e.len(), 1);
        assert!((e[0].radius - 1.0).abs() < 1e-11 && e[0].center.norm() < 1e-12);
    }

    #[test]
    fn sphere_contains_with_tolerance() {
        let s = Sphere {
            center: Vec3::new(1.0, 0.0, 0.0),
            radius: 0.5,
        };
        assert!(s.contains(&Vec3::new(1.5, 0.0, 0.0), 0.0));
        assert!(!s.contains(&Vec3::new(1.5 + 1e-9, 0.0, 0.0), 0.0));
        assert!(s.contains(&Vec3::new(1.5 + 1e-9, 0.0, 0.0), 1e-8));
        assert!(!s.contains(&Vec3::new(1.0, 0.6, 0.0), 0.05));
    }

    #[test]
    fn center_deserializes_from_xyz_array() {
        use serde::de::value::{Error, SeqDeserializer};
        let d = SeqDeserializer::<_, Error>::new([1.0, -2.0, 3.5].into_iter());
        assert_eq!(
            vec3_serde::deserialize(d).ok(),
            Some(Vec3::new(1.0, -2.0, 3.5))
        );
        let short = SeqDeserializer::<_, Error>::new([1.0, 2.0].into_iter());
        assert!(vec3_serde::deserialize(short).is_err());
    }

    // ----- minimal bounding sphere ---------------------------------------------------------

    /// Independent circumsphere of 1..4 points (LU solves), `None` when degenerate.
    fn brute_circumsphere(s: &[Vec3]) -> Option<Sphere> {
        let a = s[0];
        let center = match s.len() {
            1 => a,
            2 => (a + s[1]) / 2.0,
            3 => {
                let (u, v) = (s[1] - a, s[2] - a);
                let w = u.cross(&v);
                let m = Matrix3::from_rows(&[u.transpose(), v.transpose(), w.transpose()]);
                let rhs = Vec3::new(u.norm_squared() / 2.0, v.norm_squared() / 2.0, 0.0);
                a + m.lu().solve(&rhs)?
            }
            _ => {
                let (u, v, t) = (s[1] - a, s[2] - a, s[3] - a);
                let m = Matrix3::from_rows(&[u.transpose(), v.transpose(), t.transpose()]);
                let rhs = Vec3::new(u.norm_squared(), v.norm_squared(), t.norm_squared()) / 2.0;
                a + m.lu().solve(&rhs)?
            }
        };
        let radius = (a - center).norm();
        // Reject ill-conditioned solves: every support point on the boundary.
        s.iter()
            .all(|p| ((p - center).norm() - radius).abs() < 1e-9)
            .then_some(Sphere { center, radius })
    }

    /// Smallest circumsphere of a 1..4-subset that contains all points.
    fn brute_force(pts: &[Vec3]) -> Sphere {
        let n = pts.len();
        let mut best: Option<Sphere> = None;
        for mask in 1u32..(1 << n) {
            if mask.count_ones() > 4 {
                continue;
            }
            let sub: Vec<Vec3> = (0..n)
                .filter(|i| mask >> i & 1 == 1)
                .map(|i| pts[i])
                .collect();
            let Some(s) = brute_circumsphere(&sub) else {
                continue;
            };
            if pts.iter().all(|p| s.contains(p, 1e-10))
                && best.is_none_or(|b: Sphere| s.radius < b.radius)
            {
                best = Some(s);
            }
        }
        best.expect("some subset sphere contains all points")
    }

    fn assert_encloses(s: &Sphere, pts: &[Vec3]) {
        for p in pts {
            assert!(s.contains(p, 0.0), "{p:?} outside {s:?}");
        }
    }

    #[test]
    fn welzl_is_optimal_against_brute_force() {
        let mut r = rng(42);
        for set in 0..30 {
            let n = 3 + set % 10;
            let pts: Vec<Vec3> = (0..n).map(|_| rand_vec(&mut r, -1.0, 1.0)).collect();
            let s = minimal_bounding_sphere(&pts).expect("non-empty");
            assert_encloses(&s, &pts);
            let b = brute_force(&pts);
            assert!(
                (s.radius - b.radius).abs() < 1e-9,
                "set {set}: {} vs {}",
                s.radius,
                b.radius
            );
            assert!(
                (s.center - b.center).norm() < 1e-6,
                "set {set}: centres differ"
            );
        }
    }

    #[test]
    fn welzl_degenerate_inputs() {
        assert_eq!(minimal_bounding_sphere(&[]), None);

        let p = Vec3::new(1.0, -2.0, 3.0);
        let one = minimal_bounding_sphere(&[p]).expect("one point");
        assert_eq!(
            one,
            Sphere {
                center: p,
                radius: 0.0
            }
        );
        let dup = minimal_bounding_sphere(&[p; 17]).expect("duplicates");
        assert_eq!(
            dup,
            Sphere {
                center: p,
                radius: 0.0
            }
        );

        let q = Vec3::new(3.0, -2.0, 3.0);
        let two = minimal_bounding_sphere(&[p, q]).expect("two points");
        assert!((two.center - Vec3::new(2.0, -2.0, 3.0)).norm() < 1e-12);
        assert!((two.radius - 1.0).abs() < 1e-11);
        let mut many = vec![p; 5];
        many.extend([q; 5]);
        many.push((p + q) / 2.0);
        let twod = minimal_bounding_sphere(&many).expect("duplicated pair");
        assert!((twod.radius - 1.0).abs() < 1e-11);
        assert_encloses(&twod, &many);

        // Collinear: 50 points on a tilted line.
        let dir = Vec3::new(1.0, 2.0, -0.5).normalize();
        let line: Vec<Vec3> = (0..50).map(|i| p + dir * (i as f64 * 0.1 - 1.0)).collect();
        let l = minimal_bounding_sphere(&line).expect("line");
        assert!((l.radius - 2.45).abs() < 1e-11, "{}", l.radius);
        assert!((l.center - (p + dir * 1.45)).norm() < 1e-12);
        assert_encloses(&l, &line);

        // Coplanar: 64 points on a tilted circle of radius 0.7, plus points inside it.
        let rot = Rot3::from_euler_angles(0.4, -0.9, 1.3);
        let c = Vec3::new(0.3, 0.2, -0.1);
        let mut circle: Vec<Vec3> = (0..64)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 64.0;
                c + rot * Vec3::new(0.7 * a.cos(), 0.7 * a.sin(), 0.0)
            })
            .collect();
        circle.extend((0..20).map(|i| c + rot * Vec3::new(0.02 * i as f64, -0.01 * i as f64, 0.0)));
        let ci = minimal_bounding_sphere(&circle).expect("circle");
        assert!((ci.radius - 0.7).abs() < 1e-11, "{}", ci.radius);
        assert!((ci.center - c).norm() < 1e-12);
        assert_encloses(&ci, &circle);

        // 4 coplanar support points straight into the circumsphere: a square's fallback.
        let sq = [
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.0, -1.0, 0.0),
        ];
        let s4 = sphere_through(&sq);
        assert!((s4.radius - 1.0).abs() < 1e-12 && s4.center.norm() < 1e-12);
        let collinear3 = sphere_through(&[sq[0], Vec3::zeros(), sq[2]]);
        assert!((collinear3.radius - 1.0).abs() < 1e-12 && collinear3.center.norm() < 1e-12);

        // Cube vertices: radius = half the diagonal, far from the origin too.
        for offset in [Vec3::zeros(), Vec3::new(1000.0, -500.0, 250.0)] {
            let cube: Vec<Vec3> = (0..8)
                .map(|i| {
                    offset
                        + Vec3::new(
                            (i & 1) as f64 * 0.2,
                            (i >> 1 & 1) as f64 * 0.2,
                            (i >> 2 & 1) as f64 * 0.2,
                        )
                })
                .collect();
            let s = minimal_bounding_sphere(&cube).expect("cube");
            let half_diag = 0.1 * 3.0f64.sqrt();
            assert!((s.radius - half_diag).abs() < 1e-9, "{}", s.radius);
            assert!((s.center - offset - Vec3::repeat(0.1)).norm() < 1e-9);
            assert_encloses(&s, &cube);
        }
    }

    #[test]
    fn welzl_on_many_cospherical_points() {
        // 2000 points on a unit sphere: every 4-subset is a valid support, a hard case.
        let mut r = rng(3);
        let c = Vec3::new(-0.4, 0.9, 2.0);
        let pts: Vec<Vec3> = (0..2000)
            .map(|_| {
                loop {
                    let v = rand_vec(&mut r, -1.0, 1.0);
                    if v.norm() > 0.1 {
                        break c + v.normalize();
                    }
                }
            })
            .collect();
        let s = minimal_bounding_sphere(&pts).expect("points");
        assert_encloses(&s, &pts);
        assert!((s.radius - 1.0).abs() < 1e-9, "{}", s.radius);
        assert!((s.center - c).norm() < 1e-6);
    }

    /// Point clouds: continuous, or snapped to a coarse grid (duplicates, collinear, coplanar).
    fn cloud() -> impl Strategy<Value = Vec<Vec3>> {
        (
            prop::collection::vec(prop::array::uniform3(-5.0f64..5.0), 1..120),
            prop::bool::ANY,
        )
            .prop_map(|(v, snap)| {
                v.into_iter()
                    .map(|[x, y, z]| {
                        let p = Vec3::new(x, y, z);
                        if snap {
                            p.map(|c| (c / 2.5).round() * 2.5)
                        } else {
                            p
                        }
                    })
                    .collect()
            })
    }

    proptest! {
        #[test]
        fn welzl_encloses_is_deterministic_and_tight(pts in cloud()) {
            let s = minimal_bounding_sphere(&pts).expect("non-empty");
            for p in &pts {
                prop_assert!(s.contains(p, 0.0), "{:?} outside {:?}", p, s);
            }
            let again = minimal_bounding_sphere(&pts.clone()).expect("non-empty");
            prop_assert_eq!(s.radius.to_bits(), again.radius.to_bits());
            for k in 0..3 {
                prop_assert_eq!(s.center[k].to_bits(), again.center[k].to_bits());
            }
            // Bounds on the optimum: diameter / 2 <= r <= diameter * sqrt(3/8) (Jung).
            let d = pts
                .iter()
                .flat_map(|a| pts.iter().map(move |b| (a - b).norm()))
                .fold(0.0, f64::max);
            prop_assert!(s.radius >= d / 2.0 - 1e-9);
            prop_assert!(s.radius <= d * (3.0f64 / 8.0).sqrt() + 1e-9);
            // The minimal ball is unique: another order gives the same radius.
            let rev: Vec<Vec3> = pts.iter().rev().copied().collect();
            let r = minimal_bounding_sphere(&rev).expect("non-empty");
            prop_assert!((r.radius - s.radius).abs() < 1e-9);
        }
    }
}
