//! The scenario file as people write it: the serde types of every table and key (lengths in
//! the file's units, before any check), and the TOML parsing whose errors name the file, the
//! key path and the line and column.

use crate::error::{Error, Result};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

/// `envelope = { ... }` of an obstacle, or `envelope = "exact"` (the APFs repel from the
/// true shape).
#[derive(Debug, Clone, Default)]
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
    /// The spheres model's envelope (a covering hugging the shape): how far it may stick out
    /// beyond the shape (file units, default 10 mm).
    pub tolerance: Option<f64>,
    /// `envelope = "exact"`: the repulsion comes from the true shape's closest point.
    pub exact: bool,
}

/// The table form of [`EnvelopeSpec`].
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct EnvelopeTable {
    spheres: Option<Vec<SphereSpec>>,
    count: Option<usize>,
    overlap: Option<f64>,
    margin: Option<f64>,
    tolerance: Option<f64>,
}

impl<'de> Deserialize<'de> for EnvelopeSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = EnvelopeSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"exact\" or a table { spheres, count, overlap, margin, tolerance }")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<EnvelopeSpec, E> {
                match v {
                    "exact" => Ok(EnvelopeSpec {
                        exact: true,
                        ..Default::default()
                    }),
                    other => Err(E::invalid_value(serde::de::Unexpected::Str(other), &self)),
                }
            }
            fn visit_map<M: serde::de::MapAccess<'de>>(
                self,
                m: M,
            ) -> Result<EnvelopeSpec, M::Error> {
                let t =
                    EnvelopeTable::deserialize(serde::de::value::MapAccessDeserializer::new(m))?;
                Ok(EnvelopeSpec {
                    spheres: t.spheres,
                    count: t.count,
                    overlap: t.overlap,
                    margin: t.margin,
                    tolerance: t.tolerance,
                    exact: false,
                })
            }
        }
        d.deserialize_any(V)
    }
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
    /// The planning model: `"spheres"` (default: spheres covering every link's collision
    /// shapes, envelopes hugging the obstacles, the floor, self pairs) or `"paper"` (the
    /// paper's: joint points with a thickness, one sphere or a series per obstacle).
    pub model: Option<crate::planning_model::ModelKind>,
    /// `model = "spheres"`: how far the arm spheres may stick out beyond the link shapes
    /// (file units; default 10 mm).
    pub tolerance: Option<f64>,
    /// `model = "spheres"`: added to every arm sphere's radius (file units; default 0), e.g.
    /// for tracking error.
    pub margin: Option<f64>,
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
    /// The tool frame: a link of the robot after its last revolute joint (default `tool0`,
    /// else the last joint's link).
    pub tool: Option<String>,
    /// SRDF path: its `disable_collisions` pairs are the self pairs not checked (default:
    /// a sampled list of the pairs never in contact).
    pub srdf: Option<PathBuf>,
    /// Directories searched first for the URDF's `package://` mesh URIs (relative to this
    /// file): each a package directory or a directory holding packages.
    #[serde(default)]
    pub packages: Vec<PathBuf>,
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
    /// Named planner configurations, `[planners.<name>]`: `algorithm`, optional `model`, and
    /// that algorithm's parameters.
    #[serde(default)]
    pub planners: BTreeMap<String, toml::Table>,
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
