//! `apf-arm inspect SCENARIO`: the scenario as resolved.

use super::{Exit, print_json};
use apf_arm::error::Result;
use apf_arm::math::fmt_vec;
use apf_arm::math::{Joints, quat_xyzw, rpy_from_rot};
use apf_arm::planning_model::{ArmPoint, covering_points};
use apf_arm::robot::kinematics::tool_pose;
use apf_arm::run::endpoint_contacts;
use apf_arm::scenario::{Endpoint, EndpointSource, Scenario};
use apf_arm::scene::{ObstacleShape, cover_excess, link_shape_excess};
use clap::Args;
use serde_json::{Value, json};
use std::path::PathBuf;

/// `inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

fn endpoint_json(s: &Scenario, e: &Endpoint) -> Value {
    let x = tool_pose(&s.robot, &e.q);
    let p = x.translation.vector;
    let (source, sols) = match &e.source {
        EndpointSource::Joints => ("joints", Vec::new()),
        EndpointSource::Pose { solutions, .. } => (
            "ik",
            solutions.iter().map(|q| q.as_slice().to_vec()).collect(),
        ),
    };
    json!({
        "joints": e.q.as_slice(),
        "tool_position": [p.x, p.y, p.z],
        "tool_quaternion": quat_xyzw(&x.rotation),
        "source": source,
        "ik_solutions": sols,
    })
}

/// The obstacles of a scenario as JSON (metres).
pub fn obstacles_json(s: &Scenario) -> Vec<Value> {
    s.obstacles
        .iter()
        .map(|o| {
            let geom = match &o.shape {
                ObstacleShape::Ball { center, radius } => {
                    json!({"center": center.as_slice(), "radius": radius})
                }
                ObstacleShape::Cuboid { pose, half_extents } => json!({
                    "center": pose.translation.vector.as_slice(),
                    "size": (half_extents * 2.0).as_slice(),
                    "rpy": rpy_from_rot(&pose.rotation),
                }),
                ObstacleShape::Cylinder {
                    pose,
                    radius,
                    length,
                } => json!({
                    "center": pose.translation.vector.as_slice(),
                    "radius": radius,
                    "length": length,
                    "rpy": rpy_from_rot(&pose.rotation),
                }),
                ObstacleShape::Mesh {
                    mesh, file, pose, ..
                } => json!({
                    "file": file.display().to_string(),
                    "position": pose.translation.vector.as_slice(),
                    "rpy": rpy_from_rot(&pose.rotation),
                    "vertices": mesh.vertices.len(),
                    "triangles": mesh.triangles.len(),
                    "aabb": {"min": mesh.aabb().0.as_slice(), "max": mesh.aabb().1.as_slice()},
                }),
            };
            let list = |l: &[apf_arm::envelope::Sphere]| -> Vec<Value> {
                l.iter()
                    .map(|sp| json!({"center": sp.center.as_slice(), "radius": sp.radius}))
                    .collect()
            };
            json!({
                "name": o.name,
                "shape": o.shape.kind(),
                "geometry": geom,
                "envelope": list(&o.envelope),
                "exact": o.exact,
                "cover": {
                    "count": o.cover.len(),
                    "excess_m": cover_excess(&o.shape, &o.cover),
                    "spheres": list(&o.cover),
                },
            })
        })
        .collect()
}

/// The arm spheres of the spheres model, per link, and the worst excess over the shapes.
fn arm_json(s: &Scenario) -> Value {
    let points = covering_points(&s.collision, s.arm.tolerance, s.arm.margin);
    let spheres: Vec<Value> = points
        .iter()
        .map(|p| {
            json!({
                "link": s.robot.links[p.link].name,
                "shape": p.shape.map(|i| s.collision.shapes[i].name.clone()),
                "center": p.p_l.as_slice(),
                "radius": p.radius,
            })
        })
        .collect();
    json!({
        "model": s.arm.model.as_str(),
        "tolerance_m": s.arm.tolerance,
        "margin_m": s.arm.margin,
        "count": points.len(),
        "excess_m": arm_excess(s, &points),
        "spheres": spheres,
    })
}

/// The worst distance from the arm spheres to the shape each covers (m).
fn arm_excess(s: &Scenario, points: &[ArmPoint]) -> f64 {
    s.collision
        .shapes
        .iter()
        .enumerate()
        .map(|(i, sh)| {
            let (kind, x_ls) = &sh.kind;
            let own: Vec<apf_arm::envelope::Sphere> = points
                .iter()
                .filter(|p| p.shape == Some(i))
                .map(|p| apf_arm::envelope::Sphere {
                    center: x_ls.inverse_transform_point(&p.p_l.into()).coords,
                    radius: p.radius,
                })
                .collect();
            link_shape_excess(kind, &own)
        })
        .fold(0.0, f64::max)
}

