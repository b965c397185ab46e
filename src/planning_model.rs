//! The planning model: what the planners see of the world (the paper's model).
//!
//! - the obstacles as sphere envelopes (grouped per obstacle, ordered so that neighbours in
//!   a series are adjacent);
//! - the arm as points fixed to its links, each with a thickness `r2`: by default every joint
//!   origin that moves (elbow, wrist 1, wrist 2, flange) plus `link_points` points evenly
//!   spaced on each segment between consecutive joint origins, starting at the shoulder
//!   (default 1: the midpoints). Thickness defaults to the largest lateral radius of the
//!   link's URDF collision shapes.
//!
//! The true geometry ([`crate::scene`]) is kept apart on purpose: only the physics world and
//! the exact checker see it. Units: metres.

use crate::envelope::{Sphere, minimal_bounding_sphere};
use crate::math::{Joints, Vec3};
use crate::robot::RobotModel;
use crate::robot::model::LinkJoint;
use crate::scenario::{ArmSettings, Scenario};
use std::ops::Range;
use std::sync::Arc;

/// A point of the arm that the repulsive field acts on.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmPoint {
    /// A readable name, e.g. `link3 origin` or `link2 1/2`.
    pub name: String,
    /// Index of the link it is fixed to.
    pub link: usize,
    /// Position in the link frame (m).
    pub p_l: Vec3,
    /// Thickness r2 (m).
    pub radius: f64,
}

/// One obstacle as the planners see it.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleEnvelope {
    /// The obstacle's name.
    pub name: String,
    /// Indices into [`PlanningModel::spheres`]; neighbours in a series are adjacent.
    pub spheres: Range<usize>,
    /// The sphere enveloping the whole obstacle: its centre is the virtual obstacle of the
    /// paper's Section 3.3.
    pub enclosing: Sphere,
}

/// What the planners see.
#[derive(Debug, Clone)]
pub struct PlanningModel {
    /// The robot (kinematics, limits).
    pub robot: Arc<RobotModel>,
    /// The repelled points of the arm.
    pub points: Vec<ArmPoint>,
    /// Every envelope sphere.
    pub spheres: Vec<Sphere>,
    /// The obstacles, as ranges of spheres.
    pub obstacles: Vec<ObstacleEnvelope>,
    /// Lower joint limits (rad).
    pub lower: Joints,
    /// Upper joint limits (rad).
    pub upper: Joints,
}

/// The largest lateral radius of a link's collision shapes (m), 0 when it has none.
pub fn link_thickness(robot: &RobotModel, link: usize) -> f64 {
    robot.links[link]
        .collision
        .iter()
        .map(|c| c.kind.thickness())
        .fold(0.0, f64::max)
}

/// The default repelled points: moving joint origins plus `link_points` per segment.
pub fn default_points(robot: &RobotModel, link_points: usize) -> Vec<ArmPoint> {
    // Chain of joint links whose origins we follow: every revolute child link, then any
    // fixed link after the last joint whose origin differs (a tool offset).
    let mut chain: Vec<usize> = robot.joints.iter().map(|j| j.child_link).collect();
    let last = robot.joints[crate::math::DOF - 1].child_link;
    if let Some(x) = pose_in_ancestor(robot, robot.tool_link, last)
        && robot.tool_link != last
        && x.translation.vector.norm() > 1e-9
    {
        chain.push(robot.tool_link);
    }
    // A joint origin moves when some joint before it turns it off its own axis: the
    // origins of joints 1 and 2 of the ROCR6 sit on the joint-1 axis and never move.
    let moves = |link: usize| -> bool {
        let l = &robot.links[link];
        match l.parent {
            None => false,
            Some(p) => {
                let n = robot.links[p].num_ancestor_joints;
                if n == 0 {
                    return false;
                }
                // Does the origin lie on every ancestor joint axis? Check through a few
                // configurations instead of symbolic reasoning.
                let mut data = crate::robot::KinematicsData::new(robot);
                let mut first: Option<Vec3> = None;
                for q in [
                    Joints::zeros(),
                    Joints::repeat(0.7),
                    Joints::from([-0.9, 0.4, -1.1, 0.8, -0.3, 1.2]),
                ] {
                    crate::robot::kinematics::forward_kinematics(robot, &mut data, &q);
                    let p = data.x_wl[link].translation.vector;
                    match first {
                        None => first = Some(p),
                        Some(f) if (f - p).norm() > 1e-9 => return true,
                        _ => {}
                    }
                }
                false
            }
        }
    };
    let mut points = Vec::new();
    // Segment anchors: the last non-moving origin (the shoulder), then each moving origin.
    let mut prev: Option<usize> = None;
    for &link in &chain {
        if !moves(link) {
            prev = Some(link);
            continue;
        }
        if let Some(a) = prev {
            // Points on the segment from the origin of link a to that of `link`, fixed to the
            // link whose frame holds both: `link`'s parent chain down to a. The origin of
            // `link` is constant in the frame of its parent.
            let parent = robot.links[link].parent.unwrap_or(0);
            let p_b = robot.links[link].x_pj.translation.vector;
            // Origin of a in the parent's frame: a == parent (consecutive links), or through fixed links.
            let p_a = if a == parent {
                Vec3::zeros()
            } else {
                origin_in(robot, a, parent)
            };
            for k in 1..=link_points {
                let t = k as f64 / (link_points + 1) as f64;
                points.push(ArmPoint {
                    name: format!("{} {}/{}", robot.links[parent].name, k, link_points + 1),
                    link: parent,
                    p_l: p_a + (p_b - p_a) * t,
                    radius: link_thickness(robot, parent),
                });
            }
        }
        points.push(ArmPoint {
            name: format!("{} origin", robot.links[link].name),
            link,
            p_l: Vec3::zeros(),
            radius: link_thickness(robot, link),
        });
        prev = Some(link);
    }
    points
}

