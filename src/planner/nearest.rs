//! Nearest-neighbour search over a growing set of joint-space states (RRT-Connect's trees):
//! a linear scan while the set is small, a k-d tree ([`kiddo`]) once it holds
//! [`NearestIndex::LINEAR_BELOW`] states, so a query costs about log n instead of n and a
//! run of n extensions about n log n instead of n^2. Distances are Euclidean in joint space
//! (rad).

use crate::math::{DOF, Joints};
use kiddo::{MutableKdTree, SquaredEuclidean};

/// The states added so far, in order (indices from 0), searchable for the nearest.
#[derive(Default)]
pub struct NearestIndex {
    points: Vec<[f64; DOF]>,
    tree: Option<MutableKdTree<f64, DOF>>,
}

impl NearestIndex {
    /// Below this many states a linear scan is faster than the tree (measured on this
    /// machine: `cargo bench --bench plan -- nearest`).
    pub const LINEAR_BELOW: usize = 64;

    /// An empty index.
    pub fn new() -> Self {
        Self::default()
    }

    /// How many states it holds.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// It holds none.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Add `q`; its index is the previous [`Self::len`].
    pub fn push(&mut self, q: &Joints) {
        let p: [f64; DOF] = (*q).into();
        self.points.push(p);
        let n = self.points.len();
        if let Some(t) = self.tree.as_mut() {
            if t.add(&p, (n - 1) as u32).is_err() {
                // (a layout the tree cannot take: fall back to the scan, still exact)
                self.tree = None;
            }
        } else if n == Self::LINEAR_BELOW {
            let mut t: MutableKdTree<f64, DOF> = Default::default();
            let ok = self
                .points
                .iter()
                .enumerate()
                .all(|(i, p)| t.add(p, i as u32).is_ok());
            self.tree = ok.then_some(t);
        }
    }

    /// Index of the state nearest to `q` (the first of equals on the scan), or 0 when empty.
    pub fn nearest(&self, q: &Joints) -> usize {
        let q: [f64; DOF] = (*q).into();
        match &self.tree {
            Some(t) if self.points.len() >= Self::LINEAR_BELOW => {
                t.query(&q)
                    .nearest_one::<SquaredEuclidean<f64>>()
                    .execute()
                    .item as usize
            }
            _ => self.scan(&q),
        }
    }

    /// The linear scan (also the reference the tree is tested against).
    pub fn scan(&self, q: &[f64; DOF]) -> usize {
        let mut best = (0, f64::INFINITY);
        for (i, p) in self.points.iter().enumerate() {
            let d: f64 = (0..DOF).map(|j| (p[j] - q[j]) * (p[j] - q[j])).sum();
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }

    /// Squared distance from state `i` to `q`.
    pub fn distance_squared(&self, i: usize, q: &Joints) -> f64 {
        (0..DOF).map(|j| (self.points[i][j] - q[j]).powi(2)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn the_tree_finds_what_the_scan_finds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut idx = NearestIndex::new();
        for n in 0..3000 {
            let q = Joints::from_fn(|_, _| rng.random_range(-3.0..3.0));
            idx.push(&q);
            if n % 37 == 0 {
                for _ in 0..20 {
                    let t = Joints::from_fn(|_, _| rng.random_range(-3.5..3.5));
                    let (a, b) = (idx.nearest(&t), idx.scan(&t.into()));
                    assert_eq!(
                        idx.distance_squared(a, &t),
                        idx.distance_squared(b, &t),
                        "{n} states"
                    );
                }
            }
        }
        assert!(idx.tree.is_some());
        // states on a grid (equal coordinates on every axis) and repeated states
        let mut idx = NearestIndex::new();
        for k in 0..500 {
            let q = Joints::from_fn(|i, _| ((k + i) % 4) as f64 * 0.5);
            idx.push(&q);
        }
        let t = Joints::repeat(0.6);
        assert_eq!(
            idx.distance_squared(idx.nearest(&t), &t),
            idx.distance_squared(idx.scan(&t.into()), &t)
        );
    }
}
