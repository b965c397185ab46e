//! The exact checker of one world ([`ExactChecker`]): the robot's collision model, the
//! obstacles ready for parry with their bounding volumes ([`ObstacleGeom`]), the floor, the
//! settings ([`CheckOptions`]), and the checked pairs ([`Pair`]), each with the first joints
//! that can change its distance.

use super::collision_model::{
    RobotCollisionModel, bounding_capsule, box_capsule, inner_capsule, revolves_about,
};
use crate::math::{Iso3, Joints, Vec3};
use crate::robot::KinematicsData;
use crate::robot::kinematics::forward_kinematics;
use crate::robot::model::{LinkJoint, ShapeKind};
use crate::scene::{Obstacle, ObstacleShape};
use parry3d_f64::shape::{HalfSpace, SharedShape};
use std::sync::Arc;

/// Settings of the checker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckOptions {
    /// Motion below which a bisection stops, and distance under which it then counts as
    /// touching (m).
    pub tolerance: f64,
    /// Check the floor.
    pub floor: bool,
    /// Check self-collision.
    pub self_collision: bool,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            tolerance: 1e-5,
            floor: true,
            self_collision: true,
        }
    }
}

/// The exact checker for one world (robot + obstacles).
#[derive(Clone)]
pub struct ExactChecker {
    pub(super) robot: Arc<RobotCollisionModel>,
    pub(super) obstacles: Vec<ObstacleGeom>,
    pub(super) floor: SharedShape,
    pub(super) opts: CheckOptions,
    pub(super) pairs: Vec<Pair>,
}

/// A true obstacle ready for parry.
#[derive(Clone)]
pub(super) struct ObstacleGeom {
    pub(super) name: String,
    pub(super) shape: SharedShape,
    pub(super) pose: Iso3,
    pub(super) bound_center: Vec3,
    pub(super) bound_radius: f64,
    /// A capsule holding the obstacle (world): segment end points and radius.
    pub(super) capsule: ([Vec3; 2], f64),
    /// A capsule inside it (world), for upper bounds on distances (none for meshes).
    pub(super) inner: Option<([Vec3; 2], f64)>,
    pub(super) is_mesh: bool,
    /// A mesh's convex hull (at `pose`), for lower bounds on its distances.
    pub(super) hull: Option<Arc<crate::convex_hull::ConvexHull>>,
    /// A box's surface as 12 triangles (at `pose`) and its half extents: a mesh link's
    /// distance to the box is the two surfaces' ([`crate::sim::exact_distance::mesh_mesh_distance`],
    /// far cheaper than parry's GJK per link triangle), or 0 with the link inside.
    pub(super) box_surface: Option<(parry3d_f64::shape::TriMesh, Vec3)>,
    /// Axis-aligned bounds (for the inside test of meshes).
    pub(super) aabb: (Vec3, Vec3),
}

/// What a pair is between.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) enum Other {
    Obstacle(usize),
    Floor,
    Shape(usize),
}

/// A checked pair: robot shape `a` against `other`. Only joints `from_a..` of shape `a`'s
/// motion (and `from_b..` of shape `b`'s, for a self pair) can change the pair's distance:
/// for a self pair, joints before `min(n_a, n_b)` move both shapes rigidly together; and when
/// the shape that those joints alone move is a solid of revolution about the axis of the next
/// joint, that joint only turns the other shape about it and is skipped too.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pair {
    pub(super) a: usize,
    pub(super) other: Other,
    pub(super) from_a: usize,
    pub(super) from_b: usize,
}

/// The surface of the box of half extents `h` about the origin, as 12 triangles.
fn box_surface(h: &Vec3) -> Result<parry3d_f64::shape::TriMesh, String> {
    use crate::sim::exact_distance::BOX_FACES;
    let v: Vec<parry3d_f64::math::Vector> = (0..8)
        .map(|i| {
            let s = |bit: usize, x: f64| if i & bit != 0 { x } else { -x };
            parry3d_f64::math::Vector::new(s(1, h.x), s(2, h.y), s(4, h.z))
        })
        .collect();
    let tris = BOX_FACES
        .iter()
        .map(|f| f.map(|k| k as u32))
        .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
        .collect();
    parry3d_f64::shape::TriMesh::new(v, tris).map_err(|e| format!("box surface: {e:?}"))
}

impl ObstacleGeom {
    /// The obstacle as a convex support map holding it, for GJK lower bounds: a mesh's hull, a
    /// primitive itself; none for a flat mesh (as [`super::LinkShape::convex`]).
    pub(super) fn convex(&self) -> Option<&dyn parry3d_f64::shape::SupportMap> {
        match &self.hull {
            Some(h) => Some(h.as_ref()),
            None => self.shape.as_support_map(),
        }
    }
}