/// Pose of `link` in the frame of `ancestor` when only fixed joints lie between them.
fn pose_in_ancestor(robot: &RobotModel, link: usize, ancestor: usize) -> Option<crate::math::Iso3> {
    let mut x = crate::math::Iso3::identity();
    let mut cur = link;
    while cur != ancestor {
        let l = &robot.links[cur];
        if l.joint != LinkJoint::Fixed {
            return None;
        }
        x = l.x_pj * x;
        cur = l.parent?;
    }
    Some(x)
}

/// Position of the origin of link `a` in the frame of its descendant `b` (through fixed
/// joints only); the origin of `b` otherwise.
fn origin_in(robot: &RobotModel, a: usize, b: usize) -> Vec3 {
    pose_in_ancestor(robot, b, a).map_or(Vec3::zeros(), |x| x.inverse().translation.vector)
}

impl PlanningModel {
    /// The planning model of a scenario.
    pub fn from_scenario(s: &Scenario) -> PlanningModel {
        Self::with_obstacles(s, &s.obstacles)
    }

    /// The planning model of a scenario's robot and arm settings among `list` (a trial's
    /// jittered obstacles).
    pub fn with_obstacles(s: &Scenario, list: &[crate::scene::Obstacle]) -> PlanningModel {
        let mut spheres = Vec::new();
        let mut obstacles = Vec::new();
        for o in list {
            let start = spheres.len();
            spheres.extend_from_slice(&o.envelope);
            obstacles.push(ObstacleEnvelope {
                name: o.name.clone(),
                spheres: start..spheres.len(),
                enclosing: enclosing_sphere(&o.envelope),
            });
        }
        PlanningModel::new(s.robot.clone(), &s.arm, spheres, obstacles)
    }

    /// Build from parts.
    pub fn new(
        robot: Arc<RobotModel>,
        arm: &ArmSettings,
        spheres: Vec<Sphere>,
        obstacles: Vec<ObstacleEnvelope>,
    ) -> Self {
        let given = |p: &crate::scenario::ArmPointSetting| ArmPoint {
            name: format!(
                "{} [{:.3}, {:.3}, {:.3}]",
                robot.links[p.link].name, p.position.x, p.position.y, p.position.z
            ),
            link: p.link,
            p_l: p.position,
            radius: p
                .thickness
                .unwrap_or_else(|| link_thickness(&robot, p.link)),
        };
        let mut points = match &arm.points {
            Some(list) => list.iter().map(given).collect(),
            None => default_points(&robot, arm.link_points.unwrap_or(1)),
        };
        points.extend(arm.extra_points.iter().map(given));
        if let Some(t) = arm.thickness {
            for p in &mut points {
                p.radius = t;
            }
        }
        let lower = robot.lower_limits();
        let upper = robot.upper_limits();
        PlanningModel {
            robot,
            points,
            spheres,
            obstacles,
            lower,
            upper,
        }
    }

    /// `true` when `q` lies within the joint limits.
    pub fn within_limits(&self, q: &Joints) -> bool {
        (0..crate::math::DOF).all(|i| q[i] >= self.lower[i] && q[i] <= self.upper[i])
    }
}

/// The smallest sphere holding every sphere of a list (the centre of the virtual obstacle).
/// Exact for one sphere; for several, the minimal sphere of the centres grown by the largest
/// radius (an enclosing sphere, close to minimal for the equal-radius series we build).
pub fn enclosing_sphere(list: &[Sphere]) -> Sphere {
    match list {
        [] => Sphere {
            center: Vec3::zeros(),
            radius: 0.0,
        },
        [one] => *one,
        many => {
            let centres: Vec<Vec3> = many.iter().map(|s| s.center).collect();
            let c = minimal_bounding_sphere(&centres).map_or(Vec3::zeros(), |s| s.center);
            let r = many
                .iter()
                .map(|s| (s.center - c).norm() + s.radius)
                .fold(0.0, f64::max);
            Sphere {
                center: c,
                radius: r,
            }
        }
    }
}
