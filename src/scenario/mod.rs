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

pub mod sample;

use crate::envelope::{self, SeriesOptions, Sphere};
use crate::error::{Error, Result};
use crate::math::{DOF, Iso3, Joints, Vec3, rot_from_rpy};
use crate::mesh::TriMeshData;
use crate::robot::ik::{IkSolver, down_rotation};
use crate::robot::{RobotModel, urdf};
use crate::scene::{Obstacle, ObstacleShape, link_shape_to_parry, shape_distance};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The planners a `[planner.<name>]` table may configure.
pub const PLANNER_NAMES: [&str; 6] = [
    "improved-apf",
    "cartesian-apf",
    "sampling-apf",
    "numerical-apf",
    "genetic",
    "rrt-connect",
];

/// The largest magnitude a number in a scenario file may have (in the file's units): far
/// beyond any robot cell (1000 km in metres, 1 km in millimetres), and small enough that
/// squares and differences of such numbers stay finite.
pub const MAX_MAGNITUDE: f64 = 1e6;

/// The most spheres `envelope.count` may ask for.
pub const MAX_ENVELOPE_COUNT: usize = 1000;

/// The most extra points per segment `arm.link_points` may ask for.
pub const MAX_LINK_POINTS: usize = 100;

/// Length unit of a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    /// Metres (default).
    #[default]
    M,
    /// Millimetres (the paper's unit).
    Mm,
}

impl Units {
    /// The unit as the file writes it: `"m"` or `"mm"`.
    pub fn name(self) -> &'static str {
        match self {
            Units::M => "m",
            Units::Mm => "mm",
        }
    }

    /// Metres per file unit.
    pub fn scale(self) -> f64 {
        match self {
            Units::M => 1.0,
            Units::Mm => 1e-3,
        }
    }
}

/// Shape names in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapeName {
    /// A ball: `center`, `radius`.
    Ball,
    /// A box: `center`, `size`, optional `rpy`.
    Cuboid,
    /// A solid cylinder along its own z axis: `center`, `radius`, `length`, optional `rpy`.
    Cylinder,
    /// A triangle mesh: `file`, optional `scale`, `file_units`, `position`, `rpy`.
    Mesh,
}

/// Tool orientation keywords.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OrientationName {
    /// Tool z axis along world -z.
    Down,
}

/// `[start]` / `[goal]` as written.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndpointSpec {
    /// A configuration (rad).
    pub joints: Option<Vec<f64>>,
    /// A tool position (file units).
    pub position: Option<Vec<f64>>,
    /// `"down"`.
    pub orientation: Option<OrientationName>,
    /// Yaw of the tool x axis about world z with `orientation = "down"` (rad, default 0).
    pub yaw: Option<f64>,
    /// A full tool orientation, URDF roll-pitch-yaw (rad).
    pub rpy: Option<Vec<f64>>,
    /// The IK solution nearest to this configuration is used (rad, default all zero).
    pub ik_reference: Option<Vec<f64>>,
}

/// One sphere of an explicit envelope.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    /// Centre (file units, world frame).
    pub center: Vec<f64>,
    /// Radius (file units).
    pub radius: f64,
}

/// `envelope = { ... }` of an obstacle.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvelopeSpec {
    /// Explicit spheres: they replace the automatic envelope.
    pub spheres: Option<Vec<SphereSpec>>,
    /// Cuboids and cylinders: number of spheres along the longest axis (a cylinder's: its
    /// axis; default: slabs about as long as wide).
    pub count: Option<usize>,
    /// Cuboids and cylinders: extra length each sphere covers, as a fraction of its slab
    /// (default 0).
    pub overlap: Option<f64>,
    /// Added to every automatic sphere's radius (file units, default 0).
    pub margin: Option<f64>,
}

