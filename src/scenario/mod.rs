//! Scenario files: TOML written by people, checked loudly, resolved into SI.
//!
//! ```toml
//! name = "sphere"
//! description = "Chen et al. 2023, Table 2"
//! units = "mm"                  # lengths in this file: "m" (default) or "mm"; angles: radians
//! # robot = "../assets/rocr6.urdf"  # default: the ROCR6 shipped with the crate
//!
//! [start]
//! position = [590, -131, 112]   # tool (flange) position in the world
//! orientation = "down"          # tool z axis along world -z ...
//! yaw = 0.0                     # ... and its x axis at this angle about world z (rad)
//! # rpy = [r, p, y]             # or a full URDF roll-pitch-yaw (rad) instead of orientation
//! ik_reference = [0, 0, 0, 0, 0, 0]  # the IK solution nearest to this is used
//!
//! [goal]
//! joints = [1.2, -1.0, -0.6, -0.1, -1.6, 0.4]   # or a configuration directly (rad)
//!
//! [[obstacles]]
//! name = "sphere"
//! shape = "ball"                # "ball" | "cuboid" | "cylinder" | "mesh"
//! center = [250, -300, 112]
//! radius = 75
//! # envelope = { spheres = [{ center = [..], radius = .. }] }   # explicit spheres
//! # envelope = { count = 5, overlap = 0.25, margin = 5 }  # series (cuboid, cylinder), margin
//!
//! [planner.improved-apf]        # parameters per planner, always SI (m, rad), all optional
//! ```
//!
//! Relative paths (`robot`, mesh `file`) are resolved against the scenario file's directory.
//! Every error names the file, the key path (`obstacles[1].radius`) and what is wrong; TOML
//! syntax and type errors carry the line and column.
//!
//! The file as written is [`ScenarioFile`], every key documented in `raw.rs`; the checks of its
//! values are in `checks.rs`, and its resolution into SI, table by table, in `endpoints.rs`,
//! `obstacles.rs`, `arm.rs` and `randomize.rs`. The result is a [`Scenario`].

mod arm;
mod checks;
mod configs;
mod endpoints;
mod obstacles;
mod randomize;
mod raw;
pub mod sample;

pub use checks::{
    MAX_ARM_SPHERES, MAX_ENVELOPE_COUNT, MAX_LINK_POINTS, MAX_MAGNITUDE, MAX_SCENE_SPHERES,
};
pub use raw::{
    AlongName, ArmPointSpec, ArmSpec, ConveyorSpec, EndpointSpec, EnvelopeSpec, GoalSpec,
    ObstacleSpec, OrientationName, RandomizeSpec, ScaleSpec, ScenarioFile, ShapeName, SphereSpec,
    Units, parse_toml,
};

use arm::resolve_arm;
use checks::Check;
use configs::resolve_configs;
use endpoints::resolve_endpoint;
use obstacles::{check_clear_of_base, resolve_obstacle};
use randomize::resolve_randomize;

use crate::envelope::Sphere;
use crate::error::{Error, Result};
use crate::math::{Iso3, Joints, Vec3};
use crate::planning_model::ModelKind;
use crate::robot::ik::IkSolver;
use crate::robot::{RobotModel, urdf};
use crate::scene::Obstacle;
use crate::sim::check::RobotCollisionModel;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// `[randomize]` resolved, in SI.
#[derive(Debug, Clone, PartialEq)]
pub struct Randomization {
    /// Conveyor line start (m).
    pub from: Vec3,
    /// Conveyor line end (m).
    pub to: Vec3,
    /// Full width (m).
    pub width: f64,
    /// Distribution along the line.
    pub along: AlongName,
    /// Normal: sigma as a fraction of the length.
    pub along_sigma: f64,
    /// Height range above the line (m).
    pub height: [f64; 2],
    /// Yaw range (rad).
    pub yaw: [f64; 2],
    /// IK reference for picks.
    pub ik_reference: Option<Joints>,
    /// Obstacle position jitter half-ranges (m).
    pub obstacle_jitter: Vec3,
    /// Obstacle yaw jitter half-range (rad).
    pub obstacle_yaw_jitter: f64,
    /// Place goals: tool poses and IK references.
    pub goals: Vec<(Iso3, Option<Joints>)>,
}

