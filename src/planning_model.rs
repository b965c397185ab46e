//! The planning model: what the planners see of the world. Two of them, named, and chosen
//! per scenario (`[arm] model`) or per planner configuration:
//!
//! - **`paper`**, the paper's model (the reproduction's): the obstacles as one sphere or a
//!   series of spheres along the long axis ([`crate::scene::Obstacle::envelope`]); the arm as
//!   points fixed to its links, each with a thickness `r2`: by default every joint origin
//!   that moves (elbow, wrist 1, wrist 2, flange) plus `link_points` points evenly spaced on
//!   each segment between consecutive joint origins, starting at the shoulder (default 1: the
//!   midpoints), thickness the largest lateral radius of the link's URDF collision shapes. No
//!   floor, no self pairs. It misses parts of the links (the forearm's middle, the wrist
//!   offset) and swells flat obstacles into large spheres: a choice for the reproduction.
//! - **`spheres`**, the world that judges the plans: every moving link's collision shapes
//!   (the tool and a gripper's included) covered by spheres that stick out at most
//!   `[arm] tolerance` beyond them (plus `[arm] margin`), the obstacles covered within their
//!   `envelope.tolerance` ([`crate::scene::Obstacle::cover`]), the floor (`z = 0`, which the
//!   exact checker checks), and the pairs of arm spheres whose links may touch each other
//!   (the exact checker's self pairs).
//!
//! Either way an arm sphere `p` (centre, radius `r2`) is repelled, per obstacle, by the
//! envelope sphere nearest to it and by the nearest of that sphere's neighbours
//! ([`PlanningModel::neighbours`]): in a series the spheres before and after it (the paper's
//! rule), in a covering the spheres that overlap it, which generalizes the rule to tilings
//! of any shape. The floor repels every arm sphere straight up (within the planner's
//! `floor_d0`). The virtual obstacle of the improved APF sits at the centre of the sphere
//! enclosing an obstacle's envelope ([`ObstacleEnvelope::enclosing`]).
//!
//! The true geometry ([`crate::scene`]) is kept apart on purpose: only the physics world and
//! the exact checker see it. Units: metres.

use crate::envelope::{Sphere, minimal_bounding_sphere};
use crate::math::{Joints, Vec3};
use crate::robot::RobotModel;
use crate::robot::model::LinkJoint;
use crate::scenario::{ArmSettings, Scenario};
use crate::sim::check::{CheckOptions, ExactChecker, RobotCollisionModel};
use crate::sphere_tree::SphereTree;
use std::ops::Range;
use std::sync::Arc;

/// Which planning model.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// The paper's: joint points, one sphere or a series per obstacle, no floor.
    Paper,
    /// Spheres covering the arm's and the obstacles' true geometry, the floor, self pairs.
    #[default]
    Spheres,
}

impl ModelKind {
    /// Lower-case name, as in scenario files.
    pub fn as_str(self) -> &'static str {
        match self {
            ModelKind::Paper => "paper",
            ModelKind::Spheres => "spheres",
        }
    }
}

/// A point of the arm that the repulsive field acts on: a joint point with its thickness
/// (paper model) or a sphere covering part of a link (spheres model).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmPoint {
    /// A readable name, e.g. `link3 origin`, `link2 1/2` or `link3/forearm #2`.
    pub name: String,
    /// Index of the link it is fixed to.
    pub link: usize,
    /// Position in the link frame (m).
    pub p_l: Vec3,
    /// Thickness r2 (m): the sphere's radius.
    pub radius: f64,
    /// The collision shape it covers (index into the robot's collision shapes, as
    /// [`RobotCollisionModel::shapes`] lists them), in the spheres model.
    pub shape: Option<usize>,
}

/// Arm points that act as one: per obstacle only the group's point nearest to it is repelled
/// (and the lowest by the floor), and the group's repulsion is clamped as a whole. In the
/// paper model every point is its own group (the paper's per-point rule); in the spheres
/// model a group is a link's spheres, so a link is pushed by its closest approach, however
/// many spheres cover it.
#[derive(Debug, Clone, PartialEq)]
pub struct PointGroup {
    /// Its points (indices into [`PlanningModel::points`]), all on `link`.
    pub points: Range<usize>,
    /// The link they are fixed to.
    pub link: usize,
    /// A sphere holding the group's spheres, in the link frame: centre (m) ...
    pub bound_center: Vec3,
    /// ... and radius (m).
    pub bound_radius: f64,
    /// A bounding-sphere tree over its points (link frame), for groups of many spheres.
    pub tree: Option<SphereTree>,
}

