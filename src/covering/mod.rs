//! Sphere coverings of solids within a tolerance.
//!
//! A planner sees an obstacle as spheres. [`cover`] turns a [`Solid`] (a ball, box, cylinder or
//! capsule in its own frame, metres) into spheres with two guarantees, both by construction:
//!
//! 1. **Containment.** The union of the spheres contains the whole solid, its interior too.
//! 2. **Tolerance.** No point of a sphere is farther than `t` (the tolerance) from the solid:
//!    every sphere is centred at a point `c` of the solid with the radius `-sd(c) + t` (`sd` the
//!    signed distance), and its inscribed ball of radius `-sd(c)` lies in the solid. For a
//!    convex solid no sphere centred at `c` may be larger.
//!
//! # Construction
//!
//! - **Ball**: the ball itself. **Capsule**: spheres of radius `r + t` on the segment, at most
//!   `2 sqrt(t (2r + t))` apart, one at each end (closed form).
//! - **Box** and **cylinder** reduce to one problem on a part of the solid: the octant
//!   `[0,a] x [0,b] x [0,c]` of a box (a sphere comes with its mirror images), or the meridian
//!   half-rectangle `(r, z) in [0,a] x [0,h]` of a cylinder, where a sphere is a *ring* of `k`
//!   spheres at distance `rho` from the axis and height `z_c` (and its mirror at `-z_c`). The
//!   ring contains the whole circle through `(r, z)` iff
//!   `r^2 + rho^2 - 2 r rho cos(pi/k) + (z - z_c)^2 <= R^2`: iff `(r, z)` lies in the disk of
//!   centre `(rho cos(pi/k), z_c)` and radius `sqrt(R^2 - rho^2 sin^2(pi/k))`.
//!   - **Elements.** A quadtree cuts each face of the part into patches, small near edges and
//!     rims, larger where deep spheres reach (side `<= 0.3 sqrt(t^2 + t D)`); each patch is
//!     extended inwards into a *column* (a box; in the meridian a rectangle) down to the depth
//!     `D` where another face becomes nearer or the mirror plane (the axis) is reached. The
//!     columns together contain the part, so covering them all covers the solid, inside
//!     included. A ball contains a column iff it contains its corners: the test is exact, no
//!     sampling error enters the guarantee.
//!   - **Candidates.** Centres on nested layers, the part's boundary shrunk by the depths
//!     `d_0 = 0.3 t < ... < d_max` (`d_{i+1} = d_i + 0.3 (d_i + t)`, the last the largest depth:
//!     the mid-plane of a thin board and the axis of a thin cylinder are candidates whatever
//!     the grid), `0.3 (d + t)` apart, radius `d + t`; for a ring, numbers of spheres from the
//!     least that contains the column at hand upwards.
//!   - **Greedy set cover.** The uncovered column nearest to an edge (corners, rims first) is
//!     covered by the candidate covering the most uncovered surface area per sphere added
//!     (mirror images and ring members count), which a pattern search then moves off the grid
//!     while that covers more per sphere. The column's own centre is a candidate and the
//!     quadtree makes the column fit in its sphere, so the greedy always progresses.
//!   - **Slabs.** A box with one half extent smaller than the other two first gets a
//!     hexagonal lattice of spheres on its mid-plane (a greedy frontier packs disks poorly),
//!     which covers the columns of the thin faces away from the rim as a union.
//!   - **Prune.** Choices whose columns are all covered by others are dropped.
//!
//! Inputs: `tolerance > 0` and finite, dimensions `>= 0` and finite; callers check (it is
//! `debug_assert!`ed; in release an invalid input gives no spheres). Zero dimensions are fine
//! (a flat box, a disk, a segment, a point). The work and the number of spheres grow with the
//! size over the tolerance (as the edge length over `t`, and the face area over `t` times the
//! thickness); the output is deterministic, and boxes and cylinders are covered once per
//! process for each size and tolerance.

pub mod mesh;

use crate::envelope::Sphere;
use crate::math::Vec3;
use std::f64::consts::PI;

/// A solid in its own frame (metres), centred at the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Solid {
    /// A ball.
    Ball {
        /// The radius.
        radius: f64,
    },
    /// The axis-aligned box `[-x, x] x [-y, y] x [-z, z]`.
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
    /// The signed Euclidean distance from `p` (solid frame) to the solid's surface, in closed
    /// form: negative inside, zero on the surface, the distance to the solid outside.
    pub fn signed_distance(&self, p: &Vec3) -> f64 {
        let e = self.dims();
        let (r, h) = (e.x, e.y);
        match self {
            Solid::Ball { .. } => p.norm() - r,
            Solid::Box { .. } => {
                let q = p.abs() - e;
                q.sup(&Vec3::zeros()).norm() + q.max().min(0.0)
            }
            Solid::Cylinder { .. } => {
                let (dr, dz) = (p.x.hypot(p.y) - r, p.z.abs() - h);
                dr.max(0.0).hypot(dz.max(0.0)) + dr.max(dz).min(0.0)
            }
            Solid::Capsule { .. } => Vec3::new(p.x, p.y, p.z - p.z.max(-h).min(h)).norm() - r,
        }
    }

    /// The signed distance as `(s2, inside)`, `sd(p) = sqrt(s2) + inside`: `s2` the squared
    /// distance outside (0 inside), `inside` the (negative) depth inside (0 outside); for a
    /// ball or capsule `s2 = max(sd, 0)^2`, `inside = min(sd, 0)`. What a bound test needs
    /// without the square root.
    pub fn signed_distance_squared(&self, p: &Vec3) -> (f64, f64) {
        match *self {
            Solid::Box { half_extents } => Self::box_distance_squared(&half_extents, p),
            Solid::Cylinder {
                radius,
                half_length,
            } => Self::cylinder_distance_squared(radius, half_length, p),
            Solid::Ball { .. } | Solid::Capsule { .. } => {
                let d = self.signed_distance(p);
                (d.max(0.0).powi(2), d.min(0.0))
            }
        }
    }

    /// [`signed_distance_squared`](Self::signed_distance_squared) of the box of half extents
    /// `e`.
    #[inline]
    pub fn box_distance_squared(e: &Vec3, p: &Vec3) -> (f64, f64) {
        let q = p.abs() - e;
        (q.sup(&Vec3::zeros()).norm_squared(), q.max().min(0.0))
    }

    /// [`signed_distance_squared`](Self::signed_distance_squared) of the cylinder of radius
    /// `r` about z from `-h` to `h`.
    #[inline]
    pub fn cylinder_distance_squared(r: f64, h: f64, p: &Vec3) -> (f64, f64) {
        let (dr, dz) = (p.x.hypot(p.y) - r, p.z.abs() - h);
        let (or, oz) = (dr.max(0.0), dz.max(0.0));
        (or * or + oz * oz, dr.max(dz).min(0.0))
    }

    /// The dimensions: the half extents of a box, else `(radius, half_length, 0)`.
    fn dims(&self) -> Vec3 {
        match *self {
            Solid::Ball { radius } => Vec3::new(radius, 0.0, 0.0),
            Solid::Box { half_extents } => half_extents,
            Solid::Cylinder {
                radius,
                half_length,
            } => Vec3::new(radius, half_length, 0.0),
            Solid::Capsule {
                radius,
                half_length,
            } => Vec3::new(radius, half_length, 0.0),
        }
    }
}

