//! What the check reports: the [`Verdict`] on a motion (contact intervals as
//! [`ContactReport`]s, minimum clearances and where they were met, [`ClearanceAt`]), and how
//! the checker records a pair's distance at a time into it.
//!
//! Contacts are collected as observations per pair (each checked time at which the pair
//! was found in contact, and the checked times at which it was found clear that separate
//! them) and turned into intervals at the end: the contacts of a pair with no clear
//! observation between them are one interval, reported once with its first touch, its last
//! observed contact and its deepest observed point. A distance within the touching
//! tolerance separates nothing.

use super::checker::{ExactChecker, Other};
use super::state::StateGeom;
use crate::math::{Iso3, Vec3, from_glam, to_pose};
use serde::Serialize;
use std::collections::HashMap;

/// A contact interval found by the checker: one pair (a robot shape and an obstacle, the
/// floor or another robot shape) in contact from `t` to `t_end`, with no checked time in
/// between at which it was clear.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactReport {
    /// Time of the first touch (s).
    pub t: f64,
    /// The last checked time at which the pair was still in contact (s; `t` when it was seen
    /// in contact once). The contact ends after it and before the next checked time.
    pub t_end: f64,
    /// The robot shape (`link/shape`).
    pub link: String,
    /// The obstacle name, `floor`, or the other robot shape.
    pub obstacle: String,
    /// Penetration depth at the first touch (m, >= 0; a lower bound inside meshes).
    pub depth_m: f64,
    /// Contact point on the robot at the first touch (world, m).
    pub point: [f64; 3],
    /// Contact normal at the first touch (world, from the robot outward).
    pub normal: [f64; 3],
    /// The largest penetration depth at the checked times of the interval (m; a lower bound
    /// of the largest over the motion, which may lie between checked times).
    pub max_depth_m: f64,
    /// When it was met (s).
    pub max_depth_t: f64,
    /// The contact point on the robot there (world, m).
    pub max_depth_point: [f64; 3],
}

/// The contact observations of one check, turned into intervals by [`Self::intervals`].
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct ContactLog {
    /// (pair, time, the report when in contact, None when clear)
    events: Vec<((usize, Other), f64, Option<ContactReport>)>,
    /// Per pair: the latest time observed in contact and the latest observed clear.
    latest: HashMap<(usize, Other), (f64, f64)>,
}

impl ContactLog {
    /// Whether any contact has been observed.
    pub(super) fn any_contact(&self) -> bool {
        !self.latest.is_empty()
    }

    fn contact(&mut self, key: (usize, Other), t: f64, c: ContactReport) {
        let l = self
            .latest
            .entry(key)
            .or_insert((f64::NEG_INFINITY, f64::NEG_INFINITY));
        l.0 = l.0.max(t);
        self.events.push((key, t, Some(c)));
    }

    /// A clear observation. `always`: keep it whatever came before (bisection points, which
    /// are visited out of time order); otherwise (the samples, visited in time order after
    /// every bisection point before them) only when the pair's latest contact is later than
    /// its latest clear observation kept since, i.e. when it may separate that contact from a
    /// later one. (Cheap when nothing has touched: the samples of a clear motion return at
    /// once.)
    fn clear(&mut self, key: (usize, Other), t: f64, always: bool) {
        if !always && self.latest.is_empty() {
            return;
        }
        match self.latest.get_mut(&key) {
            Some(l) if always || l.0 > l.1 => {
                l.1 = l.1.max(t);
                self.events.push((key, t, None));
            }
            _ if always => self.events.push((key, t, None)),
            _ => {}
        }
    }

    /// Any contact with an obstacle.
    fn any_obstacle_contact(&self) -> bool {
        self.events
            .iter()
            .any(|(k, _, c)| c.is_some() && matches!(k.1, Other::Obstacle(_)))
    }

