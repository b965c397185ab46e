//! `[arm]` resolved: the settings of the arm's planning model (the points the repulsive field
//! acts on), their links looked up in the robot, in metres.

use super::checks::{Check, MAX_ARM_SPHERES, MAX_LINK_POINTS};
use super::raw::{ArmPointSpec, ArmSpec};
use super::{ArmPointSetting, ArmSettings, DEFAULT_TOLERANCE};
use crate::error::Result;
use crate::math::Vec3;
use crate::planning_model::ModelKind;
use crate::robot::RobotModel;

/// `Err` naming `arm.tolerance` when the spheres model's covering of the arm within
/// `tolerance` (m) would be too much work: a shape's covering over its budget
/// ([`crate::scene::link_covering_within_budget`], checked before it is built), or more than
/// [`MAX_ARM_SPHERES`] in all. The links the covering holds are the ones
/// [`crate::planning_model::covering_points`] covers (not the fixed base). Checked whatever
/// the scenario's model, since a `[planners.<name>]` may choose the spheres model; the
/// coverings are cached (per size and tolerance, per mesh), so the model reuses them.
fn check_arm_covering(ck: &Check, robot: &RobotModel, tolerance: f64) -> Result<()> {
    let mut total = 0;
    for l in robot.links.iter().filter(|l| l.num_ancestor_joints > 0) {
        for c in &l.collision {
            let at = |e: String| {
                ck.err(
                    "arm.tolerance",
                    format!(
                        "{}/{}: {e} (default {} mm)",
                        l.name,
                        c.name,
                        DEFAULT_TOLERANCE * 1e3
                    ),
                )
            };
            crate::scene::link_covering_within_budget(&c.kind, tolerance).map_err(at)?;
            total += crate::scene::cover_link_shape(&c.kind, tolerance).len();
            if total > MAX_ARM_SPHERES {
                return Err(at(format!(
                    "the arm's covering within {} mm holds more than {MAX_ARM_SPHERES} spheres \
                     up to this shape (their self-collision pairs grow as the square): raise \
                     the tolerance",
                    tolerance * 1e3
                )));
            }
        }
    }
    Ok(())
}

pub(super) fn resolve_arm(
    ck: &Check,
    spec: Option<&ArmSpec>,
    robot: &RobotModel,
) -> Result<ArmSettings> {
    let Some(spec) = spec else {
        check_arm_covering(ck, robot, DEFAULT_TOLERANCE)?;
        return Ok(ArmSettings::default());
    };
    let model = spec.model.unwrap_or(ModelKind::Spheres);
    // keys of one model only
    let only = |key: &str, present: bool, m: ModelKind| -> Result<()> {
        if present && model != m {
            return Err(ck.err(
                &format!("arm.{key}"),
                format!(
                    "only with model = \"{}\" (this file's arm model is \"{}\")",
                    m.as_str(),
                    model.as_str()
                ),
            ));
        }
        Ok(())
    };
    only("tolerance", spec.tolerance.is_some(), ModelKind::Spheres)?;
    only("margin", spec.margin.is_some(), ModelKind::Spheres)?;
    only("link_points", spec.link_points.is_some(), ModelKind::Paper)?;
    only("thickness", spec.thickness.is_some(), ModelKind::Paper)?;
    only("points", spec.points.is_some(), ModelKind::Paper)?;
    let tolerance = match spec.tolerance {
        Some(t) => ck.positive("arm.tolerance", t)? * ck.scale,
        None => DEFAULT_TOLERANCE,
    };
    check_arm_covering(ck, robot, tolerance)?;
    let margin = match spec.margin {
        Some(m) => ck.non_negative("arm.margin", m)? * ck.scale,
        None => 0.0,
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
        model,
        tolerance,
        margin,
        link_points: spec.link_points,
        thickness,
        points,
        extra_points,
    })
}
