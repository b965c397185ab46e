//! Sphere coverings of solids known only through a signed distance and their surface: closed
//! triangle meshes (obstacles, and robot links once mesh URDFs load).
//!
//! The same two guarantees as the primitives' coverings ([`super`]):
//! - **containment of the surface**: the surface is sampled so that every point of it lies
//!   within `delta = tolerance / 2` of a sample (a triangle is cut into sub-triangles whose
//!   edges are at most `delta`), and every sample is covered by a sphere whose radius, shrunk
//!   by `delta`, still reaches it;
//! - **tolerance**: a candidate sphere is centred either at a surface sample with radius
//!   `tolerance` (no point of it is farther than that from the sample) or at a grid point
//!   inside the solid with radius `-sd(c) + tolerance` (its inscribed ball lies inside).
//!
//! Greedy: take the first uncovered sample, and among the candidates that cover it the one
//! that covers the most uncovered samples. Deterministic (no randomness, ordered scans).
//! Units: metres.

use crate::envelope::Sphere;
use crate::math::Vec3;
use std::collections::HashMap;

/// A candidate sphere: centre and radius.
type Candidate = (Vec3, f64);

/// The most surface samples [`sample_count`] may count for one mesh's covering (about 0.5 GB
/// of points before they are thinned; MotionBenchMaker's UR5 upper arm counts 1.7e7 at 1 mm,
/// its long thin triangles cut fine).
pub const MAX_SURFACE_SAMPLES: f64 = 2e7;

/// The number of points [`cover_surface`] samples on the triangles `tris` of `vertices` at
/// `tolerance` (m), before thinning: its work and memory grow with it, as the surface area
/// over the tolerance squared. What callers check against [`MAX_SURFACE_SAMPLES`] before
/// asking for a covering.
pub fn sample_count(vertices: &[Vec3], tris: &[[u32; 3]], tolerance: f64) -> f64 {
    let spacing = 0.75 * 0.5 * tolerance;
    tris.iter()
        .map(|t| {
            let n = subdivisions(t.map(|i| vertices[i as usize]), spacing) as f64;
            0.5 * (n + 1.0) * (n + 2.0)
        })
        .sum()
}

/// How many parts [`surface_samples`] cuts the edges of the triangle `[a, b, c]` into.
fn subdivisions([a, b, c]: [Vec3; 3], spacing: f64) -> usize {
    let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
    ((longest / spacing).ceil() as usize).clamp(1, 10_000)
}

/// Points on the triangles `tris` of `vertices`, every surface point within `spacing` of one.
pub fn surface_samples(vertices: &[Vec3], tris: &[[u32; 3]], spacing: f64) -> Vec<Vec3> {
    let mut out = Vec::new();
    for t in tris {
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        let n = subdivisions([a, b, c], spacing);
        for i in 0..=n {
            for j in 0..=n - i {
                let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                out.push(a + (b - a) * u + (c - a) * v);
            }
        }
    }
    out
}

/// A uniform hash grid of points, for the neighbours within a radius.
struct Grid {
    cell: f64,
    cells: HashMap<[i64; 3], Vec<usize>>,
}

impl Grid {
    fn key(&self, p: &Vec3) -> [i64; 3] {
        [
            (p.x / self.cell).floor() as i64,
            (p.y / self.cell).floor() as i64,
            (p.z / self.cell).floor() as i64,
        ]
    }

    fn new(points: &[Vec3], cell: f64) -> Grid {
        let mut g = Grid {
            cell,
            cells: HashMap::new(),
        };
        for (i, p) in points.iter().enumerate() {
            let k = g.key(p);
            g.cells.entry(k).or_default().push(i);
        }
        g
    }

    /// The indices of `points` within `r` of `c`, in increasing order.
    fn within(&self, points: &[Vec3], c: &Vec3, r: f64, out: &mut Vec<usize>) {
        out.clear();
        let (lo, hi) = (
            self.key(&(c - Vec3::repeat(r))),
            self.key(&(c + Vec3::repeat(r))),
        );
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    if let Some(list) = self.cells.get(&[x, y, z]) {
                        out.extend(
                            list.iter()
                                .copied()
                                .filter(|&i| (points[i] - c).norm() <= r),
                        );
                    }
                }
            }
        }
        out.sort_unstable();
    }
}

/// One point of `points` per cell of a grid of spacing `cell` (the first in each, in order).
fn one_per_cell(points: Vec<Vec3>, cell: f64) -> Vec<Vec3> {
    let mut seen = std::collections::HashSet::new();
    let key = |p: &Vec3| {
        [
            (p.x / cell).floor() as i64,
            (p.y / cell).floor() as i64,
            (p.z / cell).floor() as i64,
        ]
    };
    points.into_iter().filter(|p| seen.insert(key(p))).collect()
}

