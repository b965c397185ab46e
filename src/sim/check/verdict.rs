//! What the check reports: the [`Verdict`] on a motion (contacts as [`ContactReport`]s,
//! minimum clearances and where they were met, [`ClearanceAt`]), and how the checker records
//! a pair's distance at a time into it.

use super::checker::{ExactChecker, Other};
use super::state::StateGeom;
use crate::math::{Iso3, Vec3, from_glam, to_pose};
use serde::Serialize;

/// A contact found by the checker.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactReport {
    /// Time (s).
    pub t: f64,
    /// The robot shape (`link/shape`).
    pub link: String,
    /// The obstacle name, `floor`, or the other robot shape.
    pub obstacle: String,
    /// Penetration depth (m, >= 0; a lower bound inside meshes).
    pub depth_m: f64,
    /// Contact point on the robot (world, m).
    pub point: [f64; 3],
    /// Contact normal (world, from the robot outward).
    pub normal: [f64; 3],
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
    /// Every contact interval's first contact, per pair (for logs), in time order.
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
        ContactReport {
            t,
            link: sa.name.clone(),
            obstacle: self.other_name(other),
            depth_m: depth,
            point: [point.x, point.y, point.z],
            normal: [normal.x, normal.y, normal.z],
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
        in_contact: &mut bool,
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
        if d <= 0.0 {
            if !*in_contact {
                v.contacts.push(self.contact_report(g, t, a, other, d));
            }
            *in_contact = true;
        } else {
            *in_contact = false;
        }
    }
}