    /// The contact intervals, in time order.
    pub(super) fn intervals(mut self) -> Vec<ContactReport> {
        // only a pair seen in contact has intervals (its clear observations separate them)
        if self.latest.is_empty() {
            return Vec::new();
        }
        let latest = &self.latest;
        self.events.retain(|e| latest.contains_key(&e.0));
        // by pair, then time (a clear and a contact observed at one time: the contact first)
        self.events.sort_by(|a, b| {
            let ka = (pair_order(a.0), a.1, a.2.is_none());
            let kb = (pair_order(b.0), b.1, b.2.is_none());
            ka.partial_cmp(&kb).unwrap_or(std::cmp::Ordering::Equal)
        });
        let mut out: Vec<ContactReport> = Vec::new();
        let mut open: Option<((usize, Other), ContactReport)> = None;
        for (key, t, c) in self.events {
            match (c, &mut open) {
                (Some(c), Some((k, cur))) if *k == key => {
                    cur.t_end = cur.t_end.max(t);
                    if c.depth_m > cur.max_depth_m {
                        cur.max_depth_m = c.depth_m;
                        cur.max_depth_t = t;
                        cur.max_depth_point = c.point;
                    }
                }
                (Some(c), _) => {
                    if let Some((_, done)) = open.take() {
                        out.push(done);
                    }
                    open = Some((key, c));
                }
                (None, _) => {
                    if let Some((_, done)) = open.take() {
                        out.push(done);
                    }
                }
            }
        }
        out.extend(open.map(|(_, c)| c));
        out.sort_by(|x, y| x.t.total_cmp(&y.t));
        out
    }
}

/// A total order of pairs for sorting.
fn pair_order((a, o): (usize, Other)) -> (f64, f64, f64) {
    let (k, i) = match o {
        Other::Obstacle(i) => (0.0, i as f64),
        Other::Floor => (1.0, 0.0),
        Other::Shape(i) => (2.0, i as f64),
    };
    (a as f64, k, i)
}

/// How a distance observation enters the contact log (see [`ContactLog::clear`]).
pub(super) enum Observed<'a> {
    /// At a sample (in time order); the pair's contact state at the samples.
    Sample(&'a mut bool),
    /// At a bisection point.
    Interior,
}

/// The deepest penetration of a motion as observed at the checked times (a lower bound of
/// the deepest over the motion).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Penetration {
    /// Depth (m).
    pub depth_m: f64,
    /// When (s).
    pub t: f64,
    /// The robot shape.
    pub link: String,
    /// The obstacle, `floor` or the other robot shape.
    pub obstacle: String,
    /// The contact point on the robot (world, m).
    pub point: [f64; 3],
}

/// Where a minimum clearance was met.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClearanceAt {
    /// Time (s).
    pub t: f64,
    /// The robot shape.
    pub link: String,
    /// The obstacle, `floor` or the other robot shape.
    pub obstacle: String,
}

/// The verdict on an executed motion.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Any contact with an obstacle, the floor or itself.
    pub collision: bool,
    /// The first contact in time.
    pub first_contact: Option<ContactReport>,
    /// Every contact interval, once per pair and interval, in time order of the first touch.
    pub contacts: Vec<ContactReport>,
    /// Smallest distance between the links and the obstacles (m; 0 in contact; infinity
    /// without obstacles).
    pub min_clearance_m: f64,
    /// When and between what it was met.
    pub min_clearance_at: Option<ClearanceAt>,
    /// Smallest distance between the moving links and the floor (m).
    pub min_floor_clearance_m: f64,
    /// Smallest distance between non-adjacent links (m).
    pub min_self_clearance_m: f64,
    /// Where that was.
    pub min_self_clearance_at: Option<ClearanceAt>,
    /// States checked.
    pub states: usize,
    /// Exact distance queries made.
    pub exact_queries: usize,
    /// Extra states examined by the continuous check's bisection.
    pub subdivisions: usize,
    /// Pieces of the motion the continuous check could neither certify clear nor find in
    /// contact: bisected to the depth limit with the motion bound still above the distance
    /// (a motion whose bound does not shrink with the piece, e.g. a jump between two states
    /// at one time). Each is a gap in the certificate; 0 on every shipped scenario.
    pub uncertified_pieces: usize,
    /// The first such piece, `[start, end]` (s).
    pub first_uncertified: Option<[f64; 2]>,
    /// A certified lower bound of the smallest distance between the links and the obstacles
    /// over the whole motion (m): the true minimum lies between it and `min_clearance_m`,
    /// which it is within the touching tolerance of (pieces of the motion whose bound fell
    /// short were split until it did). 0 after a contact with an obstacle; infinity
    /// without obstacles.
    pub min_clearance_certified_m: f64,
    /// The contact observations while checking (turned into `contacts` at the end).
    #[serde(skip)]
    pub(super) log: ContactLog,
    /// The certified bound's bookkeeping.
    #[serde(skip)]
    pub(super) cert: super::continuous::Certify,
}

impl Verdict {
    /// Any contact with an obstacle observed so far (not the floor, not the arm itself).
    pub(super) fn contacts_with_obstacles(&self) -> bool {
        self.log.any_obstacle_contact()
    }

