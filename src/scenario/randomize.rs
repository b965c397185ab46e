//! `[randomize]` resolved: the conveyor, the ranges and jitters of a Monte-Carlo study in SI,
//! and its place goals, each checked reachable with the tool pointing down. Drawing the
//! trials from it is [`super::sample`]'s.

use super::Randomization;
use super::checks::Check;
use super::raw::{RandomizeSpec, ScenarioFile};
use crate::error::Result;
use crate::math::{Iso3, Joints, Vec3};
use crate::robot::ik::{IkSolver, down_rotation};

pub(super) fn resolve_randomize(
    ck: &Check,
    r: &RandomizeSpec,
    raw: &ScenarioFile,
    start_ref: Option<Joints>,
    ik: Option<&IkSolver>,
) -> Result<Randomization> {
    let k = |f: &str| format!("randomize.{f}");
    if ik.is_none() {
        return Err(ck.err(
            "randomize",
            "this robot has no closed-form IK: picks cannot be solved",
        ));
    }
    let from = ck.point(&k("conveyor.from"), &r.conveyor.from)?;
    let to = ck.point(&k("conveyor.to"), &r.conveyor.to)?;
    let width = match r.conveyor.width {
        Some(w) => ck.non_negative(&k("conveyor.width"), w)? * ck.scale,
        None => 0.0,
    };
    if width > 0.0 && Vec3::new(to.x - from.x, to.y - from.y, 0.0).norm() < 1e-9 {
        return Err(ck.err(
            &k("conveyor"),
            "a conveyor with a width needs a horizontal direction (from and to differ in x or y)",
        ));
    }
    let range =
        |key: &str, v: &Option<Vec<f64>>, scale: f64, default: [f64; 2]| -> Result<[f64; 2]> {
            match v {
                None => Ok(default),
                Some(v) => {
                    let a = ck.array::<2>(&k(key), v, "min, max")?;
                    if a[0] > a[1] {
                        return Err(ck.err(&k(key), format!("min ({}) above max ({})", a[0], a[1])));
                    }
                    Ok([a[0] * scale, a[1] * scale])
                }
            }
        };
    let start_yaw = raw.start.yaw.unwrap_or(0.0);
    let height = range("height", &r.height, ck.scale, [0.0, 0.0])?;
    let yaw = range("yaw", &r.yaw, 1.0, [start_yaw, start_yaw])?;
    if r.along_sigma.is_some() && r.along.unwrap_or_default() != super::raw::AlongName::Normal {
        return Err(ck.err(
            &k("along_sigma"),
            "only with along = \"normal\" (the pick is uniform along the conveyor)",
        ));
    }
    let along_sigma = match r.along_sigma {
        Some(s) => ck.positive(&k("along_sigma"), s)?,
        None => 0.25,
    };
    let ik_reference = match &r.ik_reference {
        Some(v) => Some(ck.joints(&k("ik_reference"), v)?),
        None => start_ref,
    };
    let obstacle_jitter = match &r.obstacle_jitter {
        Some(v) => {
            let a = ck.array::<3>(&k("obstacle_jitter"), v, "dx, dy, dz")?;
            for (i, x) in a.iter().enumerate() {
                ck.non_negative(&format!("{}[{i}]", k("obstacle_jitter")), *x)?;
            }
            Vec3::from(a) * ck.scale
        }
        None => Vec3::zeros(),
    };
    let obstacle_yaw_jitter = match r.obstacle_yaw_jitter {
        Some(y) => ck.non_negative(&k("obstacle_yaw_jitter"), y)?,
        None => 0.0,
    };
    let goal_ref = match &raw.goal.ik_reference {
        Some(v) => Some(ck.joints("goal.ik_reference", v)?),
        None => None,
    };
    let mut goals = Vec::new();
    for (i, g) in r.goals.iter().flatten().enumerate() {
        let gk = format!("randomize.goals[{i}]");
        let p = ck.point(&format!("{gk}.position"), &g.position)?;
        let yaw = ck.finite(&format!("{gk}.yaw"), g.yaw.or(raw.goal.yaw).unwrap_or(0.0))?;
        let reference = match &g.ik_reference {
            Some(v) => Some(ck.joints(&format!("{gk}.ik_reference"), v)?),
            None => goal_ref,
        };
        let x = Iso3::from_parts(nalgebra::Translation3::from(p), down_rotation(yaw));
        if let Some(ik) = ik
            && ik.solve(&x, reference.as_ref()).picked.is_none()
        {
            return Err(ck.err(
                &format!("{gk}.position"),
                "unreachable with the tool pointing down",
            ));
        }
        goals.push((x, reference));
    }
    Ok(Randomization {
        from,
        to,
        width,
        along: r.along.unwrap_or_default(),
        along_sigma,
        height,
        yaw,
        ik_reference,
        obstacle_jitter,
        obstacle_yaw_jitter,
        goals,
    })
}
