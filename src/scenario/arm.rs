//! `[arm]` resolved: the settings of the arm's planning model (the points the repulsive field
//! acts on), their links looked up in the robot, in metres.

use super::checks::{Check, MAX_LINK_POINTS};
use super::raw::{ArmPointSpec, ArmSpec};
use super::{ArmPointSetting, ArmSettings};
use crate::error::Result;
use crate::math::Vec3;
use crate::robot::RobotModel;

pub(super) fn resolve_arm(
    ck: &Check,
    spec: Option<&ArmSpec>,
    robot: &RobotModel,
) -> Result<ArmSettings> {
    let Some(spec) = spec else {
        return Ok(ArmSettings::default());
    };
    let thickness = match spec.thickness {
        Some(t) => Some(ck.positive("arm.thickness", t)? * ck.scale),
        None => None,
    };
    // the points of the list `list` at key `name`
    let read = |name: &str, list: &[ArmPointSpec]| -> Result<Vec<ArmPointSetting>> {
        if list.is_empty() {
            return Err(ck.err(name, "must hold at least one point"));
        }
        let mut out = Vec::new();
        for (i, p) in list.iter().enumerate() {
            let key = format!("{name}[{i}]");
            let link = robot.link_index(&p.link).ok_or_else(|| {
                ck.err(&format!("{key}.link"), format!("unknown link {:?}", p.link))
            })?;
            let position = match &p.position {
                Some(v) => ck.point(&format!("{key}.position"), v)?,
                None => Vec3::zeros(),
            };
            let thickness = match p.thickness {
                Some(t) => Some(ck.positive(&format!("{key}.thickness"), t)? * ck.scale),
                None => None,
            };
            out.push(ArmPointSetting {
                link,
                position,
                thickness,
            });
        }
        Ok(out)
    };
    let points = match &spec.points {
        None => None,
        Some(list) => Some(read("arm.points", list)?),
    };
    let extra_points = match &spec.extra_points {
        None => Vec::new(),
        Some(list) => read("arm.extra_points", list)?,
    };
    if let Some(n) = spec.link_points
        && n > MAX_LINK_POINTS
    {
        return Err(ck.err(
            "arm.link_points",
            format!("must be at most {MAX_LINK_POINTS}, got {n}"),
        ));
    }
    Ok(ArmSettings {
        link_points: spec.link_points,
        thickness,
        points,
        extra_points,
    })
}
