//! A bounding-sphere tree over a set of spheres, for the nearest-sphere query the repulsive
//! field asks of a covering envelope many times per cycle: which sphere `j` minimizes
//! `|p - c_j| - r_j` for a point `p`.
//!
//! Built top-down (split at the median of the centres along the longest axis of their box);
//! each node holds a sphere containing its subtree's spheres, so `|p - c| - r` of a node is a
//! lower bound of every distance below it. The query descends nearest child first and prunes
//! a node whose bound is no better than the best found (or than a threshold the caller
//! gives), so it returns exactly what a linear scan would, up to ties. Units: metres.
//!
//! The nearest-sphere and nearest-centre queries run on an eight-way view of the same tree
//! (three binary levels merged into one node), whose eight child bounds are computed four at
//! a time, and scan subtrees of at most eight spheres four at a time (`wide`); the
//! closest-pair queries descend the binary tree. A query may start from a hint (the answer
//! of a nearby query), which tightens its bounds from the start without changing the
//! answer.

use crate::envelope::Sphere;
use crate::math::Vec3;

/// A node: its bounding sphere, and either a leaf (an index into the spheres) or two
/// children.
#[derive(Debug, Clone, PartialEq)]
struct Node {
    center: Vec3,
    radius: f64,
    /// `Ok(sphere)` for a leaf, `Err((left, right))` for an inner node.
    kind: Result<usize, (usize, usize)>,
    /// The subtree's spheres: `leaves[first..first + count]`.
    first: usize,
    count: usize,
}

/// The spheres in the order of the tree's leaves (depth first), as a structure of arrays for
/// scans four at a time: centres, radii and indices (as `f64`, exact below 2^53), with three
/// entries of padding after the last (never read as a sphere: masked).
#[derive(Debug, Clone, PartialEq, Default)]
struct Leaves {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    r: Vec<f64>,
    index: Vec<f64>,
}

/// A node of the eight-way tree: its children's bounding spheres (a structure of arrays;
/// unused lanes have radius minus infinity, so their bound is infinite) and what each child
/// is.
#[derive(Debug, Clone, PartialEq)]
struct WideNode {
    x: [f64; 8],
    y: [f64; 8],
    z: [f64; 8],
    r: [f64; 8],
    kids: [Kid; 8],
}

/// A child of a [`WideNode`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kid {
    /// At most [`SCAN`] spheres, `leaves[first..first + count]`, scanned.
    Bucket { first: usize, count: usize },
    /// Another wide node.
    Inner(usize),
    /// An unused lane.
    None,
}

/// The absolute slack (m) of a squared-distance test that stands in for a distance test
/// ([`within_reach`], and four at a time in [`SphereTree::scan`]): far above the rounding of
/// either.
pub(crate) const REACH_SLACK: f64 = 1e-12;

/// The relative slack of the same test, on the squared reach.
const REACH_FACTOR: f64 = 1.0 + 1e-9;

/// Whether a centre `sqrt(s2)` away may lie nearer than `reach`: `s2 < reach^2` with slack
/// for the rounding of either side ([`REACH_SLACK`], [`REACH_FACTOR`]), so `false` only when
/// it surely does not (and for a NaN).
#[inline]
pub(crate) fn within_reach(s2: f64, reach: f64) -> bool {
    let reach = reach + REACH_SLACK;
    reach > 0.0 && s2 < reach * reach * REACH_FACTOR
}

/// A subtree of at most this many spheres is scanned (four at a time) instead of descended:
/// the loose bounding spheres of a small group prune less than the scan costs.
const SCAN: usize = 8;

/// The depth-first stacks' size: a tree of `n` spheres split at the median is
/// `ceil(log2 n)` deep, and a stack that pops one node and pushes its two children holds at
/// most one more entry than that (checked when a tree is built).
const STACK: usize = 32;

/// The tree over `spheres[range]`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SphereTree {
    nodes: Vec<Node>,
    leaves: Leaves,
    /// The same tree with eight children a node (three binary levels merged), for the
    /// nearest-sphere query: a node's children are bounded four at a time.
    wide: Vec<WideNode>,
    /// `leaf[i - base]`: where sphere `i` sits in `leaves` (`usize::MAX`: not in the tree).
    base: usize,
    leaf: Vec<usize>,
}

impl SphereTree {
    /// The tree over the spheres `indices` of `spheres`.
    pub fn new(spheres: &[Sphere], indices: impl IntoIterator<Item = usize>) -> SphereTree {
        let mut idx: Vec<usize> = indices.into_iter().collect();
        // the depth the stacks allow (see STACK)
        assert!(
            idx.len() <= 1 << (STACK - 2),
            "a sphere tree holds at most 2^30 spheres"
        );
        let mut t = SphereTree::default();
        if !idx.is_empty() {
            t.build(spheres, &mut idx);
        }
        if t.nodes.first().is_some_and(|n| n.count > SCAN) {
            t.build_wide(0);
        }
        if let (Some(&lo), Some(&hi)) = (idx.iter().min(), idx.iter().max()) {
            t.base = lo;
            t.leaf = vec![usize::MAX; hi - lo + 1];
            for (k, &i) in t.leaves.index.iter().enumerate() {
                t.leaf[i as usize - lo] = k;
            }
        }
        let l = &mut t.leaves;
        for _ in 0..3 {
            for v in [&mut l.x, &mut l.y, &mut l.z, &mut l.r, &mut l.index] {
                v.push(0.0);
            }
        }
        t
    }

