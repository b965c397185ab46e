//! Geometry to Foxglove scene primitives: poses, colours, link collision shapes, obstacles,
//! envelope spheres, arrows and line strips.
//!
//! Every function here is pure (no I/O); the [`super::Recorder`] stamps and logs the results.

use crate::envelope::Sphere;
use crate::math::{Iso3, Quat, Rot3, Vec3, quat_xyzw};
use crate::robot::model::{CollisionShape, ShapeKind};
use crate::scene::{Obstacle, ObstacleShape};
use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, KeyValuePair, LinePrimitive, Point3,
    Pose, Quaternion, SceneEntity, SpherePrimitive, Timestamp, TriangleListPrimitive, Vector3,
    line_primitive,
};

/// An RGBA colour, components in `[0, 1]`.
pub type Rgba = [f64; 4];

/// Link collision shapes (`/scene/robot`).
pub const ROBOT_COLOR: Rgba = [1.0, 0.62, 0.15, 0.45];
/// True obstacle geometry (`/scene/obstacles`).
pub const OBSTACLE_COLOR: Rgba = [0.85, 0.25, 0.25, 0.45];
/// Envelope spheres the planner sees (`/scene/envelope`).
pub const ENVELOPE_COLOR: Rgba = [0.25, 0.55, 1.0, 0.22];
/// The repelled arm points with their thickness r2 (`/scene/envelope`).
pub const ARM_POINT_COLOR: Rgba = [0.2, 0.85, 0.4, 0.35];
/// The planned tool path.
pub const PLANNED_PATH_COLOR: Rgba = [0.3, 0.6, 1.0, 1.0];
/// The executed tool path.
pub const EXECUTED_PATH_COLOR: Rgba = [0.2, 0.9, 0.3, 1.0];
/// Repulsive force arrows.
pub const FORCE_COLOR: Rgba = [1.0, 0.15, 0.6, 0.95];
/// Contact points and normals.
pub const CONTACT_COLOR: Rgba = [1.0, 0.1, 0.1, 1.0];

/// A Foxglove colour.
pub fn color(c: Rgba) -> Option<Color> {
    Some(Color {
        r: c[0],
        g: c[1],
        b: c[2],
        a: c[3],
    })
}

/// A Foxglove vector.
pub fn vector3(v: &Vec3) -> Vector3 {
    Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// A Foxglove point.
pub fn point3(v: &Vec3) -> Point3 {
    Point3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// A Foxglove quaternion of a rotation matrix.
pub fn quaternion(r: &Rot3) -> Quaternion {
    let [x, y, z, w] = quat_xyzw(r);
    Quaternion { x, y, z, w }
}

/// A Foxglove pose of a transform.
pub fn pose(x: &Iso3) -> Option<Pose> {
    Some(Pose {
        position: Some(vector3(&x.translation.vector)),
        orientation: Some(quaternion(&x.rotation)),
    })
}

/// A pose at a point with the identity orientation.
pub fn pose_at(p: &Vec3) -> Option<Pose> {
    pose(&Iso3::from_parts((*p).into(), Rot3::identity()))
}

/// A Foxglove timestamp of nanoseconds since the start of the recording.
pub fn timestamp(t_ns: u64) -> Timestamp {
    Timestamp::new(
        (t_ns / 1_000_000_000).min(u32::MAX as u64) as u32,
        (t_ns % 1_000_000_000) as u32,
    )
}

/// A key-value pair.
pub fn kv(key: &str, value: impl Into<String>) -> KeyValuePair {
    KeyValuePair {
        key: key.into(),
        value: value.into(),
    }
}

/// An empty entity in `frame_id`.
pub fn entity(t_ns: u64, frame_id: &str, id: String, frame_locked: bool) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(t_ns)),
        frame_id: frame_id.into(),
        id,
        frame_locked,
        ..Default::default()
    }
}

/// A sphere of `radius` at `center`.
pub fn sphere(center: &Vec3, radius: f64, c: Rgba) -> SpherePrimitive {
    let d = 2.0 * radius;
    SpherePrimitive {
        pose: pose_at(center),
        size: Some(Vector3 { x: d, y: d, z: d }),
        color: color(c),
    }
}

/// The primitives of one link collision shape, added to `e` (in the link frame). Foxglove's
/// cylinder runs along its local z, like URDF's, so the shape pose is used as it is; a capsule
/// becomes a cylinder and two spheres; a mesh its triangle list (with its file in the
/// entity's metadata).
pub fn add_collision_shape(e: &mut SceneEntity, shape: &CollisionShape, c: Rgba) {
    match shape.kind {
        ShapeKind::Cylinder { radius, length } => {
            e.cylinders.push(cylinder(&shape.x_ls, radius, length, c))
        }
        ShapeKind::Capsule { radius, length } => {
            e.cylinders.push(cylinder(&shape.x_ls, radius, length, c));
            for s in [-0.5, 0.5] {
                let p = shape.x_ls * nalgebra::Point3::new(0.0, 0.0, s * length);
                e.spheres.push(sphere(&p.coords, radius, c));
            }
        }
        ShapeKind::Box { half_extents } => e.cubes.push(CubePrimitive {
            pose: pose(&shape.x_ls),
            size: Some(vector3(&(2.0 * half_extents))),
            color: color(c),
        }),
        ShapeKind::Sphere { radius } => {
            e.spheres
                .push(sphere(&shape.x_ls.translation.vector, radius, c));
        }
        // the triangles themselves: a viewer cannot resolve the URDF's package:// URIs
        ShapeKind::Mesh(ref m) => {
            e.metadata.push(kv(
                &format!("{}.mesh", shape.name),
                m.file.display().to_string(),
            ));
            e.triangles.push(TriangleListPrimitive {
                pose: pose(&shape.x_ls),
                points: m.data.vertices.iter().map(point3).collect(),
                color: color(c),
                colors: Vec::new(),
                indices: m.data.triangles.iter().flatten().copied().collect(),
            });
        }
    }
}

