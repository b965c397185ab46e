//! A bounding-sphere tree over a set of spheres, for the nearest-sphere query the repulsive
//! field asks of a covering envelope many times per cycle: which sphere `j` minimizes
//! `|p - c_j| - r_j` for a point `p`.
//!
//! Built top-down (split at the median of the centres along the longest axis of their box);
//! each node holds a sphere containing its subtree's spheres, so `|p - c| - r` of a node is a
//! lower bound of every distance below it. The query descends nearest child first and prunes
//! a node whose bound is no better than the best found (or than a threshold the caller
//! gives), so it returns exactly what a linear scan would, up to ties. Units: metres.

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
}

/// The tree over `spheres[range]`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SphereTree {
    nodes: Vec<Node>,
}

impl SphereTree {
    /// The tree over the spheres `indices` of `spheres`.
    pub fn new(spheres: &[Sphere], indices: impl IntoIterator<Item = usize>) -> SphereTree {
        let mut idx: Vec<usize> = indices.into_iter().collect();
        let mut t = SphereTree { nodes: Vec::new() };
        if !idx.is_empty() {
            t.build(spheres, &mut idx);
        }
        t
    }

    /// Build the subtree of `idx`; returns its node index.
    fn build(&mut self, spheres: &[Sphere], idx: &mut [usize]) -> usize {
        let n = self.nodes.len();
        if let [one] = idx {
            let s = spheres[*one];
            self.nodes.push(Node {
                center: s.center,
                radius: s.radius,
                kind: Ok(*one),
            });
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
        let mut best: Option<(usize, f64)> = None;
        let mut limit = above;
        let mut stack: [usize; 64] = [0; 64];
        let mut top = 0;
        if self.nodes.is_empty() {
            return None;
        }
        stack[0] = 0;
        top += 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top]];
            let bound = (p - node.center).norm() - node.radius - r2;
            if bound >= limit {
                continue;
            }
            match node.kind {
                Ok(j) => {
                    // a leaf's bound is its distance
                    if best.is_none_or(|(bj, bd)| bound < bd || (bound == bd && j < bj)) {
                        best = Some((j, bound));
                        limit = bound;
                    }
                }
                Err((l, r)) => {
                    let d = |k: usize| {
                        let n = &self.nodes[k];
                        (p - n.center).norm() - n.radius
                    };
                    // nearer child on top of the stack
                    let (near, far) = if d(l) <= d(r) { (l, r) } else { (r, l) };
                    if top + 2 <= stack.len() {
                        stack[top] = far;
                        stack[top + 1] = near;
                        top += 2;
                    }
                }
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
    /// The one sphere of a tree that holds one (its index, centre and radius).
    pub fn single(&self) -> Option<(usize, Vec3, f64)> {
        match self.nodes.as_slice() {
            [
                Node {
                    center,
                    radius,
                    kind: Ok(i),
                },
            ] => Some((*i, *center, *radius)),
            _ => None,
        }
    }

    /// The sphere `i` of this tree, placed by `x`, minimizing `f(c_i) - r_i` (with its value)
    /// if below `above`, for an `f` that is 1-Lipschitz (a distance function, signed or
    /// not): `f(c) - r` of a node bounds the value of every sphere below it.
    pub fn min_distance(
        &self,
        x: &crate::math::Iso3,
        f: &dyn Fn(&Vec3) -> f64,
        above: f64,
    ) -> Option<(usize, f64)> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best = None;
        let mut limit = above;
        let mut stack = [(0usize, 0.0f64); 64];
        let value = |k: usize| {
            let n = &self.nodes[k];
            f(&(x * nalgebra::Point3::from(n.center)).coords) - n.radius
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn the_tree_finds_what_a_scan_finds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for n in [1usize, 2, 3, 7, 66, 500] {
            let spheres: Vec<Sphere> = (0..n)
                .map(|_| Sphere {
                    center: Vec3::new(
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.3..0.3),
                        rng.random_range(0.0..0.6),
                    ),
                    radius: rng.random_range(0.005..0.06),
                })
                .collect();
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
                let x = crate::math::Iso3::new(
                    Vec3::new(
                        rng.random_range(-0.8..0.8),
                        rng.random_range(-0.8..0.8),
                        rng.random_range(-0.5..1.0),
                    ),
                    Vec3::new(rng.random_range(-3.0..3.0), 0.4, -1.2),
                );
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
                let got = tree.nearest(&p, r2, f64::INFINITY).unwrap();
                assert_eq!(got.0, scan.0, "n {n}");
                assert!((got.1 - scan.1).abs() < 1e-15);
                // a threshold below the best finds nothing; above it finds the same
                assert!(tree.nearest(&p, r2, scan.1).is_none());
                assert_eq!(
                    tree.nearest(&p, r2, scan.1 + 1e-9).map(|b| b.0),
                    Some(scan.0)
                );
            }
        }
    }
}