    /// Build the subtree of `idx`; returns its node index.
    fn build(&mut self, spheres: &[Sphere], idx: &mut [usize]) -> usize {
        let n = self.nodes.len();
        let (first, count) = (self.leaves.x.len(), idx.len());
        if let [one] = idx {
            let s = spheres[*one];
            self.nodes.push(Node {
                center: s.center,
                radius: s.radius,
                kind: Ok(*one),
                first,
                count,
            });
            let l = &mut self.leaves;
            l.x.push(s.center.x);
            l.y.push(s.center.y);
            l.z.push(s.center.z);
            l.r.push(s.radius);
            l.index.push(*one as f64);
            return n;
        }
        let centre = idx.iter().map(|&i| spheres[i].center).sum::<Vec3>() / idx.len() as f64;
        let radius = idx
            .iter()
            .map(|&i| (spheres[i].center - centre).norm() + spheres[i].radius)
            .fold(0.0, f64::max);
        self.nodes.push(Node {
            center: centre,
            radius,
            kind: Err((0, 0)),
            first,
            count,
        });
        let (mut lo, mut hi) = (spheres[idx[0]].center, spheres[idx[0]].center);
        for &i in idx.iter() {
            lo = lo.inf(&spheres[i].center);
            hi = hi.sup(&spheres[i].center);
        }
        let axis = (hi - lo).imax();
        idx.sort_by(|&a, &b| {
            spheres[a].center[axis]
                .total_cmp(&spheres[b].center[axis])
                .then(a.cmp(&b))
        });
        let mid = idx.len() / 2;
        let (left, right) = idx.split_at_mut(mid);
        let l = self.build(spheres, left);
        let r = self.build(spheres, right);
        self.nodes[n].kind = Err((l, r));
        n
    }

    /// The sphere `j` minimizing `|p - c_j| - r_j - r2` with that distance, if it is below
    /// `above` (pass infinity for the plain nearest sphere); `None` when none is.
    pub fn nearest(&self, p: &Vec3, r2: f64, above: f64) -> Option<(usize, f64)> {
        self.nearest_from(p, r2, above, None)
    }

    /// The centre and radius of sphere `i`, if the tree holds it.
    #[inline]
    pub fn sphere(&self, i: usize) -> Option<(Vec3, f64)> {
        let k = *self.leaf.get(i.checked_sub(self.base)?)?;
        let l = &self.leaves;
        (k != usize::MAX).then(|| (Vec3::new(l.x[k], l.y[k], l.z[k]), l.r[k]))
    }

    /// [`nearest`](Self::nearest), trying sphere `hint` first: a good guess (the answer of a
    /// nearby query) makes the bound tight from the start. The same answer, up to ties.
    pub fn nearest_from(
        &self,
        p: &Vec3,
        r2: f64,
        above: f64,
        hint: Option<usize>,
    ) -> Option<(usize, f64)> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best: Option<(usize, f64)> = None;
        let mut limit = above;
        if let Some((j, (c, r))) = hint.and_then(|j| Some((j, self.sphere(j)?))) {
            let d = (p - c).norm() - r - r2;
            if d < limit {
                best = Some((j, d));
                limit = d;
            }
        }
        self.search::<true>(p, r2, &mut best, &mut limit);
        best
    }

    /// The descent of [`nearest_from`](Self::nearest_from) (`RADII`) or
    /// [`nearest_centre`](Self::nearest_centre) from `best` at `limit`: one scan for a small
    /// tree, else the eight-way tree.
    fn search<const RADII: bool>(
        &self,
        p: &Vec3,
        r2: f64,
        best: &mut Option<(usize, f64)>,
        limit: &mut f64,
    ) {
        if self.wide.is_empty() {
            let root = &self.nodes[0];
            if let Some((j, d)) = self.scan::<RADII>(root.first, root.count, p, r2, *limit)
                && d < *limit
            {
                *best = Some((j, d));
                *limit = d;
            }
        } else {
            self.visit_wide::<RADII>(0, p, r2, best, limit);
        }
    }
}

impl SphereTree {
    /// The eight-way node over binary node `k` (more than [`SCAN`] spheres): its children
    /// are `k`'s descendants three levels down (or fewer, where a subtree is small enough to
    /// scan); returns its index in `wide`.
    fn build_wide(&mut self, k: usize) -> usize {
        let mut frontier = vec![k];
        for _ in 0..3 {
            frontier = frontier
                .into_iter()
                .flat_map(|k| match self.nodes[k].kind {
                    Err((l, r)) if self.nodes[k].count > SCAN => vec![l, r],
                    _ => vec![k],
                })
                .collect();
        }
        let w = self.wide.len();
        self.wide.push(WideNode {
            x: [0.0; 8],
            y: [0.0; 8],
            z: [0.0; 8],
            r: [f64::NEG_INFINITY; 8],
            kids: [Kid::None; 8],
        });
        for (lane, &c) in frontier.iter().enumerate() {
            let n = &self.nodes[c];
            let (centre, radius, first, count) = (n.center, n.radius, n.first, n.count);
            let kid = if count <= SCAN {
                Kid::Bucket { first, count }
            } else {
                Kid::Inner(self.build_wide(c))
            };
            let node = &mut self.wide[w];
            node.x[lane] = centre.x;
            node.y[lane] = centre.y;
            node.z[lane] = centre.z;
            node.r[lane] = radius;
            node.kids[lane] = kid;
        }
        w
    }

