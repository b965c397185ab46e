//! True obstacles: the world as the physics engine and the exact checker see it.
//!
//! Planners never see these shapes, only their sphere envelopes
//! ([`crate::envelope`]). Everything here is in metres, in the world frame (the URDF root).

use crate::convex_hull::ConvexHull;
use crate::envelope::Sphere;
use crate::math::{Iso3, Vec3, to_glam, to_pose};
use crate::mesh::TriMeshData;
use crate::robot::model::ShapeKind;
use parry3d_f64::shape::{Ball, Cuboid, Cylinder, SharedShape, TriMeshFlags};
use std::path::PathBuf;
use std::sync::Arc;

/// The geometry of a true obstacle.
#[derive(Debug, Clone)]
pub enum ObstacleShape {
    /// A ball.
    Ball {
        /// Centre in the world (m).
        center: Vec3,
        /// Radius (m).
        radius: f64,
    },
    /// A box.
    Cuboid {
        /// Pose of the box centre in the world.
        pose: Iso3,
        /// Half extents along the box's own axes (m).
        half_extents: Vec3,
    },
    /// A solid cylinder along its own z axis (URDF convention), centred at its pose.
    Cylinder {
        /// Pose of the cylinder's centre in the world; the axis is the local z.
        pose: Iso3,
        /// Radius (m).
        radius: f64,
        /// Length along the axis (m).
        length: f64,
    },
    /// A closed triangle mesh, already scaled and placed in the world frame.
    Mesh {
        /// Vertices in the world frame (m) and triangles.
        mesh: Arc<TriMeshData>,
        /// The file it came from.
        file: PathBuf,
        /// The pose the scenario gave it (for viewers that draw the mesh in its own frame).
        pose: Iso3,
        /// Its parry `TriMesh`, built once from the vertices as loaded.
        collider: MeshCollider,
        /// Where the collider is now: the rigid motion from the mesh as loaded to `mesh`
        /// (identity until a study moves the obstacle).
        placement: Iso3,
    },
}

/// A mesh's parry `TriMesh` ([`TriMeshFlags::ORIENTED`], so that inside tests work: a parry
/// `TriMesh` is hollow), with its BVH and pseudo-normals: built once when the scenario is
/// loaded and shared by every copy of the obstacle, moved or not (a study's trials move the
/// obstacle, not its collider).
#[derive(Clone)]
pub struct MeshCollider(SharedShape, Option<Arc<ConvexHull>>);

impl MeshCollider {
    /// Build from vertices and triangles.
    pub fn new(mesh: &TriMeshData) -> Result<Self, String> {
        let verts = mesh.vertices.iter().map(to_glam).collect();
        let tri = parry3d_f64::shape::TriMesh::with_flags(
            verts,
            mesh.triangles.clone(),
            TriMeshFlags::ORIENTED,
        )
        .map_err(|e| format!("cannot build the triangle mesh: {e:?}"))?;
        let hull = ConvexHull::of_points(tri.vertices()).map(Arc::new);
        Ok(MeshCollider(SharedShape::new(tri), hull))
    }

    /// The convex hull (the mesh's frame as loaded; none for a flat mesh): a shape holding
    /// the mesh, for lower bounds on its distances.
    pub fn hull(&self) -> Option<&Arc<ConvexHull>> {
        self.1.as_ref()
    }
}

impl MeshCollider {
    /// Signed distance from `p` (in the mesh's frame as loaded) to the closed mesh (m,
    /// negative inside).
    pub fn signed_distance(&self, p: &Vec3) -> f64 {
        let pt = to_glam(p);
        let proj = self
            .0
            .project_point(&parry3d_f64::math::Pose::IDENTITY, pt, true);
        let d = (proj.point - pt).length();
        if proj.is_inside {
            -self.depth(p).max(d)
        } else {
            d
        }
    }