/// The most spheres [`estimated_spheres`] may predict for one solid's covering: about 1 GB and
/// a few seconds of work at the limit (measured: a 300 x 60 x 60 mm box at 0.05 mm, 78,000
/// spheres, 0.9 GB, 3.5 s).
pub const MAX_COVERING_SPHERES: f64 = 1e5;

/// An estimate, from above for the shapes measured, of the number of spheres [`cover`] gives:
/// the face area over `tolerance` times the thickness (the smaller of the half extents, or of
/// radius and half length), plus the edge and rim length over `tolerance` (the growth the
/// module documentation states). A cube of 4 m at 10 mm: 9,600 estimated, 7,196 made; a 300 x
/// 60 x 60 mm box at 0.05 mm: 86,000 and 78,271; a 3 x 3 x 0.1 m board at 1 mm: 396,000 and
/// 65,595 (a board's lattice does better). What callers check against
/// [`MAX_COVERING_SPHERES`] before asking for a covering.
pub fn estimated_spheres(solid: &Solid, tolerance: f64) -> f64 {
    let (t, e) = (tolerance, solid.dims());
    match *solid {
        Solid::Ball { .. } => 1.0,
        Solid::Capsule {
            radius,
            half_length,
        } => 2.0 + 2.0 * half_length / (t * (2.0 * radius + t)).sqrt(),
        Solid::Box { .. } => {
            let d = 2.0 * e;
            let area = 2.0 * (d.x * d.y + d.y * d.z + d.z * d.x);
            area / (t * e.min().max(t)) + 4.0 * (d.x + d.y + d.z) / t
        }
        Solid::Cylinder {
            radius,
            half_length,
        } => {
            let area = 2.0 * PI * radius * (radius + 2.0 * half_length);
            area / (t * radius.min(half_length).max(t)) + 4.0 * PI * radius / t
        }
    }
}

/// Spheres (in the solid's frame) whose union contains the solid, none sticking out more than
/// `tolerance` (metres) beyond it; see the [module documentation](self).
///
/// # Arguments
/// * `solid` - the solid; dimensions finite and `>= 0`.
/// * `tolerance` - the largest distance from a point of a sphere to the solid; finite, `> 0`.
///
/// # Returns
/// The spheres, in a deterministic order: a ball gives itself, a capsule its spheres along the
/// axis, a cylinder its rings, a box its spheres each with its mirror images. Invalid input
/// (checked by `debug_assert!` only) gives no spheres.
pub fn cover(solid: &Solid, tolerance: f64) -> Vec<Sphere> {
    let (t, e) = (tolerance, solid.dims());
    let valid = t.is_finite() && t > 0.0 && e.iter().all(|&v| v.is_finite() && v >= 0.0);
    debug_assert!(valid, "cover: invalid solid {solid:?} or tolerance {t}");
    let (r, h) = (e.x, e.y);
    match solid {
        _ if !valid => Vec::new(),
        Solid::Ball { .. } => vec![sphere(Vec3::zeros(), r)],
        Solid::Capsule { .. } => {
            // Gaps at most 2w with w^2 + r^2 = (r + t)^2: a point nearest to the inside of the
            // segment is within r of it perpendicularly and within w of a centre along it; a
            // point nearest to an end is within r of the centre there.
            let w = (t * (2.0 * r + t)).sqrt() * (1.0 - 1e-9);
            let n = (h / w).ceil() as usize; // 0 for h = 0: one sphere
            let ball = |i| sphere(Vec3::new(0.0, 0.0, coord(i, n, 2.0 * h) - h), r + t);
            (0..=n).map(ball).collect()
        }
        Solid::Box { .. } => memoized(0, e, t, || Part::new(e.into(), [true; 3], t, false).cover()),
        Solid::Cylinder { .. } => memoized(1, e, t, || {
            Part::new(e.into(), [true, true, false], t, true).cover()
        }),
    }
}

/// The covering of a box (`kind` 0) or cylinder (1) of dimensions `e` at tolerance `t`,
/// computed by `build` once per process and shared after: the construction is deterministic,
/// and a suite's scenes repeat a few sizes (MotionBenchMaker's 700 problems hold 10,900
/// shapes of 24 sizes; a board took about 40 ms to cover).
fn memoized(kind: u8, e: Vec3, t: f64, build: impl FnOnce() -> Vec<Sphere>) -> Vec<Sphere> {
    type Key = (u8, [u64; 3], u64);
    static MEMO: std::sync::OnceLock<
        std::sync::Mutex<std::collections::HashMap<Key, std::sync::Arc<Vec<Sphere>>>>,
    > = std::sync::OnceLock::new();
    let key = (
        kind,
        [e.x.to_bits(), e.y.to_bits(), e.z.to_bits()],
        t.to_bits(),
    );
    let memo = MEMO.get_or_init(Default::default);
    let known = memo
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .get(&key)
        .cloned();
    let spheres = match known {
        Some(s) => s,
        None => {
            // (built outside the lock: another thread may build the same, which is the same)
            let s = std::sync::Arc::new(build());
            memo.lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .entry(key)
                .or_insert(s)
                .clone()
        }
    };
    spheres.as_ref().clone()
}

/// The largest distance from a point of the union of `spheres` to the solid (0 if no sphere
/// sticks out), estimated by dense sampling of each sphere's surface.
///
/// The distance to a convex solid is convex, so its maximum over a ball is on the ball's
/// surface. Each surface is sampled in 2000 nearly uniform directions, plus the six axis
/// directions, the directions from the axis and from the origin, and the gradient of the
/// signed distance at the centre: the direction in which a sphere centred inside a convex
/// solid sticks out most, so the estimate is exact for such spheres.
pub fn excess(solid: &Solid, spheres: &[Sphere]) -> f64 {
    const N: usize = 2000;
    let mut dirs: Vec<Vec3> = (0..N)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / N as f64;
            let a = PI * (3.0 - 5f64.sqrt()) * i as f64;
            Vec3::new(a.cos(), a.sin(), 0.0) * (1.0 - z * z).max(0.0).sqrt() + Vec3::z() * z
        })
        .collect();
    dirs.extend((0..6).map(|i| Vec3::ith(i % 3, if i < 3 { 1.0 } else { -1.0 })));
    let mut worst = 0.0f64;
    for s in spheres {
        let c = s.center;
        let h = 1e-7 * (1.0 + c.norm());
        let sd = |d: Vec3| solid.signed_distance(&(c + d));
        let grad = Vec3::from_fn(|i, _| sd(Vec3::ith(i, h)) - sd(Vec3::ith(i, -h)));
        let radial = Vec3::new(c.x, c.y, 0.0);
        let extra = [radial, -radial, c, -c, grad].map(|v| v.try_normalize(1e-300));
        for d in dirs.iter().copied().chain(extra.into_iter().flatten()) {
            worst = worst.max(sd(d * s.radius));
        }
    }
    worst
}