    /// Visit wide node `w` for [`nearest_from`](Self::nearest_from) (or, without `RADII`,
    /// [`nearest_centre`](Self::nearest_centre), `r2 = 0`): its children bounded four at a
    /// time (`|p - c| - r - r2` of a child's sphere bounds every distance below it, to the
    /// spheres or to their centres), visited nearest first while their bound beats the best.
    fn visit_wide<const RADII: bool>(
        &self,
        w: usize,
        p: &Vec3,
        r2: f64,
        best: &mut Option<(usize, f64)>,
        limit: &mut f64,
    ) {
        use wide::f64x4;
        let n = &self.wide[w];
        let mut bounds = [0.0f64; 8];
        for h in 0..2 {
            let load =
                |v: &[f64; 8]| f64x4::new([v[4 * h], v[4 * h + 1], v[4 * h + 2], v[4 * h + 3]]);
            let (dx, dy, dz) = (
                f64x4::splat(p.x) - load(&n.x),
                f64x4::splat(p.y) - load(&n.y),
                f64x4::splat(p.z) - load(&n.z),
            );
            let b = (dx * dx + dy * dy + dz * dz).sqrt() - load(&n.r) - f64x4::splat(r2);
            bounds[4 * h..4 * h + 4].copy_from_slice(&b.to_array());
        }
        // the children under the limit, nearest first (insertion sort of at most eight)
        let mut order = [0usize; 8];
        let mut m = 0;
        for lane in 0..8 {
            if bounds[lane] < *limit {
                let mut at = m;
                while at > 0 && bounds[order[at - 1]] > bounds[lane] {
                    order[at] = order[at - 1];
                    at -= 1;
                }
                order[at] = lane;
                m += 1;
            }
        }
        for &lane in &order[..m] {
            if bounds[lane] >= *limit {
                break;
            }
            match n.kids[lane] {
                Kid::Bucket { first, count } => {
                    if let Some((j, d)) = self.scan::<RADII>(first, count, p, r2, *limit)
                        && d < *limit
                    {
                        *best = Some((j, d));
                        *limit = d;
                    }
                }
                Kid::Inner(c) => self.visit_wide::<RADII>(c, p, r2, best, limit),
                Kid::None => {}
            }
        }
    }

    /// The sphere minimizing `|p - c_j| - r_j - r2` (`|p - c_j|` without `RADII`) among
    /// `leaves[first..first + count]`, with that distance (the lowest index on ties), when
    /// that distance is below `limit`; otherwise `None` or some sphere at `limit` or beyond
    /// (the caller compares). Four at a time, each distance computed as the scalar code does
    /// (the same operations in the same order, so the same bits).
    #[inline(always)]
    fn scan<const RADII: bool>(
        &self,
        first: usize,
        count: usize,
        p: &Vec3,
        r2: f64,
        limit: f64,
    ) -> Option<(usize, f64)> {
        use wide::f64x4;
        let l = &self.leaves;
        // a sphere can beat `limit` only if `|p - c| < reach = limit + r + r2` (`limit`
        // without the radii), tested as `|p - c|^2 < reach^2` with slack for rounding (1 pm
        // and a relative 1e-9, far above it); four spheres none of which can are skipped
        // before their square roots. The others' distances are computed as without the test,
        // so the same answer, bit for bit.
        let lim = f64x4::splat(limit + REACH_SLACK);
        let slack = f64x4::splat(REACH_FACTOR);
        let (px, py, pz, r2) = (
            f64x4::splat(p.x),
            f64x4::splat(p.y),
            f64x4::splat(p.z),
            f64x4::splat(r2),
        );
        let end = f64x4::splat((first + count) as f64);
        let lanes = f64x4::new([0.0, 1.0, 2.0, 3.0]);
        let (mut bd, mut bi) = (f64x4::splat(f64::INFINITY), f64x4::splat(f64::INFINITY));
        let mut at = first;
        while at < first + count {
            // one bounds check a load (the padding keeps `at + 4` in range)
            let load = |v: &[f64]| {
                let four: [f64; 4] = v[at..at + 4].try_into().expect("four lanes");
                f64x4::new(four)
            };
            let (dx, dy, dz) = (px - load(&l.x), py - load(&l.y), pz - load(&l.z));
            let s2 = dx * dx + dy * dy + dz * dz;
            let reach = if RADII { lim + load(&l.r) + r2 } else { lim };
            let valid = (lanes + f64x4::splat(at as f64)).simd_lt(end);
            if !(s2.simd_lt(reach * reach * slack) & reach.simd_gt(f64x4::ZERO) & valid).any() {
                at += 4;
                continue;
            }
            let centre = s2.sqrt();
            let d = if RADII {
                centre - load(&l.r) - r2
            } else {
                centre
            };
            let i = load(&l.index);
            let better = (d.simd_lt(bd) | (d.simd_eq(bd) & i.simd_lt(bi))) & valid;
            bd = better.select(d, bd);
            bi = better.select(i, bi);
            at += 4;
        }
        let (bd, bi) = (bd.to_array(), bi.to_array());
        let mut best: Option<(usize, f64)> = None;
        for k in 0..4 {
            if bd[k] < f64::INFINITY
                && best.is_none_or(|(j, d)| bd[k] < d || (bd[k] == d && (bi[k] as usize) < j))
            {
                best = Some((bi[k] as usize, bd[k]));
            }
        }
        best
    }
}

