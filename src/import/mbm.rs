//! MotionBenchMaker (Chamzas et al., RA-L 2021) problem archives into scenario files.
//!
//! The archive (`problems.tar.bz2`, as vamp ships it) holds, per problem set, pairs of YAML
//! documents `problems/<set>_<robot>/sceneNNNN.yaml` (a MoveIt planning scene) and
//! `requestNNNN.yaml` (a MoveIt motion-plan request). Each pair becomes one scenario,
//! `<set>-<NNNN>`, written as `<set>/<set>-<NNNN>.toml` under the output directory, plus an
//! `index.json` listing them all.
//!
//! How the documents are read (as vamp and robowflex read them):
//! - The set is the entry's directory name up to its last `_` (MotionBenchMaker names the
//!   directories `<set>_<robot>`: `bookshelf_small_ur5` is the set `bookshelf_small`); the
//!   number is the digits of the file name. Scene and request are paired by directory and
//!   number; the output is sorted by set, then number.
//! - Poses are in the URDF root frame (the scenario's world), metres. An object's primitive
//!   pose in the world is `pose` (when present) times `primitive_poses[k]`; a position is
//!   `[x, y, z]` or `{x, y, z}`, an orientation a quaternion `[x, y, z, w]` or `{x, y, z, w}`
//!   (finite, norm within [`QUAT_NORM_TOL`] of 1, then normalized).
//! - `box` dimensions are the full extents along the primitive's x, y, z (m); `cylinder`
//!   dimensions are `[height, radius]` (m), the axis along the primitive's z; `sphere` is
//!   `[radius]` (m). They become the scenario's `cuboid`, `cylinder` and `ball`. A mesh
//!   (`meshes[k]` with `vertices` and `triangles`, posed by `pose` times `mesh_poses[k]`) is
//!   written as an OBJ file beside the scenarios (`<set>/meshes/<name>-<id>.obj`, metres, in
//!   the mesh's own frame) and becomes a `mesh` obstacle. Cones, planes, mesh resources,
//!   octomaps and objects in another frame are refused, and so is a scene whose
//!   `fixed_frame_transforms` are not all the identity (the objects would not be where their
//!   poses in the world frame put them).
//! - Each primitive is one obstacle named after the object's `id`, or `id#k` when the object
//!   has several shapes (k counts its primitives, then its meshes, from 0).
//! - Start and goal: the arm's joints are looked up by name in the request's
//!   `start_state.joint_state` and its one goal's `joint_constraints` (rad); other joints
//!   (the gripper's) are ignored, a missing arm joint is an error.
//!
//! Parsing and conversion work on text ([`parse_scene`], [`parse_request`], [`problems`],
//! [`scenario_toml`]); [`read_archive`] and [`import`] do the file work. Every error names
//! the archive, the entry and the YAML field:
//! `problems.tar.bz2: problems/box_ur5/scene0003.yaml: world.collision_objects[2].primitives[0].dimensions: expected 3 numbers for a box, got 2`.

use crate::error::{Error, Result};
use crate::math::{Iso3, Quat, Vec3, rpy_from_rot};
use crate::output::{ensure_dir, write_atomic};
use serde::Deserialize;
use serde::de::IgnoredAny;
use std::collections::{BTreeMap, BTreeSet};
use std::io::Read;
use std::path::{Component, Path, PathBuf};

/// How far a quaternion's norm may be from 1 before it is refused (it is normalized).
pub const QUAT_NORM_TOL: f64 = 1e-3;

/// How far a scene's fixed frame transform may be from the identity (m, and rad) and still
/// be taken as the identity; any other is refused.
pub const FRAME_IDENTITY_TOL: f64 = 1e-9;

/// The largest archive entry read (bytes, decompressed): a YAML document is text input.
pub const MAX_ENTRY_BYTES: u64 = 16 << 20;

/// The most bytes read out of one archive, decompressed (a guard against bzip2 bombs).
pub const MAX_ARCHIVE_BYTES: u64 = 2 << 30;

/// The name of the index written beside the scenario directories.
pub const INDEX_FILE: &str = "index.json";

// ---------------------------------------------------------------------------------------------
// What the importer produces
// ---------------------------------------------------------------------------------------------

/// An obstacle's shape, in its own frame (metres).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A box: full extents along its own x, y, z.
    Box {
        /// Full size (m).
        size: Vec3,
    },
    /// A solid cylinder along its own z axis, centred on its origin.
    Cylinder {
        /// Length along z (m).
        length: f64,
        /// Radius (m).
        radius: f64,
    },
    /// A ball centred on its origin.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A triangle mesh.
    Mesh {
        /// Vertices in the mesh's frame (m).
        vertices: Vec<Vec3>,
        /// Triangles as 0-based vertex indices.
        triangles: Vec<[u32; 3]>,
    },
}

/// One obstacle of a scene: a primitive or mesh of a collision object, posed in the world.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// The object's id, or `id#k` for the k-th shape of an object with several.
    pub name: String,
    /// The shape's pose in the world (URDF root frame): `pose` times the shape's own pose.
    pub x_wo: Iso3,
    /// The shape.
    pub shape: Shape,
}

/// One MotionBenchMaker problem: a scene and a request, converted.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// The problem set (`bookshelf_small`).
    pub set: String,
    /// The number as the file names write it (`0001`).
    pub number: String,
    /// The scene's archive entry.
    pub scene_entry: String,
    /// The request's archive entry.
    pub request_entry: String,
    /// Start configuration in the arm's joint order (rad).
    pub start: Vec<f64>,
    /// Goal configuration in the arm's joint order (rad).
    pub goal: Vec<f64>,
    /// The obstacles, in the scene's order.
    pub obstacles: Vec<Obstacle>,
}

impl Problem {
    /// The scenario's name, `<set>-<NNNN>`.
    pub fn name(&self) -> String {
        format!("{}-{}", self.set, self.number)
    }

    /// The scenario file, relative to the output directory: `<set>/<set>-<NNNN>.toml`.
    pub fn scenario_path(&self) -> String {
        format!("{}/{}.toml", self.set, self.name())
    }
}

/// One file of an archive: its name and its text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    /// The entry's path in the archive (`problems/box_ur5/scene0001.yaml`).
    pub name: String,
    /// Its contents (UTF-8).
    pub text: String,
}

/// A read archive.
#[derive(Debug, Clone)]
pub struct Archive {
    /// The archive file, as given.
    pub path: PathBuf,
    /// SHA-256 of the archive file (hex).
    pub sha256: String,
    /// Its regular files, in archive order.
    pub entries: Vec<Entry>,
}

/// Where a YAML document came from, for error messages: the archive and the entry in it.
#[derive(Debug, Clone, Copy)]
pub struct Origin<'a> {
    /// The archive file.
    pub archive: &'a Path,
    /// The entry's name in it.
    pub entry: &'a str,
}

impl Origin<'_> {
    /// An error at the YAML field `key` of this entry.
    fn err(&self, key: &str, msg: impl Into<String>) -> Error {
        Error::input(self.archive, format!("{}: {key}", self.entry), msg)
    }

    /// An error about the whole entry.
    fn whole(&self, msg: impl Into<String>) -> Error {
        Error::input(self.archive, self.entry, msg)
    }
}

// ---------------------------------------------------------------------------------------------
// The YAML documents (only the fields read; MoveIt's others are ignored)
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Deserialize)]
struct SceneDoc {
    world: Option<WorldDoc>,
    #[serde(default)]
    fixed_frame_transforms: Vec<FrameTransformDoc>,
}

/// A `geometry_msgs/TransformStamped` of the scene's fixed frames.
#[derive(Debug, Deserialize)]
struct FrameTransformDoc {
    #[serde(default)]
    child_frame_id: String,
    transform: TransformDoc,
}

#[derive(Debug, Deserialize)]
struct TransformDoc {
    translation: XyzDoc,
    rotation: QuatDoc,
}

#[derive(Debug, Deserialize)]
struct WorldDoc {
    #[serde(default)]
    collision_objects: Vec<ObjectDoc>,
    octomap: Option<IgnoredAny>,
}

#[derive(Debug, Deserialize)]
struct ObjectDoc {
    id: String,
    header: Option<HeaderDoc>,
    pose: Option<PoseDoc>,
    #[serde(default)]
    primitives: Vec<PrimitiveDoc>,
    #[serde(default)]
    primitive_poses: Vec<PoseDoc>,
    #[serde(default)]
    meshes: Vec<MeshDoc>,
    #[serde(default)]
    mesh_poses: Vec<PoseDoc>,
    #[serde(default)]
    planes: Vec<IgnoredAny>,
    operation: Option<NameOrCode>,
}

#[derive(Debug, Deserialize)]
struct HeaderDoc {
    #[serde(default)]
    frame_id: String,
}

#[derive(Debug, Deserialize)]
struct PoseDoc {
    position: XyzDoc,
    orientation: QuatDoc,
}