/// How an endpoint was given.
#[derive(Debug, Clone, PartialEq)]
pub enum EndpointSource {
    /// As joint angles.
    Joints,
    /// As a tool pose, solved by IK: every solution within the limits, the picked one is `q`.
    Pose {
        /// The requested tool pose.
        x_wt: Iso3,
        /// All IK solutions within the limits.
        solutions: Vec<Joints>,
    },
}

/// A resolved start or goal.
#[derive(Debug, Clone, PartialEq)]
pub struct Endpoint {
    /// The configuration (rad).
    pub q: Joints,
    /// How it was given.
    pub source: EndpointSource,
}

/// A point of the arm given in the scenario (`[arm] points` or `extra_points`), in SI; the
/// planning model turns it into a [`crate::planning_model::ArmPoint`].
#[derive(Debug, Clone, PartialEq)]
pub struct ArmPointSetting {
    /// Link index in the model.
    pub link: usize,
    /// Position in the link frame (m).
    pub position: Vec3,
    /// Thickness r2 (m); None: from the link geometry.
    pub thickness: Option<f64>,
}

/// The arm's planning-model settings, in SI.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSettings {
    /// Which planning model (the scenario's default; a planner configuration may choose
    /// another).
    pub model: ModelKind,
    /// Spheres model: how far the arm spheres may stick out beyond the link shapes (m).
    pub tolerance: f64,
    /// Spheres model: added to every arm sphere's radius (m).
    pub margin: f64,
    /// Extra points per segment.
    pub link_points: Option<usize>,
    /// Thickness for every point (m).
    pub thickness: Option<f64>,
    /// Explicit points.
    pub points: Option<Vec<ArmPointSetting>>,
    /// Points added to the others.
    pub extra_points: Vec<ArmPointSetting>,
}

/// A named planner configuration, `[planners.<name>]`: a built-in algorithm, its parameters
/// (on top of the algorithm's defaults; `[planner.<algorithm>]` is not inherited) and the
/// planning model it plans in.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerConfig {
    /// The built-in planner (`algorithm = "improved-apf"`).
    pub algorithm: String,
    /// Its planning model (`model = "paper" | "spheres"`); `None`: the scenario's.
    pub model: Option<ModelKind>,
    /// The algorithm's parameters (checked by its parameter parser).
    pub table: toml::Table,
}

/// Default [`ArmSettings::tolerance`] and of the obstacles' covering envelopes (m).
pub const DEFAULT_TOLERANCE: f64 = 0.01;

impl Default for ArmSettings {
    fn default() -> Self {
        ArmSettings {
            model: ModelKind::Spheres,
            tolerance: DEFAULT_TOLERANCE,
            margin: 0.0,
            link_points: None,
            thickness: None,
            points: None,
            extra_points: Vec::new(),
        }
    }
}

/// A checked scenario in SI units.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// Description.
    pub description: String,
    /// The file it came from.
    pub file: PathBuf,
    /// The file's text.
    pub text: String,
    /// SHA-256 of the file's text, hex.
    pub hash: String,
    /// The unit the file was written in.
    pub units: Units,
    /// The robot.
    /// The SRDF the self pairs came from, if any (resolved path).
    pub srdf: Option<PathBuf>,
    pub robot: Arc<RobotModel>,
    /// The robot's collision shapes and self pairs, as the exact checker and the spheres
    /// model use them (built once per scenario).
    pub collision: Arc<RobotCollisionModel>,
    /// Start.
    pub start: Endpoint,
    /// Goal.
    pub goal: Endpoint,
    /// Obstacles with their envelopes.
    pub obstacles: Vec<Obstacle>,
    /// The arm's planning-model settings.
    pub arm: ArmSettings,
    /// Raw planner tables (checked by each planner's parameter parser).
    pub planners: BTreeMap<String, toml::Table>,
    /// Named planner configurations (`[planners.<name>]`).
    pub configs: BTreeMap<String, PlannerConfig>,
    /// Randomization for studies, if the file has `[randomize]`.
    pub randomize: Option<Randomization>,
    /// The start's IK reference and yaw, if it was given as a pose (defaults for `[randomize]`).
    pub start_ik_reference: Option<Joints>,
    /// Raw `[execution]` table (checked by the execution settings' parser).
    pub execution: Option<toml::Table>,
}

impl Scenario {
    /// Read and check a scenario file, its planner and execution tables included
    /// ([`Scenario::check_tables`]).
    pub fn load(path: &Path) -> Result<Scenario> {
        let text = crate::input::read_to_string(path, crate::input::InputKind::Text)
            .map_err(|e| Error::file(path, format!("cannot read scenario: {e}")))?;
        let s = Scenario::from_str(&text, path)?;
        s.check_tables()?;
        Ok(s)
    }