/// `[[obstacles]]` as written. Which keys are allowed depends on `shape`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Name (default `obstacle<i>`).
    pub name: Option<String>,
    /// `"ball"`, `"cuboid"`, `"cylinder"` or `"mesh"`.
    pub shape: ShapeName,
    /// Ball, cuboid or cylinder centre (file units).
    pub center: Option<Vec<f64>>,
    /// Ball or cylinder radius (file units).
    pub radius: Option<f64>,
    /// Cuboid full size along its own x, y, z (file units).
    pub size: Option<Vec<f64>>,
    /// Cylinder length along its own z axis (file units).
    pub length: Option<f64>,
    /// Cuboid, cylinder or mesh orientation, URDF roll-pitch-yaw (rad).
    pub rpy: Option<Vec<f64>>,
    /// Mesh file (OBJ or STL), relative to the scenario file.
    pub file: Option<PathBuf>,
    /// Mesh scale: one number or `[sx, sy, sz]` (default 1).
    pub scale: Option<ScaleSpec>,
    /// Units of the numbers in the mesh file: "m" (default) or "mm".
    pub file_units: Option<Units>,
    /// Mesh origin in the world (file units).
    pub position: Option<Vec<f64>>,
    /// Envelope settings.
    pub envelope: Option<EnvelopeSpec>,
}

/// A uniform or per-axis scale.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum ScaleSpec {
    /// One factor for all axes.
    Uniform(f64),
    /// One factor per axis.
    PerAxis(Vec<f64>),
}

/// One point of the arm's planning model, given explicitly.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ArmPointSpec {
    /// The URDF link the point is fixed to.
    pub link: String,
    /// Position in the link frame (file units, default the link origin).
    pub position: Option<Vec<f64>>,
    /// Thickness r2 (file units, default from the link's collision geometry).
    pub thickness: Option<f64>,
}

/// `[arm]`: the arm's planning model (the points the repulsive field acts on).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    /// Extra points evenly spaced on each segment between consecutive joint points
    /// (default 1: the midpoints).
    pub link_points: Option<usize>,
    /// Thickness r2 for every point (file units; default from the URDF collision radii).
    pub thickness: Option<f64>,
    /// Explicit points, replacing the automatic ones.
    pub points: Option<Vec<ArmPointSpec>>,
    /// Points added to the automatic (or explicit) ones, e.g. along a link the joint points
    /// miss.
    pub extra_points: Option<Vec<ArmPointSpec>>,
}

/// The file as written (after serde, before checks).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Short name.
    pub name: String,
    /// What the scenario is.
    #[serde(default)]
    pub description: String,
    /// Length unit of the file.
    #[serde(default)]
    pub units: Units,
    /// URDF path (default: the ROCR6).
    pub robot: Option<PathBuf>,
    /// Start.
    pub start: EndpointSpec,
    /// Goal.
    pub goal: EndpointSpec,
    /// Obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// The arm's planning model.
    pub arm: Option<ArmSpec>,
    /// Planner parameter tables, `[planner.<name>]`.
    #[serde(default)]
    pub planner: BTreeMap<String, toml::Table>,
    /// Randomization of Monte-Carlo studies (`[randomize]`).
    pub randomize: Option<RandomizeSpec>,
    /// Execution settings (`[execution]`).
    pub execution: Option<toml::Table>,
}

/// The conveyor: a segment (`from`, `to`) or, with `width`, a rectangle around it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConveyorSpec {
    /// One end of the conveyor's centre line (file units).
    pub from: Vec<f64>,
    /// The other end (file units).
    pub to: Vec<f64>,
    /// Full width across the line, horizontal (file units, default 0: a segment).
    pub width: Option<f64>,
}

/// Distribution of the pick along the conveyor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum AlongName {
    /// Uniform over the length.
    #[default]
    Uniform,
    /// Normal about the middle, truncated to the ends.
    Normal,
}

/// One place goal of `[randomize]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSpec {
    /// Tool position (file units); the tool points down.
    pub position: Vec<f64>,
    /// Tool yaw about world z (rad, default the scenario goal's yaw or 0).
    pub yaw: Option<f64>,
    /// IK reference (rad, default the scenario goal's).
    pub ik_reference: Option<Vec<f64>>,
}