/// Reusable buffers of [`SphereTree::closest_pair`]: a tree's node centres placed in the
/// world during one query (stamped, so that nothing is cleared between queries).
#[derive(Debug, Clone, Default)]
pub struct PlacedNodes {
    centres: Vec<Vec3>,
    stamps: Vec<u32>,
    now: u32,
}

impl PlacedNodes {
    /// A new query over `n` nodes.
    fn start(&mut self, n: usize) {
        if self.stamps.len() < n {
            self.centres.resize(n, Vec3::zeros());
            self.stamps.resize(n, 0);
        }
        self.now = self.now.wrapping_add(1);
        if self.now == 0 {
            self.stamps.fill(0);
            self.now = 1;
        }
    }

    /// Node `k`'s centre, placed by `place` if not yet in this query.
    #[inline]
    fn get(&mut self, k: usize, place: impl FnOnce() -> Vec3) -> Vec3 {
        if self.stamps[k] != self.now {
            self.centres[k] = place();
            self.stamps[k] = self.now;
        }
        self.centres[k]
    }
}

impl SphereTree {
    /// The closest pair `(i, j, d)` between this tree's spheres, placed by `x` (its frame in
    /// the world), and `other`'s (in the world), with `d = |c_i - c_j| - r_i - r_j`, if one is
    /// closer than `above`; `None` when none is. A dual descent: a pair of nodes whose bound
    /// is no better than the best pair found (or `above`) is pruned, the larger node of a
    /// pair is split.
    pub fn closest_pair(
        &self,
        x: &crate::math::Iso3,
        other: &SphereTree,
        above: f64,
        scratch: &mut PlacedNodes,
    ) -> Option<(usize, usize, f64)> {
        if self.nodes.is_empty() || other.nodes.is_empty() {
            return None;
        }
        // this tree's node centres in the world, each placed when first reached
        scratch.start(self.nodes.len());
        let mut at = |k: usize| -> Vec3 {
            scratch.get(k, || {
                (x * nalgebra::Point3::from(self.nodes[k].center)).coords
            })
        };
        let mut best: Option<(usize, usize, f64)> = None;
        let mut limit = above;
        // a pair of nodes waiting, with its bound; at most two per level of both trees
        let mut stack = [(0usize, 0usize, 0.0f64); 48];
        let mut top = 0usize;
        let bound = |ca: &Vec3, a: usize, b: usize| {
            let (na, nb) = (&self.nodes[a], &other.nodes[b]);
            (ca - nb.center).norm() - nb.radius - na.radius
        };
        let c0 = at(0);
        stack[0] = (0, 0, bound(&c0, 0, 0));
        top += 1;
        while top > 0 {
            top -= 1;
            let (a, b, lb) = stack[top];
            if lb >= limit {
                continue;
            }
            let (na, nb) = (&self.nodes[a], &other.nodes[b]);
            match (na.kind, nb.kind) {
                (Ok(i), Ok(j)) => {
                    best = Some((i, j, lb));
                    limit = lb;
                }
                _ => {
                    // split the larger inner node
                    let split_a = match (na.kind, nb.kind) {
                        (Err(_), Ok(_)) => true,
                        (Ok(_), Err(_)) => false,
                        _ => na.radius >= nb.radius,
                    };
                    let pairs = if split_a {
                        let Err((l, r)) = na.kind else { continue };
                        let (cl, cr) = (at(l), at(r));
                        [(l, b, bound(&cl, l, b)), (r, b, bound(&cr, r, b))]
                    } else {
                        let Err((l, r)) = nb.kind else { continue };
                        let ca = at(a);
                        [(a, l, bound(&ca, a, l)), (a, r, bound(&ca, a, r))]
                    };
                    // the nearer pair on top
                    let (near, far) = if pairs[0].2 <= pairs[1].2 {
                        (pairs[0], pairs[1])
                    } else {
                        (pairs[1], pairs[0])
                    };
                    for p in [far, near] {
                        if p.2 < limit && top < stack.len() {
                            stack[top] = p;
                            top += 1;
                        }
                    }
                }
            }
        }
        best
    }
}