fn cylinder(x: &Iso3, radius: f64, length: f64, c: Rgba) -> CylinderPrimitive {
    CylinderPrimitive {
        pose: pose(x),
        size: Some(Vector3 {
            x: 2.0 * radius,
            y: 2.0 * radius,
            z: length,
        }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: color(c),
    }
}

/// The true geometry of an obstacle, added to `e` (in the world frame).
pub fn add_obstacle(e: &mut SceneEntity, o: &Obstacle, c: Rgba) {
    e.metadata.push(kv("name", o.name.clone()));
    e.metadata.push(kv("shape", o.shape.kind()));
    match &o.shape {
        ObstacleShape::Ball { center, radius } => e.spheres.push(sphere(center, *radius, c)),
        ObstacleShape::Cuboid {
            pose: x,
            half_extents,
        } => e.cubes.push(CubePrimitive {
            pose: pose(x),
            size: Some(vector3(&(2.0 * half_extents))),
            color: color(c),
        }),
        ObstacleShape::Cylinder {
            pose: x,
            radius,
            length,
        } => e.cylinders.push(cylinder(x, *radius, *length, c)),
        ObstacleShape::Mesh { mesh, file, .. } => {
            e.metadata.push(kv("file", file.display().to_string()));
            e.triangles.push(TriangleListPrimitive {
                pose: pose(&Iso3::identity()),
                points: mesh.vertices.iter().map(point3).collect(),
                color: color(c),
                colors: Vec::new(),
                indices: mesh.triangles.iter().flatten().copied().collect(),
            });
        }
    }
}

/// Envelope spheres, added to `e`.
pub fn add_spheres(e: &mut SceneEntity, spheres: &[Sphere], c: Rgba) {
    e.spheres
        .extend(spheres.iter().map(|s| sphere(&s.center, s.radius, c)));
}

/// A line strip through `points` (world frame).
pub fn line_strip(points: &[Vec3], thickness: f64, c: Rgba) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: pose(&Iso3::identity()),
        thickness,
        scale_invariant: false,
        points: points.iter().map(point3).collect(),
        color: color(c),
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// An arrow with its tail at `tail`, pointing along `dir` (any length > 0), `length` long in
/// total (shaft and head).
pub fn arrow(tail: &Vec3, dir: &Vec3, length: f64, diameter: f64, c: Rgba) -> ArrowPrimitive {
    let n = dir.norm();
    let rot = if n > 0.0 {
        Quat::rotation_between(&Vec3::x(), &(dir / n))
            .unwrap_or_else(|| Quat::from_axis_angle(&Vec3::z_axis(), std::f64::consts::PI))
    } else {
        Quat::identity()
    };
    let head = (0.3 * length).min(4.0 * diameter);
    ArrowPrimitive {
        pose: pose(&Iso3::from_parts((*tail).into(), rot.to_rotation_matrix())),
        shaft_length: length - head,
        shaft_diameter: diameter,
        head_length: head,
        head_diameter: 2.0 * diameter,
        color: color(c),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrow_points_along_its_direction() {
        let a = arrow(
            &Vec3::new(1.0, 2.0, 3.0),
            &Vec3::new(0.0, -2.0, 0.0),
            0.1,
            0.005,
            FORCE_COLOR,
        );
        let p = a.pose.unwrap();
        let q = p.orientation.unwrap();
        let q = Quat::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z));
        let x = q * Vec3::x();
        assert!((x - Vec3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert!((a.shaft_length + a.head_length - 0.1).abs() < 1e-12);
        // Opposite to +x: rotation_between has no unique answer; the fallback turns about z.
        let b = arrow(&Vec3::zeros(), &-Vec3::x(), 0.1, 0.005, FORCE_COLOR);
        let q = b.pose.unwrap().orientation.unwrap();
        let q = Quat::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z));
        assert!((q * Vec3::x() + Vec3::x()).norm() < 1e-12);
    }

    #[test]
    fn timestamps_split_seconds_and_nanoseconds() {
        let t = timestamp(3_000_000_123);
        assert_eq!((t.sec(), t.nsec()), (3, 123));
    }

    #[test]
    fn cylinder_keeps_the_urdf_z_axis() {
        let shape = CollisionShape {
            name: "c".into(),
            kind: ShapeKind::Cylinder {
                radius: 0.05,
                length: 0.2,
            },
            x_ls: crate::math::iso_from_xyz_rpy([0.0, 0.0, 0.1], [0.0, 0.0, 0.0]),
        };
        let mut e = entity(0, "link1", "x".into(), true);
        add_collision_shape(&mut e, &shape, ROBOT_COLOR);
        let c = &e.cylinders[0];
        let s = c.size.unwrap();
        assert_eq!((s.x, s.y, s.z), (0.1, 0.1, 0.2));
        assert_eq!(c.pose.unwrap().position.unwrap().z, 0.1);
    }
}