/// Numbers as a sequence (`[x, y, z]`, as robowflex writes them) or as a map with the keys
/// `keys` (`{x, y, z}`, as ROS does), in the keys' order. The count is checked by the caller.
fn numbers<'de, D: serde::Deserializer<'de>>(
    d: D,
    keys: &'static [&'static str],
) -> std::result::Result<Vec<f64>, D::Error> {
    struct V(&'static [&'static str]);
    impl<'de> serde::de::Visitor<'de> for V {
        type Value = Vec<f64>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(
                f,
                "a sequence of numbers or a map {{{}}}",
                self.0.join(", ")
            )
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            mut seq: A,
        ) -> std::result::Result<Vec<f64>, A::Error> {
            let mut out = Vec::new();
            while let Some(x) = seq.next_element::<f64>()? {
                out.push(x);
            }
            Ok(out)
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut map: A,
        ) -> std::result::Result<Vec<f64>, A::Error> {
            let mut out = vec![None; self.0.len()];
            while let Some(k) = map.next_key::<String>()? {
                let Some(i) = self.0.iter().position(|n| *n == k) else {
                    return Err(serde::de::Error::unknown_field(&k, self.0));
                };
                if out[i].replace(map.next_value::<f64>()?).is_some() {
                    return Err(serde::de::Error::duplicate_field(self.0[i]));
                }
            }
            out.iter()
                .zip(self.0)
                .map(|(x, k)| x.ok_or_else(|| serde::de::Error::missing_field(k)))
                .collect()
        }
    }
    d.deserialize_any(V(keys))
}

/// A point `[x, y, z]` or `{x, y, z}`.
#[derive(Debug)]
struct XyzDoc(Vec<f64>);

impl<'de> Deserialize<'de> for XyzDoc {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        numbers(d, &["x", "y", "z"]).map(XyzDoc)
    }
}

/// A quaternion `[x, y, z, w]` or `{x, y, z, w}`.
#[derive(Debug)]
struct QuatDoc(Vec<f64>);

impl<'de> Deserialize<'de> for QuatDoc {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        numbers(d, &["x", "y", "z", "w"]).map(QuatDoc)
    }
}

/// A name (`box`, `add`) or a message constant (`1`).
#[derive(Debug)]
enum NameOrCode {
    Name(String),
    Code(i64),
}

impl<'de> Deserialize<'de> for NameOrCode {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = NameOrCode;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a name or an integer constant")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<NameOrCode, E> {
                Ok(NameOrCode::Name(v.to_string()))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<NameOrCode, E> {
                Ok(NameOrCode::Code(v))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<NameOrCode, E> {
                i64::try_from(v)
                    .map(NameOrCode::Code)
                    .map_err(|_| E::invalid_value(serde::de::Unexpected::Unsigned(v), &self))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Deserialize)]
struct PrimitiveDoc {
    #[serde(rename = "type")]
    kind: NameOrCode,
    #[serde(default)]
    dimensions: Vec<f64>,
}

#[derive(Debug, Deserialize)]
struct MeshDoc {
    resource: Option<String>,
    #[serde(default)]
    triangles: Vec<TriangleDoc>,
    #[serde(default)]
    vertices: Vec<XyzDoc>,
}

/// A triangle `[a, b, c]` (robowflex) or `{vertex_indices: [a, b, c]}` (ROS).
#[derive(Debug)]
struct TriangleDoc(Vec<i64>);

impl<'de> Deserialize<'de> for TriangleDoc {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = TriangleDoc;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("[a, b, c] or {vertex_indices: [a, b, c]}")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<TriangleDoc, A::Error> {
                let mut out = Vec::new();
                while let Some(x) = seq.next_element::<i64>()? {
                    out.push(x);
                }
                Ok(TriangleDoc(out))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> std::result::Result<TriangleDoc, A::Error> {
                const KEYS: &[&str] = &["vertex_indices"];
                let mut out = None;
                while let Some(k) = map.next_key::<String>()? {
                    if k != KEYS[0] {
                        return Err(serde::de::Error::unknown_field(&k, KEYS));
                    }
                    out = Some(map.next_value::<Vec<i64>>()?);
                }
                out.map(TriangleDoc)
                    .ok_or_else(|| serde::de::Error::missing_field(KEYS[0]))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Deserialize)]
struct RequestDoc {
    start_state: StartDoc,
    #[serde(default)]
    goal_constraints: Vec<ConstraintsDoc>,
}

#[derive(Debug, Deserialize)]
struct StartDoc {
    joint_state: Option<JointStateDoc>,
    #[serde(default)]
    attached_collision_objects: Vec<IgnoredAny>,
}

#[derive(Debug, Deserialize)]
struct JointStateDoc {
    #[serde(default)]
    name: Vec<String>,
    #[serde(default)]
    position: Vec<f64>,
}

#[derive(Debug, Deserialize)]
struct ConstraintsDoc {
    #[serde(default)]
    joint_constraints: Vec<JointConstraintDoc>,
    #[serde(default)]
    position_constraints: Vec<IgnoredAny>,
    #[serde(default)]
    orientation_constraints: Vec<IgnoredAny>,
    #[serde(default)]
    visibility_constraints: Vec<IgnoredAny>,
}

#[derive(Debug, Deserialize)]
struct JointConstraintDoc {
    joint_name: String,
    position: f64,
}

/// Deserialize a YAML document, with errors naming the field path.
fn parse_yaml<T: serde::de::DeserializeOwned>(text: &str, origin: &Origin) -> Result<T> {
    let mut options = serde_saphyr::Options::default();
    options.with_snippet = false;
    // YAML 1.2 booleans, as yaml-cpp (MoveIt's) reads them: the key `y` of `{x, y, z}` is a
    // string, not YAML 1.1's `true`
    options.strict_booleans = true;
    let mut path = None;
    serde_saphyr::with_deserializer_from_str_with_options(text, options, |de| {
        serde_path_to_error::deserialize(de).map_err(|e| {
            path = Some(e.path().to_string());
            e.into_inner()
        })
    })
    .map_err(|e| {
        let msg = e.to_string().trim().replace('\n', " ");
        match path.filter(|p| p.as_str() != ".") {
            Some(p) => origin.err(&p, msg),
            None => origin.whole(msg),
        }
    })
}

// ---------------------------------------------------------------------------------------------
// Checks and conversions
// ---------------------------------------------------------------------------------------------

fn finite(origin: &Origin, key: &str, v: &[f64]) -> Result<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(origin.err(&format!("{key}[{i}]"), "not a finite number")),
        None => Ok(()),
    }
}

fn position(origin: &Origin, key: &str, p: &XyzDoc) -> Result<Vec3> {
    let v = &p.0;
    if v.len() != 3 {
        return Err(origin.err(
            key,
            format!("expected 3 numbers [x, y, z], got {}", v.len()),
        ));
    }
    finite(origin, key, v)?;
    Ok(Vec3::new(v[0], v[1], v[2]))
}

fn orientation(origin: &Origin, key: &str, q: &QuatDoc) -> Result<Quat> {
    let v = &q.0;
    if v.len() != 4 {
        return Err(origin.err(
            key,
            format!(
                "expected a quaternion [x, y, z, w], got {} numbers",
                v.len()
            ),
        ));
    }
    finite(origin, key, v)?;
    let q = nalgebra::Quaternion::new(v[3], v[0], v[1], v[2]);
    let n = q.norm();
    if (n - 1.0).abs() > QUAT_NORM_TOL {
        return Err(origin.err(
            key,
            format!("quaternion [x, y, z, w] has norm {n}, not 1 (within {QUAT_NORM_TOL})"),
        ));
    }
    Ok(Quat::from_quaternion(q))
}

fn pose(origin: &Origin, key: &str, p: &PoseDoc) -> Result<Iso3> {
    let t = position(origin, &format!("{key}.position"), &p.position)?;
    let r = orientation(origin, &format!("{key}.orientation"), &p.orientation)?;
    Ok(Iso3::from_parts(t.into(), r.to_rotation_matrix()))
}

fn positive(origin: &Origin, key: &str, v: &[f64]) -> Result<()> {
    finite(origin, key, v)?;
    match v.iter().position(|x| *x <= 0.0) {
        Some(i) => Err(origin.err(&format!("{key}[{i}]"), format!("must be > 0, got {}", v[i]))),
        None => Ok(()),
    }
}

fn primitive(origin: &Origin, key: &str, p: &PrimitiveDoc) -> Result<Shape> {
    let kind = match &p.kind {
        NameOrCode::Name(s) => s.to_ascii_lowercase(),
        // shape_msgs/SolidPrimitive's constants
        NameOrCode::Code(1) => "box".into(),
        NameOrCode::Code(2) => "sphere".into(),
        NameOrCode::Code(3) => "cylinder".into(),
        NameOrCode::Code(4) => "cone".into(),
        NameOrCode::Code(c) => c.to_string(),
    };
    let (want, what) = match kind.as_str() {
        "box" => (3, "a box [x, y, z]"),
        "cylinder" => (2, "a cylinder [height, radius]"),
        "sphere" => (1, "a sphere [radius]"),
        "cone" => return Err(origin.err(&format!("{key}.type"), "cones are not supported")),
        other => {
            return Err(origin.err(
                &format!("{key}.type"),
                format!("unknown primitive type {other:?} (box, cylinder, sphere)"),
            ));
        }
    };
    let dk = format!("{key}.dimensions");
    let d = &p.dimensions;
    if d.len() != want {
        return Err(origin.err(
            &dk,
            format!("expected {want} numbers for {what}, got {}", d.len()),
        ));
    }
    positive(origin, &dk, d)?;
    Ok(match want {
        3 => Shape::Box {
            size: Vec3::new(d[0], d[1], d[2]),
        },
        2 => Shape::Cylinder {
            length: d[0],
            radius: d[1],
        },
        _ => Shape::Sphere { radius: d[0] },
    })
}