impl SphereTree {
    /// The closest pair `(i, j, d)` that [`closest_pair`](Self::closest_pair) finds, between
    /// this tree's spheres placed by `x` and `other`'s spheres, when `other` covers a shape of
    /// signed distance `sd` (exact, so 1-Lipschitz) and none of its spheres reaches farther
    /// than `excess` out of that shape (`sd(c_j) + r_j <= excess`, see [`covering_excess`]).
    ///
    /// Then `g(p) = sd(p) - excess` bounds from below the distance from a point `p` to every
    /// sphere of `other` wherever `g(p) > 0` (such a `p` lies outside the shape grown by
    /// `excess`, which holds every sphere), and `g(c) - r` of a node bounds every sphere below
    /// it. This tree is descended on that bound, nearest first, a node pruned when its bound
    /// is positive and no better than the best pair yet (or `above`); each sphere it reaches
    /// is looked up in `other` ([`nearest`](Self::nearest)). One closed-form distance per node
    /// where the dual descent splits both trees.
    ///
    /// The pair `hint` (say the answer at a nearby configuration) is tried first, and each
    /// lookup starts from the best pair's sphere of `other` ([`nearest_from`](Self::nearest_from)):
    /// the same answer, up to ties, found with tighter bounds.
    pub fn closest_pair_to_covering(
        &self,
        x: &crate::math::Iso3,
        other: &SphereTree,
        covered: &crate::planning_model::Covered,
        above: f64,
        hint: Option<(usize, usize)>,
    ) -> Option<(usize, usize, f64)> {
        if self.nodes.is_empty() || other.nodes.is_empty() {
            return None;
        }
        let mut best = None;
        let mut limit = above;
        if let Some((i, j)) = hint
            && let (Some((ci, ri)), Some((cj, rj))) = (self.sphere(i), other.sphere(j))
        {
            let c = (x * nalgebra::Point3::from(ci)).coords;
            let d = (c - cj).norm() - rj - ri;
            if d < limit {
                best = Some((i, j, d));
                limit = d;
            }
        }
        // this tree's frame in the solid's: one transform per node for its bound
        let to_solid = covered.pose.inverse() * x;
        let excess = covered.excess;
        // the solid's distance chosen once, outside the descent
        use crate::covering::Solid;
        match covered.solid {
            Solid::Box { half_extents: e } => self.descend_to_covering(
                x,
                other,
                &to_solid,
                excess,
                |c| Solid::box_distance_squared(&e, c),
                best,
                limit,
            ),
            Solid::Cylinder {
                radius,
                half_length,
            } => self.descend_to_covering(
                x,
                other,
                &to_solid,
                excess,
                |c| Solid::cylinder_distance_squared(radius, half_length, c),
                best,
                limit,
            ),
            solid => self.descend_to_covering(
                x,
                other,
                &to_solid,
                excess,
                |c| solid.signed_distance_squared(c),
                best,
                limit,
            ),
        }
    }