/// A sphere.
fn sphere(center: Vec3, radius: f64) -> Sphere {
    Sphere { center, radius }
}

/// Largest patch side relative to `sqrt(t^2 + t D)` (about the reach along a face of a sphere
/// deep enough for a column of depth `D`).
const PATCH: f64 = 0.3;
/// Spacing of the candidate layers and of the candidates in a layer, relative to `d + t`.
const SPACING: f64 = 0.3;
/// The pattern search of a choice stops at this fraction of its first step.
const POLISH_STOP: f64 = 1.0 / 8.0;
/// Growth factor between the numbers of spheres tried for one ring position.
const RING_GROWTH: f64 = 1.3;
/// A ring stops gaining when `rho sin(pi/k)` is below this fraction of its radius.
const RING_SATURATION: f64 = 0.15;
/// Most spheres in one ring (reached only for absurd radius over tolerance ratios).
const RING_MAX: f64 = 1e7;
/// Covering radius of the slab lattice relative to the footprint of its spheres on the faces.
const LATTICE_SLACK: f64 = 0.995;
/// Deepest quadtree level (guards against degenerate arithmetic only).
const MAX_LEVEL: u32 = 60;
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

/// A column to cover, standing on the patch `u x v` of face `face`: a box (degenerate in the
/// meridian), kept as its distinct corners.
#[derive(Clone, Copy)]
struct Element {
    verts: [Vec3; 8],
    nv: usize,
    center: Vec3,
    /// The solid's surface area the column stands for (plus a tiny floor for empty patches).
    weight: f64,
    /// Distances of the patch to the real edges of its face, smaller first: the order of work.
    key: (f64, f64),
    face: usize,
    u: [f64; 2],
    v: [f64; 2],
    level: u32,
    /// Whether the quadtree cuts it further.
    coarse: bool,
    covered: bool,
}

impl Element {
    /// Whether the ball `(c, r)` contains the column.
    fn inside(&self, c: &Vec3, r: f64) -> bool {
        let r2 = (r * (1.0 - INSIDE_REL)).powi(2);
        let near = |v: &Vec3| (v - c).norm_squared() <= r2;
        r >= 0.0 && self.verts[..self.nv].iter().all(near)
    }
}

/// A centre: of a box sphere with its mirror images (`k = 0`), or of a ring of `k` spheres at
/// `(rho, z_c) = (pos.x, pos.y)` with its mirror ring at `-z_c`.
#[derive(Clone, Copy)]
struct Choice {
    pos: Vec3,
    radius: f64,
    k: u32,
}

impl Choice {
    fn new(pos: Vec3, radius: f64, k: u32) -> Choice {
        Choice { pos, radius, k }
    }

    /// The ball of the reduced problem whose contents the choice covers: the sphere itself for
    /// a box (its mirror images contain no more of the octant), the full-circle disk of a ring
    /// (its mirror contains no more of `z >= 0`).
    fn test_ball(&self) -> (Vec3, f64) {
        if self.k == 0 {
            return (self.pos, self.radius);
        }
        let ((s, c), p) = ((PI / self.k as f64).sin_cos(), self.pos);
        let r = (self.radius.powi(2) - (p.x * s).powi(2)).max(0.0).sqrt();
        (Vec3::new(p.x * c, p.y, 0.0), r)
    }

    /// The number of spheres the choice adds.
    fn cost(&self) -> f64 {
        match self.k {
            0 => (1u32 << (0..3).filter(|&i| self.pos[i] > 0.0).count()) as f64,
            k if self.pos.y > 0.0 => 2.0 * k as f64,
            k => k as f64,
        }
    }

    /// The spheres of the choice, in the solid's frame.
    fn emit(&self, out: &mut Vec<Sphere>) {
        let (p, radius) = (self.pos, self.radius);
        if self.k == 0 {
            for mask in 0..8 {
                let flip = |i: usize| mask & (1 << i) != 0;
                if !(0..3).any(|i| flip(i) && p[i] <= 0.0) {
                    let center = Vec3::from_fn(|i, _| if flip(i) { -p[i] } else { p[i] });
                    out.push(sphere(center, radius));
                }
            }
            return;
        }
        let zs: &[f64] = if p.y > 0.0 { &[p.y, -p.y] } else { &[p.y] };
        for (m, &z) in zs.iter().enumerate() {
            for j in 0..self.k {
                // The mirror ring is turned by half a step: it fills between the other's spheres.
                let a = 2.0 * PI * (j as f64 + 0.5 * m as f64) / self.k as f64;
                out.push(sphere(Vec3::new(p.x * a.cos(), p.x * a.sin(), z), radius));
            }
        }
    }
}

/// The elements of one face, bucketed on a grid over the face's in-face coordinates.
struct FaceGrid {
    axis: usize,
    cell: [f64; 2],
    n: [usize; 2],
    buckets: Vec<Vec<u32>>,
}

impl FaceGrid {
    /// The bucket index along in-face axis `a` (0 or 1) of coordinate `x`, clamped.
    fn bucket(&self, x: f64, a: usize) -> usize {
        ((x / self.cell[a].max(f64::MIN_POSITIVE)).floor().max(0.0) as usize).min(self.n[a] - 1)
    }
}

/// The two axes other than `i`.
fn others(i: usize) -> (usize, usize) {
    ((i + 1) % 3, (i + 2) % 3)
}

/// Grid coordinate `a` of `n` equal steps over `[0, len]` (exactly `len` at `a = n`; `n = 0`
/// only for `len = 0`).
fn coord(a: usize, n: usize, len: f64) -> f64 {
    if a >= n {
        len
    } else {
        a as f64 * len / n as f64
    }
}

/// Indices `a` in `0..=n` of the grid over `[0, len]` whose coordinate is in `[lo, hi]`.
/// The range may hold a few more (callers check the distance).
fn index_range(n: usize, len: f64, lo: f64, hi: f64) -> std::ops::RangeInclusive<usize> {
    let s = if n > 0 { len / n as f64 } else { f64::INFINITY };
    (lo / s).ceil().max(0.0) as usize..=(hi / s).floor().min(n as f64) as usize
}