    /// Distance from `p` inside the mesh to its surface (m).
    fn depth(&self, p: &Vec3) -> f64 {
        let pt = to_glam(p);
        let proj = self
            .0
            .project_point(&parry3d_f64::math::Pose::IDENTITY, pt, false);
        (proj.point - pt).length()
    }
}

impl std::fmt::Debug for MeshCollider {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.as_trimesh().map_or(0, |t| t.num_triangles());
        write!(f, "MeshCollider({n} triangles)")
    }
}

/// A true obstacle with its planning envelopes.
#[derive(Debug, Clone)]
pub struct Obstacle {
    /// Name (from the scenario, or `obstacle<i>`).
    pub name: String,
    /// True geometry.
    pub shape: ObstacleShape,
    /// The paper model's sphere envelope (one sphere, or a series along the long axis),
    /// ordered so that neighbours in a series are adjacent.
    pub envelope: Vec<Sphere>,
    /// The spheres model's envelope: spheres covering the shape within a tolerance
    /// ([`crate::covering`]); neighbours are the spheres that overlap.
    pub cover: Vec<Sphere>,
    /// The APFs repel from the true shape itself (`envelope = "exact"`), in either model.
    pub exact: bool,
}

impl Obstacle {
    /// An obstacle with the paper model's `envelope` and the covering of its shape within
    /// `tolerance` (m) grown by `margin` (m).
    pub fn new(
        name: impl Into<String>,
        shape: ObstacleShape,
        envelope: Vec<Sphere>,
        tolerance: f64,
        margin: f64,
    ) -> Obstacle {
        let cover = covering(&shape, tolerance)
            .into_iter()
            .map(|s| Sphere {
                center: s.center,
                radius: s.radius + margin,
            })
            .collect();
        Obstacle {
            name: name.into(),
            shape,
            envelope,
            cover,
            exact: false,
        }
    }
}

/// The solid of a link's collision primitive, in the primitive's frame (none for a mesh).
pub fn link_solid(kind: &ShapeKind) -> Option<crate::covering::Solid> {
    use crate::covering::Solid;
    Some(match *kind {
        ShapeKind::Cylinder { radius, length } => Solid::Cylinder {
            radius,
            half_length: 0.5 * length,
        },
        ShapeKind::Capsule { radius, length } => Solid::Capsule {
            radius,
            half_length: 0.5 * length,
        },
        ShapeKind::Box { half_extents } => Solid::Box { half_extents },
        ShapeKind::Sphere { radius } => Solid::Ball { radius },
        ShapeKind::Mesh(_) => return None,
    })
}

/// Spheres (in the shape's frame) covering a link's collision shape within `tolerance` (m):
/// [`crate::covering::cover`] of a primitive, [`crate::robot::link_mesh::LinkMesh::cover`]
/// of a mesh.
pub fn cover_link_shape(kind: &ShapeKind, tolerance: f64) -> Vec<Sphere> {
    match (kind, link_solid(kind)) {
        (ShapeKind::Mesh(m), _) => m.cover(tolerance).as_ref().clone(),
        (_, Some(solid)) => crate::covering::cover(&solid, tolerance),
        (_, None) => Vec::new(),
    }
}

/// How far `spheres` (in the shape's frame) stick out beyond a link's collision shape (m).
pub fn link_shape_excess(kind: &ShapeKind, spheres: &[Sphere]) -> f64 {
    match (kind, link_solid(kind)) {
        (ShapeKind::Mesh(m), _) => m.excess(spheres),
        (_, Some(solid)) => crate::covering::excess(&solid, spheres),
        (_, None) => 0.0,
    }
}