/// `[randomize]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomizeSpec {
    /// Where picks are drawn.
    pub conveyor: ConveyorSpec,
    /// `"uniform"` (default) or `"normal"` along the conveyor.
    pub along: Option<AlongName>,
    /// With `"normal"`: standard deviation as a fraction of the length (default 0.25).
    pub along_sigma: Option<f64>,
    /// Range of the pick height above the conveyor line, `[min, max]` (file units, default [0, 0]).
    pub height: Option<Vec<f64>>,
    /// Range of the tool yaw about world z, `[min, max]` (rad, default the start's yaw).
    pub yaw: Option<Vec<f64>>,
    /// IK reference for the pick (rad, default the start's `ik_reference`).
    pub ik_reference: Option<Vec<f64>>,
    /// Uniform jitter of every obstacle's position, `+-[dx, dy, dz]` (file units, default none).
    pub obstacle_jitter: Option<Vec<f64>>,
    /// Uniform jitter of every obstacle's yaw about world z, `+-` (rad, default 0).
    pub obstacle_yaw_jitter: Option<f64>,
    /// Place goals, one drawn uniformly per trial (default: the scenario's goal).
    pub goals: Option<Vec<GoalSpec>>,
}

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

/// A point of the arm's planning model, in SI.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmPoint {
    /// Link index in the model.
    pub link: usize,
    /// Position in the link frame (m).
    pub position: Vec3,
    /// Thickness r2 (m); None: from the link geometry.
    pub thickness: Option<f64>,
}

/// The arm's planning-model settings, in SI.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ArmSettings {
    /// Extra points per segment.
    pub link_points: Option<usize>,
    /// Thickness for every point (m).
    pub thickness: Option<f64>,
    /// Explicit points.
    pub points: Option<Vec<ArmPoint>>,
    /// Points added to the others.
    pub extra_points: Vec<ArmPoint>,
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
    pub robot: Arc<RobotModel>,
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
    /// Randomization for studies, if the file has `[randomize]`.
    pub randomize: Option<Randomization>,
    /// The start's IK reference and yaw, if it was given as a pose (defaults for `[randomize]`).
    pub start_ik_reference: Option<Joints>,
    /// Raw `[execution]` table (checked by the execution settings' parser).
    pub execution: Option<toml::Table>,
}

/// Line and column (1-based) of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Deserialize a TOML document into `T`, with errors that name the file, the key path and
/// the line and column.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, file: &Path) -> Result<T> {
    let de = toml::Deserializer::parse(text).map_err(|e| toml_error(text, file, None, &e))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let key = (path != ".").then_some(path);
        toml_error(text, file, key, e.inner())
    })
}

fn toml_error(text: &str, file: &Path, key: Option<String>, e: &toml::de::Error) -> Error {
    let msg = e.message().trim().replace('\n', " ");
    let msg = match e.span() {
        Some(span) => {
            let (l, c) = line_col(text, span.start);
            format!("line {l}, column {c}: {msg}")
        }
        None => msg,
    };
    Error::Input {
        file: file.to_path_buf(),
        key,
        msg,
    }
}

/// A checker for values read from one file.
struct Check<'a> {
    file: &'a Path,
    scale: f64,
}

impl Check<'_> {
    fn err(&self, key: &str, msg: impl Into<String>) -> Error {
        Error::input(self.file, key, msg)
    }

    fn finite(&self, key: &str, v: f64) -> Result<f64> {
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

    fn positive(&self, key: &str, v: f64) -> Result<f64> {
        let v = self.finite(key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be > 0, got {v}")))
        }
    }

    fn non_negative(&self, key: &str, v: f64) -> Result<f64> {
        let v = self.finite(key, v)?;
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be >= 0, got {v}")))
        }
    }

    fn array<const N: usize>(&self, key: &str, v: &[f64], what: &str) -> Result<[f64; N]> {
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
    fn point(&self, key: &str, v: &[f64]) -> Result<Vec3> {
        Ok(Vec3::from(self.array::<3>(key, v, "x, y, z")?) * self.scale)
    }

    fn joints(&self, key: &str, v: &[f64]) -> Result<Joints> {
        Ok(Joints::from(self.array::<DOF>(
            key,
            v,
            "one angle per joint, rad",
        )?))
    }

    fn rpy(&self, key: &str, v: Option<&Vec<f64>>) -> Result<crate::math::Rot3> {
        match v {
            None => Ok(crate::math::Rot3::identity()),
            Some(v) => Ok(rot_from_rpy(self.array::<3>(
                key,
                v,
                "roll, pitch, yaw, rad",
            )?)),
        }
    }

    fn forbid(&self, key: &str, present: bool, why: &str) -> Result<()> {
        if present {
            Err(self.err(key, format!("not allowed {why}")))
        } else {
            Ok(())
        }
    }

    fn require<'v, T>(&self, key: &str, v: Option<&'v T>, why: &str) -> Result<&'v T> {
        v.ok_or_else(|| self.err(key, format!("missing ({why})")))
    }
}

