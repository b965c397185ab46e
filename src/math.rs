//! The one place for the crate's numeric types and for every conversion between
//! nalgebra (planning math) and glam (rapier / parry).
//!
//! Units everywhere inside the crate: metres, radians, seconds.
//!
//! Frame notation (Drake monogram style): `X_WL` is the pose of frame L in frame W,
//! `p_WP` the position of point P in W, `q` the joint angles.

use nalgebra as na;

/// Degrees of freedom of the arm. The crate models 6-DOF serial arms (the ROCR6);
/// fixing the size at compile time keeps the planning loop free of heap allocation.
pub const DOF: usize = 6;

/// A 3-vector (metres, or unitless for directions).
pub type Vec3 = na::Vector3<f64>;
/// A 3x3 matrix.
pub type Mat3 = na::Matrix3<f64>;
/// A rotation matrix.
pub type Rot3 = na::Rotation3<f64>;
/// A unit quaternion.
pub type Quat = na::UnitQuaternion<f64>;
/// A rigid transform stored as rotation matrix + translation (cheap to compose).
pub type Iso3 = na::IsometryMatrix3<f64>;
/// A joint-space vector (radians).
pub type Joints = na::SVector<f64, DOF>;
/// The 3 x n positional Jacobian of a point.
pub type Jacobian3 = na::SMatrix<f64, 3, DOF>;
/// The 6 x n geometric Jacobian (linear rows first, then angular).
pub type Jacobian6 = na::SMatrix<f64, 6, DOF>;

/// Rotation from URDF roll-pitch-yaw (fixed axes X, then Y, then Z: `R = Rz(y) Ry(p) Rx(r)`).
pub fn rot_from_rpy(rpy: [f64; 3]) -> Rot3 {
    Rot3::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

/// URDF roll-pitch-yaw of a rotation (inverse of [`rot_from_rpy`]).
pub fn rpy_from_rot(r: &Rot3) -> [f64; 3] {
    let (roll, pitch, yaw) = r.euler_angles();
    [roll, pitch, yaw]
}

/// A transform from a URDF `<origin xyz rpy>`.
pub fn iso_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Iso3 {
    Iso3::from_parts(
        na::Translation3::new(xyz[0], xyz[1], xyz[2]),
        rot_from_rpy(rpy),
    )
}

/// Rotation about the world-fixed `axis` (unit) by `angle` (rad).
pub fn rot_about(axis: &Vec3, angle: f64) -> Rot3 {
    Rot3::from_axis_angle(&na::Unit::new_unchecked(*axis), angle)
}

/// Quaternion `[x, y, z, w]` of a rotation matrix (the order Foxglove and ROS use).
pub fn quat_xyzw(r: &Rot3) -> [f64; 4] {
    let q = Quat::from_rotation_matrix(r);
    [q.i, q.j, q.k, q.w]
}

/// `true` when every component is finite.
pub fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Wrap an angle to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut w = a.rem_euclid(two_pi);
    if w > std::f64::consts::PI {
        w -= two_pi;
    }
    w
}

// ---------------------------------------------------------------------------------------------
// glam <-> nalgebra (rapier 0.36 and parry 0.31 use glam types)
// ---------------------------------------------------------------------------------------------

/// A parry/rapier vector from a nalgebra vector.
pub fn to_glam(v: &Vec3) -> parry3d_f64::math::Vector {
    parry3d_f64::math::Vector::new(v.x, v.y, v.z)
}

/// A nalgebra vector from a parry/rapier vector.
pub fn from_glam(v: parry3d_f64::math::Vector) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

/// A parry/rapier pose from a transform.
pub fn to_pose(x: &Iso3) -> parry3d_f64::math::Pose {
    let iso = na::Isometry3::from_parts(x.translation, Quat::from_rotation_matrix(&x.rotation));
    iso.into()
}

/// A transform from a parry/rapier pose.
pub fn from_pose(p: &parry3d_f64::math::Pose) -> Iso3 {
    let iso: na::Isometry3<f64> = (*p).into();
    Iso3::from_parts(iso.translation, iso.rotation.to_rotation_matrix())
}

/// Format a vector for people: `[0.1234, -0.5000, ...]` with `prec` decimals.
pub fn fmt_vec(v: &[f64], prec: usize) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.prec$}")).collect();
    format!("[{}]", parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_matches_urdf_convention() {
        // URDF: R = Rz(y) Ry(p) Rx(r)
        let (r, p, y) = (0.3, -0.7, 1.9);
        let expect = Rot3::from_axis_angle(&Vec3::z_axis(), y)
            * Rot3::from_axis_angle(&Vec3::y_axis(), p)
            * Rot3::from_axis_angle(&Vec3::x_axis(), r);
        assert!((rot_from_rpy([r, p, y]).matrix() - expect.matrix()).norm() < 1e-14);
        let back = rpy_from_rot(&expect);
        assert!((back[0] - r).abs() < 1e-12 && (back[1] - p).abs() < 1e-12);
        assert!((back[2] - y).abs() < 1e-12);
    }

    #[test]
    fn pose_round_trip_through_glam() {
        let x = iso_from_xyz_rpy([0.1, -0.2, 0.3], [0.4, 0.5, -0.6]);
        let back = from_pose(&to_pose(&x));
        assert!((back.to_homogeneous() - x.to_homogeneous()).norm() < 1e-12);
        let v = Vec3::new(1.0, 2.0, 3.0);
        assert_eq!(from_glam(to_glam(&v)), v);
    }

    #[test]
    fn wrap_angle_range() {
        use std::f64::consts::PI;
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap_angle(-0.5 - 4.0 * PI) + 0.5).abs() < 1e-12);
    }
}