impl Part {
    fn new(ext: [f64; 3], real: [bool; 3], t: f64, ring: bool) -> Part {
        let m = (0..3).filter(|&i| real[i]).map(|i| ext[i]);
        let m = m.fold(f64::INFINITY, f64::min);
        let mut layers = Vec::new();
        let mut d = SPACING * t;
        while d < m {
            layers.push(d);
            d += SPACING * (d + t);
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
        let d = (0..3).filter(|&i| self.real[i]).map(|i| self.ext[i] - p[i]);
        d.fold(f64::INFINITY, f64::min).max(0.0)
    }

    /// The columns of all faces: the leaves of the quadtree.
    fn elements(&self) -> Vec<Element> {
        let mut elems = Vec::new();
        let root = |i: usize| {
            let (j, k) = others(i);
            self.column(i, [0.0, self.ext[j]], [0.0, self.ext[k]], 0)
        };
        let mut stack: Vec<Element> = (0..3).filter(|&i| self.real[i]).map(root).collect();
        while let Some(e) = stack.pop() {
            match e.coarse && e.level < MAX_LEVEL {
                true => self.children(&e, &mut stack),
                false => elems.push(e),
            }
        }
        elems
    }

    fn cover(&self) -> Vec<Sphere> {
        let mut elems = self.elements();
        let grids = self.grids(&elems);
        let mut chosen = self.lattice(&mut elems, &grids);
        let fixed = chosen.len();
        let mut order: Vec<usize> = (0..elems.len()).collect();
        let by_key = |a: &usize, b: &usize| elems[*a].key.partial_cmp(&elems[*b].key);
        order.sort_by(|a, b| by_key(a, b).unwrap_or(std::cmp::Ordering::Equal)); // stable
        let mut options = Vec::new();
        for ei in order {
            if elems[ei].covered {
                continue;
            }
            let target = elems[ei];
            options.clear();
            self.options(&target, &mut options);
            let mut best: Option<(f64, Choice)> = None;
            for ch in &options {
                let ratio = self.ratio(ch, &grids, &elems);
                if best.is_none_or(|(b, _)| ratio > b * (1.0 + 1e-9)) {
                    best = Some((ratio, *ch));
                }
            }
            // The column's own centre contains it (see `column`); this only guards rounding.
            debug_assert!(best.is_some(), "no candidate covers a column");
            if let Some((ratio, ch)) = best {
                let ch = self.polish(ch, ratio, &target, &grids, &elems);
                self.take(&ch, &mut elems, &grids);
                chosen.push(ch);
            }
            elems[ei].covered = true;
        }
        let mut out = Vec::new();
        for ch in &self.prune(chosen, fixed, &elems) {
            ch.emit(&mut out);
        }
        out
    }

    /// The hexagonal lattice of a slab (a box with one half extent `m` smaller than the other
    /// two): spheres of radius `m + t` on the mid-plane, over the deepest layer, mirror
    /// symmetric. Every point of the plane is within `rho` (the lattice's covering radius,
    /// just below the radius of a sphere's section by the thin faces) of a lattice point, so a
    /// patch of a thin face whose disk of radius `rho +` its half-diagonal lies in the
    /// lattice's rectangle is covered by the union, and so is its column (a sphere's sections
    /// only widen towards the mid-plane). Other columns count as covered only inside one
    /// sphere. Returns the lattice's choices.
    fn lattice(&self, elems: &mut [Element], grids: &[FaceGrid]) -> Vec<Choice> {
        let mut out = Vec::new();
        let m = self.layers[self.layers.len() - 1];
        let thin: Vec<usize> = (0..3).filter(|&i| self.ext[i] <= m).collect();
        if self.ring || thin.len() != 1 {
            return out;
        }
        let (r, i) = (m + self.t, thin[0]);
        let (j, k) = others(i);
        let rho = (r * r - m * m).sqrt() * LATTICE_SLACK;
        let rect = [self.ext[j] - m, self.ext[k] - m];
        if rect[0].min(rect[1]) < 2.0 * rho {
            return out; // too narrow for a lattice to pay
        }
        let (dx, dy) = (3f64.sqrt() * rho, 1.5 * rho);
        for row in 0..=(rect[1] / dy) as usize {
            let off = if row % 2 == 1 { 0.5 * dx } else { 0.0 };
            for col in 0..=((rect[0] - off) / dx).max(-1.0) as isize {
                let mut p = Vec3::zeros();
                (p[j], p[k]) = ((off + col as f64 * dx).min(rect[0]), row as f64 * dy);
                out.push(Choice::new(p, r, 0));
            }
        }
        for e in elems.iter_mut().filter(|e| e.face == i) {
            let reach = rho + 0.5 * (e.u[1] - e.u[0]).hypot(e.v[1] - e.v[0]);
            let fits = |a: usize, l: usize| e.center[a] + reach <= rect[l] * (1.0 - 1e-9);
            e.covered |= fits(j, 0) && fits(k, 1);
        }
        for ch in &out {
            self.take(ch, elems, grids);
        }
        out
    }

    /// The open surface area a choice covers per sphere.
    fn ratio(&self, ch: &Choice, grids: &[FaceGrid], elems: &[Element]) -> f64 {
        let (c, r) = ch.test_ball();
        let mut gain = 0.0;
        self.visit(grids, elems, &c, r, |e| gain += elems[e].weight);
        gain / ch.cost()
    }

    /// Moves a choice off the candidate grid while that covers more per sphere: a pattern
    /// search, steps along the axes halved when no step helps; a ring also tries one sphere
    /// more and one less. The choice keeps containing `target`, its radius stays `depth + t`.
    fn polish(
        &self,
        mut ch: Choice,
        mut ratio: f64,
        target: &Element,
        grids: &[FaceGrid],
        elems: &[Element],
    ) -> Choice {
        let mut h = 0.5 * SPACING * ch.radius;
        let stop = h * POLISH_STOP;
        while h > stop {
            let mut moved = false;
            for (a, sign) in (0..6).map(|i| (i % 3, if i < 3 { -1.0 } else { 1.0 })) {
                if !self.real[a] {
                    continue;
                }
                let mut p = ch.pos;
                p[a] = (p[a] + sign * h).max(0.0).min(self.ext[a]);
                let ks = if self.ring && ch.k > 1 { 0..3 } else { 1..2 };
                for dk in ks {
                    // A ring on the axis is one sphere.
                    let k = if self.ring && p.x <= 0.0 {
                        1
                    } else {
                        ch.k + dk - 1
                    };
                    let c = Choice::new(p, self.depth(&p) + self.t, k);
                    let (tc, tr) = c.test_ball();
                    if target.inside(&tc, tr) {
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

    /// The column standing on the patch `u x v` of the face `x_i = ext_i`: it reaches down to
    /// the depth where another face becomes nearer (or to the mirror plane), so the columns of
    /// all faces together contain the part.
    fn column(&self, i: usize, u: [f64; 2], v: [f64; 2], level: u32) -> Element {
        let (j, k) = others(i);
        let t = self.t;
        let (mut lo, mut hi) = (Vec3::zeros(), Vec3::zeros());
        (lo[j], hi[j], lo[k], hi[k]) = (u[0], u[1], v[0], v[1]);
        let reals = [j, k].into_iter().filter(|&l| self.real[l]);
        let d = reals
            .clone()
            .fold(self.ext[i], |d, l| d.min(self.ext[l] - lo[l]));
        let d = d.max(0.0);
        (lo[i], hi[i]) = (self.ext[i] - d, self.ext[i]);
        let center = (lo + hi) * 0.5;
        // Cut until the column fits in the sphere at its centre, a candidate of the greedy.
        let fits = (hi - lo).norm() * 0.5 <= self.depth(&center) + 0.9 * t;
        let (su, sv) = (u[1] - u[0], v[1] - v[0]);
        let coarse = su.max(sv) > PATCH * (t * t + t * d).sqrt() || (!fits && su.max(sv) > 0.0);
        let mut verts = [Vec3::zeros(); 8];
        let mut nv = 0;
        for mask in 0..8 {
            let p = Vec3::from_fn(|a, _| if mask & (1 << a) != 0 { hi[a] } else { lo[a] });
            if !verts[..nv].contains(&p) {
                (verts[nv], nv) = (p, nv + 1);
            }
        }
        let area = match (self.ring, i) {
            (true, 0) => 2.0 * PI * self.ext[0] * su.max(sv),
            (true, _) => PI * (hi[0] * hi[0] - lo[0] * lo[0]),
            (false, _) => su * sv,
        };
        let mut dist: Vec<f64> = reals.map(|l| self.ext[l] - hi[l]).collect();
        dist.sort_by(f64::total_cmp);
        dist.resize(2, 0.0);
        let weight = area + 1e-9 * t * t;
        let (key, face, covered) = ((dist[0], dist[1]), i, false);
        Element {
            verts,
            nv,
            center,
            weight,
            key,
            face,
            u,
            v,
            level,
            coarse,
            covered,
        }
    }

    /// Cuts a column's patch in two across its long side, or in four.
    fn children(&self, e: &Element, out: &mut Vec<Element>) {
        let (su, sv) = (e.u[1] - e.u[0], e.v[1] - e.v[0]);
        let halves = |w: [f64; 2], cut: bool| match cut {
            true => vec![[w[0], 0.5 * (w[0] + w[1])], [0.5 * (w[0] + w[1]), w[1]]],
            false => vec![w],
        };
        for u in halves(e.u, su >= 0.5 * sv) {
            for v in halves(e.v, sv >= 0.5 * su) {
                out.push(self.column(e.face, u, v, e.level + 1));
            }
        }
    }

    /// Buckets the elements of each face.
    fn grids(&self, elems: &[Element]) -> Vec<FaceGrid> {
        let mut grids = Vec::new();
        for axis in (0..3).filter(|&i| self.real[i]) {
            let (j, k) = others(axis);
            let mut cell = [0.0f64; 2];
            for e in elems.iter().filter(|e| e.face == axis) {
                cell = [cell[0].max(e.u[1] - e.u[0]), cell[1].max(e.v[1] - e.v[0])];
            }
            let mut n = [1usize; 2];
            for (a, l) in [j, k].into_iter().enumerate() {
                cell[a] = cell[a].max(self.ext[l] / 512.0);
                if cell[a] > 0.0 {
                    n[a] = ((self.ext[l] / cell[a]).ceil() as usize).clamp(1, 512);
                }
            }
            let mut g = FaceGrid {
                axis,
                cell,
                n,
                buckets: vec![Vec::new(); n[0] * n[1]],
            };
            for (ei, e) in elems.iter().enumerate().filter(|(_, e)| e.face == axis) {
                let b = g.bucket(e.center[j], 0) * n[1] + g.bucket(e.center[k], 1);
                g.buckets[b].push(ei as u32);
            }
            grids.push(g);
        }
        grids
    }

    /// Calls `f` on each uncovered element (index) that the ball `(c, r)` contains.
    fn visit(&self, gs: &[FaceGrid], es: &[Element], c: &Vec3, r: f64, mut f: impl FnMut(usize)) {
        for g in gs {
            let off = c[g.axis] - self.ext[g.axis];
            if off.abs() > r {
                continue;
            }
            // The patch of a contained column lies in the ball's disk on the face.
            let reach = (r * r - off * off).sqrt();
            let (j, k) = others(g.axis);
            for x in g.bucket(c[j] - reach, 0)..=g.bucket(c[j] + reach, 0) {
                for y in g.bucket(c[k] - reach, 1)..=g.bucket(c[k] + reach, 1) {
                    for &e in &g.buckets[x * g.n[1] + y] {
                        let e = e as usize;
                        if !es[e].covered && es[e].inside(c, r) {
                            f(e);
                        }
                    }
                }
            }
        }
    }

    /// Takes a choice: the columns it contains become covered.
    fn take(&self, ch: &Choice, elems: &mut [Element], grids: &[FaceGrid]) {
        let (c, r) = ch.test_ball();
        let mut hit = Vec::new();
        self.visit(grids, elems, &c, r, |e| hit.push(e));
        hit.into_iter().for_each(|e| elems[e].covered = true);
    }

    /// The candidates that contain `e`: every layer position within reach, for a ring with
    /// each useful number of spheres; and the column's own centre.
    fn options(&self, e: &Element, out: &mut Vec<Choice>) {
        let c = e.center;
        for &d in &self.layers {
            let r = d + self.t;
            let inner: [f64; 3] = std::array::from_fn(|a| (self.ext[a] - d).max(0.0));
            let n = inner.map(|len| (len / (SPACING * r)).ceil() as usize);
            for i in (0..3).filter(|&i| self.real[i] && (c[i] - inner[i]).abs() <= r) {
                let (j, k) = others(i);
                for aj in index_range(n[j], inner[j], c[j] - r, c[j] + r) {
                    for ak in index_range(n[k], inner[k], c[k] - r, c[k] + r) {
                        // A point on a face of lower index was offered there already.
                        let on = |l: usize, a: usize| self.real[l] && l < i && a == n[l];
                        let mut p = Vec3::zeros();
                        p[i] = inner[i];
                        (p[j], p[k]) = (coord(aj, n[j], inner[j]), coord(ak, n[k], inner[k]));
                        if !on(j, aj) && !on(k, ak) && (p - c).norm_squared() <= r * r {
                            self.push_options(e, p, r, out);
                        }
                    }
                }
            }
        }
        self.push_options(e, c, self.depth(&c) + self.t, out);
    }

    /// The choices at centre `p` with sphere radius `r` that contain `e`.
    fn push_options(&self, e: &Element, p: Vec3, r: f64, out: &mut Vec<Choice>) {
        if !self.ring {
            if e.inside(&p, r) {
                out.push(Choice::new(p, r, 0));
            }
            return;
        }
        let Some(mut k) = ring_min(e, p.x, p.y, r) else {
            return;
        };
        // On the axis (k = 1) this is 1.
        let k_hi = (PI * p.x / (RING_SATURATION * r))
            .ceil()
            .clamp(k, RING_MAX.max(k));
        loop {
            // The closed form of `ring_min` and the corner test may round differently.
            let mut fit = (k as u32..k as u32 + 3).map(|k| Choice::new(p, r, k));
            out.extend(fit.find(|ch| {
                let (c, rr) = ch.test_ball();
                e.inside(&c, rr)
            }));
            if k >= k_hi {
                break;
            }
            k = (k + 1.0).max((k * RING_GROWTH).ceil()).min(k_hi);
        }
    }

    /// Drops choices whose columns all lie in other choices too (latest first), but not the
    /// `fixed` first ones (the lattice, which covers some columns only as a union).
    fn prune(&self, chosen: Vec<Choice>, fixed: usize, elems: &[Element]) -> Vec<Choice> {
        let mut all = elems.to_vec();
        all.iter_mut().for_each(|e| e.covered = false);
        let grids = self.grids(&all);
        let mut count = vec![0u32; all.len()];
        let mut members: Vec<Vec<usize>> = Vec::with_capacity(chosen.len());
        for ch in &chosen {
            let (c, r) = ch.test_ball();
            let mut m = Vec::new();
            self.visit(&grids, &all, &c, r, |e| m.push(e));
            m.iter().for_each(|&e| count[e] += 1);
            members.push(m);
        }
        let mut keep = vec![true; chosen.len()];
        for q in (fixed..chosen.len()).rev() {
            if members[q].iter().all(|&e| count[e] >= 2) {
                keep[q] = false;
                members[q].iter().for_each(|&e| count[e] -= 1);
            }
        }
        let kept = chosen.into_iter().zip(keep);
        kept.filter_map(|(c, k)| k.then_some(c)).collect()
    }
}

/// The fewest spheres `k` of a ring at `(rho, zc)` with radius `r` whose full-circle disk
/// contains the meridian column `e`, as a float (`None` if no `k` does).
fn ring_min(e: &Element, rho: f64, zc: f64, r: f64) -> Option<f64> {
    let mut k = 1.0f64;
    for v in &e.verts[..e.nv] {
        // Contained iff s <= 2 rv rho cos(pi / k).
        let s = v.x * v.x + rho * rho + (v.y - zc).powi(2) - r * r;
        if s > -2.0 * v.x * rho {
            let q = s / (2.0 * v.x * rho);
            if q.is_nan() || q >= 1.0 || PI / q.acos() > RING_MAX {
                return None;
            }
            k = k.max((PI / q.acos()).ceil());
        }
    }
    Some(k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::collections::HashMap;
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

    /// How far outside a sphere a point may be and still count as covered.
    const SLACK: f64 = 1e-9;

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

    fn capsule(radius: f64, length: f64) -> Solid {
        Solid::Capsule {
            radius,
            half_length: 0.5 * length,
        }
    }

    fn beam() -> Solid {
        cuboid(0.06, 0.06, 0.30)
    }

    fn board() -> Solid {
        cuboid(0.7, 0.7, 0.04)
    }

    /// The union of spheres, bucketed for fast membership tests.
    struct Union<'a> {
        spheres: &'a [Sphere],
        cell: f64,
        map: HashMap<[i64; 3], Vec<usize>>,
    }

    impl<'a> Union<'a> {
        fn new(spheres: &'a [Sphere]) -> Self {
            let cell = spheres.iter().map(|s| s.radius).fold(1e-6, f64::max);
            let mut map: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
            for (i, s) in spheres.iter().enumerate() {
                map.entry(Self::key(cell, &s.center)).or_default().push(i);
            }
            Union { spheres, cell, map }
        }

        fn key(cell: f64, p: &Vec3) -> [i64; 3] {
            [0, 1, 2].map(|i| (p[i] / cell).floor() as i64)
        }

        fn contains(&self, p: &Vec3) -> bool {
            let k = Self::key(self.cell, p);
            (0..27).any(|n| {
                let c = [k[0] + n % 3 - 1, k[1] + n / 3 % 3 - 1, k[2] + n / 9 - 1];
                let hit = |&i: &usize| {
                    let s = &self.spheres[i];
                    (p - s.center).norm() <= s.radius + SLACK
                };
                self.map.get(&c).is_some_and(|v| v.iter().any(hit))
            })
        }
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

    /// Points on the surface: grids of about `step` spacing on every face, cap and rim
    /// (edges, rims and corners included), plus random points projected onto the surface.
    fn surface(solid: &Solid, step: f64, rng: &mut ChaCha8Rng) -> Vec<Vec3> {
        let n = |len: f64| ((len / step).ceil() as usize).clamp(1, 2000);
        let lin = |a: f64, b: f64, i: usize, n: usize| a + (b - a) * i as f64 / n as f64;
        let mut pts = Vec::new();
        let mut ring = |r: f64, z: f64| {
            let m = n(2.0 * PI * r).max(8);
            for j in 0..m {
                let a = 2.0 * PI * j as f64 / m as f64;
                pts.push(Vec3::new(r * a.cos(), r * a.sin(), z));
            }
        };
        match *solid {
            Solid::Ball { radius: r } | Solid::Capsule { radius: r, .. } => {
                let h = if let Solid::Capsule { half_length, .. } = *solid {
                    half_length
                } else {
                    0.0
                };
                let m = n(PI * r).max(4);
                for i in 0..=m {
                    let a = PI * i as f64 / m as f64;
                    let z = r * a.cos() + if a < 0.5 * PI { h } else { -h };
                    ring(r * a.sin(), z);
                }
                for i in 0..=n(2.0 * h) {
                    ring(r, lin(-h, h, i, n(2.0 * h)));
                }
            }
            Solid::Cylinder {
                radius: r,
                half_length: h,
            } => {
                for i in 0..=n(2.0 * h) {
                    ring(r, lin(-h, h, i, n(2.0 * h)));
                }
                for i in 0..=n(r) {
                    ring(lin(0.0, r, i, n(r)), h);
                    ring(lin(0.0, r, i, n(r)), -h);
                }
            }
            Solid::Box { half_extents: e } => {
                for (ax, sign) in (0..6).map(|i| (i % 3, if i < 3 { 1.0 } else { -1.0 })) {
                    let (j, k) = others(ax);
                    let (nj, nk) = (n(2.0 * e[j]), n(2.0 * e[k]));
                    for a in 0..=nj {
                        for b in 0..=nk {
                            let mut p = Vec3::zeros();
                            p[ax] = sign * e[ax];
                            p[j] = lin(-e[j], e[j], a, nj);
                            p[k] = lin(-e[k], e[k], b, nk);
                            pts.push(p);
                        }
                    }
                }
            }
        }
        let ext = bounding(solid);
        for _ in 0..3000 {
            let mut p = Vec3::from_fn(|i, _| rng.random_range(-1.0..1.0) * ext[i]);
            for _ in 0..4 {
                let h = 1e-7 * (1.0 + ext.norm());
                let sd = |q: Vec3| solid.signed_distance(&q);
                let g = Vec3::from_fn(|i, _| sd(p + Vec3::ith(i, h)) - sd(p - Vec3::ith(i, h)));
                if let Some(g) = g.try_normalize(1e-300) {
                    p -= g * sd(p);
                }
            }
            if solid.signed_distance(&p).abs() < 1e-12 {
                pts.push(p);
            }
        }
        pts
    }

    /// Random points inside the solid, and its centre.
    fn interior(solid: &Solid, n: usize, rng: &mut ChaCha8Rng) -> Vec<Vec3> {
        let ext = bounding(solid);
        let mut pts = vec![Vec3::zeros()];
        for _ in 0..20 * n {
            let p = Vec3::from_fn(|i, _| rng.random_range(-1.0..1.0) * ext[i]);
            if solid.signed_distance(&p) <= 0.0 && pts.len() <= n {
                pts.push(p);
            }
        }
        pts
    }

    /// Points of the solid (`step` apart on the surface, random inside) outside the union.
    fn uncovered(solid: &Solid, spheres: &[Sphere], step: f64, rng: &mut ChaCha8Rng) -> usize {
        let union = Union::new(spheres);
        let mut pts = surface(solid, step, rng);
        pts.extend(interior(solid, 3000, rng));
        pts.iter().filter(|p| !union.contains(p)).count()
    }

    /// Covers `solid` at tolerance `t`, checks both guarantees and returns the sphere count.
    fn check(solid: &Solid, t: f64, rng: &mut ChaCha8Rng) -> usize {
        let spheres = cover(solid, t);
        assert!(!spheres.is_empty(), "{solid:?} t={t}: no spheres");
        for s in &spheres {
            assert!(
                s.center.iter().all(|x| x.is_finite()),
                "{solid:?} t={t}: {s:?}"
            );
            assert!(
                s.radius.is_finite() && s.radius >= 0.0,
                "{solid:?} t={t}: {s:?}"
            );
            assert!(
                solid.signed_distance(&s.center) <= 1e-12,
                "{solid:?}: centre outside"
            );
        }
        let extent = bounding(solid).max();
        let step = (t / 6.0).max(extent / 250.0);
        let missed = uncovered(solid, &spheres, step, rng);
        assert_eq!(
            missed, 0,
            "{solid:?} t={t}: {missed} points of the solid uncovered"
        );
        let x = excess(solid, &spheres);
        assert!(x <= t + 1e-9, "{solid:?} t={t}: excess {x}");
        spheres.len()
    }

    #[test]
    fn signed_distance_at_known_points() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        let b = cuboid(2.0, 4.0, 6.0); // half extents 1, 2, 3
        let sd = |s: &Solid, x: f64, y: f64, z: f64| s.signed_distance(&Vec3::new(x, y, z));
        assert!(close(sd(&b, 0.0, 0.0, 0.0), -1.0)); // centre: nearest face x = 1
        assert!(close(sd(&b, 0.5, 1.5, 0.0), -0.5)); // inside, nearest x and y faces
        assert!(close(sd(&b, 1.0, 0.3, -2.0), 0.0)); // on a face
        assert!(close(sd(&b, 3.0, 0.0, 0.0), 2.0)); // outside a face
        assert!(close(sd(&b, 2.0, 3.0, 0.0), 2f64.sqrt())); // outside an edge
        assert!(close(sd(&b, -2.0, 3.0, 5.0), 6f64.sqrt())); // outside a corner
        let c = cyl(1.0, 4.0); // radius 1, half length 2
        assert!(close(sd(&c, 0.0, 0.0, 0.0), -1.0));
        assert!(close(sd(&c, 0.0, 0.0, 1.5), -0.5)); // nearest the cap
        assert!(close(sd(&c, 0.6, 0.8, 0.0), 0.0)); // on the side
        assert!(close(sd(&c, 0.0, 0.5, 2.0), 0.0)); // on a cap
        assert!(close(sd(&c, 3.0, 4.0, 0.0), 4.0)); // outside the side
        assert!(close(sd(&c, 0.3, 0.0, -5.0), 3.0)); // outside a cap
        assert!(close(sd(&c, 0.0, 4.0, 6.0), 5.0)); // outside the rim: (3, 4)
        let k = capsule(1.0, 2.0); // radius 1, segment z in [-1, 1]
        assert!(close(sd(&k, 0.0, 0.0, 0.0), -1.0));
        assert!(close(sd(&k, 0.0, 0.0, 2.0), 0.0)); // tip of a cap
        assert!(close(sd(&k, 3.0, 0.0, 0.5), 2.0)); // beside the segment
        assert!(close(sd(&k, 0.0, 3.0, -5.0), 4.0)); // beyond an end: (3, 4) from (0, 0, -1)
        let s = Solid::Ball { radius: 2.0 };
        assert!(close(sd(&s, 0.0, 0.0, 0.0), -2.0));
        assert!(close(sd(&s, 0.0, 3.0, 4.0), 3.0));
        // Brute force: the distance from outside points to dense samples of a box surface.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let pts = surface(&b, 0.02, &mut rng);
        for _ in 0..20 {
            let p = Vec3::from_fn(|_, _| rng.random_range(-5.0..5.0));
            let d = solid_min_distance(&pts, &p);
            let s = b.signed_distance(&p);
            if s > 0.0 {
                assert!((s - d).abs() < 0.02, "{p:?}: {s} vs brute force {d}");
            }
        }
    }

    fn solid_min_distance(pts: &[Vec3], p: &Vec3) -> f64 {
        pts.iter()
            .map(|q| (q - p).norm())
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn excess_of_hand_made_spheres() {
        let b = cuboid(2.0, 2.0, 2.0); // half extents 1
        let s = |x: f64, r: f64| Sphere {
            center: Vec3::new(x, 0.0, 0.0),
            radius: r,
        };
        assert_eq!(excess(&b, &[s(0.0, 0.5)]), 0.0); // inside
        assert!((excess(&b, &[s(0.0, 1.5)]) - 0.5).abs() < 1e-9); // out through every face
        assert!((excess(&b, &[s(0.0, 0.5), s(0.5, 0.7)]) - 0.2).abs() < 1e-9); // worst one
        assert!((excess(&b, &[s(3.0, 0.5)]) - 2.5).abs() < 1e-9); // outside altogether
        let c = cyl(1.0, 2.0);
        let t = Sphere {
            center: Vec3::new(0.3, 0.4, 0.0),
            radius: 0.75,
        };
        assert!((excess(&c, &[t]) - 0.25).abs() < 1e-9); // through the side, radially
    }

    #[test]
    fn the_checks_can_fail() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for solid in [beam(), cyl(0.04, 0.253), capsule(0.05, 0.2)] {
            let t = 0.01;
            let spheres = cover(&solid, t);
            let shrunk: Vec<Sphere> = spheres
                .iter()
                .map(|s| Sphere {
                    radius: s.radius * 0.9,
                    ..*s
                })
                .collect();
            assert!(
                uncovered(&solid, &shrunk, t / 6.0, &mut rng) > 0,
                "{solid:?}"
            );
            let grown: Vec<Sphere> = spheres
                .iter()
                .map(|s| Sphere {
                    radius: s.radius + 0.1 * t,
                    ..*s
                })
                .collect();
            assert!(excess(&solid, &grown) > t + 1e-9, "{solid:?}");
        }
    }

    #[test]
    fn robot_links_beam_and_board() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for t in [0.01, 0.005, 0.02] {
            for &(r, l) in &LINKS {
                check(&cyl(r, l), t, &mut rng);
            }
            check(&beam(), t, &mut rng);
            check(&board(), t, &mut rng);
            check(&cyl(0.3, 1.0), t, &mut rng);
        }
    }

    #[test]
    fn degenerate_and_extreme_inputs() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let cases = [
            (cuboid(0.7, 0.7, 0.002), 0.01),    // a thin board
            (cyl(0.3, 0.0005), 0.01),           // a thin disk
            (cyl(0.0001, 0.1), 0.01),           // a wire
            (cyl(0.5, 0.5), 0.002),             // large against the tolerance
            (cuboid(0.001, 0.001, 0.001), 0.1), // smaller than the tolerance
            (cuboid(0.0, 0.0, 0.0), 0.01),      // points
            (cyl(0.0, 0.0), 0.01),
            (capsule(0.0, 0.0), 0.01),
            (Solid::Ball { radius: 0.0 }, 0.01),
            (cuboid(0.2, 0.0, 0.0), 0.01), // segments
            (cyl(0.0, 0.2), 0.01),
            (capsule(0.0, 0.2), 0.01),
            (cuboid(0.2, 0.3, 0.0), 0.01), // flat
            (cyl(0.1, 0.0), 0.01),
            (cuboid(1e-9, 0.2, 0.3), 0.01),
            (capsule(0.001, 0.3), 0.05),
        ];
        for (solid, t) in cases {
            let start = Instant::now();
            let n = cover(&solid, t).len();
            println!("{solid:?} t={t}: {n} spheres in {:?}", start.elapsed());
            check(&solid, t, &mut rng);
        }
    }

    #[test]
    fn random_solids() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for case in 0..60 {
            let mut dim = || match rng.random_range(0..8) {
                0 => 0.0,
                1 => rng.random_range(0.0..0.003),
                _ => rng.random_range(0.0..0.25),
            };
            let (a, b, c) = (dim(), dim(), dim());
            let solid = match case % 4 {
                0 => Solid::Box {
                    half_extents: Vec3::new(a, b, c),
                },
                1 => Solid::Cylinder {
                    radius: a,
                    half_length: b,
                },
                2 => Solid::Capsule {
                    radius: a,
                    half_length: b,
                },
                _ => Solid::Ball { radius: a },
            };
            let t = rng.random_range(0.003..0.05);
            check(&solid, t, &mut rng);
        }
    }

    /// The columns of a part contain every point of it (the interior guarantee).
    #[test]
    fn columns_contain_the_part() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let parts = [
            Part::new([0.15, 0.03, 0.03], [true; 3], 0.01, false),
            Part::new([0.35, 0.35, 0.02], [true; 3], 0.005, false),
            Part::new([0.2, 0.25, 0.3], [true; 3], 0.002, false),
            Part::new([0.3, 0.5, 0.0], [true, true, false], 0.002, true),
            Part::new([0.04, 0.01, 0.0], [true, true, false], 0.01, true),
        ];
        for part in parts {
            let elems = part.elements();
            let within = |e: &Element, p: &Vec3| {
                let vs = &e.verts[..e.nv];
                (0..3).all(|a| {
                    let lo = vs.iter().map(|v| v[a]).fold(f64::INFINITY, f64::min);
                    let hi = vs.iter().map(|v| v[a]).fold(f64::NEG_INFINITY, f64::max);
                    lo - 1e-12 <= p[a] && p[a] <= hi + 1e-12
                })
            };
            for _ in 0..3000 {
                let p = Vec3::from_fn(|a, _| rng.random_range(0.0..=1.0) * part.ext[a]);
                assert!(elems.iter().any(|e| within(e, &p)), "{:?}: {p:?}", part.ext);
            }
        }
    }

    #[test]
    fn balls_and_capsules_are_exact() {
        let ball = Solid::Ball { radius: 0.1 };
        let s = cover(&ball, 0.01);
        assert_eq!(s.len(), 1);
        assert!(excess(&ball, &s) < 1e-12);
        let k = capsule(0.05, 0.2); // spacing up to 2 sqrt(0.01 * 0.11) = 0.066
        assert_eq!(cover(&k, 0.01).len(), 5);
        assert!((excess(&k, &cover(&k, 0.01)) - 0.01).abs() < 1e-9);
    }

    #[test]
    fn deterministic() {
        for solid in [beam(), board(), cyl(0.07, 0.1)] {
            assert_eq!(cover(&solid, 0.01), cover(&solid, 0.01));
        }
    }

    #[cfg(not(debug_assertions))]
    #[test]
    fn invalid_input_gives_nothing() {
        assert!(cover(&beam(), 0.0).is_empty());
        assert!(cover(&beam(), f64::NAN).is_empty());
        assert!(cover(&cyl(-1.0, 0.1), 0.01).is_empty());
        assert!(cover(&cuboid(f64::INFINITY, 1.0, 1.0), 0.01).is_empty());
    }

    /// Sphere counts (measured, then bounded with some slack) and timings; run with
    /// `cargo test --release --lib covering -- --nocapture` to see them.
    #[test]
    fn counts() {
        let bounds = [(0.01, 270, 75, 600, 380), (0.005, 800, 190, 1600, 950)];
        for (t, links_max, beam_max, board_max, big_max) in bounds {
            let start = Instant::now();
            let links: Vec<usize> = LINKS
                .iter()
                .map(|&(r, l)| cover(&cyl(r, l), t).len())
                .collect();
            let took = start.elapsed();
            let worst = LINKS
                .iter()
                .map(|&(r, l)| excess(&cyl(r, l), &cover(&cyl(r, l), t)));
            let worst = worst.fold(0.0, f64::max);
            let total: usize = links.iter().sum();
            println!("t={t}: links {links:?} = {total} spheres in {took:?}, excess {worst:.6}");
            assert!(total <= links_max, "t={t}: {total} spheres for the links");
            let big = cyl(0.3, 1.0);
            for (name, solid, max) in [
                ("beam", beam(), beam_max),
                ("board", board(), board_max),
                ("cylinder 0.3 x 1.0", big, big_max),
            ] {
                let start = Instant::now();
                let s = cover(&solid, t);
                let took = start.elapsed();
                let x = excess(&solid, &s);
                println!(
                    "t={t}: {name}: {} spheres in {took:?}, excess {x:.6}",
                    s.len()
                );
                assert!(s.len() <= max, "t={t}: {name}: {} spheres", s.len());
            }
        }
    }

    #[test]
    fn the_estimate_of_a_covering_bounds_its_spheres_from_above() {
        for (solid, t) in [
            (
                Solid::Box {
                    half_extents: Vec3::new(0.15, 0.03, 0.03),
                },
                0.002,
            ),
            (
                Solid::Box {
                    half_extents: Vec3::new(0.3, 0.2, 0.01),
                },
                0.005,
            ),
            (
                Solid::Cylinder {
                    radius: 0.05,
                    half_length: 0.11,
                },
                0.002,
            ),
            (
                Solid::Capsule {
                    radius: 0.04,
                    half_length: 0.1,
                },
                0.001,
            ),
            (Solid::Ball { radius: 0.1 }, 0.01),
        ] {
            let (made, estimate) = (cover(&solid, t).len() as f64, estimated_spheres(&solid, t));
            assert!(
                made <= estimate && estimate <= 20.0 * made.max(1.0),
                "{solid:?} at {t}: {made} made, {estimate} estimated"
            );
        }
    }
}
