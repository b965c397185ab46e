//! The checks of a file's values (finite, in range, of the right length, present or absent),
//! each refusal naming the file and the key, and the limits on the file's numbers and counts.

use crate::error::{Error, Result};
use crate::math::{DOF, Joints, Vec3, rot_from_rpy};
use std::path::Path;

/// The largest magnitude a number in a scenario file may have (in the file's units): far
/// beyond any robot cell (1000 km in metres, 1 km in millimetres), and small enough that
/// squares and differences of such numbers stay finite.
pub const MAX_MAGNITUDE: f64 = 1e6;

/// The most spheres `envelope.count` may ask for.
pub const MAX_ENVELOPE_COUNT: usize = 1000;

/// The most extra points per segment `arm.link_points` may ask for.
pub const MAX_LINK_POINTS: usize = 100;

/// The most covering spheres the obstacles of a scenario may have in all (the spheres model
/// holds them; 6 boxes of 78,000 spheres each ran out of 4 GB).
pub const MAX_SCENE_SPHERES: usize = 200_000;

/// The most covering spheres the arm may have in all: the spheres model pairs them for the
/// self-collision terms, so its memory grows as their square (26,000 spheres asked for 4 GB).
pub const MAX_ARM_SPHERES: usize = 10_000;

/// A checker for values read from one file.
pub(super) struct Check<'a> {
    pub(super) file: &'a Path,
    pub(super) scale: f64,
}

impl Check<'_> {
    pub(super) fn err(&self, key: &str, msg: impl Into<String>) -> Error {
        Error::input(self.file, key, msg)
    }

    pub(super) fn finite(&self, key: &str, v: f64) -> Result<f64> {
        if !v.is_finite() {
            Err(self.err(key, format!("must be a finite number, got {v}")))
        } else if v.abs() > MAX_MAGNITUDE {
            Err(self.err(
                key,
                format!("{v:e} is too large (the magnitude may be at most {MAX_MAGNITUDE:e})"),
            ))
        } else {
            Ok(v)
        }
    }

    pub(super) fn positive(&self, key: &str, v: f64) -> Result<f64> {
        let v = self.finite(key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be > 0, got {v}")))
        }
    }

    pub(super) fn non_negative(&self, key: &str, v: f64) -> Result<f64> {
        let v = self.finite(key, v)?;
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be >= 0, got {v}")))
        }
    }

    pub(super) fn array<const N: usize>(
        &self,
        key: &str,
        v: &[f64],
        what: &str,
    ) -> Result<[f64; N]> {
        if v.len() != N {
            return Err(self.err(
                key,
                format!("expected {N} numbers ({what}), got {}", v.len()),
            ));
        }
        let mut out = [0.0; N];
        for (i, x) in v.iter().enumerate() {
            out[i] = self.finite(&format!("{key}[{i}]"), *x)?;
        }
        Ok(out)
    }

    /// A length vector in file units -> metres.
    pub(super) fn point(&self, key: &str, v: &[f64]) -> Result<Vec3> {
        Ok(Vec3::from(self.array::<3>(key, v, "x, y, z")?) * self.scale)
    }

    pub(super) fn joints(&self, key: &str, v: &[f64]) -> Result<Joints> {
        Ok(Joints::from(self.array::<DOF>(
            key,
            v,
            "one angle per joint, rad",
        )?))
    }

    pub(super) fn rpy(&self, key: &str, v: Option<&Vec<f64>>) -> Result<crate::math::Rot3> {
        match v {
            None => Ok(crate::math::Rot3::identity()),
            Some(v) => Ok(rot_from_rpy(self.array::<3>(
                key,
                v,
                "roll, pitch, yaw, rad",
            )?)),
        }
    }

    pub(super) fn forbid(&self, key: &str, present: bool, why: &str) -> Result<()> {
        if present {
            Err(self.err(key, format!("not allowed {why}")))
        } else {
            Ok(())
        }
    }

    pub(super) fn require<'v, T>(&self, key: &str, v: Option<&'v T>, why: &str) -> Result<&'v T> {
        v.ok_or_else(|| self.err(key, format!("missing ({why})")))
    }
}