impl Scenario {
    /// Read and check a scenario file, its planner and execution tables included
    /// ([`Scenario::check_tables`]).
    pub fn load(path: &Path) -> Result<Scenario> {
        let text = std::fs::read_to_string(path)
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
        let robot = match &raw.robot {
            None => RobotModel::rocr6()?,
            Some(p) => {
                let p = base_dir.join(p);
                if !p.exists() {
                    return Err(ck.err("robot", format!("URDF file {} not found", p.display())));
                }
                urdf::load(&p)?
            }
        };
        let ik = IkSolver::new(&robot).ok();
        let start = resolve_endpoint(&ck, "start", &raw.start, &robot, ik.as_ref())?;
        let goal = resolve_endpoint(&ck, "goal", &raw.goal, &robot, ik.as_ref())?;
        if (start.q - goal.q).amax() < 1e-9 {
            return Err(ck.err("goal", "equals the start configuration: nothing to plan"));
        }
        let mut obstacles = Vec::with_capacity(raw.obstacles.len());
        for (i, spec) in raw.obstacles.iter().enumerate() {
            let key = format!("obstacles[{i}]");
            let o = resolve_obstacle(&ck, &key, i, spec, &base_dir)?;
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
            if !PLANNER_NAMES.contains(&name.as_str()) {
                return Err(ck.err(
                    &format!("planner.{name}"),
                    format!("unknown planner (known: {})", PLANNER_NAMES.join(", ")),
                ));
            }
        }
        use sha2::Digest;
        let hash = sha2::Sha256::digest(text.as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        let scenario = Scenario {
            name: raw.name,
            description: raw.description,
            file: path.to_path_buf(),
            text: text.to_string(),
            hash,
            units: raw.units,
            robot: Arc::new(robot),
            start,
            goal,
            obstacles,
            arm,
            planners: raw.planner,
            randomize,
            start_ik_reference,
            execution: raw.execution,
        };
        Ok(scenario)
    }

    /// Check every `[planner.<name>]` table (with the parameter parser of that planner) and
    /// the `[execution]` table. [`Scenario::from_str`] keeps them raw for the planner and
    /// execution constructors; [`Scenario::load`] calls this, so that every command refuses
    /// a typo in any of them, not only the command that builds that planner.
    pub fn check_tables(&self) -> Result<()> {
        crate::sim::execute::ExecutionSettings::from_table(&self.file, self.execution.as_ref())?;
        for name in self.planners.keys() {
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

fn resolve_endpoint(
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

fn resolve_obstacle(
    ck: &Check,
    key: &str,
    index: usize,
    spec: &ObstacleSpec,
    base_dir: &Path,
) -> Result<Obstacle> {
    let k = |f: &str| format!("{key}.{f}");
    let name = spec
        .name
        .clone()
        .unwrap_or_else(|| format!("obstacle{index}"));
    if name.trim().is_empty() {
        return Err(ck.err(&k("name"), "must not be empty"));
    }
    let what = match spec.shape {
        ShapeName::Ball => "for shape = \"ball\"",
        ShapeName::Cuboid => "for shape = \"cuboid\"",
        ShapeName::Cylinder => "for shape = \"cylinder\"",
        ShapeName::Mesh => "for shape = \"mesh\"",
    };
    let env = spec.envelope.clone().unwrap_or_default();
    let margin = match env.margin {
        Some(m) => ck.non_negative(&k("envelope.margin"), m)? * ck.scale,
        None => 0.0,
    };
    let series = matches!(spec.shape, ShapeName::Cuboid | ShapeName::Cylinder);
    if !series {
        ck.forbid(
            &k("envelope.count"),
            env.count.is_some(),
            "(a sphere series is for cuboids and cylinders)",
        )?;
        ck.forbid(
            &k("envelope.overlap"),
            env.overlap.is_some(),
            "(a sphere series is for cuboids and cylinders)",
        )?;
    }
    let count = match env.count {
        Some(0) => return Err(ck.err(&k("envelope.count"), "must be >= 1")),
        Some(c) if c > MAX_ENVELOPE_COUNT => {
            return Err(ck.err(
                &k("envelope.count"),
                format!("must be at most {MAX_ENVELOPE_COUNT}, got {c}"),
            ));
        }
        c => c,
    };
    let overlap = match env.overlap {
        Some(o) => ck.non_negative(&k("envelope.overlap"), o)?,
        None => 0.0,
    };
    let series = SeriesOptions { count, overlap };
    // the keys each shape takes; any other is refused
    let allowed: &[&str] = match spec.shape {
        ShapeName::Ball => &["center", "radius"],
        ShapeName::Cuboid => &["center", "size", "rpy"],
        ShapeName::Cylinder => &["center", "radius", "length", "rpy"],
        ShapeName::Mesh => &["file", "scale", "file_units", "position", "rpy"],
    };
    for (f, present) in [
        ("center", spec.center.is_some()),
        ("radius", spec.radius.is_some()),
        ("size", spec.size.is_some()),
        ("length", spec.length.is_some()),
        ("rpy", spec.rpy.is_some()),
        ("file", spec.file.is_some()),
        ("scale", spec.scale.is_some()),
        ("file_units", spec.file_units.is_some()),
        ("position", spec.position.is_some()),
    ] {
        if !allowed.contains(&f) {
            ck.forbid(&k(f), present, what)?;
        }
    }
    // the centre, and a required positive length (file units, scaled to metres)
    let center = |what: &str| {
        ck.point(
            &k("center"),
            ck.require(&k("center"), spec.center.as_ref(), what)?,
        )
    };
    let length = |f: &str, value: Option<&f64>, what: &str| -> Result<f64> {
        Ok(ck.positive(&k(f), *ck.require(&k(f), value, what)?)? * ck.scale)
    };
    let (shape, auto) = match spec.shape {
        ShapeName::Ball => {
            let center = center("ball centre")?;
            let radius = length("radius", spec.radius.as_ref(), "ball radius")?;
            (
                ObstacleShape::Ball { center, radius },
                envelope::ball(center, radius),
            )
        }
        ShapeName::Cuboid => {
            let center = center("cuboid centre")?;
            let size = ck.array::<3>(
                &k("size"),
                ck.require(&k("size"), spec.size.as_ref(), "cuboid size x, y, z")?,
                "size x, y, z",
            )?;
            for (i, s) in size.iter().enumerate() {
                ck.positive(&format!("{}[{i}]", k("size")), *s)?;
            }
            let half = Vec3::from(size) * (0.5 * ck.scale);
            let pose = Iso3::from_parts(
                nalgebra::Translation3::from(center),
                ck.rpy(&k("rpy"), spec.rpy.as_ref())?,
            );
            let spheres = envelope::cuboid_series(&pose, &half, &series);
            (
                ObstacleShape::Cuboid {
                    pose,
                    half_extents: half,
                },
                spheres,
            )
        }
        ShapeName::Cylinder => {
            let center = center("cylinder centre")?;
            let radius = length("radius", spec.radius.as_ref(), "cylinder radius")?;
            let length = length("length", spec.length.as_ref(), "cylinder length")?;
            let pose = Iso3::from_parts(
                nalgebra::Translation3::from(center),
                ck.rpy(&k("rpy"), spec.rpy.as_ref())?,
            );
            let spheres = envelope::cylinder_series(&pose, radius, length, &series);
            (
                ObstacleShape::Cylinder {
                    pose,
                    radius,
                    length,
                },
                spheres,
            )
        }
        ShapeName::Mesh => {
            let rel = ck.require(&k("file"), spec.file.as_ref(), "mesh file, OBJ or STL")?;
            let file = base_dir.join(rel);
            let mut mesh =
                TriMeshData::load(&file).map_err(|e| ck.err(&k("file"), e.to_string()))?;
            mesh.check_closed(&file)
                .map_err(|e| ck.err(&k("file"), e.to_string()))?;
            mesh.orient_outward();
            let unit = spec.file_units.unwrap_or_default().scale();
            let scale = match &spec.scale {
                None => Vec3::repeat(1.0),
                Some(ScaleSpec::Uniform(s)) => Vec3::repeat(ck.positive(&k("scale"), *s)?),
                Some(ScaleSpec::PerAxis(v)) => {
                    let a = ck.array::<3>(&k("scale"), v, "sx, sy, sz")?;
                    for (i, s) in a.iter().enumerate() {
                        ck.positive(&format!("{}[{i}]", k("scale")), *s)?;
                    }
                    Vec3::from(a)
                }
            } * unit;
            let position = match &spec.position {
                Some(p) => ck.point(&k("position"), p)?,
                None => Vec3::zeros(),
            };
            let pose = Iso3::from_parts(
                nalgebra::Translation3::from(position),
                ck.rpy(&k("rpy"), spec.rpy.as_ref())?,
            );
            let world = mesh.transformed(&scale, &pose);
            let spheres = envelope::points_envelope(&world.vertices);
            (
                ObstacleShape::mesh(Arc::new(world), file, pose)
                    .map_err(|e| ck.err(&k("file"), e))?,
                spheres,
            )
        }
    };
    let envelope = match &env.spheres {
        Some(list) => {
            if env.count.is_some() || env.overlap.is_some() || env.margin.is_some() {
                return Err(ck.err(
                    &k("envelope"),
                    "explicit spheres cannot be combined with count, overlap or margin",
                ));
            }
            if list.is_empty() {
                return Err(ck.err(&k("envelope.spheres"), "must hold at least one sphere"));
            }
            let mut out = Vec::with_capacity(list.len());
            for (j, s) in list.iter().enumerate() {
                let sk = format!("{key}.envelope.spheres[{j}]");
                out.push(Sphere {
                    center: ck.point(&format!("{sk}.center"), &s.center)?,
                    radius: ck.positive(&format!("{sk}.radius"), s.radius)? * ck.scale,
                });
            }
            out
        }
        None => auto
            .into_iter()
            .map(|s| Sphere {
                center: s.center,
                radius: s.radius + margin,
            })
            .collect(),
    };
    Ok(Obstacle {
        name,
        shape,
        envelope,
    })
}

/// An obstacle that overlaps the robot's fixed base makes every plan meaningless: refuse it.
fn check_clear_of_base(ck: &Check, key: &str, o: &Obstacle, robot: &RobotModel) -> Result<()> {
    let (shape, x_w) = o.shape.to_parry().map_err(|e| ck.err(key, e))?;
    for link in robot.links.iter().filter(|l| l.num_ancestor_joints == 0) {
        let mut x_wl = Iso3::identity();
        let mut cur = Some(link);
        while let Some(l) = cur {
            x_wl = l.x_pj * x_wl;
            cur = l.parent.map(|p| &robot.links[p]);
        }
        for c in &link.collision {
            let (s, x_ls) = link_shape_to_parry(&c.kind, &c.x_ls);
            if shape_distance(&shape, &x_w, &s, &(x_wl * x_ls)) <= 0.0 {
                return Err(ck.err(
                    key,
                    format!(
                        "{:?} overlaps the robot base ({} of {})",
                        o.name, c.name, link.name
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn resolve_randomize(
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

fn resolve_arm(ck: &Check, spec: Option<&ArmSpec>, robot: &RobotModel) -> Result<ArmSettings> {
    let Some(spec) = spec else {
        return Ok(ArmSettings::default());
    };
    let thickness = match spec.thickness {
        Some(t) => Some(ck.positive("arm.thickness", t)? * ck.scale),
        None => None,
    };
    // the points of the list `list` at key `name`
    let read = |name: &str, list: &[ArmPointSpec]| -> Result<Vec<ArmPoint>> {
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
            out.push(ArmPoint {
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

#[cfg(test)]
mod tests {
    use super::*;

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
