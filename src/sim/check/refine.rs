//! The best-first refinement of the minimum clearances, after the continuous check: the
//! samples where only a lower bound on a pair's distance is known ([`Pending`], ordered by
//! the bound), tightened from the pair's nearest exact distances and from the bounding
//! volumes at the sample's geometry (kept in [`StoredGeom`]), and queried exactly only while
//! they could lower the best distance of their kind.

use super::checker::{ExactChecker, Other, Pair};
use super::state::StateGeom;
use super::verdict::Verdict;
use crate::math::{Iso3, Joints, Vec3};
use crate::robot::KinematicsData;

/// A pending bound of the refinement: `(bound, state, pair)`, ordered by the bound.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pending(pub(super) f64, pub(super) usize, pub(super) usize);

impl PartialEq for Pending {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == std::cmp::Ordering::Equal
    }
}

impl Eq for Pending {}

impl PartialOrd for Pending {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

impl Ord for Pending {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0
            .total_cmp(&o.0)
            .then(self.1.cmp(&o.1))
            .then(self.2.cmp(&o.2))
    }
}

/// The shapes' world geometry at every sample (what the pair queries read), kept for the
/// refinement and for the clearance certification of pieces that start at a sample, so that
/// they need no forward kinematics there; not kept beyond
/// [`StoredGeom::MAX_ENTRIES`] shape-states (the refinement then recomputes).
pub(super) struct StoredGeom {
    n: usize,
    x: Vec<Iso3>,
    c: Vec<Vec3>,
    seg: Vec<[Vec3; 2]>,
    low: Vec<f64>,
}

impl StoredGeom {
    const MAX_ENTRIES: usize = 1 << 16;

    pub(super) fn new(n: usize, samples: usize) -> Self {
        let cap = if n * samples <= Self::MAX_ENTRIES {
            n * samples
        } else {
            0
        };
        StoredGeom {
            n,
            x: Vec::with_capacity(cap),
            c: Vec::with_capacity(cap),
            seg: Vec::with_capacity(cap),
            low: Vec::with_capacity(cap),
        }
    }

    /// Keep `g` as the next sample's geometry (while there is room).
    pub(super) fn push(&mut self, g: &StateGeom) {
        if self.x.len() + self.n <= self.x.capacity() {
            self.x.extend_from_slice(&g.x);
            self.c.extend_from_slice(&g.c);
            self.seg.extend_from_slice(&g.seg);
            self.low.extend_from_slice(&g.low);
        }
    }

    /// Put sample `k`'s geometry of `pair`'s shapes into `g`; false if not kept.
    pub(super) fn load(&self, k: usize, g: &mut StateGeom, pair: &Pair) -> bool {
        if (k + 1) * self.n > self.x.len() {
            return false;
        }
        let mut put = |s: usize| {
            let i = k * self.n + s;
            g.x[s] = self.x[i];
            g.c[s] = self.c[i];
            g.seg[s] = self.seg[i];
            g.low[s] = self.low[i];
        };
        put(pair.a);
        if let Other::Shape(b) = pair.other {
            put(b);
        }
        true
    }
}

impl ExactChecker {
    /// Refine the pending bound `(lb, k, p)` (state `k`, pair `p`) if it could lower the
    /// best distance of its kind. Returns a tighter bound when that is above `next` (the
    /// next smallest pending bound), for the entry to be queued again; otherwise makes the
    /// exact query (or finds it needless) and returns `None`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn refine(
        &self,
        v: &mut Verdict,
        samples: &[(f64, Joints)],
        stored: &StoredGeom,
        kin: &mut KinematicsData,
        gm: &mut StateGeom,
        cum: &[f64],
        known: &mut [Vec<(usize, f64)>],
        (lb, k, p): (f64, usize, usize),
        next: f64,
    ) -> Option<f64> {
        let ns = samples.len();
        let pair = &self.pairs[p];
        let (a, other) = (pair.a, pair.other);
        let best = self.category_best(v, other);
        if lb >= best {
            return None;
        }
        let kp = &known[p];
        let i = kp.partition_point(|e| e.0 < k);
        let before = i.checked_sub(1).map(|j| kp[j]);
        let after = kp.get(i).copied();
        let mut tight = [before, after]
            .into_iter()
            .flatten()
            .map(|(e, d)| d - (cum[p * ns + k] - cum[p * ns + e]).abs())
            .fold(lb, f64::max);
        if tight >= best {
            return None;
        }
        if !stored.load(k, gm, pair) {
            self.pair_geom(&samples[k].1, kin, gm, pair);
        }
        tight = tight.max(self.lower_bound(gm, a, other));
        if tight >= best {
            return None;
        }
        if tight > next && tight > lb {
            return Some(tight);
        }
        // (a mesh pair found no nearer than `best` keeps that as its bound: the same use)
        let d = self.exact_below(gm, a, other, best);
        v.exact_queries += 1;
        known[p].insert(i, (k, d));
        let mut quiet = false;
        self.record(
            v,
            gm,
            samples[k].0,
            a,
            other,
            d,
            super::verdict::Observed::Sample(&mut quiet),
        );
        None
    }
}