/// How far `spheres` (world frame) stick out beyond an obstacle (m): estimated by sampling
/// each sphere's surface.
pub fn cover_excess(shape: &ObstacleShape, spheres: &[Sphere]) -> f64 {
    use crate::covering::excess;
    let local = |pose: &Iso3| -> Vec<Sphere> {
        spheres
            .iter()
            .map(|s| Sphere {
                center: pose.inverse_transform_point(&s.center.into()).coords,
                radius: s.radius,
            })
            .collect()
    };
    match shape {
        ObstacleShape::Ball { center, radius } => {
            let pose = Iso3::translation(center.x, center.y, center.z);
            excess(
                &crate::covering::Solid::Ball { radius: *radius },
                &local(&pose),
            )
        }
        ObstacleShape::Cuboid { .. } | ObstacleShape::Cylinder { .. } => {
            let (solid, pose) = shape.primitive().expect("a cuboid or cylinder");
            excess(&solid, &local(&pose))
        }
        ObstacleShape::Mesh { .. } => {
            crate::covering::mesh::excess_by_sampling(spheres, &|p| shape_signed_distance(shape, p))
        }
    }
}

/// Signed distance from `p` to an obstacle (m, negative inside) and its gradient (the unit
/// direction away from the shape), by central differences of [`shape_signed_distance`].
pub fn shape_distance_and_normal(shape: &ObstacleShape, p: &Vec3) -> (f64, Vec3) {
    const H: f64 = 1e-6;
    let d = shape_signed_distance(shape, p);
    let g = Vec3::from_fn(|i, _| {
        let mut a = *p;
        let mut b = *p;
        a[i] += H;
        b[i] -= H;
        (shape_signed_distance(shape, &a) - shape_signed_distance(shape, &b)) / (2.0 * H)
    });
    let n = g.norm();
    (d, if n > 1e-12 { g / n } else { Vec3::z() })
}

impl ObstacleShape {
    /// A cuboid or cylinder as a solid in its own frame, with that frame in the world.
    pub fn primitive(&self) -> Option<(crate::covering::Solid, Iso3)> {
        use crate::covering::Solid;
        match self {
            ObstacleShape::Cuboid { pose, half_extents } => Some((
                Solid::Box {
                    half_extents: *half_extents,
                },
                *pose,
            )),
            ObstacleShape::Cylinder {
                pose,
                radius,
                length,
            } => Some((
                Solid::Cylinder {
                    radius: *radius,
                    half_length: 0.5 * length,
                },
                *pose,
            )),
            ObstacleShape::Ball { .. } | ObstacleShape::Mesh { .. } => None,
        }
    }
}

/// Signed distance from a point to an obstacle (m, negative inside): closed forms for the
/// primitives, parry's solid projection onto a mesh (oriented: inside counts).
pub fn shape_signed_distance(shape: &ObstacleShape, p: &Vec3) -> f64 {
    let local = |pose: &Iso3| pose.inverse_transform_point(&(*p).into()).coords;
    match shape {
        ObstacleShape::Ball { center, radius } => (p - center).norm() - radius,
        ObstacleShape::Cuboid { .. } | ObstacleShape::Cylinder { .. } => {
            let (solid, pose) = shape.primitive().expect("a cuboid or cylinder");
            solid.signed_distance(&local(&pose))
        }
        ObstacleShape::Mesh {
            collider,
            placement,
            ..
        } => {
            let q = placement.inverse_transform_point(&(*p).into()).coords;
            collider.signed_distance(&q)
        }
    }
}

/// What a covering covers: a primitive solid, or a mesh's surface (and its inside).
#[derive(Clone, Copy)]
pub enum Coverable<'a> {
    /// A primitive in its own frame.
    Solid(crate::covering::Solid),
    /// A triangle mesh.
    Mesh(&'a crate::mesh::TriMeshData),
}