    /// The descent of [`closest_pair_to_covering`](Self::closest_pair_to_covering), from the
    /// pair `best` (at `limit`), with the solid's `sd2` (`(s2, inside)` of
    /// [`Solid::signed_distance_squared`](crate::covering::Solid::signed_distance_squared)).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn descend_to_covering<F: Fn(&Vec3) -> (f64, f64)>(
        &self,
        x: &crate::math::Iso3,
        other: &SphereTree,
        to_solid: &crate::math::Iso3,
        excess: f64,
        sd2: F,
        mut best: Option<(usize, usize, f64)>,
        mut limit: f64,
    ) -> Option<(usize, usize, f64)> {
        // (node, its centre's squared distance outside the solid, its depth inside): the
        // bound `sqrt(s2) + inside - excess - r` is tested without its square root
        let mut stack = [(0usize, 0.0f64, 0.0f64); STACK];
        // a node placed in the solid's frame with its squared distance (a function always
        // inlined: as a closure it was an out-of-line call per node, 8 % of a beam plan)
        #[inline(always)]
        fn placed<F: Fn(&Vec3) -> (f64, f64)>(
            nodes: &[Node],
            to_solid: &crate::math::Iso3,
            sd2: &F,
            k: usize,
        ) -> (usize, f64, f64) {
            let c = (to_solid * nalgebra::Point3::from(nodes[k].center)).coords;
            let (s2, inside) = sd2(&c);
            (k, s2, inside)
        }
        let node = |k: usize| placed(&self.nodes, to_solid, &sd2, k);
        // the bound `b` is positive and at least `limit`: outside, `b = sqrt(s2) - e` with
        // `e = excess + r >= 0`
        let pruned = |(k, s2, _): (usize, f64, f64), limit: f64| {
            let e = excess + self.nodes[k].radius;
            if limit > 0.0 {
                s2 >= (limit + e) * (limit + e)
            } else {
                s2 > e * e
            }
        };
        stack[0] = node(0);
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let entry = stack[top];
            if pruned(entry, limit) {
                continue;
            }
            let k = entry.0;
            match self.nodes[k].kind {
                Ok(i) => {
                    // the sphere in the world, where `other`'s spheres are
                    let c = (x * nalgebra::Point3::from(self.nodes[k].center)).coords;
                    let from = best.map(|b: (usize, usize, f64)| b.1);
                    if let Some((j, d)) = other.nearest_from(&c, self.nodes[k].radius, limit, from)
                    {
                        best = Some((i, j, d));
                        limit = d;
                    }
                }
                Err((l, r)) => {
                    let (a, b) = (node(l), node(r));
                    // nearer first (by distance outside, then depth inside; the order only
                    // decides how soon the bound tightens)
                    let (near, far) = if (a.1, a.2) <= (b.1, b.2) {
                        (a, b)
                    } else {
                        (b, a)
                    };
                    for p in [far, near] {
                        if !pruned(p, limit) && top < stack.len() {
                            stack[top] = p;
                            top += 1;
                        }
                    }
                }
            }
        }
        best
    }

    /// The sphere `i` of this tree, placed by `x`, whose centre is nearest to `c`, with that
    /// distance `|c_i - c|`, if below `above` (the radii play no part: `|c_n - c| - r_n` of a
    /// node bounds every centre below it). Measured in the tree's frame (`c` is moved there
    /// once): the world distance up to rounding.
    pub fn nearest_centre(
        &self,
        x: &crate::math::Iso3,
        c: &Vec3,
        above: f64,
    ) -> Option<(usize, f64)> {
        if self.nodes.is_empty() {
            return None;
        }
        let c = x.inverse_transform_point(&(*c).into()).coords;
        let (mut best, mut limit) = (None, above);
        self.search::<false>(&c, 0.0, &mut best, &mut limit);
        best
    }

    /// The one sphere of a tree that holds one (its index, centre and radius).
    pub fn single(&self) -> Option<(usize, Vec3, f64)> {
        match self.nodes.as_slice() {
            [
                Node {
                    center,
                    radius,
                    kind: Ok(i),
                    ..
                },
            ] => Some((*i, *center, *radius)),
            _ => None,
        }
    }

    /// The sphere `i` of this tree, placed by `x`, minimizing `f(c_i) - r_i` (with its value)
    /// if below `above`, for an `f` that is 1-Lipschitz (a distance function, signed or
    /// not): `f(c) - r` of a node bounds the value of every sphere below it.
    pub fn min_distance<F: Fn(&Vec3) -> f64 + ?Sized>(
        &self,
        x: &crate::math::Iso3,
        f: &F,
        above: f64,
    ) -> Option<(usize, f64)> {
        self.min_of(|c| f(&(x * nalgebra::Point3::from(*c)).coords), above)
    }

    /// [`Self::min_distance`] for the height above the plane `z = z0`, `f(p) = p.z - z0`:
    /// the same sphere and value, bit for bit, computing only the height of each centre
    /// ([`height_of`]).
    pub fn min_height(&self, x: &crate::math::Iso3, z0: f64, above: f64) -> Option<(usize, f64)> {
        self.min_of(|c| height_of(x, c) - z0, above)
    }

    /// The descent of [`Self::min_distance`], `f_of(c)` the value of `f` at the world place
    /// of a centre `c` given in the tree's frame.
    #[inline]
    fn min_of(&self, f_of: impl Fn(&Vec3) -> f64, above: f64) -> Option<(usize, f64)> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best = None;
        let mut limit = above;
        let mut stack = [(0usize, 0.0f64); STACK];
        let value = |k: usize| {
            let n = &self.nodes[k];
            f_of(&n.center) - n.radius
        };
        stack[0] = (0, value(0));
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let (k, v) = stack[top];
            if v >= limit {
                continue;
            }
            match self.nodes[k].kind {
                Ok(i) => {
                    best = Some((i, v));
                    limit = v;
                }
                Err((l, r)) => {
                    let (vl, vr) = (value(l), value(r));
                    let (near, far) = if vl <= vr {
                        ((l, vl), (r, vr))
                    } else {
                        ((r, vr), (l, vl))
                    };
                    for p in [far, near] {
                        if p.1 < limit && top < stack.len() {
                            stack[top] = p;
                            top += 1;
                        }
                    }
                }
            }
        }
        best
    }
}

/// The height of `x * p`, `(x * p).z`, computed as nalgebra computes the whole point
/// (`(r20 p0 + r21 p1) + r22 p2`, then the translation), so the same bits, without its other
/// two coordinates.
#[inline]
pub fn height_of(x: &crate::math::Iso3, p: &Vec3) -> f64 {
    let r = x.rotation.matrix();
    ((r[(2, 0)] * p.x + r[(2, 1)] * p.y) + r[(2, 2)] * p.z) + x.translation.vector.z
}