fn mesh(origin: &Origin, key: &str, m: &MeshDoc) -> Result<Shape> {
    if m.resource.is_some() {
        return Err(origin.err(
            &format!("{key}.resource"),
            "meshes from resource files are not supported (only inline vertices and triangles)",
        ));
    }
    let mut vertices = Vec::with_capacity(m.vertices.len());
    for (i, v) in m.vertices.iter().enumerate() {
        vertices.push(position(origin, &format!("{key}.vertices[{i}]"), v)?);
    }
    if m.triangles.is_empty() {
        return Err(origin.err(&format!("{key}.triangles"), "a mesh needs triangles"));
    }
    let mut triangles = Vec::with_capacity(m.triangles.len());
    for (i, t) in m.triangles.iter().enumerate() {
        let (idx, tk) = (&t.0, format!("{key}.triangles[{i}]"));
        if idx.len() != 3 {
            return Err(origin.err(&tk, format!("expected 3 vertex indices, got {}", idx.len())));
        }
        let mut tri = [0u32; 3];
        for (j, &x) in idx.iter().enumerate() {
            if x < 0 || x as usize >= vertices.len() {
                return Err(origin.err(
                    &format!("{tk}[{j}]"),
                    format!(
                        "vertex index {x} out of range (the mesh has {} vertices)",
                        vertices.len()
                    ),
                ));
            }
            tri[j] = x as u32;
        }
        triangles.push(tri);
    }
    Ok(Shape::Mesh {
        vertices,
        triangles,
    })
}

/// The obstacles of a MoveIt planning scene (YAML text), in the world frame.
///
/// Arguments: `text`, the scene document; `origin`, where it came from (for errors).
///
/// # Errors
/// An [`Error::Input`] naming the archive, the entry and the field when the YAML is
/// malformed, a dimension count or value is wrong, a quaternion is not unit, the counts of
/// shapes and poses differ, an id is empty or repeated, or the scene holds something not
/// supported (cones, planes, mesh resources, an octomap, another frame than the world,
/// an operation other than add, a fixed frame transform other than the identity).
pub fn parse_scene(text: &str, origin: &Origin) -> Result<Vec<Obstacle>> {
    let doc: SceneDoc = parse_yaml(text, origin)?;
    // Objects are read in the world frame as the URDF root; a fixed frame transform that is
    // not the identity says some frame (the world itself, perhaps) is elsewhere, which the
    // poses here would silently ignore.
    for (i, t) in doc.fixed_frame_transforms.iter().enumerate() {
        // (another frame's transform moves nothing read here: objects in other frames are
        // refused anyway)
        if !matches!(t.child_frame_id.as_str(), "" | "world" | "/world") {
            continue;
        }
        let key = format!("fixed_frame_transforms[{i}].transform");
        let tk = format!("{key}.translation");
        let rk = format!("{key}.rotation");
        let x = position(origin, &tk, &t.transform.translation)?;
        let q = orientation(origin, &rk, &t.transform.rotation)?;
        let (k, what) = if x.norm() > FRAME_IDENTITY_TOL {
            (tk, format!("[{}, {}, {}] m", x.x, x.y, x.z))
        } else if q.angle() > FRAME_IDENTITY_TOL {
            (rk, format!("a rotation of {} rad", q.angle()))
        } else {
            continue;
        };
        return Err(origin.err(
            &k,
            format!(
                "{what} for the frame {:?}: only identity fixed frame transforms are supported \
                 (objects are read in the world frame, the URDF root)",
                t.child_frame_id
            ),
        ));
    }
    let Some(world) = doc.world else {
        return Ok(Vec::new());
    };
    if world.octomap.is_some() {
        return Err(origin.err("world.octomap", "octomaps are not supported"));
    }
    let mut out: Vec<Obstacle> = Vec::new();
    let mut ids = BTreeSet::new();
    for (i, o) in world.collision_objects.iter().enumerate() {
        let key = format!("world.collision_objects[{i}]");
        let k = |f: &str| format!("{key}.{f}");
        if o.id.trim().is_empty() {
            return Err(origin.err(&k("id"), "must not be empty"));
        }
        if !ids.insert(o.id.as_str()) {
            return Err(origin.err(&k("id"), format!("duplicate object id {:?}", o.id)));
        }
        if let Some(h) = &o.header
            && !matches!(h.frame_id.as_str(), "" | "world" | "/world")
        {
            return Err(origin.err(
                &k("header.frame_id"),
                format!(
                    "frame {:?}: only objects in the world (URDF root) frame are supported",
                    h.frame_id
                ),
            ));
        }
        match &o.operation {
            None => {}
            Some(NameOrCode::Name(s)) if s.eq_ignore_ascii_case("add") => {}
            Some(NameOrCode::Code(0)) => {}
            Some(op) => {
                return Err(origin.err(
                    &k("operation"),
                    format!("only \"add\" is supported, got {op:?}"),
                ));
            }
        }
        if !o.planes.is_empty() {
            return Err(origin.err(&k("planes"), "planes are not supported"));
        }
        for (shapes, poses, n, p) in [
            (
                "primitives",
                "primitive_poses",
                o.primitives.len(),
                o.primitive_poses.len(),
            ),
            ("meshes", "mesh_poses", o.meshes.len(), o.mesh_poses.len()),
        ] {
            if n != p {
                return Err(origin.err(
                    &k(poses),
                    format!("{p} poses for {n} {shapes}: expected one pose per shape"),
                ));
            }
        }
        let x_wp = match &o.pose {
            Some(p) => pose(origin, &k("pose"), p)?,
            None => Iso3::identity(),
        };
        let count = o.primitives.len() + o.meshes.len();
        let name = |j: usize| {
            if count == 1 {
                o.id.clone()
            } else {
                format!("{}#{j}", o.id)
            }
        };
        for (j, (p, x)) in o.primitives.iter().zip(&o.primitive_poses).enumerate() {
            let shape = primitive(origin, &k(&format!("primitives[{j}]")), p)?;
            let x_po = pose(origin, &k(&format!("primitive_poses[{j}]")), x)?;
            out.push(Obstacle {
                name: name(j),
                x_wo: x_wp * x_po,
                shape,
            });
        }
        for (j, (m, x)) in o.meshes.iter().zip(&o.mesh_poses).enumerate() {
            let shape = mesh(origin, &k(&format!("meshes[{j}]")), m)?;
            let x_po = pose(origin, &k(&format!("mesh_poses[{j}]")), x)?;
            out.push(Obstacle {
                name: name(o.primitives.len() + j),
                x_wo: x_wp * x_po,
                shape,
            });
        }
    }
    // `id#k` may meet another object's id
    let mut names = BTreeSet::new();
    for o in &out {
        if !names.insert(o.name.as_str()) {
            return Err(origin.whole(format!(
                "two obstacles would be named {:?} (an id and an `id#k` of a multi-shape object)",
                o.name
            )));
        }
    }
    Ok(out)
}

/// The start and goal of a MoveIt motion-plan request (YAML text), in the order of the arm's
/// joints `arm` (rad), matched by name.
///
/// # Errors
/// An [`Error::Input`] naming the archive, the entry and the field when the YAML is
/// malformed, an arm joint is missing from the start state or the goal, a joint is given
/// twice, names and positions differ in count, a value is not finite, or the request has
/// not exactly one goal of joint constraints only (or objects attached to the robot).
pub fn parse_request(text: &str, origin: &Origin, arm: &[String]) -> Result<(Vec<f64>, Vec<f64>)> {
    let doc: RequestDoc = parse_yaml(text, origin)?;
    if !doc.start_state.attached_collision_objects.is_empty() {
        return Err(origin.err(
            "start_state.attached_collision_objects",
            "objects attached to the robot are not supported",
        ));
    }
    let (names, positions) = match &doc.start_state.joint_state {
        Some(js) => (js.name.as_slice(), js.position.as_slice()),
        None => (&[][..], &[][..]),
    };
    if names.len() != positions.len() {
        return Err(origin.err(
            "start_state.joint_state.position",
            format!("{} positions for {} names", positions.len(), names.len()),
        ));
    }
    finite(origin, "start_state.joint_state.position", positions)?;
    let mut start_map = BTreeMap::new();
    for (i, n) in names.iter().enumerate() {
        if start_map.insert(n.as_str(), positions[i]).is_some() {
            return Err(origin.err(
                &format!("start_state.joint_state.name[{i}]"),
                format!("joint {n:?} is listed twice"),
            ));
        }
    }
    let start = arm
        .iter()
        .enumerate()
        .map(|(i, j)| {
            start_map.get(j.as_str()).copied().ok_or_else(|| {
                origin.err(
                    "start_state.joint_state.name",
                    format!(
                        "the arm's joint {j:?} (joint {} of the robot) is missing",
                        i + 1
                    ),
                )
            })
        })
        .collect::<Result<Vec<f64>>>()?;
    let goal = match doc.goal_constraints.as_slice() {
        [g] => g,
        other => {
            return Err(origin.err(
                "goal_constraints",
                format!("expected one goal, got {}", other.len()),
            ));
        }
    };
    for (f, n) in [
        ("position_constraints", goal.position_constraints.len()),
        (
            "orientation_constraints",
            goal.orientation_constraints.len(),
        ),
        ("visibility_constraints", goal.visibility_constraints.len()),
    ] {
        if n > 0 {
            return Err(origin.err(
                &format!("goal_constraints[0].{f}"),
                "only joint-space goals (joint_constraints) are supported",
            ));
        }
    }
    let mut goal_map = BTreeMap::new();
    for (i, c) in goal.joint_constraints.iter().enumerate() {
        let key = format!("goal_constraints[0].joint_constraints[{i}]");
        if !c.position.is_finite() {
            return Err(origin.err(&format!("{key}.position"), "not a finite number"));
        }
        if goal_map.insert(c.joint_name.as_str(), c.position).is_some() {
            return Err(origin.err(
                &format!("{key}.joint_name"),
                format!("joint {:?} is constrained twice", c.joint_name),
            ));
        }
    }
    let goal = arm
        .iter()
        .enumerate()
        .map(|(i, j)| {
            goal_map.get(j.as_str()).copied().ok_or_else(|| {
                origin.err(
                    "goal_constraints[0].joint_constraints",
                    format!(
                        "no constraint on the arm's joint {j:?} (joint {} of the robot)",
                        i + 1
                    ),
                )
            })
        })
        .collect::<Result<Vec<f64>>>()?;
    Ok((start, goal))
}