/// `Err` (a message saying how much work and what to change) when covering `what` within
/// `tolerance` (m) would be more work than the coverings allow: more spheres than
/// [`crate::covering::MAX_COVERING_SPHERES`] by [`crate::covering::estimated_spheres`], or
/// more surface samples than [`crate::covering::mesh::MAX_SURFACE_SAMPLES`] by
/// [`crate::covering::mesh::sample_count`]. Such a size or tolerance is off by its units, not
/// a task; unchecked, it ends in an out-of-memory abort.
pub fn covering_within_budget(what: Coverable, tolerance: f64) -> Result<(), String> {
    use crate::covering::{MAX_COVERING_SPHERES, estimated_spheres, mesh};
    let (n, max, unit) = match what {
        Coverable::Solid(solid) => (
            estimated_spheres(&solid, tolerance),
            MAX_COVERING_SPHERES,
            "spheres",
        ),
        Coverable::Mesh(m) => (
            mesh::sample_count(&m.vertices, &m.triangles, tolerance),
            mesh::MAX_SURFACE_SAMPLES,
            "surface samples",
        ),
    };
    if n <= max {
        return Ok(());
    }
    Err(format!(
        "covering it within {} mm would take about {n:.1e} {unit} (at most {max:.0e}): raise \
         the tolerance, or check the size and its units",
        tolerance * 1e3
    ))
}

/// [`covering_within_budget`] for a link's collision shape.
pub fn link_covering_within_budget(kind: &ShapeKind, tolerance: f64) -> Result<(), String> {
    match (kind, link_solid(kind)) {
        (ShapeKind::Mesh(m), _) => covering_within_budget(Coverable::Mesh(&m.data), tolerance),
        (_, Some(solid)) => covering_within_budget(Coverable::Solid(solid), tolerance),
        (_, None) => Ok(()),
    }
}

/// [`covering_within_budget`] for an obstacle's shape (a ball is its own covering).
pub fn obstacle_covering_within_budget(
    shape: &ObstacleShape,
    tolerance: f64,
) -> Result<(), String> {
    match shape {
        ObstacleShape::Ball { .. } => Ok(()),
        ObstacleShape::Mesh { mesh, .. } => {
            covering_within_budget(Coverable::Mesh(mesh), tolerance)
        }
        _ => match shape.primitive() {
            Some((solid, _)) => covering_within_budget(Coverable::Solid(solid), tolerance),
            None => Ok(()),
        },
    }
}

/// Spheres (world frame) covering `shape` within `tolerance` (m): [`crate::covering::cover`]
/// of the primitive in its own frame, placed; a mesh's surface by
/// [`crate::covering::mesh::cover_surface`].
pub fn covering(shape: &ObstacleShape, tolerance: f64) -> Vec<Sphere> {
    use crate::covering::{Solid, cover};
    let placed = |solid: Solid, pose: &Iso3| -> Vec<Sphere> {
        cover(&solid, tolerance)
            .into_iter()
            .map(|s| Sphere {
                center: pose.transform_point(&s.center.into()).coords,
                radius: s.radius,
            })
            .collect()
    };
    match shape {
        ObstacleShape::Ball { center, radius } => vec![Sphere {
            center: *center,
            radius: *radius,
        }],
        ObstacleShape::Cuboid { .. } | ObstacleShape::Cylinder { .. } => {
            let (solid, pose) = shape.primitive().expect("a cuboid or cylinder");
            placed(solid, &pose)
        }
        ObstacleShape::Mesh { mesh, .. } => {
            let (lo, hi) = mesh.aabb();
            // interior candidates: about 20 across the largest extent, never finer than t
            let grid = ((hi - lo).max() / 20.0).max(tolerance);
            crate::covering::mesh::cover_surface(
                &mesh.vertices,
                &mesh.triangles,
                tolerance,
                grid,
                &|p| shape_signed_distance(shape, p),
            )
        }
    }
}

impl ObstacleShape {
    /// A mesh obstacle from its world vertices (building its collider).
    pub fn mesh(mesh: Arc<TriMeshData>, file: PathBuf, pose: Iso3) -> Result<Self, String> {
        let collider = MeshCollider::new(&mesh)?;
        Ok(ObstacleShape::Mesh {
            mesh,
            file,
            pose,
            collider,
            placement: Iso3::identity(),
        })
    }