/// How far the spheres reach out of the shape of signed distance `sd` at most,
/// `max (sd(c) + r)` (m; 0 for none), the `excess` of
/// [`SphereTree::closest_pair_to_covering`].
pub fn covering_excess(spheres: &[Sphere], sd: impl Fn(&Vec3) -> f64) -> f64 {
    spheres
        .iter()
        .map(|s| sd(&s.center) + s.radius)
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// A pose translated within the box `[lo, hi]` (m), turned about an axis of random first
    /// component.
    fn random_pose(
        rng: &mut rand_chacha::ChaCha8Rng,
        lo: [f64; 3],
        hi: [f64; 3],
    ) -> crate::math::Iso3 {
        crate::math::Iso3::new(
            Vec3::new(
                rng.random_range(lo[0]..hi[0]),
                rng.random_range(lo[1]..hi[1]),
                rng.random_range(lo[2]..hi[2]),
            ),
            Vec3::new(rng.random_range(-3.0..3.0), 0.4, -1.2),
        )
    }

    /// `n` spheres of radius 5 to 60 mm with centres in a box 0.6 m wide and high.
    fn random_spheres(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> Vec<Sphere> {
        (0..n)
            .map(|_| Sphere {
                center: Vec3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(0.0..0.6),
                ),
                radius: rng.random_range(0.005..0.06),
            })
            .collect()
    }

    /// The height descent is the distance descent with `p.z - z0`, bit for bit, and
    /// `height_of` the height nalgebra's full transform gives.
    #[test]
    fn the_height_descent_is_the_distance_descent_to_a_plane() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18);
        for n in [1usize, 2, 9, 120] {
            let spheres = random_spheres(&mut rng, n);
            let tree = SphereTree::new(&spheres, 0..n);
            for _ in 0..200 {
                let x = random_pose(&mut rng, [-0.8, -0.8, -0.5], [0.8, 0.8, 1.0]);
                let z0 = rng.random_range(-0.2..0.2);
                let above = [f64::INFINITY, 0.05, rng.random_range(-0.5..0.5)][n % 3];
                let by_distance = tree.min_distance(&x, &|p: &Vec3| p.z - z0, above);
                let by_height = tree.min_height(&x, z0, above);
                assert_eq!(
                    by_distance.map(|(i, d)| (i, d.to_bits())),
                    by_height.map(|(i, d)| (i, d.to_bits()))
                );
                for s in &spheres {
                    let full = (x * nalgebra::Point3::from(s.center)).coords.z;
                    assert_eq!(height_of(&x, &s.center).to_bits(), full.to_bits());
                }
            }
        }
    }

    /// `within_reach` is false only when a sphere surely cannot beat the limit, tested as
    /// `nearest_neighbour` tests it: the reach `limit + r + r2` of a sphere of radius `r`
    /// whose distance `(|v| - r) - r2` is just below `limit` (the tightest limit it beats,
    /// negative too); and it does refuse a sphere well beyond.
    #[test]
    fn within_reach_never_refuses_what_is_within() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200_000 {
            let scale = [1e-3, 1.0, 30.0][rng.random_range(0..3)];
            let v = Vec3::from_fn(|_, _| rng.random_range(-scale..scale));
            let (r, r2) = (
                rng.random_range(0.0..0.1 * scale),
                rng.random_range(0.0..0.1 * scale),
            );
            let (s2, dist) = (v.norm_squared(), v.norm());
            let d = dist - r - r2;
            let limit = d.next_up();
            assert!(d < limit);
            assert!(within_reach(s2, limit + r + r2), "{v:?} {r} {r2}");
            // well beyond: refused, so that a test that never refuses fails here
            assert!(!within_reach(s2, 0.99 * dist));
            assert!(!within_reach(f64::NAN, limit + r + r2));
        }
        assert!(!within_reach(0.0, -1.0));
    }

    #[test]
    fn the_tree_finds_what_a_scan_finds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for n in [1usize, 2, 3, 7, 66, 500] {
            let spheres = random_spheres(&mut rng, n);
            let tree = SphereTree::new(&spheres, 0..n);
            // closest pairs against a second, moved set
            let others: Vec<Sphere> = (0..n.min(40))
                .map(|_| Sphere {
                    center: Vec3::new(
                        rng.random_range(-0.1..0.1),
                        rng.random_range(-0.1..0.1),
                        rng.random_range(-0.1..0.1),
                    ),
                    radius: rng.random_range(0.0..0.03),
                })
                .collect();
            let other_tree = SphereTree::new(&others, 0..others.len());
            for _ in 0..50 {
                let x = random_pose(&mut rng, [-0.8, -0.8, -0.5], [0.8, 0.8, 1.0]);
                let scan = others
                    .iter()
                    .enumerate()
                    .flat_map(|(i, a)| {
                        let ca = (x * nalgebra::Point3::from(a.center)).coords;
                        spheres
                            .iter()
                            .enumerate()
                            .map(move |(j, b)| (i, j, (ca - b.center).norm() - b.radius - a.radius))
                    })
                    .min_by(|p, q| p.2.total_cmp(&q.2))
                    .unwrap();
                let mut placed = PlacedNodes::default();
                let got = other_tree
                    .closest_pair(&x, &tree, f64::INFINITY, &mut placed)
                    .unwrap();
                assert!((got.2 - scan.2).abs() < 1e-12, "n {n}: {got:?} {scan:?}");
                assert!(
                    other_tree
                        .closest_pair(&x, &tree, scan.2, &mut placed)
                        .is_none()
                );
            }
            for _ in 0..200 {
                let p = Vec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-0.5..1.5),
                );
                let r2 = rng.random_range(0.0..0.05);
                let scan = spheres
                    .iter()
                    .enumerate()
                    .map(|(j, s)| (j, (p - s.center).norm() - s.radius - r2))
                    .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
                    .unwrap();
                let centre = spheres
                    .iter()
                    .enumerate()
                    .map(|(j, s)| (j, (p - s.center).norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
                    .unwrap();
                let id = crate::math::Iso3::identity();
                assert_eq!(tree.nearest_centre(&id, &p, f64::INFINITY), Some(centre));
                assert!(tree.nearest_centre(&id, &p, centre.1).is_none());
                let got = tree.nearest(&p, r2, f64::INFINITY).unwrap();
                assert_eq!(got.0, scan.0, "n {n}");
                assert!((got.1 - scan.1).abs() < 1e-15);
                // a threshold below the best finds nothing; above it finds the same
                assert!(tree.nearest(&p, r2, scan.1).is_none());
                assert_eq!(
                    tree.nearest(&p, r2, scan.1 + 1e-9).map(|b| b.0),
                    Some(scan.0)
                );
                // the tightest threshold above it: the skipping of spheres that cannot beat
                // a threshold (before their square roots) keeps the best, bit for bit
                let bits = |v: Option<(usize, f64)>| v.map(|(j, d)| (j, d.to_bits()));
                let tight = Some((scan.0, scan.1.to_bits()));
                assert_eq!(bits(tree.nearest(&p, r2, scan.1.next_up())), tight);
                let hint = Some(rng.random_range(0..n));
                assert_eq!(
                    bits(tree.nearest_from(&p, r2, scan.1.next_up(), hint)),
                    tight
                );
                assert_eq!(
                    bits(tree.nearest_centre(&id, &p, centre.1.next_up())),
                    Some((centre.0, centre.1.to_bits()))
                );
            }
        }
    }

    #[test]
    fn the_descent_by_the_covered_shape_finds_the_dual_descents_pair() {
        // Coverings of random boxes and cylinders (their own frames, placed), against random
        // arm-like sphere sets moved about them: the same pair and distance as the dual
        // descent, and nothing below a threshold under the best.
        use crate::covering::{Solid, cover};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(14);
        let mut near = 0;
        for case in 0..40 {
            let dims = Vec3::new(
                rng.random_range(0.01..0.5),
                rng.random_range(0.01..0.5),
                rng.random_range(0.01..0.5),
            );
            let solid = if case % 2 == 0 {
                Solid::Box { half_extents: dims }
            } else {
                Solid::Cylinder {
                    radius: dims.x,
                    half_length: dims.y,
                }
            };
            let pose = crate::math::Iso3::new(
                Vec3::new(0.3, -0.2, 0.4),
                Vec3::new(rng.random_range(-1.0..1.0), 0.3, -0.7),
            );
            let covering: Vec<Sphere> = cover(&solid, rng.random_range(0.005..0.03))
                .into_iter()
                .map(|s| Sphere {
                    center: (pose * nalgebra::Point3::from(s.center)).coords,
                    radius: s.radius,
                })
                .collect();
            let sd = |p: &Vec3| {
                solid.signed_distance(&pose.inverse_transform_point(&(*p).into()).coords)
            };
            let covered = crate::planning_model::Covered {
                solid,
                pose,
                excess: covering_excess(&covering, sd) + 1e-12,
            };
            let obstacle = SphereTree::new(&covering, 0..covering.len());
            let arm: Vec<Sphere> = (0..rng.random_range(2..60))
                .map(|k| Sphere {
                    center: Vec3::new(0.0, 0.0, 0.01 * k as f64),
                    radius: rng.random_range(0.01..0.06),
                })
                .collect();
            let arm_tree = SphereTree::new(&arm, 0..arm.len());
            for _ in 0..100 {
                let x = random_pose(&mut rng, [-0.6, -0.9, -0.3], [1.2, 0.6, 1.0]);
                let mut placed = PlacedNodes::default();
                let dual = arm_tree.closest_pair(&x, &obstacle, f64::INFINITY, &mut placed);
                let (i, j, d) = dual.unwrap();
                let by_shape =
                    arm_tree.closest_pair_to_covering(&x, &obstacle, &covered, f64::INFINITY, None);
                assert_eq!(by_shape.map(|p| (p.0, p.1)), Some((i, j)), "case {case}");
                assert!((by_shape.unwrap().2 - d).abs() < 1e-15);
                // started from a hint (a random pair, or the answer): the same answer
                let guess = (
                    rng.random_range(0..arm.len()),
                    rng.random_range(0..covering.len()),
                );
                for hint in [guess, (i, j)] {
                    let hinted = arm_tree.closest_pair_to_covering(
                        &x,
                        &obstacle,
                        &covered,
                        f64::INFINITY,
                        Some(hint),
                    );
                    assert_eq!(hinted, by_shape, "case {case}, hint {hint:?}");
                }
                assert!(
                    arm_tree
                        .closest_pair_to_covering(&x, &obstacle, &covered, d, None)
                        .is_none()
                );
                // within 0.1 m, as the field asks
                let within = arm_tree.closest_pair_to_covering(&x, &obstacle, &covered, 0.1, None);
                assert_eq!(within.is_some(), d < 0.1);
                near += usize::from(d < 0.1);
            }
        }
        assert!(near > 500, "{near} of 4000 pairs within 0.1 m");
    }
}