/// What an archive entry's name says: scene or request, its directory and number.
#[derive(Debug, Clone, PartialEq, Eq)]
struct EntryName {
    is_scene: bool,
    dir: String,
    number: String,
}

fn entry_name(name: &str) -> Option<EntryName> {
    let mut parts = name.trim_end_matches('/').rsplit('/');
    let file = parts.next()?;
    let dir = parts.next()?;
    let stem = file.strip_suffix(".yaml")?;
    let (is_scene, number) = match (stem.strip_prefix("scene"), stem.strip_prefix("request")) {
        (Some(n), _) => (true, n),
        (_, Some(n)) => (false, n),
        _ => return None,
    };
    if dir.is_empty() || number.is_empty() || !number.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some(EntryName {
        is_scene,
        dir: dir.to_string(),
        number: number.to_string(),
    })
}

/// The problem set a directory holds: its name up to the last `_` (`box_ur5` -> `box`).
pub fn set_name(dir: &str) -> &str {
    match dir.rfind('_') {
        Some(i) if i > 0 => &dir[..i],
        _ => dir,
    }
}

/// Why `set` cannot name a directory of the output, or `None` when it can: a set becomes the
/// directory `<out>/<set>/`, so only a plain name stays inside the output (no `/` or `\`,
/// not `.` or `..`, no leading `.`, no control characters, not empty) and one that is not
/// the index file's name ([`INDEX_FILE`], in any case).
pub fn unsafe_set_name(set: &str) -> Option<&'static str> {
    if set.is_empty() {
        Some("is empty")
    } else if set == "." || set == ".." {
        Some("is a path step, not a name")
    } else if set.starts_with('.') {
        Some("starts with '.'")
    } else if set.contains(['/', '\\']) {
        Some("holds a path separator")
    } else if set.chars().any(char::is_control) {
        Some("holds a control character")
    } else if set.eq_ignore_ascii_case(INDEX_FILE) {
        Some("is the name of the index file")
    } else {
        None
    }
}

/// The problems of an archive's entries: scenes and requests paired by directory and number,
/// parsed and converted, sorted by set, then number. Entries that are neither
/// (`<dir>/sceneNNNN.yaml` nor `<dir>/requestNNNN.yaml`) are left out and returned by name.
///
/// Arguments: `archive`, the archive file (for errors); `entries`, its files; `arm`, the
/// arm's joint names in the robot's order.
///
/// # Errors
/// An [`Error::Input`] when a set's name is not a plain directory name
/// ([`unsafe_set_name`]), an entry appears twice, a scene has no request or a request no
/// scene, two directories make the same set, there is no problem at all, or a document is
/// wrong ([`parse_scene`], [`parse_request`]).
pub fn problems(
    archive: &Path,
    entries: &[Entry],
    arm: &[String],
) -> Result<(Vec<Problem>, Vec<String>)> {
    #[derive(Default)]
    struct Pair<'a> {
        scene: Option<&'a Entry>,
        request: Option<&'a Entry>,
    }
    let mut pairs: BTreeMap<(String, u128, String), Pair> = BTreeMap::new();
    let mut set_dirs: BTreeMap<String, String> = BTreeMap::new();
    let mut ignored = Vec::new();
    for e in entries {
        let Some(n) = entry_name(&e.name) else {
            ignored.push(e.name.clone());
            continue;
        };
        let set = set_name(&n.dir).to_string();
        if let Some(why) = unsafe_set_name(&set) {
            return Err(Error::input(
                archive,
                e.name.clone(),
                format!(
                    "the set name {set:?} (of the directory {:?}) {why}: a set must be a plain \
                     directory name",
                    n.dir
                ),
            ));
        }
        if let Some(d) = set_dirs.insert(set.clone(), n.dir.clone())
            && d != n.dir
        {
            return Err(Error::file(
                archive,
                format!(
                    "the directories {d:?} and {:?} both hold the set {set:?}",
                    n.dir
                ),
            ));
        }
        // numbers longer than u128 sort after the others, by their text
        let num = n.number.parse::<u128>().unwrap_or(u128::MAX);
        let pair = pairs.entry((set, num, n.number)).or_default();
        let slot = if n.is_scene {
            &mut pair.scene
        } else {
            &mut pair.request
        };
        if let Some(first) = slot.replace(e) {
            return Err(Error::input(
                archive,
                e.name.clone(),
                format!("appears twice in the archive (first as {:?})", first.name),
            ));
        }
    }
    if pairs.is_empty() {
        return Err(Error::file(
            archive,
            "no MotionBenchMaker problems in the archive (expected <dir>/sceneNNNN.yaml and \
             <dir>/requestNNNN.yaml entries)",
        ));
    }
    let mut out = Vec::with_capacity(pairs.len());
    for ((set, _, number), pair) in pairs {
        let (scene, request) = match (pair.scene, pair.request) {
            (Some(s), Some(r)) => (s, r),
            (Some(s), None) => {
                return Err(Error::input(
                    archive,
                    s.name.clone(),
                    "has no request beside it",
                ));
            }
            (None, Some(r)) => {
                return Err(Error::input(
                    archive,
                    r.name.clone(),
                    "has no scene beside it",
                ));
            }
            (None, None) => unreachable!("a pair is made for an entry"),
        };
        let obstacles = parse_scene(
            &scene.text,
            &Origin {
                archive,
                entry: &scene.name,
            },
        )?;
        let (start, goal) = parse_request(
            &request.text,
            &Origin {
                archive,
                entry: &request.name,
            },
            arm,
        )?;
        out.push(Problem {
            set,
            number,
            scene_entry: scene.name.clone(),
            request_entry: request.name.clone(),
            start,
            goal,
            obstacles,
        });
    }
    Ok((out, ignored))
}

// ---------------------------------------------------------------------------------------------
// Writing scenarios
// ---------------------------------------------------------------------------------------------

/// A number as TOML writes it, exactly (the shortest text that reads back to the same `f64`).
fn num(x: f64) -> String {
    debug_assert!(x.is_finite());
    // Debug always has a `.` or an exponent, so TOML reads a float
    format!("{x:?}")
}

fn nums(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| num(*x)).collect();
    format!("[{}]", parts.join(", "))
}

/// A TOML basic string.
fn string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// The file name part of an obstacle's mesh file: characters other than ASCII letters,
/// digits, `-`, `_` and `.` become `_`.
fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The mesh file of the obstacle `o` of `p`, relative to the set's directory:
/// `meshes/<name>-<id>.obj`.
pub fn mesh_file(p: &Problem, o: &Obstacle) -> String {
    format!("meshes/{}-{}.obj", p.name(), file_safe(&o.name))
}

/// A mesh as a Wavefront OBJ file (metres, in the mesh's own frame).
pub fn mesh_obj(vertices: &[Vec3], triangles: &[[u32; 3]]) -> String {
    let mut s = String::from("# written by apf-arm import mbm; metres\n");
    for v in vertices {
        s.push_str(&format!("v {} {} {}\n", num(v.x), num(v.y), num(v.z)));
    }
    for t in triangles {
        s.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    s
}

/// The paths and names a scenario file refers to, as written into it.
#[derive(Debug, Clone)]
pub struct ScenarioRefs<'a> {
    /// The archive's file name (for the description).
    pub archive_name: &'a str,
    /// The URDF, relative to the scenario's directory when possible.
    pub robot: &'a str,
    /// The SRDF, likewise.
    pub srdf: Option<&'a str>,
}

