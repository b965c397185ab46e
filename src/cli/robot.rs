//! `apf-arm robot fk` and `apf-arm robot ik`.

use super::{Exit, fixed_arg, joints_arg, print_json, usage};
use apf_arm::error::Result;
use apf_arm::math::fmt_vec;
use apf_arm::math::{Iso3, Joints, quat_xyzw, rot_from_rpy};
use apf_arm::robot::ik::{IkSolver, down_rotation};
use apf_arm::robot::kinematics::forward_kinematics;
use apf_arm::robot::{KinematicsData, RobotModel, urdf};
use clap::{Args, Subcommand};
use serde_json::json;
use std::path::PathBuf;

/// Kinematics commands.
#[derive(Debug, Subcommand)]
pub enum RobotCommand {
    /// Forward kinematics: every link frame and the tool at a configuration.
    Fk(FkArgs),
    /// Inverse kinematics: every solution for a tool pose within the joint limits.
    Ik(IkArgs),
}

/// `robot fk`.
#[derive(Debug, Args)]
pub struct FkArgs {
    /// Joint angles, rad, comma-separated: a,b,c,d,e,f.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    pub joints: Vec<f64>,
    /// URDF of the robot (default: the ROCR6 shipped in assets/rocr6.urdf).
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// `robot ik`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("orientation").required(true).args(["down", "rpy"])))]
pub struct IkArgs {
    /// Tool position in the world, metres: x,y,z.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    pub position: Vec<f64>,
    /// Tool pointing down (tool z along world -z), tool x at --yaw about world z.
    #[arg(long)]
    pub down: bool,
    /// With --down: yaw of the tool x axis about world z, rad [default: 0].
    #[arg(long, allow_hyphen_values = true, conflicts_with = "rpy")]
    pub yaw: Option<f64>,
    /// Tool orientation as URDF roll,pitch,yaw (fixed axes X, Y, Z), rad.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub rpy: Option<Vec<f64>>,
    /// Pick the solution nearest to this configuration, rad (default: all zero).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub reference: Option<Vec<f64>>,
    /// URDF of the robot (default: the ROCR6).
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Run a `robot` subcommand.
pub fn run(cmd: RobotCommand) -> Result<Exit> {
    match cmd {
        RobotCommand::Fk(a) => fk(a),
        RobotCommand::Ik(a) => ik(a),
    }
}

fn load_model(path: &Option<PathBuf>) -> Result<RobotModel> {
    match path {
        Some(p) => urdf::load(p),
        None => RobotModel::rocr6(),
    }
}

/// `{"name", "position", "quaternion"}` of a frame.
pub fn frame_json(name: &str, x: &Iso3) -> serde_json::Value {
    let p = x.translation.vector;
    json!({"name": name, "position": [p.x, p.y, p.z], "quaternion": quat_xyzw(&x.rotation)})
}

fn fk(a: FkArgs) -> Result<Exit> {
    let q = joints_arg("--joints", &a.joints)?;
    let model = load_model(&a.urdf)?;
    let mut data = KinematicsData::new(&model);
    forward_kinematics(&model, &mut data, &q);
    if !model.within_limits(&q, 0.0) {
        eprintln!("warning: --joints lies outside the joint limits");
    }
    if a.json {
        let links: Vec<_> = model
            .links
            .iter()
            .zip(&data.x_wl)
            .map(|(l, x)| frame_json(&l.name, x))
            .collect();
        let tool = &model.links[model.tool_link];
        print_json(&json!({
            "joints": q.as_slice(),
            "links": links,
            "tool": frame_json(&tool.name, &data.x_wl[model.tool_link]),
        }))?;
    } else {
        println!("joints (rad): {}", fmt_vec(q.as_slice(), 4));
        println!(
            "{:<12} {:>28}   {:>36}",
            "link", "position (m)", "quaternion (x, y, z, w)"
        );
        for (l, x) in model.links.iter().zip(&data.x_wl) {
            let p = x.translation.vector;
            println!(
                "{:<12} {:>28}   {:>36}",
                l.name,
                fmt_vec(p.as_slice(), 4),
                fmt_vec(&quat_xyzw(&x.rotation), 4)
            );
        }
    }
    Ok(Exit::Ok)
}

fn ik(a: IkArgs) -> Result<Exit> {
    let p: [f64; 3] = fixed_arg("--position", &a.position, "x, y, z in metres")?;
    let rot = match &a.rpy {
        Some(r) => rot_from_rpy(fixed_arg("--rpy", r, "roll, pitch, yaw in rad")?),
        None => {
            let yaw = a.yaw.unwrap_or(0.0);
            if !yaw.is_finite() {
                return Err(usage("--yaw: not a finite number"));
            }
            down_rotation(yaw)
        }
    };
    let reference = a
        .reference
        .as_deref()
        .map(|r| joints_arg("--reference", r))
        .transpose()?;
    let model = load_model(&a.urdf)?;
    let solver = IkSolver::new(&model)?;
    let target = Iso3::from_parts(nalgebra::Translation3::new(p[0], p[1], p[2]), rot);
    let res = solver.solve(&target, reference.as_ref());
    let reason = res.failure.as_ref().map(|f| f.to_string());
    if a.json {
        let sols: Vec<&[f64]> = res.solutions.iter().map(Joints::as_slice).collect();
        print_json(&json!({
            "solutions": sols,
            "picked": res.picked.as_ref().map(Joints::as_slice),
            "reason": reason,
        }))?;
    } else {
        println!("tool position (m): {}", fmt_vec(&p, 4));
        println!(
            "{} solution(s) within the joint limits:",
            res.solutions.len()
        );
        for s in &res.solutions {
            let mark = if Some(s) == res.picked.as_ref() {
                "  <- picked (nearest to the reference)"
            } else {
                ""
            };
            println!("  {}{mark}", fmt_vec(s.as_slice(), 4));
        }
        if let Some(r) = &reason {
            println!("{r}");
        }
    }
    Ok(if res.picked.is_some() {
        Exit::Ok
    } else {
        Exit::Failed
    })
}