/// Groups of consecutive points on one link (`per_link`), or one group per point.
pub fn point_groups(points: &[ArmPoint], per_link: bool) -> Vec<PointGroup> {
    let mut groups: Vec<PointGroup> = Vec::new();
    let mut start = 0;
    for i in 1..=points.len() {
        let split = i == points.len()
            || !per_link
            || points[i].link != points[start].link
            || points[i].shape.is_none();
        if !split {
            continue;
        }
        let members = &points[start..i];
        let centres: Vec<Vec3> = members.iter().map(|p| p.p_l).collect();
        let c = match members {
            [one] => one.p_l,
            _ => minimal_bounding_sphere(&centres).map_or(members[0].p_l, |s| s.center),
        };
        let r = members
            .iter()
            .map(|p| (p.p_l - c).norm() + p.radius)
            .fold(0.0, f64::max);
        let spheres: Vec<Sphere> = points
            .iter()
            .map(|p| Sphere {
                center: p.p_l,
                radius: p.radius,
            })
            .collect();
        groups.push(PointGroup {
            points: start..i,
            link: points[start].link,
            bound_center: c,
            bound_radius: r,
            tree: (members.len() > 1).then(|| SphereTree::new(&spheres, start..i)),
        });
        start = i;
    }
    groups
}

/// One obstacle as the planners see it.
#[derive(Debug, Clone)]
pub struct ObstacleEnvelope {
    /// The obstacle's name.
    pub name: String,
    /// Indices into [`PlanningModel::spheres`]; neighbours in a series are adjacent.
    pub spheres: Range<usize>,
    /// The sphere enveloping the whole obstacle: its centre is the virtual obstacle of the
    /// paper's Section 3.3.
    pub enclosing: Sphere,
    /// A bounding-sphere tree over its spheres for the nearest-sphere query (the spheres
    /// model's coverings); `None`: a linear scan (the paper's few spheres).
    pub tree: Option<SphereTree>,
    /// The true shape, when the planners repel from it (`envelope = "exact"`): then
    /// `spheres` is empty and `enclosing` encloses the shape's covering.
    pub exact: Option<crate::scene::ObstacleShape>,
    /// The primitive (cuboid or cylinder) that `tree`'s covering covers: the nearest pair of
    /// an arm tree to the covering is then found by the shape's closed-form distance
    /// ([`SphereTree::closest_pair_to_covering`]).
    pub covered: Option<Covered>,
}

/// A primitive covered by an obstacle's spheres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covered {
    /// The solid in its own frame.
    pub solid: crate::covering::Solid,
    /// That frame in the world.
    pub pose: crate::math::Iso3,
    /// How far the covering reaches out of the solid at most (m,
    /// [`crate::sphere_tree::covering_excess`]), a hair over for rounding.
    pub excess: f64,
}

/// What the planners see.
#[derive(Debug, Clone)]
pub struct PlanningModel {
    /// Which model it is.
    pub kind: ModelKind,
    /// The robot (kinematics, limits).
    pub robot: Arc<RobotModel>,
    /// The repelled points (spheres) of the arm.
    pub points: Arc<[ArmPoint]>,
    /// The points grouped as they act ([`PointGroup`]).
    pub groups: Arc<[PointGroup]>,
    /// Every envelope sphere.
    pub spheres: Vec<Sphere>,
    /// `neighbours[j]`: the spheres of sphere `j`'s obstacle adjacent to it (the second
    /// repulsive term): `j - 1` and `j + 1` in a series, the overlapping spheres in a
    /// covering.
    pub neighbours: Vec<Vec<usize>>,
    /// The obstacles, as ranges of spheres.
    pub obstacles: Vec<ObstacleEnvelope>,
    /// Height of the floor plane (m), when the model has a floor (the spheres model).
    pub floor: Option<f64>,
    /// Pairs of arm points (indices into `points`, `a < b`) on links that may touch each
    /// other (the exact checker's self pairs); empty in the paper model.
    pub self_pairs: Arc<[(usize, usize)]>,
    /// `self_pairs` by the pair of groups they join: `(group a, group b, range into
    /// self_pairs)`, so that a pair of links far apart is skipped at once.
    pub self_groups: Arc<[(usize, usize, Range<usize>)]>,
    /// The true world (the exact checker of the robot and these obstacles), for planners that
    /// check validity in the true geometry (`checker = "exact"`); `None` when built from
    /// parts.
    pub exact: Option<Arc<ExactChecker>>,
    /// Lower joint limits (rad).
    pub lower: Joints,
    /// Upper joint limits (rad).
    pub upper: Joints,
}