/// The scenario TOML of a problem (metres, radians). Mesh obstacles refer to
/// [`mesh_file`]; the OBJ text is [`mesh_obj`].
pub fn scenario_toml(p: &Problem, refs: &ScenarioRefs) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "# Imported by `apf-arm import mbm` from {} ({} and {}).\n",
        refs.archive_name, p.scene_entry, p.request_entry
    ));
    s.push_str(&format!("name = {}\n", string(&p.name())));
    let description = format!(
        "MotionBenchMaker problem {} {}: {} and {} of {}",
        p.set, p.number, p.scene_entry, p.request_entry, refs.archive_name
    );
    s.push_str(&format!("description = {}\n", string(&description)));
    s.push_str("units = \"m\"\n");
    s.push_str(&format!("robot = {}\n", string(refs.robot)));
    if let Some(srdf) = refs.srdf {
        s.push_str(&format!("srdf = {}\n", string(srdf)));
    }
    s.push_str(&format!("\n[start]\njoints = {}\n", nums(&p.start)));
    s.push_str(&format!("\n[goal]\njoints = {}\n", nums(&p.goal)));
    for o in &p.obstacles {
        let t = o.x_wo.translation.vector;
        let center = [t.x, t.y, t.z];
        let rpy = rpy_from_rot(&o.x_wo.rotation);
        s.push_str(&format!("\n[[obstacles]]\nname = {}\n", string(&o.name)));
        match &o.shape {
            Shape::Box { size } => {
                s.push_str("shape = \"cuboid\"\n");
                s.push_str(&format!("center = {}\n", nums(&center)));
                s.push_str(&format!("size = {}\n", nums(size.as_slice())));
                s.push_str(&format!("rpy = {}\n", nums(&rpy)));
            }
            Shape::Cylinder { length, radius } => {
                s.push_str("shape = \"cylinder\"\n");
                s.push_str(&format!("center = {}\n", nums(&center)));
                s.push_str(&format!("radius = {}\n", num(*radius)));
                s.push_str(&format!("length = {}\n", num(*length)));
                s.push_str(&format!("rpy = {}\n", nums(&rpy)));
            }
            Shape::Sphere { radius } => {
                s.push_str("shape = \"ball\"\n");
                s.push_str(&format!("center = {}\n", nums(&center)));
                s.push_str(&format!("radius = {}\n", num(*radius)));
            }
            Shape::Mesh { .. } => {
                s.push_str("shape = \"mesh\"\n");
                s.push_str(&format!("file = {}\n", string(&mesh_file(p, o))));
                s.push_str("file_units = \"m\"\n");
                s.push_str(&format!("position = {}\n", nums(&center)));
                s.push_str(&format!("rpy = {}\n", nums(&rpy)));
            }
        }
    }
    s
}

/// `to` relative to the directory `from`; both absolute and normalized (as
/// [`std::fs::canonicalize`] makes them). `None` when they have different roots (another
/// drive on Windows).
pub fn relative_path(from: &Path, to: &Path) -> Option<PathBuf> {
    let f: Vec<Component> = from.components().collect();
    let t: Vec<Component> = to.components().collect();
    if f.first() != t.first() {
        return None;
    }
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..f.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c);
    }
    Some(out)
}

// ---------------------------------------------------------------------------------------------
// The archive and the output directory
// ---------------------------------------------------------------------------------------------

/// The regular files of a `.tar.bz2` archive held in memory, in archive order.
///
/// # Errors
/// An [`Error::Input`] naming `archive` (and the entry) when the data is not bzip2 or tar,
/// an entry's name or text is not UTF-8, or an entry or the whole exceeds
/// [`MAX_ENTRY_BYTES`] or [`MAX_ARCHIVE_BYTES`].
pub fn entries_from_tar_bz2(bytes: &[u8], archive: &Path) -> Result<Vec<Entry>> {
    let bad = |e: std::io::Error| Error::file(archive, format!("not a readable .tar.bz2: {e}"));
    let decoder = Capped {
        inner: bzip2::read::BzDecoder::new(bytes),
        left: MAX_ARCHIVE_BYTES,
    };
    let mut tar = tar::Archive::new(decoder);
    let mut out = Vec::new();
    for e in tar.entries().map_err(bad)? {
        let mut e = e.map_err(bad)?;
        if !e.header().entry_type().is_file() {
            continue;
        }
        let name = match e.path() {
            Ok(p) => match p.to_str() {
                Some(s) => s.to_string(),
                None => return Err(Error::file(archive, "an entry's name is not UTF-8")),
            },
            Err(err) => return Err(bad(err)),
        };
        let size = e.size();
        if size > MAX_ENTRY_BYTES {
            return Err(Error::input(
                archive,
                name,
                format!("{size} bytes, over the {MAX_ENTRY_BYTES}-byte cap for an entry"),
            ));
        }
        let mut buf = Vec::with_capacity(size as usize);
        e.read_to_end(&mut buf).map_err(bad)?;
        let text = String::from_utf8(buf)
            .map_err(|err| Error::input(archive, name.clone(), format!("not UTF-8 text: {err}")))?;
        out.push(Entry { name, text });
    }
    Ok(out)
}

/// A reader that fails once more than `left` bytes have come through it.
struct Capped<R> {
    inner: R,
    left: u64,
}

impl<R: Read> Read for Capped<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.left = self.left.checked_sub(n as u64).ok_or_else(|| {
            std::io::Error::other(format!(
                "more than {MAX_ARCHIVE_BYTES} bytes when decompressed"
            ))
        })?;
        Ok(n)
    }
}

/// Read a `.tar.bz2` archive: its SHA-256 and its regular files.
///
/// # Errors
/// An [`Error::Input`] naming `path` when it cannot be read or is not a readable archive
/// ([`entries_from_tar_bz2`]).
pub fn read_archive(path: &Path) -> Result<Archive> {
    // the input module's largest cap short of trial records (256 MiB)
    let bytes = crate::input::read(path, crate::input::InputKind::Mesh)
        .map_err(|e| Error::file(path, format!("cannot read the archive: {e}")))?;
    use sha2::Digest;
    let sha256 = sha2::Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let entries = entries_from_tar_bz2(&bytes, path)?;
    Ok(Archive {
        path: path.to_path_buf(),
        sha256,
        entries,
    })
}

/// What [`import`] needs besides the archive.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The arm's joint names, in the robot model's order.
    pub arm_joints: Vec<String>,
    /// The robot's URDF (an existing file): the scenarios' `robot`.
    pub robot: PathBuf,
    /// The SRDF (an existing file), if any: the scenarios' `srdf`.
    pub srdf: Option<PathBuf>,
    /// Replace an earlier import in the output directory: its sets are removed first (see
    /// [`import`]). Without it the output directory must be empty.
    pub force: bool,
}

/// One set in [`Imported`] and the index.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct SetCount {
    /// The set.
    pub set: String,
    /// The archive directory it came from.
    pub directory: String,
    /// Its problems (scenarios written).
    pub problems: usize,
    /// Obstacles in all its scenarios.
    pub obstacles: usize,
}

/// One problem in the index.
#[derive(Debug, Clone, serde::Serialize)]
struct IndexProblem {
    set: String,
    name: String,
    scenario: String,
    scene: String,
    request: String,
    obstacles: usize,
}

/// `index.json`.
#[derive(Debug, Clone, serde::Serialize)]
struct Index {
    importer: &'static str,
    archive: String,
    archive_sha256: String,
    robot: String,
    srdf: Option<String>,
    arm_joints: Vec<String>,
    sets: Vec<SetCount>,
    ignored_entries: Vec<String>,
    problems: Vec<IndexProblem>,
}

/// What [`import`] wrote.
#[derive(Debug, Clone)]
pub struct Imported {
    /// The output directory.
    pub dir: PathBuf,
    /// The index file.
    pub index: PathBuf,
    /// Per set, in order.
    pub sets: Vec<SetCount>,
    /// The problems, in order (as in the index).
    pub problems: Vec<Problem>,
    /// Mesh files written.
    pub meshes: usize,
    /// Archive entries that are neither scene nor request.
    pub ignored: Vec<String>,
}

fn path_str(p: &Path, what: &str) -> Result<String> {
    p.to_str()
        .map(str::to_string)
        .ok_or_else(|| Error::file(p, format!("the {what} path is not UTF-8")))
}

fn canonical(p: &Path, what: &str) -> Result<PathBuf> {
    std::fs::canonicalize(p).map_err(|e| Error::file(p, format!("cannot find the {what}: {e}")))
}

/// What `index.json` of an earlier import holds that `--force` needs: its sets.
#[derive(Debug, Deserialize)]
struct EarlierIndex {
    importer: String,
    sets: Vec<EarlierSet>,
}

#[derive(Debug, Deserialize)]
struct EarlierSet {
    set: String,
}

/// The sets of the earlier import in the non-empty directory `out` (its [`INDEX_FILE`]),
/// each a plain name ([`unsafe_set_name`]): what a forced import removes first.
///
/// # Errors
/// An [`Error::Input`] naming the index when there is none, it is not an index of this
/// importer, or a set in it is not a plain name (an import never wrote it, and removing it
/// could reach outside `out`).
fn earlier_sets(out: &Path) -> Result<Vec<String>> {
    let path = out.join(INDEX_FILE);
    let not_ours = |why: String| {
        Error::file(
            &path,
            format!(
                "{why}: --force replaces only an earlier import (or writes into an empty \
                 directory); remove the directory's contents or choose another --out"
            ),
        )
    };
    let text = crate::input::read_to_string(&path, crate::input::InputKind::Text).map_err(|e| {
        not_ours(format!(
            "the output directory holds no earlier import ({e})"
        ))
    })?;
    let index: EarlierIndex = serde_json::from_str(&text)
        .map_err(|e| not_ours(format!("not an index of `apf-arm import`: {e}")))?;
    if index.importer != "mbm" {
        return Err(Error::input(
            &path,
            "importer",
            format!("{:?}: not an index of `apf-arm import mbm`", index.importer),
        ));
    }
    let mut sets = Vec::with_capacity(index.sets.len());
    for (i, s) in index.sets.into_iter().enumerate() {
        if let Some(why) = unsafe_set_name(&s.set) {
            return Err(Error::input(
                &path,
                format!("sets[{i}].set"),
                format!("{:?} {why}: not a set an import writes", s.set),
            ));
        }
        sets.push(s.set);
    }
    Ok(sets)
}