    /// Check a scenario given as text; `path` names it in errors and anchors relative paths.
    pub fn from_str(text: &str, path: &Path) -> Result<Scenario> {
        let raw: ScenarioFile = parse_toml(text, path)?;
        let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let ck = Check {
            file: path,
            scale: raw.units.scale(),
        };
        if raw.name.trim().is_empty() {
            return Err(ck.err("name", "must not be empty"));
        }
        let mut robot = match &raw.robot {
            None => RobotModel::rocr6()?,
            Some(p) => {
                let p = base_dir.join(p);
                if !p.exists() {
                    return Err(ck.err("robot", format!("URDF file {} not found", p.display())));
                }
                if p.is_dir() {
                    return Err(ck.err(
                        "robot",
                        format!("{} is a directory, expected a URDF file", p.display()),
                    ));
                }
                let packages: Vec<PathBuf> =
                    raw.packages.iter().map(|d| base_dir.join(d)).collect();
                if let Some(d) = packages.iter().find(|d| !d.is_dir()) {
                    return Err(ck.err("packages", format!("{} is not a directory", d.display())));
                }
                urdf::load_with(&p, &packages)?
            }
        };
        if let Some(t) = &raw.tool {
            robot.set_tool(t).map_err(|e| ck.err("tool", e))?;
        }
        let ik = IkSolver::new(&robot).ok();
        let start = resolve_endpoint(&ck, "start", &raw.start, &robot, ik.as_ref())?;
        let goal = resolve_endpoint(&ck, "goal", &raw.goal, &robot, ik.as_ref())?;
        if (start.q - goal.q).amax() < 1e-9 {
            return Err(ck.err("goal", "equals the start configuration: nothing to plan"));
        }
        let mut obstacles = Vec::with_capacity(raw.obstacles.len());
        let mut spheres = 0;
        for (i, spec) in raw.obstacles.iter().enumerate() {
            let key = format!("obstacles[{i}]");
            let o = resolve_obstacle(&ck, &key, i, spec, &base_dir)?;
            // (each covering is bounded on its own; the planning model holds them all)
            spheres += o.cover.len();
            if spheres > checks::MAX_SCENE_SPHERES {
                return Err(ck.err(
                    &key,
                    format!(
                        "the obstacles' coverings up to this one hold {spheres} spheres, at \
                         most {} in all: raise their envelope.tolerance",
                        checks::MAX_SCENE_SPHERES
                    ),
                ));
            }
            if obstacles.iter().any(|p: &Obstacle| p.name == o.name) {
                return Err(ck.err(
                    &format!("{key}.name"),
                    format!("duplicate obstacle name {:?}", o.name),
                ));
            }
            check_clear_of_base(&ck, &key, &o, &robot)?;
            obstacles.push(o);
        }
        let arm = resolve_arm(&ck, raw.arm.as_ref(), &robot)?;
        let start_ik_reference = match &raw.start.ik_reference {
            Some(r) => Some(ck.joints("start.ik_reference", r)?),
            None => None,
        };
        let randomize = match &raw.randomize {
            None => None,
            Some(r) => Some(resolve_randomize(
                &ck,
                r,
                &raw,
                start_ik_reference,
                ik.as_ref(),
            )?),
        };
        for name in raw.planner.keys() {
            if !crate::planner::AVAILABLE.contains(&name.as_str()) {
                return Err(ck.err(
                    &format!("planner.{name}"),
                    format!(
                        "unknown planner (known: {})",
                        crate::planner::AVAILABLE.join(", ")
                    ),
                ));
            }
        }
        let configs = resolve_configs(&ck, &raw.planners)?;
        use sha2::Digest;
        let hash = sha2::Sha256::digest(text.as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        let robot = Arc::new(robot);
        let mut srdf_path = None;
        let collision = match &raw.srdf {
            None => RobotCollisionModel::new(robot.clone()),
            Some(p) => {
                let p = base_dir.join(p);
                if !p.exists() {
                    return Err(ck.err("srdf", format!("SRDF file {} not found", p.display())));
                }
                if p.is_dir() {
                    return Err(ck.err(
                        "srdf",
                        format!("{} is a directory, expected an SRDF file", p.display()),
                    ));
                }
                let srdf = crate::robot::srdf::load(&p)?;
                srdf.check_robot(&robot.name)?;
                srdf_path = Some(p.clone());
                let links: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
                RobotCollisionModel::with_disabled_link_pairs(
                    robot.clone(),
                    &srdf.link_pairs(&links)?,
                )
            }
        };
        let scenario = Scenario {
            name: raw.name,
            description: raw.description,
            file: path.to_path_buf(),
            text: text.to_string(),
            hash,
            units: raw.units,
            collision: Arc::new(collision),
            srdf: srdf_path,
            robot,
            start,
            goal,
            obstacles,
            arm,
            planners: raw.planner,
            configs,
            randomize,
            start_ik_reference,
            execution: raw.execution,
        };
        Ok(scenario)
    }

    /// Check every `[planner.<name>]` and `[planners.<name>]` table (with the parameter parser
    /// of that planner) and
    /// the `[execution]` table. [`Scenario::from_str`] keeps them raw for the planner and
    /// execution constructors; [`Scenario::load`] calls this, so that every command refuses
    /// a typo in any of them, not only the command that builds that planner.
    pub fn check_tables(&self) -> Result<()> {
        crate::sim::execute::ExecutionSettings::from_table(&self.file, self.execution.as_ref())?;
        for name in self.planners.keys().chain(self.configs.keys()) {
            crate::planner::from_scenario(name, self)?;
        }
        Ok(())
    }

    /// Every envelope sphere of every obstacle, in order, with the obstacle index.
    pub fn envelope_spheres(&self) -> impl Iterator<Item = (usize, &Sphere)> {
        self.obstacles
            .iter()
            .enumerate()
            .flat_map(|(i, o)| o.envelope.iter().map(move |s| (i, s)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::ObstacleShape;

    const MIN: &str = r#"
name = "t"
units = "mm"
[start]
joints = [0, -1, -1, 0, -1.5, 0]
[goal]
joints = [1, -1, -1, 0, -1.5, 0]
[[obstacles]]
name = "ball"
shape = "ball"
center = [250, -300, 112]
radius = 75
"#;

    fn err(text: &str) -> String {
        Scenario::from_str(text, Path::new("s.toml"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn minimal_scenario_resolves_in_si() {
        let s = Scenario::from_str(MIN, Path::new("s.toml")).unwrap();
        assert_eq!(s.obstacles.len(), 1);
        match &s.obstacles[0].shape {
            ObstacleShape::Ball { center, radius } => {
                assert!((center - Vec3::new(0.25, -0.3, 0.112)).norm() < 1e-12);
                assert!((radius - 0.075).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(s.obstacles[0].envelope.len(), 1);
        assert_eq!(s.hash.len(), 64);
    }

    #[test]
    fn errors_name_file_key_and_position() {
        let e = err(&MIN.replace("radius = 75", "radius = -75"));
        assert_eq!(e, "s.toml: obstacles[0].radius: must be > 0, got -75");
        let e = err(&MIN.replace("radius = 75", "radus = 75"));
        assert!(
            e.starts_with("s.toml: obstacles[0].radus: line 12, column 1: unknown field `radus`"),
            "{e}"
        );
        let e = err(&MIN.replace("units = \"mm\"", "units = \"inch\""));
        assert!(e.contains("units") && e.contains("line 3"), "{e}");
        let e = err(&MIN.replace(
            "joints = [1, -1, -1, 0, -1.5, 0]",
            "joints = [1, -1, -1, 0, -1.5]",
        ));
        assert!(e.contains("goal.joints: expected 6 numbers"), "{e}");
        let e = err(&MIN.replace(
            "joints = [1, -1, -1, 0, -1.5, 0]",
            "joints = [0, -1, -1, 0, -1.5, 0]",
        ));
        assert!(e.contains("goal: equals the start"), "{e}");
        let e = err(&MIN.replace("radius = 75", "radius = nan"));
        assert!(
            e.contains("obstacles[0].radius: must be a finite number"),
            "{e}"
        );
        let e = err(&MIN.replace("center = [250, -300, 112]", "center = [0, 0, 50]"));
        assert!(
            e.contains("obstacles[0]") && e.contains("overlaps the robot base"),
            "{e}"
        );
        let e = err(&MIN.replace("name = \"t\"", "name = \"t\"\n[planner.foo]\nx = 1"));
        assert!(e.contains("planner.foo: unknown planner"), "{e}");
        let e = err("name = ");
        assert!(e.starts_with("s.toml: line 1, column"), "{e}");
    }
}