    /// A parry shape and its pose in the world (a mesh's shared collider: see
    /// [`MeshCollider`]).
    pub fn to_parry(&self) -> Result<(SharedShape, Iso3), String> {
        Ok(match self {
            ObstacleShape::Ball { center, radius } => (
                SharedShape::new(Ball::new(*radius)),
                Iso3::from_parts(nalgebra::Translation3::from(*center), Default::default()),
            ),
            ObstacleShape::Cuboid { pose, half_extents } => {
                (SharedShape::new(Cuboid::new(to_glam(half_extents))), *pose)
            }
            ObstacleShape::Cylinder {
                pose,
                radius,
                length,
            } => link_shape_to_parry(
                &ShapeKind::Cylinder {
                    radius: *radius,
                    length: *length,
                },
                pose,
            ),
            ObstacleShape::Mesh {
                collider,
                placement,
                ..
            } => (collider.0.clone(), *placement),
        })
    }

    /// Axis-aligned bounds in the world (m).
    pub fn aabb(&self) -> (Vec3, Vec3) {
        match self {
            ObstacleShape::Ball { center, radius } => {
                (center.add_scalar(-radius), center.add_scalar(*radius))
            }
            ObstacleShape::Cuboid { pose, half_extents } => {
                let r = pose.rotation.matrix().abs() * half_extents;
                (pose.translation.vector - r, pose.translation.vector + r)
            }
            ObstacleShape::Cylinder {
                pose,
                radius,
                length,
            } => {
                // the axis's extent, grown by the end disks' (r sqrt(1 - a_i^2))
                let a = pose.rotation * Vec3::z();
                let r =
                    a.map(|ai| 0.5 * length * ai.abs() + radius * (1.0 - ai * ai).max(0.0).sqrt());
                (pose.translation.vector - r, pose.translation.vector + r)
            }
            ObstacleShape::Mesh { mesh, .. } => mesh.aabb(),
        }
    }

    /// A short name of the kind of shape.
    pub fn kind(&self) -> &'static str {
        match self {
            ObstacleShape::Ball { .. } => "ball",
            ObstacleShape::Cuboid { .. } => "cuboid",
            ObstacleShape::Cylinder { .. } => "cylinder",
            ObstacleShape::Mesh { .. } => "mesh",
        }
    }
}

/// A parry shape for a link collision primitive and the pose of the parry shape in the link
/// frame (parry's cylinders and capsules run along y, URDF's along z).
pub fn link_shape_to_parry(kind: &ShapeKind, x_ls: &Iso3) -> (SharedShape, Iso3) {
    let z_to_y = Iso3::from_parts(
        Default::default(),
        crate::math::Rot3::from_axis_angle(&Vec3::x_axis(), std::f64::consts::FRAC_PI_2),
    );
    match *kind {
        ShapeKind::Cylinder { radius, length } => (
            SharedShape::new(Cylinder::new(0.5 * length, radius)),
            x_ls * z_to_y,
        ),
        ShapeKind::Capsule { radius, length } => {
            (SharedShape::capsule_y(0.5 * length, radius), x_ls * z_to_y)
        }
        ShapeKind::Box { half_extents } => {
            (SharedShape::new(Cuboid::new(to_glam(&half_extents))), *x_ls)
        }
        ShapeKind::Sphere { radius } => (SharedShape::new(Ball::new(radius)), *x_ls),
        ShapeKind::Mesh(ref m) => (m.collider(), *x_ls),
    }
}

/// Exact distance between two placed parry shapes (m; 0 when they touch or overlap); two
/// triangle meshes by [`crate::sim::exact_distance::mesh_mesh_distance`] (parry's own query
/// walks one mesh's BVH for every triangle of the other).
pub fn shape_distance(a: &SharedShape, x_a: &Iso3, b: &SharedShape, x_b: &Iso3) -> f64 {
    if let (Some(ta), Some(tb)) = (a.as_trimesh(), b.as_trimesh()) {
        return crate::sim::exact_distance::mesh_mesh_distance(ta, x_a, tb, x_b, f64::INFINITY);
    }
    parry3d_f64::query::distance(&to_pose(x_a), a.as_ref(), &to_pose(x_b), b.as_ref())
        .map(|d| d.distance)
        .unwrap_or(0.0)
}
