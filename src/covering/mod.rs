//! Sphere coverings of solids within a tolerance.
//!
//! A planner sees an obstacle as spheres. [`cover`] turns a [`Solid`] (a ball, box, cylinder or
//! capsule in its own frame, metres) into spheres with two guarantees, both by construction:
//!
//! 1. **Containment.** The union of the spheres contains the whole solid (its interior too, not
//!    only its surface).
//! 2. **Tolerance.** No point of any sphere is farther than `tolerance` from the solid. Every
//!    sphere is centred at a point `c` of the solid and has the radius `-sd(c) + t` (`sd` the
//!    signed distance, `t` the tolerance): its inscribed ball of radius `-sd(c)` lies in the
//!    solid, so the sphere lies within `t` of it. For a convex solid this radius is also the
//!    largest one a sphere centred at `c` may have.
//!
//! # Construction
//!
//! - **Ball**: the ball itself. **Capsule**: spheres of radius `r + t` on the segment, at most
//!   `2 sqrt(t (2r + t))` apart, one at each end (closed form).
//! - **Box** and **cylinder** reduce to one problem on a symmetric part of the solid: the
//!   octant `[0,a] x [0,b] x [0,c]` of a box (the mirror images of a sphere cover the other
//!   octants), and the meridian half-rectangle `(r, z) in [0,a] x [0,h]` of a cylinder, where a
//!   *ring* of `k` equal spheres at distance `rho` from the axis and height `z_c` (mirrored to
//!   `-z_c`) contains the whole circle through `(r, z)` iff
//!   `r^2 + rho^2 - 2 r rho cos(pi/k) + (z - z_c)^2 <= R^2`, i.e. iff `(r, z)` lies in the disk
//!   of centre `(rho cos(pi/k), z_c)` and radius `sqrt(R^2 - rho^2 sin^2(pi/k))`.
//!   - **Elements.** Each face of the part is cut by a quadtree into patches, small near edges
//!     (rims) and larger where deep spheres can reach (size `<= 0.3 sqrt(t^2 + t D)`); each
//!     patch is extended inwards into a *column* (a box, in the meridian a rectangle) down to
//!     the depth `D` where another face becomes nearer or the mirror plane (axis) is reached.
//!     The columns together contain the whole part, so covering every column covers the solid,
//!     inside included. A column is convex, so a ball contains it iff it contains its corners:
//!     the containment test is exact and no sampling error enters the guarantee.
//!   - **Candidates.** Centres on nested layers: the boundary of the part shrunk by depths
//!     `d_0 = t/4 < d_1 < ... < d_max` (`d_{i+1} = d_i + (d_i + t)/4`, the last one the largest
//!     depth, so the mid-plane of a thin board and the axis of a thin cylinder are candidates
//!     whatever the grid), each sampled with spacing `(d + t)/4`, radius `d + t`. For a ring,
//!     the numbers of spheres `k` from the smallest that contains the element at hand upwards.
//!   - **Greedy set cover.** The uncovered column nearest to an edge (corners and rims first)
//!     is covered by the candidate that covers the most uncovered surface area per sphere
//!     added (its mirror images and the spheres of a ring count). The column's own centre is a
//!     candidate too, and the quadtree makes every column fit in it, so the greedy always
//!     progresses. A last pass drops choices whose columns are all covered by others.
//!
//! Inputs: `tolerance > 0` and finite, dimensions `>= 0` and finite; callers check (it is
//! `debug_assert!`ed; in release an invalid input gives no spheres). Zero dimensions are fine
//! (a flat box, a disk, a segment, a point). The work and the number of spheres grow with the
//! size of the solid over the tolerance (roughly as its edge length over `t` and its face area
//! over `t` times its thickness); the output is deterministic.

pub mod mesh;

use crate::envelope::Sphere;
use crate::math::Vec3;
use std::f64::consts::PI;

/// A solid in its own frame (metres), centred at the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Solid {
    /// A ball of this radius.
    Ball {
        /// The radius.
        radius: f64,
    },
    /// An axis-aligned box `[-x, x] x [-y, y] x [-z, z]`.
    Box {
        /// The half extents `(x, y, z)`.
        half_extents: Vec3,
    },
    /// A cylinder about the local z axis, from `z = -half_length` to `z = half_length`.
    Cylinder {
        /// The radius.
        radius: f64,
        /// Half the length along z.
        half_length: f64,
    },
    /// The points within `radius` of the segment from `(0, 0, -half_length)` to
    /// `(0, 0, half_length)`.
    Capsule {
        /// The radius.
        radius: f64,
        /// Half the length of the segment.
        half_length: f64,
    },
}

impl Solid {
    /// The signed Euclidean distance from `p` (solid frame) to the solid's surface: negative
    /// inside, zero on the surface, positive outside (then it is the distance to the solid).
    /// Exact closed forms.
    pub fn signed_distance(&self, p: &Vec3) -> f64 {
        match *self {
            Solid::Ball { radius } => p.norm() - radius,
            Solid::Box { half_extents: e } => {
                let q = Vec3::new(p.x.abs() - e.x, p.y.abs() - e.y, p.z.abs() - e.z);
                let outside = Vec3::new(q.x.max(0.0), q.y.max(0.0), q.z.max(0.0)).norm();
                outside + q.x.max(q.y).max(q.z).min(0.0)
            }
            Solid::Cylinder {
                radius,
                half_length,
            } => {
                let dr = p.x.hypot(p.y) - radius;
                let dz = p.z.abs() - half_length;
                dr.max(0.0).hypot(dz.max(0.0)) + dr.max(dz).min(0.0)
            }
            Solid::Capsule {
                radius,
                half_length,
            } => {
                let z = p.z.max(-half_length).min(half_length);
                Vec3::new(p.x, p.y, p.z - z).norm() - radius
            }
        }
    }

    /// Whether every dimension is finite and `>= 0`.
    fn is_valid(&self) -> bool {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        match *self {
            Solid::Ball { radius } => ok(radius),
            Solid::Box { half_extents: e } => ok(e.x) && ok(e.y) && ok(e.z),
            Solid::Cylinder {
                radius,
                half_length,
            }
            | Solid::Capsule {
                radius,
                half_length,
            } => ok(radius) && ok(half_length),
        }
    }
}