    /// A pair found clear at a sample by its bound (no distance computed).
    pub(super) fn log_clear_at_sample(&mut self, a: usize, other: Other, t: f64) {
        self.log.clear((a, other), t, false);
    }

    /// The largest penetration depth observed over all contact intervals, and its interval.
    pub fn deepest_contact(&self) -> Option<&ContactReport> {
        self.contacts
            .iter()
            .max_by(|a, b| a.max_depth_m.total_cmp(&b.max_depth_m))
    }

    /// The deepest observed penetration of the motion: depth, when, and between what.
    pub fn max_penetration(&self) -> Option<Penetration> {
        self.deepest_contact().map(|c| Penetration {
            depth_m: c.max_depth_m,
            t: c.max_depth_t,
            link: c.link.clone(),
            obstacle: c.obstacle.clone(),
            point: c.max_depth_point,
        })
    }

    /// Total time in contact (s): the sum over the contact intervals of `t_end - t`.
    pub fn contact_time_s(&self) -> f64 {
        self.contacts.iter().fold(0.0, |a, c| a + (c.t_end - c.t))
    }
}

impl ExactChecker {
    fn other_name(&self, other: Other) -> String {
        match other {
            Other::Obstacle(o) => self.obstacles[o].name.clone(),
            Other::Floor => "floor".into(),
            Other::Shape(b) => self.robot.shapes[b].name.clone(),
        }
    }

    fn contact_report(
        &self,
        g: &StateGeom,
        t: f64,
        a: usize,
        other: Other,
        d: f64,
    ) -> ContactReport {
        let sa = &self.robot.shapes[a];
        let (sb, xb) = match other {
            Other::Obstacle(o) => (&self.obstacles[o].shape, self.obstacles[o].pose),
            Other::Floor => (&self.floor, Iso3::identity()),
            Other::Shape(b) => (&self.robot.shapes[b].shape, g.x[b]),
        };
        let c = parry3d_f64::query::contact(
            &to_pose(&g.x[a]),
            sa.shape.as_ref(),
            &to_pose(&xb),
            sb.as_ref(),
            0.0,
        )
        .ok()
        .flatten();
        let (depth, point, normal) = match c {
            Some(c) => (
                (-c.dist).max(0.0).max(-d),
                from_glam(c.point1),
                from_glam(c.normal1),
            ),
            None => ((-d).max(0.0), g.c[a], Vec3::z()),
        };
        let point = [point.x, point.y, point.z];
        ContactReport {
            t,
            t_end: t,
            link: sa.name.clone(),
            obstacle: self.other_name(other),
            depth_m: depth,
            point,
            normal: [normal.x, normal.y, normal.z],
            max_depth_m: depth,
            max_depth_t: t,
            max_depth_point: point,
        }
    }

    /// The best distance so far of `other`'s kind.
    pub(super) fn category_best(&self, v: &Verdict, other: Other) -> f64 {
        match other {
            Other::Obstacle(_) => v.min_clearance_m,
            Other::Floor => v.min_floor_clearance_m,
            Other::Shape(_) => v.min_self_clearance_m,
        }
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn record(
        &self,
        v: &mut Verdict,
        g: &StateGeom,
        t: f64,
        a: usize,
        other: Other,
        d: f64,
        observed: Observed<'_>,
    ) {
        let at = || ClearanceAt {
            t,
            link: self.robot.shapes[a].name.clone(),
            obstacle: self.other_name(other),
        };
        let dd = d.max(0.0);
        match other {
            Other::Obstacle(_) => {
                if dd < v.min_clearance_m {
                    v.min_clearance_m = dd;
                    v.min_clearance_at = Some(at());
                }
            }
            Other::Floor => v.min_floor_clearance_m = v.min_floor_clearance_m.min(dd),
            Other::Shape(_) => {
                if dd < v.min_self_clearance_m {
                    v.min_self_clearance_m = dd;
                    v.min_self_clearance_at = Some(at());
                }
            }
        }
        let key = (a, other);
        if d <= 0.0 {
            let c = self.contact_report(g, t, a, other, d);
            v.log.contact(key, t, c);
        } else if d > self.opts.tolerance {
            // (a distance within the tolerance is touching: it does not separate contacts)
            v.log.clear(key, t, matches!(observed, Observed::Interior));
        }
        if let Observed::Sample(in_contact) = observed {
            *in_contact = d <= 0.0;
        }
    }
}
