//! `[start]` and `[goal]` resolved: joint angles within the limits, or a tool pose solved by
//! the robot's closed-form IK.

use super::checks::Check;
use super::raw::{EndpointSpec, OrientationName};
use super::{Endpoint, EndpointSource};
use crate::error::Result;
use crate::math::Iso3;
use crate::robot::RobotModel;
use crate::robot::ik::{IkSolver, down_rotation};

pub(super) fn resolve_endpoint(
    ck: &Check,
    key: &str,
    spec: &EndpointSpec,
    robot: &RobotModel,
    ik: Option<&IkSolver>,
) -> Result<Endpoint> {
    let k = |f: &str| format!("{key}.{f}");
    match (&spec.joints, &spec.position) {
        (Some(_), Some(_)) => Err(ck.err(key, "give either joints or position, not both")),
        (None, None) => Err(ck.err(
            key,
            "missing: give joints = [6 angles] or position = [x, y, z] with orientation",
        )),
        (Some(j), None) => {
            ck.forbid(&k("orientation"), spec.orientation.is_some(), "with joints")?;
            ck.forbid(&k("rpy"), spec.rpy.is_some(), "with joints")?;
            ck.forbid(&k("yaw"), spec.yaw.is_some(), "with joints")?;
            ck.forbid(
                &k("ik_reference"),
                spec.ik_reference.is_some(),
                "with joints",
            )?;
            let q = ck.joints(&k("joints"), j)?;
            for (i, jt) in robot.joints.iter().enumerate() {
                if q[i] < jt.lower || q[i] > jt.upper {
                    return Err(ck.err(
                        &format!("{key}.joints[{i}]"),
                        format!(
                            "{} = {:.4} rad is outside the limits [{:.4}, {:.4}] of {}",
                            jt.name, q[i], jt.lower, jt.upper, jt.name
                        ),
                    ));
                }
            }
            Ok(Endpoint {
                q,
                source: EndpointSource::Joints,
            })
        }
        (None, Some(p)) => {
            let p = ck.point(&k("position"), p)?;
            let rot = match (spec.orientation, &spec.rpy) {
                (Some(_), Some(_)) => {
                    return Err(ck.err(key, "give either orientation or rpy, not both"));
                }
                (None, None) => {
                    return Err(ck.err(
                        &k("orientation"),
                        "missing: give orientation = \"down\" or rpy = [r, p, y]",
                    ));
                }
                (Some(OrientationName::Down), None) => {
                    let yaw = ck.finite(&k("yaw"), spec.yaw.unwrap_or(0.0))?;
                    down_rotation(yaw)
                }
                (None, Some(r)) => {
                    ck.forbid(
                        &k("yaw"),
                        spec.yaw.is_some(),
                        "with rpy (put the yaw in rpy)",
                    )?;
                    ck.rpy(&k("rpy"), Some(r))?
                }
            };
            let reference = match &spec.ik_reference {
                Some(r) => Some(ck.joints(&k("ik_reference"), r)?),
                None => None,
            };
            let ik = ik.ok_or_else(|| {
                ck.err(
                    &k("position"),
                    "this robot has no closed-form IK: give joints instead",
                )
            })?;
            let x_wt = Iso3::from_parts(nalgebra::Translation3::from(p), rot);
            let res = ik.solve(&x_wt, reference.as_ref());
            match (res.picked, res.failure) {
                (Some(q), _) => Ok(Endpoint {
                    q,
                    source: EndpointSource::Pose {
                        x_wt,
                        solutions: res.solutions,
                    },
                }),
                (None, f) => Err(ck.err(
                    &k("position"),
                    format!(
                        "pose [{:.4}, {:.4}, {:.4}] m: {}",
                        p.x,
                        p.y,
                        p.z,
                        f.map_or_else(|| "unreachable".to_string(), |f| f.to_string())
                    ),
                )),
            }
        }
    }
}