/// Spheres (in the solid's frame) whose union contains the solid, none sticking out more than
/// `tolerance` (metres) beyond it. See the [module documentation](self) for the construction.
///
/// # Arguments
/// * `solid` - the solid; dimensions finite and `>= 0`.
/// * `tolerance` - the largest allowed distance from a point of a sphere to the solid;
///   finite and `> 0`.
///
/// # Returns
/// The spheres, in a deterministic order: a ball gives itself, a capsule its spheres along the
/// axis, a cylinder its rings, a box its spheres with their mirror images one after the other.
/// Invalid input (checked by `debug_assert!` only) gives no spheres.
pub fn cover(solid: &Solid, tolerance: f64) -> Vec<Sphere> {
    let t = tolerance;
    let valid = t.is_finite() && t > 0.0 && solid.is_valid();
    debug_assert!(valid, "cover: invalid solid {solid:?} or tolerance {t}");
    if !valid {
        return Vec::new();
    }
    match *solid {
        Solid::Ball { radius } => vec![Sphere {
            center: Vec3::zeros(),
            radius,
        }],
        Solid::Capsule {
            radius,
            half_length,
        } => capsule(radius, half_length, t),
        Solid::Box { half_extents: e } => Part::new([e.x, e.y, e.z], [true; 3], t, false).cover(),
        Solid::Cylinder {
            radius,
            half_length,
        } => Part::new([radius, half_length, 0.0], [true, true, false], t, true).cover(),
    }
}

/// The largest distance from a point of the union of `spheres` to the solid (0 if no sphere
/// sticks out), estimated by dense sampling of each sphere's surface.
///
/// The distance to a convex solid is convex, so its maximum over a ball is on the ball's
/// surface. Each surface is sampled in about 2000 nearly uniform directions, plus the six axis
/// directions, the directions away from the axis and from the origin, and the direction of the
/// gradient of the signed distance at the centre (where a sphere centred inside a convex
/// solid sticks out most), so for boxes, cylinders, capsules and balls the estimate is exact for
/// spheres centred inside.
pub fn excess(solid: &Solid, spheres: &[Sphere]) -> f64 {
    const N: usize = 2000;
    let golden = PI * (3.0 - 5f64.sqrt());
    let mut dirs: Vec<Vec3> = (0..N)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / N as f64;
            let s = (1.0 - z * z).max(0.0).sqrt();
            let a = golden * i as f64;
            Vec3::new(s * a.cos(), s * a.sin(), z)
        })
        .collect();
    for i in 0..3 {
        let mut u = Vec3::zeros();
        u[i] = 1.0;
        dirs.push(u);
        dirs.push(-u);
    }
    let mut worst = 0.0f64;
    let mut extra = Vec::with_capacity(5);
    for s in spheres {
        extra.clear();
        let c = s.center;
        let radial = Vec3::new(c.x, c.y, 0.0);
        for v in [radial, c] {
            if v.norm() > 0.0 {
                extra.push(v.normalize());
                extra.push(-v.normalize());
            }
        }
        let h = 1e-7 * (1.0 + c.norm());
        let g = Vec3::from_fn(|i, _| {
            let mut d = Vec3::zeros();
            d[i] = h;
            solid.signed_distance(&(c + d)) - solid.signed_distance(&(c - d))
        });
        if g.norm() > 1e-12 * h {
            extra.push(g.normalize());
        }
        for d in dirs.iter().chain(extra.iter()) {
            worst = worst.max(solid.signed_distance(&(c + d * s.radius)));
        }
    }
    worst
}