impl ExactChecker {
    /// A checker for `obstacles` around the robot of `robot`.
    pub fn new(
        robot: Arc<RobotCollisionModel>,
        obstacles: &[Obstacle],
        opts: CheckOptions,
    ) -> Result<Self, String> {
        let mut geoms = Vec::with_capacity(obstacles.len());
        for o in obstacles {
            let (shape, pose) = o.shape.to_parry()?;
            let (lo, hi) = o.shape.aabb();
            let c = 0.5 * (lo + hi);
            let r = match &o.shape {
                ObstacleShape::Ball { radius, .. } => *radius,
                ObstacleShape::Cuboid { half_extents, .. } => half_extents.norm(),
                ObstacleShape::Cylinder { radius, length, .. } => radius.hypot(0.5 * length),
                ObstacleShape::Mesh { mesh, .. } => mesh
                    .vertices
                    .iter()
                    .map(|v| (v - c).norm())
                    .fold(0.0, f64::max),
            };
            let c = match &o.shape {
                ObstacleShape::Ball { center, .. } => *center,
                ObstacleShape::Cuboid { pose, .. } | ObstacleShape::Cylinder { pose, .. } => {
                    pose.translation.vector
                }
                ObstacleShape::Mesh { .. } => c,
            };
            // a cylinder's: its axis and radius
            let cylinder = match &o.shape {
                ObstacleShape::Cylinder {
                    pose,
                    radius,
                    length,
                } => Some((
                    ShapeKind::Cylinder {
                        radius: *radius,
                        length: *length,
                    },
                    *pose,
                )),
                _ => None,
            };
            let capsule = match (&o.shape, &cylinder) {
                (ObstacleShape::Cuboid { pose, half_extents }, _) => {
                    box_capsule(half_extents, pose)
                }
                (_, Some((kind, pose))) => bounding_capsule(kind, pose),
                _ => ([c, c], r),
            };
            let inner = match &o.shape {
                ObstacleShape::Ball { .. } => Some(([c, c], r)),
                ObstacleShape::Cuboid { pose, half_extents } => Some(inner_capsule(
                    &ShapeKind::Box {
                        half_extents: *half_extents,
                    },
                    pose,
                )),
                ObstacleShape::Cylinder { .. } => cylinder
                    .as_ref()
                    .map(|(kind, pose)| inner_capsule(kind, pose)),
                ObstacleShape::Mesh { .. } => None,
            };
            geoms.push(ObstacleGeom {
                name: o.name.clone(),
                shape,
                pose,
                bound_center: c,
                bound_radius: r,
                capsule,
                inner,
                aabb: (lo, hi),
                is_mesh: matches!(o.shape, ObstacleShape::Mesh { .. }),
                hull: match &o.shape {
                    ObstacleShape::Mesh { collider, .. } => collider.hull().cloned(),
                    _ => None,
                },
                box_surface: match &o.shape {
                    ObstacleShape::Cuboid { half_extents, .. } => {
                        Some((box_surface(half_extents)?, *half_extents))
                    }
                    _ => None,
                },
            });
        }
        let mut ck = ExactChecker {
            robot,
            obstacles: geoms,
            floor: SharedShape::new(HalfSpace::new(parry3d_f64::math::Vector::Z)),
            opts,
            pairs: Vec::new(),
        };
        ck.pairs = ck.pairs();
        Ok(ck)
    }

    /// The self pairs checked: the robot shapes (`link/shape`) of each, in the order checked.
    pub fn self_pairs(&self) -> Vec<[String; 2]> {
        self.pairs
            .iter()
            .filter_map(|p| match p.other {
                Other::Shape(b) => Some([
                    self.robot.shapes[p.a].name.clone(),
                    self.robot.shapes[b].name.clone(),
                ]),
                _ => None,
            })
            .collect()
    }

    /// The touching tolerance, m.
    pub fn tolerance(&self) -> f64 {
        self.opts.tolerance
    }

    /// The list of pairs to check.
    fn pairs(&self) -> Vec<Pair> {
        let rm = &self.robot;
        let mut v = Vec::new();
        for (i, s) in rm.shapes.iter().enumerate() {
            let moving = s.joints > 0;
            if !moving {
                continue; // the base: fixed, checked against obstacles once by the scenario
            }
            for o in 0..self.obstacles.len() {
                v.push(Pair {
                    a: i,
                    other: Other::Obstacle(o),
                    from_a: 0,
                    from_b: 0,
                });
            }
            if self.opts.floor && rm.robot.links[s.link].joint != LinkJoint::Root {
                v.push(Pair {
                    a: i,
                    other: Other::Floor,
                    from_a: 0,
                    from_b: 0,
                });
            }
        }
        if self.opts.self_collision {
            let mut kin = KinematicsData::new(&rm.robot);
            forward_kinematics(&rm.robot, &mut kin, &Joints::zeros());
            for &(a, b) in &rm.self_pairs {
                // The arm is a serial chain: both shapes hang below joints
                // 0..min(n_a, n_b), which move them rigidly together.
                let (na, nb) = (rm.shapes[a].joints, rm.shapes[b].joints);
                let from = na.min(nb);
                let (mut from_a, mut from_b) = (from, from);
                // The shape those joints alone move, if a solid of revolution about the next
                // joint's axis (both rigid in the same frame, so checked at q = 0): that joint
                // turns the other shape about it, which changes no distance.
                let (fixed, other_joints) = if na <= nb { (a, nb) } else { (b, na) };
                let sf = &rm.shapes[fixed];
                if from < other_joints
                    && revolves_about(&sf.kind.0, &(kin.x_wl[sf.link] * sf.kind.1), &kin, from)
                {
                    if na <= nb {
                        from_b = from + 1;
                    } else {
                        from_a = from + 1;
                    }
                }
                // no joint moves the two relative to each other (links fixed to one another,
                // e.g. a flange, a sensor and a gripper): their distance never changes, so
                // the pair is checked only if they touch (then every state is in collision)
                if from_a >= na && from_b >= nb {
                    let (sa, sb) = (&rm.shapes[a], &rm.shapes[b]);
                    let d = crate::scene::shape_distance(
                        &sa.shape,
                        &(kin.x_wl[sa.link] * sa.x_ls),
                        &sb.shape,
                        &(kin.x_wl[sb.link] * sb.x_ls),
                    );
                    if d > self.opts.tolerance {
                        continue;
                    }
                }
                v.push(Pair {
                    a,
                    other: Other::Shape(b),
                    from_a,
                    from_b,
                });
            }
        }
        v
    }
}

impl std::fmt::Debug for ExactChecker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "ExactChecker({} shapes, {} obstacles, {} pairs)",
            self.robot.shapes.len(),
            self.obstacles.len(),
            self.pairs.len()
        )
    }
}