/// Run `inspect`.
pub fn run(a: InspectArgs) -> Result<Exit> {
    let s = Scenario::load(&a.scenario)?;
    let contacts = endpoint_contacts(&s)?;
    if a.json {
        let contact = |which: &str| {
            contacts
                .iter()
                .find(|(w, _)| *w == which)
                .map(|(_, c)| serde_json::to_value(c).unwrap_or_default())
        };
        print_json(&json!({
            "name": s.name,
            "description": s.description,
            "file": s.file.display().to_string(),
            "hash": s.hash,
            "units_in_file": s.units.name(),
            "units": "m, rad",
            "robot": {
                "name": s.robot.name,
                "urdf": s.robot.urdf_path.display().to_string(),
                "tool": s.robot.links[s.robot.tool_link].name,
                "ik": ik_kind(&s),
                "srdf": s.srdf.as_ref().map(|p| p.display().to_string()),
                "self_pairs": s.collision.self_pairs.len(),
            },
            "start": endpoint_json(&s, &s.start),
            "goal": endpoint_json(&s, &s.goal),
            "start_contact": contact("start"),
            "goal_contact": contact("goal"),
            "arm": arm_json(&s),
            "obstacles": obstacles_json(&s),
            "planners": s.planners.keys().collect::<Vec<_>>(),
            "configurations": s.configs.iter().map(|(n, c)| json!({
                "name": n,
                "algorithm": c.algorithm,
                "model": c.model.unwrap_or(s.arm.model).as_str(),
            })).collect::<Vec<_>>(),
        }))?;
        return Ok(Exit::Ok);
    }
    println!(
        "scenario {} ({}), sha256 {}",
        s.name,
        s.file.display(),
        &s.hash[..12]
    );
    if !s.description.is_empty() {
        println!("  {}", s.description);
    }
    println!(
        "robot {} from {}, tool frame {}, IK {}",
        s.robot.name,
        s.robot.urdf_path.display(),
        s.robot.links[s.robot.tool_link].name,
        ik_kind(&s)
    );
    println!(
        "  {} self pairs of link shapes checked ({})",
        s.collision.self_pairs.len(),
        s.srdf.as_ref().map_or(
            "sampled: non-adjacent pairs not in contact in 95 % of 500 seeded configurations"
                .to_string(),
            |p| format!("every pair but the SRDF's disabled ones, {}", p.display())
        )
    );
    println!(
        "all lengths in metres, angles in radians (the file is in {})",
        s.units.name()
    );
    for (label, e) in [("start", &s.start), ("goal", &s.goal)] {
        let p = tool_pose(&s.robot, &e.q).translation.vector;
        let how = match &e.source {
            EndpointSource::Joints => "given as joints".to_string(),
            EndpointSource::Pose { solutions, .. } => format!(
                "IK: nearest of {} solutions within the limits",
                solutions.len()
            ),
        };
        println!(
            "{label:<6} q = {}  tool at {}  ({how})",
            fmt_vec(Joints::as_slice(&e.q), 4),
            fmt_vec(p.as_slice(), 4)
        );
    }
    for (which, c) in &contacts {
        println!(
            "{which:<6} IN COLLISION in the true geometry: {} touches {} ({:.1} mm deep)",
            c.link,
            c.obstacle,
            c.depth_m * 1e3
        );
    }
    let points = covering_points(&s.collision, s.arm.tolerance, s.arm.margin);
    println!(
        "planning model {} (the scenario's; a [planners.<name>] may choose another)",
        s.arm.model.as_str()
    );
    println!(
        "  arm: {} spheres covering the links within {:.1} mm (worst excess {:.1} mm){}",
        points.len(),
        s.arm.tolerance * 1e3,
        arm_excess(&s, &points) * 1e3,
        if s.arm.margin > 0.0 {
            format!(", grown by {:.1} mm", s.arm.margin * 1e3)
        } else {
            String::new()
        }
    );
    for (n, c) in &s.configs {
        println!(
            "  configuration {n}: {} in the {} model",
            c.algorithm,
            c.model.unwrap_or(s.arm.model).as_str()
        );
    }
    println!("{} obstacle(s):", s.obstacles.len());
    for o in &s.obstacles {
        let desc = match &o.shape {
            ObstacleShape::Ball { center, radius } => {
                format!("ball at {} r {radius:.4}", fmt_vec(center.as_slice(), 4))
            }
            ObstacleShape::Cuboid { pose, half_extents } => format!(
                "cuboid at {} size {}",
                fmt_vec(pose.translation.vector.as_slice(), 4),
                fmt_vec((half_extents * 2.0).as_slice(), 4)
            ),
            ObstacleShape::Cylinder {
                pose,
                radius,
                length,
            } => format!(
                "cylinder at {} r {radius:.4} length {length:.4}",
                fmt_vec(pose.translation.vector.as_slice(), 4)
            ),
            ObstacleShape::Mesh { mesh, file, .. } => {
                format!(
                    "mesh {} ({} triangles)",
                    file.display(),
                    mesh.triangles.len()
                )
            }
        };
        println!("  {:<12} {desc}", o.name);
        if o.exact {
            println!(
                "  {:<12}   envelope = \"exact\": the APFs repel from the true shape itself",
                ""
            );
        }
        println!(
            "  {:<12}   spheres model: {} covering spheres, worst excess {:.1} mm",
            "",
            o.cover.len(),
            cover_excess(&o.shape, &o.cover) * 1e3
        );
        for sp in &o.envelope {
            println!(
                "  {:<12}   paper model: envelope sphere at {} r {:.4}",
                "",
                fmt_vec(sp.center.as_slice(), 4),
                sp.radius
            );
        }
    }
    Ok(Exit::Ok)
}

/// "closed form" or "numerical": the scenario's IK solver.
fn ik_kind(s: &Scenario) -> &'static str {
    match apf_arm::robot::ik::IkSolver::new(&s.robot) {
        Ok(ik) if !ik.is_numerical() => "closed form",
        _ => "numerical",
    }
}