/// The capsule: spheres of radius `r + t` on the segment, evenly spaced at most
/// `2 sqrt(t (2r + t))` apart, the first and last at the ends. A point whose nearest segment
/// point `q` is inside the segment is within `r` of `q` perpendicularly and `q` within half
/// the spacing of a centre; a point nearest to an end is within `r` of that end's centre.
fn capsule(r: f64, h: f64, t: f64) -> Vec<Sphere> {
    let half_gap = (t * (2.0 * r + t)).sqrt() * (1.0 - 1e-9);
    let n = if h > 0.0 {
        (h / half_gap).ceil().max(1.0) as usize
    } else {
        0
    };
    (0..=n)
        .map(|i| {
            let z = if n == 0 {
                0.0
            } else if i == n {
                h
            } else {
                -h + 2.0 * h * i as f64 / n as f64
            };
            Sphere {
                center: Vec3::new(0.0, 0.0, z),
                radius: r + t,
            }
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The reduced problem: a box octant, or a cylinder's meridian half-rectangle
// ---------------------------------------------------------------------------------------------

/// Largest patch size relative to `sqrt(t^2 + t D)` (the reach along a face of a sphere deep
/// enough for a column of depth `D`).
fn patch() -> f64 {
    std::env::var("PATCH")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.3)
}
/// Spacing of the candidate layers and of the candidates in a layer, relative to `d + t`.
fn spacing() -> f64 {
    std::env::var("SPACING")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.25)
}
/// Growth factor between the numbers of spheres tried for one ring position.
const RING_GROWTH: f64 = 1.3;
/// A ring stops gaining when `rho sin(pi/k)` is below this fraction of its radius.
const RING_SATURATION: f64 = 0.15;
/// Most spheres in one ring (guards against degenerate arithmetic only).
const RING_MAX: f64 = 1e7;
/// Deepest quadtree level (guards against degenerate arithmetic only).
const MAX_LEVEL: u32 = 60;
thread_local! { static POPS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) }; static OPTS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) }; }
fn latfine() -> f64 {
    std::env::var("LATFINE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1e300)
}
fn polish_div() -> f64 {
    std::env::var("POL")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(8.0)
}
fn fine() -> f64 {
    std::env::var("FINE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.05)
}
/// Relative shrink of every containment test, so that rounding cannot let a corner slip out.
const INSIDE_REL: f64 = 1e-12;

/// The region `[0, ext_0] x [0, ext_1] x [0, ext_2]`, with a face at `x_i = ext_i` for each
/// `real` axis (the other sides are mirror planes or, in the meridian, the axis `r = 0`; a
/// non-real axis has extent 0 and carries nothing). Box: the octant, `ring = false`. Cylinder:
/// the meridian `(r, z, 0)`, `ring = true`.
struct Part {
    ext: [f64; 3],
    real: [bool; 3],
    t: f64,
    ring: bool,
    /// Candidate depths, increasing, the last the largest depth of the part.
    layers: Vec<f64>,
}

/// One column to cover: the box `lo..hi` (degenerate in the meridian) standing on the patch
/// `u x v` of face `face`, kept as its distinct corners.
#[derive(Clone, Copy)]
struct Element {
    verts: [Vec3; 8],
    nv: usize,
    lo: Vec3,
    hi: Vec3,
    center: Vec3,
    /// The solid's surface area the column stands for (plus a tiny floor for empty patches).
    weight: f64,
    /// Distances of the patch to the real edges of its face, smaller first: the order of work.
    key: (f64, f64),
    face: usize,
    u: [f64; 2],
    v: [f64; 2],
    level: u32,
    /// Whether the initial quadtree cuts it further.
    coarse: bool,
    covered: bool,
    /// False once cut into smaller columns.
    alive: bool,
}

impl Element {
    /// Whether the ball `(c, r)` contains the column.
    fn inside(&self, c: &Vec3, r: f64) -> bool {
        let r2 = (r * (1.0 - INSIDE_REL)).powi(2);
        r >= 0.0
            && self.verts[..self.nv]
                .iter()
                .all(|v| (v - c).norm_squared() <= r2)
    }

    /// Whether the ball `(c, r)` meets the column.
    fn meets(&self, c: &Vec3, r: f64) -> bool {
        let q = Vec3::from_fn(|a, _| c[a].max(self.lo[a]).min(self.hi[a]));
        (q - c).norm_squared() <= r * r
    }

    fn open(&self) -> bool {
        self.alive && !self.covered
    }
}

/// Heap order of the elements: by key, then index.
#[derive(PartialEq)]
struct Key(f64, f64, usize);

impl Eq for Key {}

impl PartialOrd for Key {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

impl Ord for Key {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (o.0.total_cmp(&self.0))
            .then(o.1.total_cmp(&self.1))
            .then(o.2.cmp(&self.2))
    }
}

/// A chosen or candidate centre: a box centre with its mirror images (`k = 0`), or a ring of
/// `k` spheres at `(rho, z_c) = (pos.x, pos.y)` and its mirror at `-z_c`.
#[derive(Clone, Copy, Debug)]
struct Choice {
    pos: Vec3,
    radius: f64,
    k: u32,
}

impl Choice {
    /// The ball of the reduced problem whose contents the choice covers: the sphere itself for
    /// a box (its mirror images cover nothing more of the octant), the full-circle disk of a
    /// ring (its mirror covers nothing more of `z >= 0`).
    fn test_ball(&self) -> (Vec3, f64) {
        if self.k == 0 {
            return (self.pos, self.radius);
        }
        let (s, c) = (PI / self.k as f64).sin_cos();
        let rho = self.pos.x;
        let r2 = self.radius * self.radius - (rho * s).powi(2);
        (Vec3::new(rho * c, self.pos.y, 0.0), r2.max(0.0).sqrt())
    }

    /// The number of spheres the choice adds.
    fn cost(&self) -> f64 {
        if self.k == 0 {
            let n = (0..3).filter(|&i| self.pos[i] > 0.0).count();
            (1u32 << n) as f64
        } else {
            let mirror = if self.pos.y > 0.0 { 2.0 } else { 1.0 };
            self.k as f64 * mirror
        }
    }

    /// The spheres of the choice, in the solid's frame.
    fn emit(&self, out: &mut Vec<Sphere>) {
        let radius = self.radius;
        if self.k == 0 {
            for mask in 0..8u32 {
                let skip = (0..3).any(|i| mask & (1 << i) != 0 && self.pos[i] <= 0.0);
                if !skip {
                    let sign = |i: usize| if mask & (1 << i) != 0 { -1.0 } else { 1.0 };
                    let center = Vec3::from_fn(|i, _| sign(i) * self.pos[i]);
                    out.push(Sphere { center, radius });
                }
            }
            return;
        }
        let (rho, zc) = (self.pos.x, self.pos.y);
        let zs: &[f64] = if zc > 0.0 { &[zc, -zc] } else { &[zc] };
        for (m, &z) in zs.iter().enumerate() {
            for j in 0..self.k {
                // The mirror ring is turned by half a step: it fills between the other's spheres.
                let a = 2.0 * PI * (j as f64 + 0.5 * m as f64) / self.k as f64;
                let center = Vec3::new(rho * a.cos(), rho * a.sin(), z);
                out.push(Sphere { center, radius });
            }
        }
    }
}

/// Elements of one face, bucketed on a grid over the face's two in-face coordinates.
struct FaceGrid {
    axis: usize,
    cell: [f64; 2],
    n: [usize; 2],
    buckets: Vec<Vec<u32>>,
}

impl FaceGrid {
    /// The bucket index along in-face axis `a` (0 or 1) of coordinate `x`, clamped.
    fn bucket(&self, x: f64, a: usize) -> usize {
        if self.cell[a] > 0.0 {
            ((x / self.cell[a]).floor().max(0.0) as usize).min(self.n[a] - 1)
        } else {
            0
        }
    }

    /// The bucket of an element of this face.
    fn slot(&self, e: &Element) -> usize {
        let (j, k) = others(self.axis);
        self.bucket(e.center[j], 0) * self.n[1] + self.bucket(e.center[k], 1)
    }

    /// The buckets `[b0, b1]` that hold elements whose in-face centre may be within `reach`
    /// of the in-face point `c`.
    fn range(&self, c: &Vec3, reach: f64) -> ([usize; 2], [usize; 2]) {
        let (j, k) = others(self.axis);
        (
            [self.bucket(c[j] - reach, 0), self.bucket(c[j] + reach, 0)],
            [self.bucket(c[k] - reach, 1), self.bucket(c[k] + reach, 1)],
        )
    }

    fn remove(&mut self, ei: usize, e: &Element) {
        let slot = self.slot(e);
        let b = &mut self.buckets[slot];
        if let Some(q) = b.iter().position(|&x| x as usize == ei) {
            b.swap_remove(q);
        }
    }
}

/// The two axes other than `i`.
fn others(i: usize) -> (usize, usize) {
    ((i + 1) % 3, (i + 2) % 3)
}

/// Grid coordinate `a` of `n` equal steps over `[0, len]` (exactly `len` at `a = n`).
fn coord(a: usize, n: usize, len: f64) -> f64 {
    if a >= n {
        if n == 0 { 0.0 } else { len }
    } else {
        a as f64 * len / n as f64
    }
}

/// Number of steps of at most `g` over `[0, len]`.
fn steps(len: f64, g: f64) -> usize {
    if len > 0.0 {
        (len / g).ceil().max(1.0) as usize
    } else {
        0
    }
}

/// Indices `a` in `0..=n` of the grid over `[0, len]` whose coordinate is in `[lo, hi]`.
fn index_range(n: usize, len: f64, lo: f64, hi: f64) -> std::ops::RangeInclusive<usize> {
    if n == 0 {
        return if lo <= 0.0 && hi >= 0.0 { 0..=0 } else { 1..=0 };
    }
    let s = len / n as f64;
    let a = (lo / s).ceil().max(0.0);
    let b = (hi / s).floor().min(n as f64);
    if a > b {
        1..=0
    } else {
        a as usize..=b as usize
    }
}

impl Part {
    fn new(ext: [f64; 3], real: [bool; 3], t: f64, ring: bool) -> Part {
        let m = (0..3)
            .filter(|&i| real[i])
            .map(|i| ext[i])
            .fold(f64::INFINITY, f64::min);
        let mut layers = Vec::new();
        let mut d = spacing() * t;
        while d < m {
            layers.push(d);
            d += spacing() * (d + t);
        }
        layers.push(m);
        Part {
            ext,
            real,
            t,
            ring,
            layers,
        }
    }

    /// Distance from a point of the part to the nearest face: `-sd` of the solid there.
    fn depth(&self, p: &Vec3) -> f64 {
        (0..3)
            .filter(|&i| self.real[i])
            .map(|i| self.ext[i] - p[i])
            .fold(f64::INFINITY, f64::min)
            .max(0.0)
    }

    fn cover(&self) -> Vec<Sphere> {
        // The initial quadtree of every face.
        let mut elems = Vec::new();
        let mut stack: Vec<Element> = (0..3)
            .filter(|&i| self.real[i])
            .map(|i| {
                let (j, k) = others(i);
                self.column(i, [0.0, self.ext[j]], [0.0, self.ext[k]], 0)
            })
            .collect();
        while let Some(e) = stack.pop() {
            if e.coarse && e.level < MAX_LEVEL {
                self.children(&e, &mut stack);
            } else {
                elems.push(e);
            }
        }
        let mut grids = self.grids(&elems);
        let mut heap: std::collections::BinaryHeap<Key> = (elems.iter().enumerate())
            .map(|(i, e)| Key(e.key.0, e.key.1, i))
            .collect();
        let mut chosen: Vec<Choice> = Vec::new();
        let mut options = Vec::new();
        if std::env::var("LAT").is_ok() {
            if let Some((i, rho, rect, lat)) = self.lattice() {
                let (j, k) = others(i);
                for ei in 0..elems.len() {
                    let e = elems[ei];
                    if e.face != i || !e.open() {
                        continue;
                    }
                    let h = 0.5 * (e.u[1] - e.u[0]).hypot(e.v[1] - e.v[0]);
                    let reach = rho + h;
                    if e.center[j] + reach <= rect[0] && e.center[k] + reach <= rect[1] {
                        elems[ei].covered = true;
                        grids
                            .iter_mut()
                            .find(|g| g.axis == i)
                            .unwrap()
                            .remove(ei, &e);
                    }
                }
                for ch in lat {
                    self.take(&ch, &mut elems, &mut grids, &mut heap, latfine() * self.t);
                    chosen.push(ch);
                }
            }
        }
        while let Some(Key(_, _, ei)) = heap.pop() {
            if !elems[ei].open() {
                continue;
            }
            let target = elems[ei];
            options.clear();
            self.options(&target, &mut options);
            POPS.with(|c| c.set(c.get() + 1));
            OPTS.with(|c| c.set(c.get() + options.len()));
            let mut best: Option<(f64, Choice)> = None;
            for ch in &options {
                let (c, r) = ch.test_ball();
                let mut gain = 0.0;
                self.visit(&grids, &elems, &c, r, |e| gain += elems[e].weight);
                let ratio = gain / ch.cost();
                if best.is_none_or(|(b, _)| ratio > b * (1.0 + 1e-9)) {
                    best = Some((ratio, *ch));
                }
            }
            let Some((ratio, ch)) = best else {
                debug_assert!(false, "no candidate covers a column");
                elems[ei].covered = true;
                continue;
            };
            let ch = self.polish(ch, ratio, &target, &grids, &elems);
            self.take(&ch, &mut elems, &mut grids, &mut heap, fine() * self.t);
            debug_assert!(!elems[ei].open());
            chosen.push(ch);
        }
        if std::env::var("STATS").is_ok() {
            eprintln!(
                "elems {} chosen {} pops {} opts {}",
                elems.len(),
                chosen.len(),
                POPS.with(|c| c.get()),
                OPTS.with(|c| c.get())
            );
            POPS.with(|c| c.set(0));
            OPTS.with(|c| c.set(0));
        }
        let mut chosen = self.prune(chosen, &elems);
        if std::env::var("SWAP").is_ok() {
            self.improve(&mut chosen, &elems);
        }
        let mut out = Vec::new();
        for ch in &chosen {
            ch.emit(&mut out);
        }
        out
    }

    /// The gain per sphere of a choice: the open surface area it covers over its spheres.
    fn ratio(&self, ch: &Choice, grids: &[FaceGrid], elems: &[Element]) -> f64 {
        let (c, r) = ch.test_ball();
        let mut gain = 0.0;
        self.visit(grids, elems, &c, r, |e| gain += elems[e].weight);
        gain / ch.cost()
    }

    /// Moves a choice off the candidate grid while that covers more per sphere (pattern
    /// search: steps along the axes, halved when no step helps; a ring also tries one sphere
    /// more or less). The choice keeps containing `target` and its radius stays `depth + t`.
    fn polish(
        &self,
        mut ch: Choice,
        mut ratio: f64,
        target: &Element,
        grids: &[FaceGrid],
        elems: &[Element],
    ) -> Choice {
        let mut h = 0.5 * spacing() * ch.radius;
        let stop = h / polish_div();
        while h > stop {
            let mut moved = false;
            for a in (0..3).filter(|&a| self.real[a]) {
                for sign in [-1.0, 1.0] {
                    let mut p = ch.pos;
                    p[a] = (p[a] + sign * h).max(0.0).min(self.ext[a]);
                    let mut cands = vec![Choice {
                        pos: p,
                        radius: self.depth(&p) + self.t,
                        k: ch.k,
                    }];
                    if self.ring && ch.k > 1 {
                        cands.push(Choice {
                            k: ch.k - 1,
                            ..cands[0]
                        });
                        cands.push(Choice {
                            k: ch.k + 1,
                            ..cands[0]
                        });
                    }
                    for c in cands {
                        let (tc, tr) = c.test_ball();
                        if !target.inside(&tc, tr) {
                            continue;
                        }
                        let q = self.ratio(&c, grids, elems);
                        if q > ratio * (1.0 + 1e-9) {
                            (ch, ratio, moved) = (c, q, true);
                        }
                    }
                }
            }
            if !moved {
                h *= 0.5;
            }
        }
        ch
    }

    /// A hexagonal lattice of spheres on the mid-plane of a slab (a box whose smallest half
    /// extent is smaller than the other two), mirror-symmetric, inside the deepest layer.
    /// Returns the thin axis, the lattice's covering radius, the half extents of the
    /// rectangle it fills and its choices.
    fn lattice(&self) -> Option<(usize, f64, [f64; 2], Vec<Choice>)> {
        if self.ring {
            return None;
        }
        let m = *self.layers.last().unwrap();
        let thin: Vec<usize> = (0..3).filter(|&i| self.ext[i] <= m).collect();
        if thin.len() != 1 {
            return None;
        }
        let i = thin[0];
        let (j, k) = others(i);
        let r = m + self.t;
        let rho = (r * r - m * m).sqrt() * 0.98;
        let rect = [self.ext[j] - m, self.ext[k] - m];
        let (dx, dy) = (3f64.sqrt() * rho, 1.5 * rho);
        let clamp = std::env::var("CLAMP").is_ok();
        let mut out = Vec::new();
        let mut row = 0usize;
        loop {
            let mut y = row as f64 * dy;
            if y > rect[1] {
                if !clamp || (row as f64 - 1.0) * dy >= rect[1] * (1.0 - 1e-9) {
                    break;
                }
                y = rect[1];
            }
            let off = if row % 2 == 1 { 0.5 * dx } else { 0.0 };
            let mut col = 0usize;
            loop {
                let mut x = off + col as f64 * dx;
                if x > rect[0] {
                    if !clamp || off + (col as f64 - 1.0) * dx >= rect[0] * (1.0 - 1e-9) {
                        break;
                    }
                    x = rect[0];
                }
                let mut p = Vec3::zeros();
                p[j] = x;
                p[k] = y;
                out.push(Choice {
                    pos: p,
                    radius: r,
                    k: 0,
                });
                col += 1;
                if x >= rect[0] {
                    break;
                }
            }
            row += 1;
            if y >= rect[1] {
                break;
            }
        }
        Some((
            i,
            rho,
            [rect[0] * (1.0 - 1e-9), rect[1] * (1.0 - 1e-9)],
            out,
        ))
    }

    /// The column standing on the patch `u x v` of the face `x_i = ext_i`.
    fn column(&self, i: usize, u: [f64; 2], v: [f64; 2], level: u32) -> Element {
        let (j, k) = others(i);
        let t = self.t;
        let (mut lo, mut hi) = (Vec3::zeros(), Vec3::zeros());
        (lo[j], hi[j], lo[k], hi[k]) = (u[0], u[1], v[0], v[1]);
        let mut d = self.ext[i];
        for l in [j, k].into_iter().filter(|&l| self.real[l]) {
            d = d.min(self.ext[l] - lo[l]);
        }
        let d = d.max(0.0);
        (lo[i], hi[i]) = (self.ext[i] - d, self.ext[i]);
        let center = (lo + hi) * 0.5;
        let fits = (hi - lo).norm() * 0.5 <= self.depth(&center) + 0.9 * t;
        let (su, sv) = (u[1] - u[0], v[1] - v[0]);
        let coarse = su.max(sv) > patch() * (t * t + t * d).sqrt() || !fits;
        let mut verts = [Vec3::zeros(); 8];
        let mut nv = 0;
        for mask in 0..8 {
            let p = Vec3::from_fn(|a, _| if mask & (1 << a) != 0 { hi[a] } else { lo[a] });
            if !verts[..nv].contains(&p) {
                verts[nv] = p;
                nv += 1;
            }
        }
        let area = match (self.ring, i) {
            (true, 0) => 2.0 * PI * self.ext[0] * (hi[1] - lo[1]),
            (true, _) => PI * (hi[0] * hi[0] - lo[0] * lo[0]),
            (false, _) => su * sv,
        };
        let mut dist: Vec<f64> = [j, k]
            .into_iter()
            .filter(|&l| self.real[l])
            .map(|l| self.ext[l] - hi[l])
            .collect();
        dist.sort_by(f64::total_cmp);
        Element {
            verts,
            nv,
            lo,
            hi,
            center,
            weight: {
                let sc = patch() * (t * t + t * d).sqrt();
                match std::env::var("W").as_deref() {
                    Ok("1") => 1.0,
                    Ok("2") => (area + 1e-9 * t * t) / (sc * sc),
                    Ok("3") => {
                        ((area + 1e-9 * t * t) / (sc * sc)).sqrt() * (area + 1e-9 * t * t).sqrt()
                    }
                    Ok("4") => {
                        (area + 1e-9 * t * t)
                            * (1.0 + t / (t + dist.first().copied().unwrap_or(0.0)))
                    }
                    _ => area + 1e-9 * t * t,
                }
            },
            key: {
                let dj = if self.real[j] {
                    self.ext[j] - hi[j]
                } else {
                    0.0
                };
                let dk = if self.real[k] {
                    self.ext[k] - hi[k]
                } else {
                    0.0
                };
                match std::env::var("KEY").as_deref() {
                    Ok("1") => (dj, dk),
                    Ok("2") => (dk, dj),
                    Ok("3") => (
                        dist.first().copied().unwrap_or(0.0)
                            + 0.25 * dist.get(1).copied().unwrap_or(0.0),
                        0.0,
                    ),
                    Ok("4") => (dj.min(dk) + 0.1 * dj.max(dk), 0.0),
                    _ => (
                        dist.first().copied().unwrap_or(0.0),
                        dist.get(1).copied().unwrap_or(0.0),
                    ),
                }
            },
            face: i,
            u,
            v,
            level,
            coarse,
            covered: false,
            alive: true,
        }
    }

    /// Cuts a column's patch in two along its long side, or in four.
    fn children(&self, e: &Element, out: &mut Vec<Element>) {
        let (u, v) = (e.u, e.v);
        let (su, sv) = (u[1] - u[0], v[1] - v[0]);
        let (um, vm) = (0.5 * (u[0] + u[1]), 0.5 * (v[0] + v[1]));
        let us: &[[f64; 2]] = &[[u[0], um], [um, u[1]]];
        let vs: &[[f64; 2]] = &[[v[0], vm], [vm, v[1]]];
        let (us, vs) = if su > 2.0 * sv {
            (us, &[v][..])
        } else if sv > 2.0 * su {
            (&[u][..], vs)
        } else {
            (us, vs)
        };
        for uu in us {
            for vv in vs {
                out.push(self.column(e.face, *uu, *vv, e.level + 1));
            }
        }
    }

    /// Buckets the open elements of each face.
    fn grids(&self, elems: &[Element]) -> Vec<FaceGrid> {
        let mut grids = Vec::new();
        for i in (0..3).filter(|&i| self.real[i]) {
            let (j, k) = others(i);
            let mut cell = [0.0f64; 2];
            for e in elems.iter().filter(|e| e.face == i && e.alive) {
                cell[0] = cell[0].max(e.u[1] - e.u[0]);
                cell[1] = cell[1].max(e.v[1] - e.v[0]);
            }
            let mut n = [1usize; 2];
            for (a, l) in [j, k].into_iter().enumerate() {
                cell[a] = cell[a].max(self.ext[l] / 512.0);
                if cell[a] > 0.0 {
                    n[a] = ((self.ext[l] / cell[a]).ceil() as usize).clamp(1, 512);
                }
            }
            let mut g = FaceGrid {
                axis: i,
                cell,
                n,
                buckets: vec![Vec::new(); n[0] * n[1]],
            };
            for (ei, e) in elems
                .iter()
                .enumerate()
                .filter(|(_, e)| e.face == i && e.alive)
            {
                let b = g.slot(e);
                g.buckets[b].push(ei as u32);
            }
            grids.push(g);
        }
        grids
    }

    /// Calls `f` on each bucketed element (index) that the ball `(c, r)` contains.
    fn visit(
        &self,
        grids: &[FaceGrid],
        elems: &[Element],
        c: &Vec3,
        r: f64,
        mut f: impl FnMut(usize),
    ) {
        for g in grids {
            let off = c[g.axis] - self.ext[g.axis];
            if off.abs() > r {
                continue;
            }
            // The patch of a contained column lies in the ball's disk on the face.
            let (a, b) = g.range(c, (r * r - off * off).sqrt());
            for x in a[0]..=a[1] {
                for y in b[0]..=b[1] {
                    for &e in &g.buckets[x * g.n[1] + y] {
                        if elems[e as usize].inside(c, r) {
                            f(e as usize);
                        }
                    }
                }
            }
        }
    }

    /// Takes a choice: the open columns it contains become covered; those it only cuts are
    /// cut into smaller ones (down to `fine() * t`), so the next choices see what is left.
    fn take(
        &self,
        ch: &Choice,
        elems: &mut Vec<Element>,
        grids: &mut [FaceGrid],
        heap: &mut std::collections::BinaryHeap<Key>,
        min: f64,
    ) {
        let (c, r) = ch.test_ball();
        let mut hit = Vec::new();
        for (gi, g) in grids.iter().enumerate() {
            let off = c[g.axis] - self.ext[g.axis];
            if off.abs() > r {
                continue;
            }
            let reach = (r * r - off * off).sqrt() + g.cell[0].max(g.cell[1]);
            let (a, b) = g.range(&c, reach);
            for x in a[0]..=a[1] {
                for y in b[0]..=b[1] {
                    for &e in &g.buckets[x * g.n[1] + y] {
                        if elems[e as usize].meets(&c, r) {
                            hit.push((gi, e as usize));
                        }
                    }
                }
            }
        }
        let mut stack = Vec::new();
        for (gi, ei) in hit {
            let e = elems[ei];
            if e.inside(&c, r) {
                elems[ei].covered = true;
                grids[gi].remove(ei, &e);
            } else if (e.u[1] - e.u[0]).max(e.v[1] - e.v[0]) > min && e.level < MAX_LEVEL {
                elems[ei].alive = false;
                grids[gi].remove(ei, &e);
                self.children(&e, &mut stack);
                while let Some(mut n) = stack.pop() {
                    if n.inside(&c, r) {
                        n.covered = true;
                        elems.push(n);
                    } else if n.meets(&c, r)
                        && (n.u[1] - n.u[0]).max(n.v[1] - n.v[0]) > min
                        && n.level < MAX_LEVEL
                    {
                        self.children(&n, &mut stack);
                    } else {
                        let ni = elems.len();
                        heap.push(Key(n.key.0, n.key.1, ni));
                        let slot = grids[gi].slot(&n);
                        grids[gi].buckets[slot].push(ni as u32);
                        elems.push(n);
                    }
                }
            }
        }
    }

    /// The candidates that contain `e`: every layer position within reach, with for a ring
    /// each useful number of spheres; and the column's own centre.
    fn options(&self, e: &Element, out: &mut Vec<Choice>) {
        let c = e.center;
        for &d in &self.layers {
            let r = d + self.t;
            let g = spacing() * (d + self.t);
            let inner: [f64; 3] = std::array::from_fn(|a| (self.ext[a] - d).max(0.0));
            let n: [usize; 3] = std::array::from_fn(|a| steps(inner[a], g));
            for i in (0..3).filter(|&i| self.real[i]) {
                if (c[i] - inner[i]).abs() > r {
                    continue;
                }
                let (j, k) = others(i);
                for aj in index_range(n[j], inner[j], c[j] - r, c[j] + r) {
                    for ak in index_range(n[k], inner[k], c[k] - r, c[k] + r) {
                        // A point on a face of lower index was offered there already.
                        let dup = (self.real[j] && j < i && aj == n[j])
                            || (self.real[k] && k < i && ak == n[k]);
                        if dup {
                            continue;
                        }
                        let mut p = Vec3::zeros();
                        (p[i], p[j], p[k]) = (
                            inner[i],
                            coord(aj, n[j], inner[j]),
                            coord(ak, n[k], inner[k]),
                        );
                        if (p - c).norm_squared() <= r * r {
                            self.push_options(e, p, r, out);
                        }
                    }
                }
            }
        }
        let own = self.depth(&c) + self.t;
        self.push_options(e, c, own, out);
    }

    /// The choices at centre `p` with sphere radius `r` that contain `e`.
    fn push_options(&self, e: &Element, p: Vec3, r: f64, out: &mut Vec<Choice>) {
        if !self.ring {
            let ch = Choice {
                pos: p,
                radius: r,
                k: 0,
            };
            if e.inside(&ch.test_ball().0, r) {
                out.push(ch);
            }
            return;
        }
        let rho = p.x;
        let Some(mut k) = ring_min(e, rho, p.y, r) else {
            return;
        };
        let k_hi = if rho > 0.0 {
            (PI * rho / (RING_SATURATION * r))
                .ceil()
                .min(RING_MAX)
                .max(k)
        } else {
            1.0
        };
        loop {
            let mut ch = Choice {
                pos: p,
                radius: r,
                k: k as u32,
            };
            // The closed form of `ring_min` and the corner test may round differently.
            for _ in 0..3 {
                let (c, rr) = ch.test_ball();
                if e.inside(&c, rr) {
                    out.push(ch);
                    break;
                }
                ch.k += 1;
            }
            if k >= k_hi {
                break;
            }
            k = (k + 1.0).max((k * RING_GROWTH).ceil()).min(k_hi);
        }
    }

    /// Every candidate position of every layer.
    fn all_positions(&self) -> Vec<(Vec3, f64)> {
        let mut out = Vec::new();
        for &d in &self.layers {
            let r = d + self.t;
            let g = spacing() * (d + self.t);
            let inner: [f64; 3] = std::array::from_fn(|a| (self.ext[a] - d).max(0.0));
            let n: [usize; 3] = std::array::from_fn(|a| steps(inner[a], g));
            for i in (0..3).filter(|&i| self.real[i]) {
                let (j, k) = others(i);
                for aj in 0..=n[j] {
                    for ak in 0..=n[k] {
                        let dup = (self.real[j] && j < i && aj == n[j])
                            || (self.real[k] && k < i && ak == n[k]);
                        if dup {
                            continue;
                        }
                        let mut p = Vec3::zeros();
                        (p[i], p[j], p[k]) = (
                            inner[i],
                            coord(aj, n[j], inner[j]),
                            coord(ak, n[k], inner[k]),
                        );
                        out.push((p, r));
                    }
                }
            }
        }
        out
    }

    /// Local search: adds a candidate when the choices it makes redundant have more spheres.
    fn improve(&self, chosen: &mut Vec<Choice>, elems: &[Element]) {
        let grids = self.grids(elems);
        let mut members: Vec<Vec<usize>> = Vec::new();
        let mut by_elem: Vec<Vec<u32>> = vec![Vec::new(); elems.len()];
        let mut count = vec![0u32; elems.len()];
        for (q, ch) in chosen.iter().enumerate() {
            let (c, r) = ch.test_ball();
            let mut m = Vec::new();
            self.visit(&grids, elems, &c, r, |e| m.push(e));
            for &e in &m {
                by_elem[e].push(q as u32);
                count[e] += 1;
            }
            members.push(m);
        }
        let mut alive = vec![true; chosen.len()];
        let cands: Vec<Choice> = if self.ring {
            Vec::new()
        } else {
            self.all_positions()
                .into_iter()
                .map(|(p, r)| Choice {
                    pos: p,
                    radius: r,
                    k: 0,
                })
                .collect()
        };
        for pass in 0..2 {
            let mut changed = false;
            for x in &cands {
                let (c, r) = x.test_ball();
                let mut xs = Vec::new();
                self.visit(&grids, elems, &c, r, |e| xs.push(e));
                let mut qs: Vec<u32> = xs
                    .iter()
                    .flat_map(|&e| by_elem[e].iter().copied())
                    .filter(|&q| alive[q as usize])
                    .collect();
                qs.sort_unstable();
                qs.dedup();
                if qs.len() < 2 {
                    continue;
                }
                qs.sort_by(|&a, &b| {
                    chosen[b as usize]
                        .cost()
                        .total_cmp(&chosen[a as usize].cost())
                        .then(a.cmp(&b))
                });
                for &e in &xs {
                    count[e] += 1;
                }
                let mut removed = Vec::new();
                let mut saved = 0.0;
                for &q in &qs {
                    if members[q as usize].iter().all(|&e| count[e] >= 2) {
                        for &e in &members[q as usize] {
                            count[e] -= 1;
                        }
                        removed.push(q);
                        saved += chosen[q as usize].cost();
                    }
                }
                if saved > x.cost() + 1e-9 {
                    for &q in &removed {
                        alive[q as usize] = false;
                    }
                    let q = chosen.len() as u32;
                    for &e in &xs {
                        by_elem[e].push(q);
                    }
                    chosen.push(*x);
                    members.push(xs);
                    alive.push(true);
                    changed = true;
                } else {
                    for &q in &removed {
                        for &e in &members[q as usize] {
                            count[e] += 1;
                        }
                    }
                    for &e in &xs {
                        count[e] -= 1;
                    }
                }
            }
            let _ = pass;
            if !changed {
                break;
            }
        }
        let kept: Vec<Choice> = (0..chosen.len())
            .filter(|&q| alive[q])
            .map(|q| chosen[q])
            .collect();
        *chosen = kept;
    }

    /// Drops choices whose columns all lie in other choices too (latest first).
    fn prune(&self, chosen: Vec<Choice>, elems: &[Element]) -> Vec<Choice> {
        let grids = self.grids(elems);
        let mut count = vec![0u32; elems.len()];
        let mut members: Vec<Vec<usize>> = Vec::with_capacity(chosen.len());
        for ch in &chosen {
            let (c, r) = ch.test_ball();
            let mut m = Vec::new();
            self.visit(&grids, elems, &c, r, |e| m.push(e));
            for &e in &m {
                count[e] += 1;
            }
            members.push(m);
        }
        let mut keep = vec![true; chosen.len()];
        for q in (0..chosen.len()).rev() {
            if members[q].iter().all(|&e| count[e] >= 2) {
                keep[q] = false;
                for &e in &members[q] {
                    count[e] -= 1;
                }
            }
        }
        (0..chosen.len())
            .filter(|&q| keep[q])
            .map(|q| chosen[q])
            .collect()
    }
}

/// The fewest spheres `k` of a ring at `(rho, zc)` with radius `r` whose full-circle disk
/// contains the meridian column `e`, as a float (`None` if no `k` does).
fn ring_min(e: &Element, rho: f64, zc: f64, r: f64) -> Option<f64> {
    let mut k = 1.0f64;
    for v in &e.verts[..e.nv] {
        let (rv, dz) = (v.x, v.y - zc);
        // Contained iff s <= 2 rv rho cos(pi / k).
        let s = rv * rv + rho * rho + dz * dz - r * r;
        if s <= -2.0 * rv * rho {
            continue;
        }
        let q = s / (2.0 * rv * rho);
        if !(q < 1.0) {
            return None;
        }
        let kk = (PI / q.acos()).ceil();
        if kk > RING_MAX {
            return None;
        }
        k = k.max(kk);
    }
    Some(k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::time::Instant;

    /// The robot's link cylinders, (radius, length) in metres.
    const LINKS: [(f64, f64); 11] = [
        (0.07, 0.10),
        (0.06, 0.035),
        (0.06, 0.13),
        (0.045, 0.21),
        (0.05, 0.11),
        (0.04, 0.253),
        (0.04, 0.1233),
        (0.04, 0.2071),
        (0.04, 0.08),
        (0.035, 0.0991),
        (0.035, 0.02),
    ];

    fn cyl(radius: f64, length: f64) -> Solid {
        Solid::Cylinder {
            radius,
            half_length: 0.5 * length,
        }
    }

    fn cuboid(x: f64, y: f64, z: f64) -> Solid {
        Solid::Box {
            half_extents: Vec3::new(0.5 * x, 0.5 * y, 0.5 * z),
        }
    }

    /// Whether `p` lies in the union of `spheres` (up to 1e-9 m).
    fn in_union(spheres: &[Sphere], p: &Vec3) -> bool {
        spheres
            .iter()
            .any(|s| (p - s.center).norm() <= s.radius + 1e-9)
    }

    /// Points on the surface of `solid`, about `n` along each direction of each face
    /// (edges, rims and corners included), plus random ones.
    fn surface(solid: &Solid, n: usize, rng: &mut ChaCha8Rng) -> Vec<Vec3> {
        let mut pts = Vec::new();
        let lin = |a: f64, b: f64, i: usize, n: usize| a + (b - a) * i as f64 / n as f64;
        match *solid {
            Solid::Ball { radius } | Solid::Capsule { radius, .. } => {
                let h = match *solid {
                    Solid::Capsule { half_length, .. } => half_length,
                    _ => 0.0,
                };
                let m = 4 * n * n;
                for i in 0..m {
                    let z = 1.0 - (2.0 * i as f64 + 1.0) / m as f64;
                    let s = (1.0 - z * z).sqrt();
                    let a = 2.399963229728653 * i as f64;
                    let off = if z >= 0.0 { h } else { -h };
                    pts.push(Vec3::new(s * a.cos(), s * a.sin(), z) * radius + Vec3::z() * off);
                }
                for i in 0..=n {
                    for j in 0..4 * n {
                        let a = 2.0 * PI * j as f64 / (4 * n) as f64;
                        pts.push(Vec3::new(
                            radius * a.cos(),
                            radius * a.sin(),
                            lin(-h, h, i, n),
                        ));
                    }
                }
            }
            Solid::Box { half_extents: e } => {
                for ax in 0..3 {
                    let (j, k) = others(ax);
                    for sign in [-1.0, 1.0] {
                        for a in 0..=n {
                            for b in 0..=n {
                                let mut p = Vec3::zeros();
                                p[ax] = sign * e[ax];
                                p[j] = lin(-e[j], e[j], a, n);
                                p[k] = lin(-e[k], e[k], b, n);
                                pts.push(p);
                            }
                        }
                    }
                }
            }
            Solid::Cylinder {
                radius,
                half_length: h,
            } => {
                let m = 8 * n;
                for i in 0..=n {
                    for j in 0..m {
                        let a = 2.0 * PI * j as f64 / m as f64;
                        let (c, s) = (a.cos(), a.sin());
                        pts.push(Vec3::new(radius * c, radius * s, lin(-h, h, i, n)));
                        for z in [-h, h] {
                            let r = lin(0.0, radius, i, n);
                            pts.push(Vec3::new(r * c, r * s, z));
                        }
                    }
                }
            }
        }
        // Random points pushed onto the surface along the signed distance's gradient.
        let ext = bounding(solid);
        for _ in 0..2000 {
            let mut p = Vec3::from_fn(|i, _| rng.random_range(-ext[i]..=ext[i] + 1e-300));
            for _ in 0..4 {
                let d = solid.signed_distance(&p);
                let h = 1e-7 * (1.0 + ext.norm());
                let g = Vec3::from_fn(|i, _| {
                    let mut u = Vec3::zeros();
                    u[i] = h;
                    solid.signed_distance(&(p + u)) - solid.signed_distance(&(p - u))
                });
                if g.norm() > 0.0 {
                    p -= g.normalize() * d;
                }
            }
            if solid.signed_distance(&p).abs() < 1e-12 {
                pts.push(p);
            }
        }
        pts
    }

    /// Half extents of the solid's bounding box.
    fn bounding(solid: &Solid) -> Vec3 {
        match *solid {
            Solid::Ball { radius } => Vec3::repeat(radius),
            Solid::Box { half_extents } => half_extents,
            Solid::Cylinder {
                radius,
                half_length,
            } => Vec3::new(radius, radius, half_length),
            Solid::Capsule {
                radius,
                half_length,
            } => Vec3::new(radius, radius, radius + half_length),
        }
    }

    /// Random points inside the solid (and its centre).
    fn interior(solid: &Solid, n: usize, rng: &mut ChaCha8Rng) -> Vec<Vec3> {
        let ext = bounding(solid);
        let mut pts = vec![Vec3::zeros()];
        for _ in 0..20 * n {
            let p = Vec3::from_fn(|i, _| rng.random_range(-ext[i]..=ext[i] + 1e-300));
            if solid.signed_distance(&p) <= 0.0 {
                pts.push(p);
                if pts.len() > n {
                    break;
                }
            }
        }
        pts
    }

    /// Covers `solid` and checks both guarantees; returns the number of spheres.
    fn check(solid: &Solid, t: f64, n: usize, rng: &mut ChaCha8Rng) -> usize {
        let spheres = cover(solid, t);
        assert!(!spheres.is_empty(), "{solid:?} t={t}: no spheres");
        for s in &spheres {
            assert!(s.center.iter().all(|x| x.is_finite()) && s.radius.is_finite());
            assert!(s.radius >= 0.0);
        }
        for p in surface(solid, n, rng) {
            assert!(
                in_union(&spheres, &p),
                "{solid:?} t={t}: surface point {p:?} uncovered"
            );
        }
        for p in interior(solid, 2000, rng) {
            assert!(
                in_union(&spheres, &p),
                "{solid:?} t={t}: inner point {p:?} uncovered"
            );
        }
        let x = excess(solid, &spheres);
        assert!(x <= t + 1e-9, "{solid:?} t={t}: excess {x}");
        spheres.len()
    }

    #[test]
    fn fixed_cases() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for t in [0.01, 0.005, 0.02] {
            for &(r, l) in &LINKS {
                check(&cyl(r, l), t, 120, &mut rng);
            }
            check(&cuboid(0.06, 0.06, 0.30), t, 150, &mut rng);
            check(&cuboid(0.7, 0.7, 0.04), t, 300, &mut rng);
            check(&cyl(0.3, 1.0), t, 300, &mut rng);
        }
    }

    #[test]
    fn report() {
        for t in [0.01, 0.005] {
            let mut total = 0;
            let start = Instant::now();
            let mut worst: f64 = 0.0;
            for &(r, l) in &LINKS {
                let s = cover(&cyl(r, l), t);
                total += s.len();
                println!("  cyl r={r} l={l} t={t}: {}", s.len());
            }
            let el = start.elapsed();
            for &(r, l) in &LINKS {
                worst = worst.max(excess(&cyl(r, l), &cover(&cyl(r, l), t)));
            }
            println!("links t={t}: {total} spheres, {el:?}, worst excess {worst:.6}");
            for (name, solid) in [
                ("beam", cuboid(0.06, 0.06, 0.30)),
                ("board", cuboid(0.7, 0.7, 0.04)),
                ("big cylinder", cyl(0.3, 1.0)),
            ] {
                let start = Instant::now();
                let s = cover(&solid, t);
                let el = start.elapsed();
                println!(
                    "{name} t={t}: {} spheres, {el:?}, excess {:.6}",
                    s.len(),
                    excess(&solid, &s)
                );
            }
        }
    }
}
#[cfg(test)]
mod dbg {
    use super::*;
    #[test]
    fn dump() {
        let e: Vec<f64> = std::env::var("BOX")
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        let s = cover(
            &Solid::Box {
                half_extents: Vec3::new(e[0], e[1], e[2]),
            },
            e[3],
        );
        let mut f = String::new();
        for x in s.iter().filter(|s| s.center.iter().all(|&v| v >= 0.0)) {
            f += &format!(
                "{} {} {} {}\n",
                x.center.x, x.center.y, x.center.z, x.radius
            );
        }
        std::fs::write("/tmp/dump.txt", f).unwrap();
        println!("total {}", s.len());
    }
}
