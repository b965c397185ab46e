//! The modified (Craig) D-H table of the paper (Table 1) and its forward kinematics.
//!
//! `T(i-1, i) = RotX(alpha[i-1]) TransX(a[i-1]) RotZ(theta[i] + offset[i]) TransZ(d[i])`.
//!
//! This is an independent reference for the URDF: a test checks that the URDF-built model
//! reproduces it, and [`mdh_from_model`] reads the table back out of a model (the
//! closed-form inverse kinematics uses it).
//!
//! Sign reading: Table 1 as extracted lost the signs of its pi/2 entries. We use the reading
//! that `../shared/paper/NOTES.md` measured as landing closest to the paper's Cartesian
//! positions: offsets `theta2 - pi/2`, `theta4 + pi/2`; `alpha = [0, pi/2, 0, 0, -pi/2, -pi/2]`.
//! With it, the paper's joint configurations (entries 1-5 negated) point the tool down.

use crate::error::{Error, Result};
use crate::math::{DOF, Iso3, Joints, Rot3, Vec3};
use crate::robot::model::{LinkJoint, RobotModel};
use nalgebra as na;
use std::f64::consts::FRAC_PI_2;

/// One row of a modified D-H table (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MdhRow {
    /// Twist `alpha[i-1]` about the previous x axis (rad).
    pub alpha: f64,
    /// Length `a[i-1]` along the previous x axis (m).
    pub a: f64,
    /// Joint angle offset (rad), added to `theta[i]`.
    pub offset: f64,
    /// Offset `d[i]` along the new z axis (m).
    pub d: f64,
}

/// The ROCR6 of the paper, Table 1, in metres, with the sign reading above.
pub const ROCR6_MDH: [MdhRow; DOF] = [
    MdhRow {
        alpha: 0.0,
        a: 0.0,
        offset: 0.0,
        d: 0.1223,
    },
    MdhRow {
        alpha: FRAC_PI_2,
        a: 0.0,
        offset: -FRAC_PI_2,
        d: 0.0,
    },
    MdhRow {
        alpha: 0.0,
        a: -0.270,
        offset: 0.0,
        d: 0.0,
    },
    MdhRow {
        alpha: 0.0,
        a: -0.253,
        offset: FRAC_PI_2,
        d: 0.1233,
    },
    MdhRow {
        alpha: -FRAC_PI_2,
        a: 0.0,
        offset: 0.0,
        d: 0.2071,
    },
    MdhRow {
        alpha: -FRAC_PI_2,
        a: 0.0,
        offset: 0.0,
        d: 0.0991,
    },
];

/// `T(i-1, i)` for one row at joint angle `theta`.
pub fn mdh_transform(row: &MdhRow, theta: f64) -> Iso3 {
    let rx = Rot3::from_axis_angle(&Vec3::x_axis(), row.alpha);
    let rz = Rot3::from_axis_angle(&Vec3::z_axis(), theta + row.offset);
    let t = Vec3::new(row.a, 0.0, 0.0) + rx * Vec3::new(0.0, 0.0, row.d);
    Iso3::from_parts(na::Translation3::from(t), rx * rz)
}

/// Poses of the D-H frames 1..6 in frame 0 at configuration `q`.
pub fn mdh_forward(table: &[MdhRow; DOF], q: &Joints) -> [Iso3; DOF] {
    let mut out = [Iso3::identity(); DOF];
    let mut x = Iso3::identity();
    for i in 0..DOF {
        x *= mdh_transform(&table[i], q[i]);
        out[i] = x;
    }
    out
}

/// Read the modified D-H table out of a model whose revolute joints turn about their frame's
/// z axis and whose joint `i` frame hangs directly from joint `i-1`'s link (fixed joints in
/// between are not allowed). Fails with a reason when the model has another shape.
pub fn mdh_from_model(model: &RobotModel) -> Result<[MdhRow; DOF]> {
    let fail =
        |msg: String| Error::file(&model.urdf_path, format!("not a modified D-H chain: {msg}"));
    let mut rows = [ROCR6_MDH[0]; DOF];
    for (i, j) in model.joints.iter().enumerate() {
        let link = &model.links[j.child_link];
        if (j.axis - Vec3::z()).norm() > 1e-12 {
            return Err(fail(format!("joint {} axis is not +z", j.name)));
        }
        let parent = link
            .parent
            .ok_or_else(|| fail("joint on the root".into()))?;
        let parent_ok = if i == 0 {
            model.links[parent].joint == LinkJoint::Root
        } else {
            parent == model.joints[i - 1].child_link
        };
        if !parent_ok {
            return Err(fail(format!(
                "joint {} does not follow the previous joint directly",
                j.name
            )));
        }
        let r = link.x_pj.rotation.matrix();
        let t = link.x_pj.translation.vector;
        // R = RotX(alpha) RotZ(offset): third column is (0, -sin alpha, cos alpha).
        if r[(0, 2)].abs() > 1e-9 {
            return Err(fail(format!(
                "joint {} origin rotation is not RotX * RotZ",
                j.name
            )));
        }
        let alpha = (-r[(1, 2)]).atan2(r[(2, 2)]);
        let rz = Rot3::from_axis_angle(&Vec3::x_axis(), -alpha) * link.x_pj.rotation;
        let offset = rz[(1, 0)].atan2(rz[(0, 0)]);
        let (s, c) = alpha.sin_cos();
        let d = -s * t.y + c * t.z;
        // The translation must be (a, -sin(alpha) d, cos(alpha) d).
        if (t.y + s * d).abs() > 1e-9 || (t.z - c * d).abs() > 1e-9 {
            return Err(fail(format!(
                "joint {} origin translation is not (a, -sin(alpha) d, cos(alpha) d)",
                j.name
            )));
        }
        rows[i] = MdhRow {
            alpha,
            a: t.x,
            offset,
            d,
        };
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_read_back_from_urdf() {
        let m = RobotModel::rocr6().unwrap();
        let rows = mdh_from_model(&m).unwrap();
        for (r, e) in rows.iter().zip(ROCR6_MDH.iter()) {
            assert!((r.alpha - e.alpha).abs() < 1e-12, "{r:?} vs {e:?}");
            assert!((r.a - e.a).abs() < 1e-12 && (r.d - e.d).abs() < 1e-12);
            assert!(
                (crate::math::wrap_angle(r.offset - e.offset)).abs() < 1e-12,
                "{r:?} vs {e:?}"
            );
        }
    }
}