/// Import a MotionBenchMaker archive into `out`: one scenario per problem
/// (`<set>/<set>-<NNNN>.toml`, meshes in `<set>/meshes/`) and `index.json`, each written
/// atomically. The scenarios refer to the robot and SRDF by paths relative to their own
/// directory (absolute where no relative path exists).
///
/// `out` must be empty (or missing) unless `force` is set; then it must hold an earlier
/// import: the set directories its `index.json` lists, and those of this import, are removed
/// before anything is written (other files are left), so that the directory holds what this
/// import wrote and nothing of the earlier one (a suite run on it runs these problems only).
/// The archive is read and checked whole first: a bad archive removes nothing.
///
/// # Errors
/// [`Error::InvalidArgument`] when `out` is a non-empty directory and `force` is not set;
/// an [`Error::Input`] for an unreadable archive, robot or SRDF or a wrong document
/// ([`problems`]), or (with `force`) a non-empty `out` without an earlier import's
/// `index.json`; an [`Error::Output`] when a file cannot be written or removed.
pub fn import(archive: &Path, settings: &Settings, out: &Path) -> Result<Imported> {
    let robot = canonical(&settings.robot, "robot")?;
    let srdf = match &settings.srdf {
        Some(p) => Some(canonical(p, "SRDF")?),
        None => None,
    };
    let ar = read_archive(archive)?;
    let (problems, ignored) = problems(archive, &ar.entries, &settings.arm_joints)?;
    let non_empty = std::fs::read_dir(out).is_ok_and(|mut d| d.next().is_some());
    if non_empty && !settings.force {
        return Err(Error::invalid_argument(format!(
            "{}: the output directory is not empty (--force replaces an earlier import there)",
            out.display()
        )));
    }
    let earlier = if non_empty {
        earlier_sets(out)?
    } else {
        Vec::new()
    };
    ensure_dir(out)?;
    let dir = canonical(out, "output directory")?;
    // the earlier import's sets and those about to be written go first, so that the
    // directory ends up holding this import only (and not a crashed one's leftovers)
    let new_sets: BTreeSet<&str> = problems.iter().map(|p| p.set.as_str()).collect();
    for set in earlier.iter().map(String::as_str).chain(new_sets) {
        crate::output::remove_path(&dir.join(set))?;
    }
    let archive_name = archive
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| archive.display().to_string());
    let mut sets: Vec<SetCount> = Vec::new();
    let mut index = Vec::with_capacity(problems.len());
    let mut meshes = 0;
    let mut ready_dirs = BTreeSet::new();
    for p in &problems {
        let set_dir = dir.join(&p.set);
        if ready_dirs.insert(set_dir.clone()) {
            ensure_dir(&set_dir)?;
        }
        let refer = |target: &Path, what: &str| {
            let rel = relative_path(&set_dir, target).unwrap_or_else(|| target.to_path_buf());
            path_str(&rel, what)
        };
        let robot_ref = refer(&robot, "robot")?;
        let srdf_ref = match &srdf {
            Some(s) => Some(refer(s, "SRDF")?),
            None => None,
        };
        let refs = ScenarioRefs {
            archive_name: &archive_name,
            robot: &robot_ref,
            srdf: srdf_ref.as_deref(),
        };
        let mut files = BTreeSet::new();
        for o in &p.obstacles {
            if let Shape::Mesh {
                vertices,
                triangles,
            } = &o.shape
            {
                let rel = mesh_file(p, o);
                if !files.insert(rel.clone()) {
                    return Err(Error::input(
                        archive,
                        p.scene_entry.clone(),
                        format!(
                            "two meshes would be written to {rel} (ids that differ only in characters unfit for file names)"
                        ),
                    ));
                }
                let path = set_dir.join(&rel);
                if let Some(parent) = path.parent()
                    && ready_dirs.insert(parent.to_path_buf())
                {
                    ensure_dir(parent)?;
                }
                write_atomic(&path, mesh_obj(vertices, triangles).as_bytes())?;
                meshes += 1;
            }
        }
        let text = scenario_toml(p, &refs);
        write_atomic(&dir.join(p.scenario_path()), text.as_bytes())?;
        let directory = p
            .scene_entry
            .rsplit('/')
            .nth(1)
            .unwrap_or_default()
            .to_string();
        match sets.last_mut() {
            Some(s) if s.set == p.set => {
                s.problems += 1;
                s.obstacles += p.obstacles.len();
            }
            _ => sets.push(SetCount {
                set: p.set.clone(),
                directory,
                problems: 1,
                obstacles: p.obstacles.len(),
            }),
        }
        index.push(IndexProblem {
            set: p.set.clone(),
            name: p.name(),
            scenario: p.scenario_path(),
            scene: p.scene_entry.clone(),
            request: p.request_entry.clone(),
            obstacles: p.obstacles.len(),
        });
    }
    let idx = Index {
        importer: "mbm",
        archive: path_str(&canonical(archive, "archive")?, "archive")?,
        archive_sha256: ar.sha256,
        robot: path_str(&robot, "robot")?,
        srdf: srdf.as_deref().map(|s| path_str(s, "SRDF")).transpose()?,
        arm_joints: settings.arm_joints.clone(),
        sets: sets.clone(),
        ignored_entries: ignored.clone(),
        problems: index,
    };
    let mut json = serde_json::to_string_pretty(&idx)?;
    json.push('\n');
    let index_path = dir.join(INDEX_FILE);
    write_atomic(&index_path, json.as_bytes())?;
    Ok(Imported {
        dir,
        index: index_path,
        sets,
        problems,
        meshes,
        ignored,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rot_from_rpy;

    const ARCHIVE: &str = "problems.tar.bz2";

    fn origin(entry: &str) -> Origin<'_> {
        Origin {
            archive: Path::new(ARCHIVE),
            entry,
        }
    }

    fn scene(text: &str) -> Result<Vec<Obstacle>> {
        parse_scene(text, &origin("problems/box_ur5/scene0003.yaml"))
    }

    fn scene_err(text: &str) -> String {
        scene(text).unwrap_err().to_string()
    }

    fn arm() -> Vec<String> {
        ["j1", "j2", "j3", "j4", "j5", "j6"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    fn close(a: &Iso3, b: &Iso3, tol: f64) -> bool {
        (a.to_homogeneous() - b.to_homogeneous()).abs().max() < tol
    }

    const TWO_OBJECTS: &str = r#"
name: ""
world:
  collision_objects:
    - id: shelf
      pose:
        position: [1.0, 2.0, 3.0]
        orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]
      primitives:
        - type: box
          dimensions: [0.4, 0.2, 0.1]
      primitive_poses:
        - position: [0.5, 0, 0.25]
          orientation: [0, 0, 0, 1]
    - primitive_poses:
        - orientation: {x: 0.7071067811865476, y: 0, z: 0, w: 0.7071067811865476}
          position: {x: 0.1, y: 0.2, z: 0.3}
      primitives:
        - dimensions: [0.14, 0.03]
          type: cylinder
      id: can
"#;

    #[test]
    fn a_box_is_posed_by_pose_times_primitive_pose() {
        let obs = scene(TWO_OBJECTS).unwrap();
        assert_eq!(obs.len(), 2);
        let b = &obs[0];
        assert_eq!(b.name, "shelf");
        assert_eq!(
            b.shape,
            Shape::Box {
                size: Vec3::new(0.4, 0.2, 0.1)
            }
        );
        // the object turned 90 degrees about z: its +x offset of 0.5 becomes +y in the world
        let want = Iso3::from_parts(
            Vec3::new(1.0, 2.5, 3.25).into(),
            rot_from_rpy([0.0, 0.0, std::f64::consts::FRAC_PI_2]),
        );
        assert!(close(&b.x_wo, &want, 1e-12), "{}", b.x_wo);
    }

    #[test]
    fn cylinder_dimensions_are_height_then_radius_and_quaternions_x_y_z_w() {
        let obs = scene(TWO_OBJECTS).unwrap();
        let c = &obs[1];
        assert_eq!(c.name, "can");
        assert_eq!(
            c.shape,
            Shape::Cylinder {
                length: 0.14,
                radius: 0.03
            }
        );
        // [x, y, z, w] = [s, 0, 0, s]: 90 degrees about x (read as [w, x, y, z] it would be
        // about y), the axis of the cylinder along world -y
        let want = Iso3::from_parts(
            Vec3::new(0.1, 0.2, 0.3).into(),
            rot_from_rpy([std::f64::consts::FRAC_PI_2, 0.0, 0.0]),
        );
        assert!(close(&c.x_wo, &want, 1e-12), "{}", c.x_wo);
        let axis = c.x_wo.rotation * Vec3::z();
        assert!((axis - Vec3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn several_primitives_are_named_id_hash_k_and_spheres_are_balls() {
        let text = r#"
world:
  collision_objects:
    - id: post
      primitives:
        - {type: sphere, dimensions: [0.1]}
        - {type: box, dimensions: [1, 1, 1]}
      primitive_poses:
        - {position: [0, 0, 1], orientation: [0, 0, 0, 1]}
        - {position: [0, 0, 0], orientation: [0, 0, 0, 1]}
"#;
        let obs = scene(text).unwrap();
        let names: Vec<&str> = obs.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(names, ["post#0", "post#1"]);
        assert_eq!(obs[0].shape, Shape::Sphere { radius: 0.1 });
        assert_eq!(obs[0].x_wo.translation.vector, Vec3::new(0.0, 0.0, 1.0));
    }

    #[test]
    fn a_wrong_dimension_count_names_entry_and_field() {
        let text = TWO_OBJECTS.replace("[0.4, 0.2, 0.1]", "[0.4, 0.2]");
        assert_eq!(
            scene_err(&text),
            "problems.tar.bz2: problems/box_ur5/scene0003.yaml: \
             world.collision_objects[0].primitives[0].dimensions: expected 3 numbers for a box \
             [x, y, z], got 2"
        );
        let text = TWO_OBJECTS.replace("[0.14, 0.03]", "[0.14, 0.03, 1]");
        assert!(
            scene_err(&text).contains(
                "world.collision_objects[1].primitives[0].dimensions: expected 2 numbers for a \
                 cylinder [height, radius], got 3"
            ),
            "{}",
            scene_err(&text)
        );
        let text = TWO_OBJECTS.replace("[0.14, 0.03]", "[0.14, -0.03]");
        assert!(
            scene_err(&text)
                .contains("collision_objects[1].primitives[0].dimensions[1]: must be > 0"),
            "{}",
            scene_err(&text)
        );
    }

    #[test]
    fn a_non_unit_quaternion_is_refused_and_a_nearly_unit_one_normalized() {
        let text = TWO_OBJECTS.replace("[0, 0, 0, 1]", "[0, 0, 0, 0.5]");
        let e = scene_err(&text);
        assert!(
            e.contains(
                "world.collision_objects[0].primitive_poses[0].orientation: quaternion \
                 [x, y, z, w] has norm 0.5, not 1"
            ),
            "{e}"
        );
        let text = TWO_OBJECTS.replace("[0, 0, 0, 1]", "[0, 0, 0, 1, 0]");
        assert!(scene_err(&text).contains("expected a quaternion [x, y, z, w], got 5"));
        let text = TWO_OBJECTS.replace("[0, 0, 0, 1]", "[0, 0, 0, .nan]");
        assert!(
            scene_err(&text).contains("primitive_poses[0].orientation[3]: not a finite number"),
            "{}",
            scene_err(&text)
        );
        // within the tolerance: normalized, so the pose is the exact rotation
        let text = TWO_OBJECTS.replace("[0, 0, 0, 1]", "[0, 0, 0, 1.0005]");
        let obs = scene(&text).unwrap();
        let r = obs[0].x_wo.rotation.matrix();
        assert!((r * r.transpose() - crate::math::Mat3::identity()).norm() < 1e-14);
    }

    #[test]
    fn unsupported_or_inconsistent_scenes_are_refused() {
        let cases = [
            (
                TWO_OBJECTS.replace("type: box", "type: cone"),
                "primitives[0].type: cones are not supported",
            ),
            (
                TWO_OBJECTS.replace("    - id: shelf\n", "    - id: shelf\n      planes: [{coef: [0, 0, 1, 0]}]\n"),
                "collision_objects[0].planes: planes are not supported",
            ),
            (
                TWO_OBJECTS.replace("id: can", "id: shelf"),
                "collision_objects[1].id: duplicate object id \"shelf\"",
            ),
            (
                TWO_OBJECTS.replace("      id: can\n", "      id: can\n      header: {frame_id: base_link}\n"),
                "collision_objects[1].header.frame_id: frame \"base_link\"",
            ),
            (
                TWO_OBJECTS.replace("      id: can\n", "      id: can\n      operation: remove\n"),
                "collision_objects[1].operation: only \"add\"",
            ),
            (
                TWO_OBJECTS.replace(
                    "      primitive_poses:\n        - position: [0.5, 0, 0.25]\n          orientation: [0, 0, 0, 1]\n",
                    "      primitive_poses: []\n",
                ),
                "collision_objects[0].primitive_poses: 0 poses for 1 primitives",
            ),
            (
                TWO_OBJECTS.replace("position: [1.0, 2.0, 3.0]", "position: [1.0, 2.0]"),
                "collision_objects[0].pose.position: expected 3 numbers [x, y, z], got 2",
            ),
        ];
        for (text, want) in cases {
            let e = scene_err(&text);
            assert!(e.contains(want), "{e}\nwanted: {want}");
            assert!(e.starts_with("problems.tar.bz2: problems/box_ur5/scene0003.yaml: "));
        }
    }

    #[test]
    fn a_fixed_frame_transform_other_than_the_identity_is_refused() {
        let frames = |t: &str, r: &str| {
            format!(
                "fixed_frame_transforms:\n  - header: {{frame_id: world}}\n    child_frame_id: \
                 world\n    transform:\n      translation: {t}\n      rotation: {r}\n{TWO_OBJECTS}"
            )
        };
        // the identity (as MoveIt writes the planning frame's) changes nothing
        for (t, r) in [
            ("[0, 0, 0]", "[0, 0, 0, 1]"),
            ("{x: 0, y: 0, z: 0}", "{x: 0, y: 0, z: 0, w: -1}"),
        ] {
            assert_eq!(scene(&frames(t, r)).unwrap(), scene(TWO_OBJECTS).unwrap());
        }
        assert_eq!(
            scene_err(&frames("[5, 5, 5]", "[0, 0, 0, 1]")),
            "problems.tar.bz2: problems/box_ur5/scene0003.yaml: \
             fixed_frame_transforms[0].transform.translation: [5, 5, 5] m for the frame \
             \"world\": only identity fixed frame transforms are supported (objects are read in \
             the world frame, the URDF root)"
        );
        let e = scene_err(&frames(
            "[0, 0, 0]",
            "[0, 0, 0.7071067811865476, 0.7071067811865476]",
        ));
        assert!(
            e.contains("fixed_frame_transforms[0].transform.rotation: a rotation of 1.57"),
            "{e}"
        );
        let e = scene_err(&frames("[0, 0]", "[0, 0, 0, 1]"));
        assert!(
            e.contains("fixed_frame_transforms[0].transform.translation: expected 3 numbers"),
            "{e}"
        );
    }

    #[test]
    fn yaml_type_errors_name_the_field_path() {
        let text = TWO_OBJECTS.replace("dimensions: [0.4, 0.2, 0.1]", "dimensions: [0.4, a, 0.1]");
        let e = scene_err(&text);
        assert!(
            e.starts_with(
                "problems.tar.bz2: problems/box_ur5/scene0003.yaml: \
                 world.collision_objects[0].primitives[0].dimensions[1]: "
            ),
            "{e}"
        );
        assert_eq!(e.lines().count(), 1);
        let e = scene_err("world: [unclosed");
        assert!(
            e.starts_with("problems.tar.bz2: problems/box_ur5/scene0003.yaml: "),
            "{e}"
        );
        // a scene without a world has no obstacles
        assert!(scene("name: empty\n").unwrap().is_empty());
    }

    #[test]
    fn inline_meshes_are_read_with_their_pose() {
        let text = r#"
world:
  collision_objects:
    - id: wedge
      pose: {position: [1, 0, 0], orientation: [0, 0, 0, 1]}
      meshes:
        - vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0], {x: 0, y: 0, z: 1}]
          triangles: [[0, 2, 1], [0, 1, 3], {vertex_indices: [0, 3, 2]}, [1, 2, 3]]
      mesh_poses:
        - {position: [0, 0, 2], orientation: [0, 0, 0, 1]}
"#;
        let obs = scene(text).unwrap();
        assert_eq!(obs[0].x_wo.translation.vector, Vec3::new(1.0, 0.0, 2.0));
        match &obs[0].shape {
            Shape::Mesh {
                vertices,
                triangles,
            } => {
                assert_eq!(vertices[3], Vec3::new(0.0, 0.0, 1.0));
                assert_eq!(triangles[2], [0, 3, 2]);
                let obj = mesh_obj(vertices, triangles);
                assert!(
                    obj.contains("\nv 0.0 0.0 1.0\n") && obj.contains("\nf 1 4 3\n"),
                    "{obj}"
                );
            }
            other => panic!("{other:?}"),
        }
        let e = scene_err(&text.replace("[1, 2, 3]]", "[1, 2, 4]]"));
        assert!(
            e.contains("meshes[0].triangles[3][2]: vertex index 4 out of range"),
            "{e}"
        );
    }

    const REQUEST: &str = r#"
goal_constraints:
  - joint_constraints:
      - joint_name: j1
        position: -0.5
      - {position: 0.2, joint_name: j3}
      - {joint_name: j2, position: 0.1}
      - {joint_name: j4, position: 0.3}
      - {joint_name: j6, position: 0.5}
      - {joint_name: j5, position: 0.4}
group_name: manipulator
start_state:
  joint_state:
    position: [9, 1.2, -1.1, 0, -1.3, -1.4, 2.5]
    name: [finger, j1, j2, j3, j4, j5, j6]
"#;

    fn request(text: &str) -> Result<(Vec<f64>, Vec<f64>)> {
        parse_request(text, &origin("problems/box_ur5/request0003.yaml"), &arm())
    }

    #[test]
    fn joints_are_matched_by_name_and_extras_ignored() {
        let (start, goal) = request(REQUEST).unwrap();
        assert_eq!(start, [1.2, -1.1, 0.0, -1.3, -1.4, 2.5]);
        assert_eq!(goal, [-0.5, 0.1, 0.2, 0.3, 0.4, 0.5]);
    }

    #[test]
    fn a_missing_or_repeated_arm_joint_is_an_error() {
        let e = request(&REQUEST.replace("finger, j1, j2", "finger, j1, jx"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "problems.tar.bz2: problems/box_ur5/request0003.yaml: start_state.joint_state.name: \
             the arm's joint \"j2\" (joint 2 of the robot) is missing"
        );
        let e = request(&REQUEST.replace("joint_name: j6", "joint_name: j7"))
            .unwrap_err()
            .to_string();
        assert!(
            e.ends_with(
                "goal_constraints[0].joint_constraints: no constraint on the arm's joint \"j6\" \
                 (joint 6 of the robot)"
            ),
            "{e}"
        );
        let e = request(&REQUEST.replace("joint_name: j6", "joint_name: j5"))
            .unwrap_err()
            .to_string();
        assert!(
            e.ends_with("joint_constraints[5].joint_name: joint \"j5\" is constrained twice"),
            "{e}"
        );
        let e = request(&REQUEST.replace("[9, 1.2,", "[1.2,"))
            .unwrap_err()
            .to_string();
        assert!(
            e.ends_with("start_state.joint_state.position: 6 positions for 7 names"),
            "{e}"
        );
        let two_goals = REQUEST.replace(
            "group_name:",
            "  - joint_constraints: [{joint_name: j1, position: 0}]\ngroup_name:",
        );
        let e = request(&two_goals).unwrap_err().to_string();
        assert!(
            e.ends_with("goal_constraints: expected one goal, got 2"),
            "{e}"
        );
    }

    #[test]
    fn the_toml_reads_back_to_the_same_numbers() {
        let obs = scene(TWO_OBJECTS).unwrap();
        let (start, goal) = request(REQUEST).unwrap();
        let mut p = Problem {
            set: "box".into(),
            number: "0003".into(),
            scene_entry: "problems/box_ur5/scene0003.yaml".into(),
            request_entry: "problems/box_ur5/request0003.yaml".into(),
            start,
            goal,
            obstacles: obs,
        };
        // awkward numbers: tiny, huge, negative zero, many digits
        p.start[0] = 1e-300;
        p.start[1] = -0.0;
        p.goal[2] = 1.0 / 3.0;
        p.goal[3] = 1e17;
        let refs = ScenarioRefs {
            archive_name: ARCHIVE,
            robot: "../../ur5 \"x\".urdf",
            srdf: Some("../ur5.srdf"),
        };
        let text = scenario_toml(&p, &refs);
        let raw: crate::scenario::ScenarioFile =
            crate::scenario::parse_toml(&text, Path::new("s.toml")).unwrap();
        assert_eq!(raw.name, "box-0003");
        assert_eq!(
            raw.robot.as_deref(),
            Some(Path::new("../../ur5 \"x\".urdf"))
        );
        assert_eq!(raw.srdf.as_deref(), Some(Path::new("../ur5.srdf")));
        assert!(
            raw.description
                .contains("problems/box_ur5/request0003.yaml")
        );
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(raw.start.joints.as_ref().unwrap()), bits(&p.start));
        assert_eq!(bits(raw.goal.joints.as_ref().unwrap()), bits(&p.goal));
        assert_eq!(raw.obstacles.len(), 2);
        let b = &raw.obstacles[0];
        assert_eq!(b.shape, crate::scenario::ShapeName::Cuboid);
        assert_eq!(b.size.as_deref(), Some(&[0.4, 0.2, 0.1][..]));
        let c = &raw.obstacles[1];
        assert_eq!(c.shape, crate::scenario::ShapeName::Cylinder);
        assert_eq!((c.radius, c.length), (Some(0.03), Some(0.14)));
        // the written centre and rpy give back the world pose
        for (o, spec) in p.obstacles.iter().zip(&raw.obstacles) {
            let c = spec.center.as_ref().unwrap();
            let r = spec.rpy.as_ref().unwrap();
            let x = Iso3::from_parts(
                Vec3::new(c[0], c[1], c[2]).into(),
                rot_from_rpy([r[0], r[1], r[2]]),
            );
            assert!(close(&x, &o.x_wo, 1e-15), "{}: {x} vs {}", o.name, o.x_wo);
        }
    }

    #[test]
    fn rpy_round_trips_at_gimbal_lock() {
        // pitch +90 degrees, with a roll and a yaw
        let q = Quat::from_euler_angles(0.3, std::f64::consts::FRAC_PI_2, 0.7);
        let text = TWO_OBJECTS.replace(
            "[0, 0, 0.7071067811865476, 0.7071067811865476]",
            &format!("[{:?}, {:?}, {:?}, {:?}]", q.i, q.j, q.k, q.w),
        );
        let obs = scene(&text).unwrap();
        let r = obs[0].x_wo.rotation;
        let back = rot_from_rpy(rpy_from_rot(&r));
        assert!((back.matrix() - r.matrix()).norm() < 1e-12);
    }

    #[test]
    fn entries_pair_by_directory_and_number_and_sort() {
        let entry = |name: &str, text: &str| Entry {
            name: name.into(),
            text: text.into(),
        };
        let scene_text = "world:\n  collision_objects: []\n";
        let entries = vec![
            entry("problems/table_ur5/request0010.yaml", REQUEST),
            entry("problems/box_ur5/scene0002.yaml", scene_text),
            entry("problems/table_ur5/scene0010.yaml", scene_text),
            entry("problems/box_ur5/request0002.yaml", REQUEST),
            entry("problems/table_ur5/scene0009.yaml", TWO_OBJECTS),
            entry("problems/table_ur5/request0009.yaml", REQUEST),
            entry("problems/README.md", "not a problem"),
        ];
        let (ps, ignored) = problems(Path::new(ARCHIVE), &entries, &arm()).unwrap();
        let names: Vec<String> = ps.iter().map(|p| p.name()).collect();
        assert_eq!(names, ["box-0002", "table-0009", "table-0010"]);
        assert_eq!(ps[1].obstacles.len(), 2);
        assert_eq!(ps[1].scenario_path(), "table/table-0009.toml");
        assert_eq!(ignored, ["problems/README.md"]);
        // a scene without its request
        let e = problems(Path::new(ARCHIVE), &entries[1..], &arm())
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "problems.tar.bz2: problems/table_ur5/scene0010.yaml: has no request beside it"
        );
        // nothing to import
        assert!(problems(Path::new(ARCHIVE), &entries[6..], &arm()).is_err());
    }

    #[test]
    fn set_names_drop_the_robot_suffix() {
        assert_eq!(set_name("bookshelf_small_ur5"), "bookshelf_small");
        assert_eq!(set_name("box_ur5"), "box");
        assert_eq!(set_name("cage"), "cage");
    }

    #[test]
    fn a_set_name_that_is_not_a_plain_directory_name_is_refused() {
        for bad in [
            "..",
            ".",
            ".hidden",
            "a\\b",
            "a\u{1}b",
            "index.json",
            "INDEX.JSON",
            "",
        ] {
            assert!(unsafe_set_name(bad).is_some(), "{bad:?} accepted");
        }
        for good in ["box", "bookshelf_small", "a.b", "cage-2"] {
            assert_eq!(unsafe_set_name(good), None, "{good:?} refused");
        }
        let scene_text = "world:\n  collision_objects: []\n";
        for (dir, set) in [
            ("..", ".."),
            (".._ur5", ".."),
            ("index.json_ur5", "index.json"),
        ] {
            let entries = [
                Entry {
                    name: format!("problems/{dir}/scene0001.yaml"),
                    text: scene_text.into(),
                },
                Entry {
                    name: format!("problems/{dir}/request0001.yaml"),
                    text: REQUEST.into(),
                },
            ];
            let e = problems(Path::new(ARCHIVE), &entries, &arm())
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with(&format!(
                    "problems.tar.bz2: problems/{dir}/scene0001.yaml: the set name {set:?} (of \
                     the directory {dir:?}) "
                )),
                "{e}"
            );
        }
    }

    #[test]
    fn relative_paths_climb_to_the_common_ancestor() {
        let rel = |a: &str, b: &str| relative_path(Path::new(a), Path::new(b)).unwrap();
        assert_eq!(
            rel("/out/box", "/data/ur5.urdf"),
            Path::new("../../data/ur5.urdf")
        );
        assert_eq!(
            rel("/data/out/box", "/data/ur5.urdf"),
            Path::new("../../ur5.urdf")
        );
        assert_eq!(rel("/data", "/data/r/ur5.urdf"), Path::new("r/ur5.urdf"));
        assert_eq!(relative_path(Path::new("/a"), Path::new("b")), None);
    }
}