/// A point given in the scenario (`[arm] points` or `extra_points`).
fn given_point(robot: &RobotModel, p: &crate::scenario::ArmPointSetting) -> ArmPoint {
    ArmPoint {
        name: format!(
            "{} [{:.3}, {:.3}, {:.3}]",
            robot.links[p.link].name, p.position.x, p.position.y, p.position.z
        ),
        link: p.link,
        p_l: p.position,
        radius: p.thickness.unwrap_or_else(|| link_thickness(robot, p.link)),
        shape: None,
    }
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
                    shape: None,
                });
            }
        }
        points.push(ArmPoint {
            name: format!("{} origin", robot.links[link].name),
            link,
            p_l: Vec3::zeros(),
            radius: link_thickness(robot, link),
            shape: None,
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

/// The arm's half of the spheres model: its spheres, their groups and self pairs. It depends
/// only on the robot and `[arm]`, not on the obstacles, so [`ArmSpheres::of`] builds it once
/// per scenario and every trial's model shares it (building it took about 20 % of a
/// kinematic trial of `conveyor-sphere`).
#[derive(Debug)]
pub struct ArmSpheres {
    /// [`PlanningModel::points`].
    pub points: Arc<[ArmPoint]>,
    /// [`PlanningModel::groups`].
    pub groups: Arc<[PointGroup]>,
    /// [`PlanningModel::self_pairs`].
    pub self_pairs: Arc<[(usize, usize)]>,
    /// [`PlanningModel::self_groups`].
    pub self_groups: Arc<[(usize, usize, Range<usize>)]>,
}

/// What [`ArmSpheres`] is built from: the robot's collision model (held weakly: an entry
/// whose model is gone is stale) and the `[arm]` settings it reads.
struct ArmKey {
    collision: std::sync::Weak<RobotCollisionModel>,
    tolerance: f64,
    margin: f64,
    extra_points: Vec<crate::scenario::ArmPointSetting>,
}

impl ArmKey {
    fn matches(&self, s: &Scenario) -> bool {
        self.collision
            .upgrade()
            .is_some_and(|c| Arc::ptr_eq(&c, &s.collision))
            && self.tolerance == s.arm.tolerance
            && self.margin == s.arm.margin
            && self.extra_points == s.arm.extra_points
    }
}

impl ArmSpheres {
    /// The arm spheres of scenario `s`: built on the first call for its robot and `[arm]`,
    /// shared afterwards (a process-wide memo; deterministic, so sharing changes nothing).
    pub fn of(s: &Scenario) -> Arc<ArmSpheres> {
        type Memo = std::sync::Mutex<Vec<(ArmKey, Arc<ArmSpheres>)>>;
        static MEMO: std::sync::OnceLock<Memo> = std::sync::OnceLock::new();
        let memo = MEMO.get_or_init(Default::default);
        let known = memo
            .lock()
            .ok()
            .and_then(|m| m.iter().find(|(k, _)| k.matches(s)).map(|(_, a)| a.clone()));
        if let Some(a) = known {
            return a;
        }
        let built = Arc::new(Self::build(s));
        if let Ok(mut m) = memo.lock() {
            m.retain(|(k, _)| k.collision.strong_count() > 0);
            m.push((
                ArmKey {
                    collision: Arc::downgrade(&s.collision),
                    tolerance: s.arm.tolerance,
                    margin: s.arm.margin,
                    extra_points: s.arm.extra_points.clone(),
                },
                built.clone(),
            ));
        }
        built
    }

    fn build(s: &Scenario) -> ArmSpheres {
        let mut points = covering_points(&s.collision, s.arm.tolerance, s.arm.margin);
        points.extend(s.arm.extra_points.iter().map(|p| given_point(&s.robot, p)));
        let groups = point_groups(&points, true);
        // the points of each shape, then every point pair of each allowed shape pair
        let pairs: std::collections::BTreeSet<(usize, usize)> = s
            .collision
            .self_pairs
            .iter()
            .map(|&(a, b)| (a.min(b), a.max(b)))
            .collect();
        let mut of_shape: Vec<Vec<usize>> = vec![Vec::new(); s.collision.shapes.len()];
        for (i, p) in points.iter().enumerate() {
            if let Some(sh) = p.shape
                && let Some(list) = of_shape.get_mut(sh)
            {
                list.push(i);
            }
        }
        let mut self_pairs = Vec::new();
        for &(sa, sb) in &pairs {
            let (Some(pa), Some(pb)) = (of_shape.get(sa), of_shape.get(sb)) else {
                continue;
            };
            for &i in pa {
                for &j in pb {
                    if i != j && (sa != sb || i < j) {
                        self_pairs.push((i.min(j), i.max(j)));
                    }
                }
            }
        }
        let group_of: Vec<usize> = {
            let mut g = vec![0; points.len()];
            for (k, gr) in groups.iter().enumerate() {
                for i in gr.points.clone() {
                    g[i] = k;
                }
            }
            g
        };
        self_pairs.sort_by_key(|&(a, b)| (group_of[a], group_of[b], a, b));
        let mut self_groups = Vec::new();
        let mut start = 0;
        for k in 1..=self_pairs.len() {
            let key = |i: usize| {
                let (a, b) = self_pairs[i];
                (group_of[a], group_of[b])
            };
            if k == self_pairs.len() || key(k) != key(start) {
                let (ga, gb) = key(start);
                self_groups.push((ga, gb, start..k));
                start = k;
            }
        }
        ArmSpheres {
            points: points.into(),
            groups: groups.into(),
            self_pairs: self_pairs.into(),
            self_groups: self_groups.into(),
        }
    }
}

/// Spheres covering every collision shape of every moving link (link frames), within
/// `tolerance` and grown by `margin` (m).
pub fn covering_points(
    collision: &RobotCollisionModel,
    tolerance: f64,
    margin: f64,
) -> Vec<ArmPoint> {
    let robot = &collision.robot;
    let mut points = Vec::new();
    for (si, shape) in collision.shapes.iter().enumerate() {
        if robot.links[shape.link].num_ancestor_joints == 0 {
            continue;
        }
        let (kind, x_ls) = &shape.kind;
        for (k, s) in crate::scene::cover_link_shape(kind, tolerance)
            .into_iter()
            .enumerate()
        {
            points.push(ArmPoint {
                name: format!("{} #{k}", shape.name),
                link: shape.link,
                p_l: x_ls.transform_point(&s.center.into()).coords,
                radius: s.radius + margin,
                shape: Some(si),
            });
        }
    }
    points
}

/// Which model a planner sees, and the obstacles' envelope in it.
fn obstacle_spheres(kind: ModelKind, o: &crate::scene::Obstacle) -> &[Sphere] {
    match kind {
        ModelKind::Paper => &o.envelope,
        ModelKind::Spheres => &o.cover,
    }
}

impl PlanningModel {
    /// The planning model of a scenario, of the kind its `[arm] model` names.
    pub fn from_scenario(s: &Scenario) -> PlanningModel {
        Self::with_obstacles(s, &s.obstacles)
    }

    /// The planning model of a scenario's robot and arm settings among `list` (a trial's
    /// jittered obstacles), of the kind its `[arm] model` names.
    pub fn with_obstacles(s: &Scenario, list: &[crate::scene::Obstacle]) -> PlanningModel {
        Self::of_kind(s, list, s.arm.model)
    }

    /// The planning model `planner` plans in (its own, or the scenario's) among `list`.
    pub fn for_planner(
        s: &Scenario,
        list: &[crate::scene::Obstacle],
        planner: &dyn crate::planner::Planner,
    ) -> PlanningModel {
        Self::of_kind(s, list, planner.model().unwrap_or(s.arm.model))
    }

    /// The planning model of `kind` for a scenario's robot and arm settings among `list`.
    pub fn of_kind(
        s: &Scenario,
        list: &[crate::scene::Obstacle],
        kind: ModelKind,
    ) -> PlanningModel {
        let mut spheres = Vec::new();
        let mut neighbours = Vec::new();
        let mut obstacles = Vec::new();
        for o in list {
            let start = spheres.len();
            let own = obstacle_spheres(kind, o);
            if !o.exact {
                spheres.extend_from_slice(own);
            }
            let end = spheres.len();
            // a covering's neighbours: the spheres that overlap (a series': `new` gives them)
            if kind == ModelKind::Spheres {
                neighbours.extend(overlapping(&spheres, start..end));
            }
            obstacles.push(ObstacleEnvelope {
                name: o.name.clone(),
                spheres: start..end,
                enclosing: enclosing_sphere(own),
                tree: (kind == ModelKind::Spheres && !o.exact)
                    .then(|| SphereTree::new(&spheres, start..end)),
                exact: o.exact.then(|| o.shape.clone()),
                covered: o
                    .shape
                    .primitive()
                    .filter(|_| kind == ModelKind::Spheres && !o.exact && end - start > 1)
                    .map(|(solid, pose)| {
                        let sd = |p: &Vec3| crate::scene::shape_signed_distance(&o.shape, p);
                        // a hair over, for the rounding of the distances that will be bounded
                        let e = crate::sphere_tree::covering_excess(&spheres[start..end], sd);
                        Covered {
                            solid,
                            pose,
                            excess: e + 1e-12,
                        }
                    }),
            });
        }
        let mut m = PlanningModel::new(s.robot.clone(), &s.arm, spheres, obstacles);
        // the true world as the judge checks it: with the scenario's touching tolerance
        let opts = CheckOptions {
            tolerance: crate::sim::execute::ExecutionSettings::contact_tolerance_of(
                s.execution.as_ref(),
            ),
            ..Default::default()
        };
        m.exact = ExactChecker::new(s.collision.clone(), list, opts)
            .ok()
            .map(Arc::new);
        if kind == ModelKind::Spheres {
            m.kind = kind;
            m.neighbours = neighbours;
            m.floor = Some(0.0);
            let arm = ArmSpheres::of(s);
            m.points = arm.points.clone();
            m.groups = arm.groups.clone();
            m.self_pairs = arm.self_pairs.clone();
            m.self_groups = arm.self_groups.clone();
        }
        m
    }

    /// Build the paper model from parts: the arm points of `arm`, the envelope `spheres`
    /// grouped into `obstacles` as series (neighbours `j - 1`, `j + 1`), no floor.
    pub fn new(
        robot: Arc<RobotModel>,
        arm: &ArmSettings,
        spheres: Vec<Sphere>,
        obstacles: Vec<ObstacleEnvelope>,
    ) -> Self {
        let mut points = match &arm.points {
            Some(list) => list.iter().map(|p| given_point(&robot, p)).collect(),
            None => default_points(&robot, arm.link_points.unwrap_or(1)),
        };
        points.extend(arm.extra_points.iter().map(|p| given_point(&robot, p)));
        if let Some(t) = arm.thickness {
            for p in &mut points {
                p.radius = t;
            }
        }
        let neighbours = obstacles
            .iter()
            .flat_map(|o| {
                let r = o.spheres.clone();
                r.clone().map(move |j| {
                    [j.wrapping_sub(1), j + 1]
                        .into_iter()
                        .filter(|i| r.contains(i))
                        .collect()
                })
            })
            .collect();
        let lower = robot.lower_limits();
        let upper = robot.upper_limits();
        PlanningModel {
            kind: ModelKind::Paper,
            groups: point_groups(&points, false).into(),
            robot,
            points: points.into(),
            spheres,
            neighbours,
            obstacles,
            floor: None,
            self_pairs: Arc::new([]),
            self_groups: Arc::new([]),
            exact: None,
            lower,
            upper,
        }
    }

    /// `true` when every point group is one point (no tree), no obstacle has a tree or is
    /// repelled from its true shape, and there is no floor: the paper model's structure (but
    /// for obstacles with `envelope = "exact"`), which the field evaluates point by point.
    pub fn is_pointwise(&self) -> bool {
        self.floor.is_none()
            && self
                .obstacles
                .iter()
                .all(|o| o.tree.is_none() && o.exact.is_none())
            && self
                .groups
                .iter()
                .all(|g| g.tree.is_none() && g.points.len() == 1)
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

/// For each sphere of `spheres[range]`, the others of the range that it overlaps,
/// `|c_i - c_j| < r_i + r_j`, in index order: the lists the test of every pair gives, by a
/// sweep along the axis the centres spread most along (spheres sorted by that coordinate; a
/// sphere farther along it from `j` than `r_j` plus the largest radius overlaps neither `j`
/// nor, being sorted, any sphere after it in the sweep; with a margin for rounding). The
/// pairs found are put in index order by two counting passes, and each list is allocated
/// once at its size. A mesh covering of a few hundred spheres, each overlapping some thirty,
/// is built per trial where the obstacle is jittered: by every pair, and then by a sweep whose
/// lists grew as they were found, it took a tenth of a kinematic trial.
pub fn overlapping(spheres: &[Sphere], range: Range<usize>) -> Vec<Vec<usize>> {
    let list = &spheres[range.clone()];
    let n = list.len();
    let (lo, hi) = list.iter().fold(
        (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
        |(lo, hi), s| (lo.inf(&s.center), hi.sup(&s.center)),
    );
    let axis = (hi - lo).iamax();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| list[a].center[axis].total_cmp(&list[b].center[axis]));
    // the sweep's coordinates in its order, side by side
    let key: Vec<f64> = order.iter().map(|&i| list[i].center[axis]).collect();
    let r_max = list.iter().map(|s| s.radius).fold(0.0, f64::max);
    // (owner, member) in both directions, local indices
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    for (k, &j) in order.iter().enumerate() {
        let (cj, rj) = (list[j].center, list[j].radius);
        let reach = (rj + r_max) * (1.0 + 1e-9) + 1e-12;
        let ahead = key[k + 1..].partition_point(|&x| x - key[k] <= reach);
        for &i in &order[k + 1..k + 1 + ahead] {
            // the pair's test, the same either way round: `a - b` is `-(b - a)` exactly
            if (list[i].center - cj).norm() < list[i].radius + rj {
                pairs.push((i, j));
                pairs.push((j, i));
            }
        }
    }
    // by member (a counting sort), then dealt to the owners in that order: each list ascends
    // (a sphere is as often an owner as a member: its count is its list's length)
    let mut count = vec![0usize; n];
    for &(_, m) in &pairs {
        count[m] += 1;
    }
    let mut next: Vec<usize> = count
        .iter()
        .scan(0, |at, &c| {
            *at += c;
            Some(*at - c)
        })
        .collect();
    let mut by_member = vec![(0usize, 0usize); pairs.len()];
    for &(o, m) in &pairs {
        by_member[next[m]] = (o, m);
        next[m] += 1;
    }
    let mut out: Vec<Vec<usize>> = count.iter().map(|&c| Vec::with_capacity(c)).collect();
    for (o, m) in by_member {
        out[o].push(range.start + m);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The sweep finds the same overlapping spheres, in the same order, as the test of every
    /// pair: random clouds of spheres of mixed sizes (a coincident pair, and a pair touching
    /// along x up to rounding, as a covering's grid makes them), in a range inside a longer
    /// list.
    #[test]
    fn the_sweep_finds_the_overlaps_of_every_pair() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for case in 0..200 {
            let n = rng.random_range(0..120);
            let spread = rng.random_range(0.01..1.0);
            let mut spheres: Vec<Sphere> = (0..n + 5)
                .map(|_| Sphere {
                    center: Vec3::new(
                        rng.random_range(-spread..spread),
                        rng.random_range(-spread..spread),
                        rng.random_range(-spread..spread),
                    ),
                    radius: rng.random_range(0.0..0.1),
                })
                .collect();
            if n > 3 {
                // ties: a copy, and a sphere touching another along x (up to rounding)
                spheres[4] = spheres[3];
                spheres[5].center =
                    spheres[3].center + Vec3::x() * (spheres[3].radius + spheres[5].radius);
            }
            let range = 2..(n + 2).max(2);
            let every_pair: Vec<Vec<usize>> = range
                .clone()
                .map(|j| {
                    range
                        .clone()
                        .filter(|&i| {
                            i != j
                                && (spheres[i].center - spheres[j].center).norm()
                                    < spheres[i].radius + spheres[j].radius
                        })
                        .collect()
                })
                .collect();
            assert_eq!(overlapping(&spheres, range), every_pair, "case {case}");
        }
    }
}