/// Spheres covering the surface `tris` of `vertices` within `tolerance` (m), given the
/// solid's signed distance `sd` (negative inside; never negative for a surface that bounds
/// no solid). Interior candidates sit on a grid of spacing `grid` (m) over the bounding box.
///
/// The surface is sampled at spacing `0.75 delta`, then thinned to one sample per cell of
/// diagonal `0.25 delta` (a mesh of many small triangles repeats its corners), so that every
/// surface point is still within `delta` of a sample. Surface candidates are thinned to one
/// per cell of side `delta`; a sample no candidate reaches gets its own sphere (radius
/// `tolerance`), so every sample is covered.
pub fn cover_surface(
    vertices: &[Vec3],
    tris: &[[u32; 3]],
    tolerance: f64,
    grid: f64,
    sd: &dyn Fn(&Vec3) -> f64,
) -> Vec<Sphere> {
    let t = tolerance;
    let delta = 0.5 * t;
    let samples = one_per_cell(
        surface_samples(vertices, tris, 0.75 * delta),
        0.25 * delta / 3f64.sqrt(),
    );
    if samples.is_empty() {
        return Vec::new();
    }
    // candidates: samples thinned (radius t), and the interior grid points (radius -sd + t)
    let mut cands: Vec<Candidate> = one_per_cell(samples.clone(), delta)
        .into_iter()
        .map(|p| (p, t))
        .collect();
    let (mut lo, mut hi) = (samples[0], samples[0]);
    for p in &samples {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let n = |len: f64| ((len / grid).floor() as usize).min(200);
    let (nx, ny, nz) = (n(hi.x - lo.x), n(hi.y - lo.y), n(hi.z - lo.z));
    let centre = 0.5 * (lo + hi);
    for i in 0..=nx {
        for j in 0..=ny {
            for k in 0..=nz {
                // a grid through the box's centre, so that thin solids get their mid-plane
                let off = |m: usize, c: usize| (c as f64 - 0.5 * m as f64) * grid;
                let p = centre + Vec3::new(off(nx, i), off(ny, j), off(nz, k));
                let d = sd(&p);
                if d < 0.0 {
                    cands.push((p, t - d));
                }
            }
        }
    }
    let r_max = cands.iter().map(|c| c.1).fold(0.0, f64::max);
    let sample_grid = Grid::new(&samples, t.max(1e-6));
    let centres: Vec<Vec3> = cands.iter().map(|c| c.0).collect();
    let cand_grid = Grid::new(&centres, r_max.max(1e-6));
    let mut covered = vec![false; samples.len()];
    let (mut near, mut inside) = (Vec::new(), Vec::new());
    let mut out = Vec::new();
    for s in 0..samples.len() {
        if covered[s] {
            continue;
        }
        // the candidates reaching sample s (shrunk by delta), and the one covering most
        cand_grid.within(&centres, &samples[s], r_max, &mut near);
        let mut best: Option<(usize, usize)> = None;
        for &c in &near {
            let (cc, r) = cands[c];
            if (samples[s] - cc).norm() > r - delta {
                continue;
            }
            sample_grid.within(&samples, &cc, r - delta, &mut inside);
            let gain = inside.iter().filter(|&&i| !covered[i]).count();
            if best.is_none_or(|(_, g)| gain > g) {
                best = Some((c, gain));
            }
        }
        // no candidate reaches it: its own sphere (radius t, shrunk to t - delta > 0)
        let (cc, r) = best.map_or((samples[s], t), |(c, _)| cands[c]);
        sample_grid.within(&samples, &cc, r - delta, &mut inside);
        for &i in &inside {
            covered[i] = true;
        }
        covered[s] = true;
        out.push(Sphere {
            center: cc,
            radius: r,
        });
    }
    out
}

/// How far `spheres` stick out beyond the solid of signed distance `sd` (m, 0 if none does):
/// the largest `sd` over points sampled on each sphere's surface (a lower estimate of the
/// true excess, which [`cover_surface`] bounds by construction).
pub fn excess_by_sampling(spheres: &[Sphere], sd: &dyn Fn(&Vec3) -> f64) -> f64 {
    // a Fibonacci sphere of directions
    const N: usize = 200;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let dirs: Vec<Vec3> = (0..N)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / N as f64;
            let r = (1.0 - z * z).sqrt();
            let a = golden * i as f64;
            Vec3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect();
    spheres
        .iter()
        .flat_map(|s| dirs.iter().map(move |d| sd(&(s.center + d * s.radius))))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed unit cube's 12 triangles, outward.
    fn cube(h: f64) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let v: Vec<Vec3> = (0..8)
            .map(|i| {
                Vec3::new(
                    if i & 1 == 0 { -h } else { h },
                    if i & 2 == 0 { -h } else { h },
                    if i & 4 == 0 { -h } else { h },
                )
            })
            .collect();
        let t = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        (v, t)
    }

    fn box_sd(h: f64) -> impl Fn(&Vec3) -> f64 {
        move |p: &Vec3| {
            let q = p.abs() - Vec3::repeat(h);
            q.sup(&Vec3::zeros()).norm() + q.max().min(0.0)
        }
    }

    #[test]
    fn a_box_mesh_is_covered_within_the_tolerance() {
        for (h, t) in [(0.05, 0.01), (0.2, 0.01), (0.01, 0.02), (0.1, 0.005)] {
            let (v, tris) = cube(h);
            let sd = box_sd(h);
            let spheres = cover_surface(&v, &tris, t, t, &sd);
            // containment: a finer sampling of the surface than the covering used
            for p in surface_samples(&v, &tris, 0.1 * t) {
                assert!(
                    spheres
                        .iter()
                        .any(|s| (p - s.center).norm() <= s.radius + 1e-9),
                    "h {h} t {t}: {p:?} uncovered"
                );
            }
            // tolerance: the farthest point of every sphere from the box
            for s in &spheres {
                let far = s.radius + sd(&s.center);
                assert!(far <= t + 1e-9, "h {h} t {t}: sticks out {far}");
            }
            assert!(spheres.len() < 2000, "{} spheres", spheres.len());
        }
    }

    #[test]
    fn sample_count_counts_what_the_covering_samples() {
        for (h, t) in [(0.05, 0.01), (0.2, 0.003)] {
            let (v, tris) = cube(h);
            let n = surface_samples(&v, &tris, 0.75 * 0.5 * t).len();
            assert_eq!(sample_count(&v, &tris, t), n as f64);
        }
    }
}
