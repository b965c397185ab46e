//! Triangle-mesh obstacles loaded from OBJ or STL files.
//!
//! Supported formats, chosen by the file extension (case-insensitive):
//! - `.obj` (Wavefront OBJ, read with `tobj`): polygons are triangulated and every object and
//!   group in the file is merged into one mesh; materials, normals and texture coordinates are
//!   ignored.
//! - `.stl` (ASCII or binary, read with `stl_io`).
//!
//! The coordinates in the file are taken to be metres, in the obstacle's own frame, unless the
//! scenario's `scale` says otherwise (see [`TriMeshData::transformed`]).
//!
//! On loading, vertices with bitwise-identical coordinates are merged (STL stores every
//! triangle's corners separately, and OBJ files may repeat positions across objects or for
//! different normals), so that [`TriMeshData::is_closed`] can check that the surface is
//! watertight: a closed surface is needed to tell inside from outside.

use std::collections::HashMap;
use std::io::{BufReader, Cursor};
use std::path::Path;

use crate::error::{Error, Result};
use crate::math::{Iso3, Vec3};

/// A triangle is degenerate when its area is at most this times the squared diagonal of the
/// mesh's bounding box.
const DEGENERATE_REL_AREA: f64 = 1e-12;

/// The extensions [`TriMeshData::load`] understands, for error messages.
const SUPPORTED: &str = "supported: .obj, .stl";

/// An indexed triangle mesh in metres.
///
/// Triangles list vertex indices counter-clockwise seen from outside (after
/// [`TriMeshData::orient_outward`]), so their normals point out of the solid.
#[derive(Debug, Clone, PartialEq)]
pub struct TriMeshData {
    /// Vertex positions (m).
    pub vertices: Vec<Vec3>,
    /// Triangles as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

/// What is wrong with one undirected edge of a mesh that is not closed.
struct BadEdge {
    /// The edge's vertex indices, smaller first.
    edge: (u32, u32),
    /// How many triangles traverse it from the smaller index to the larger.
    forward: usize,
    /// How many triangles traverse it from the larger index to the smaller.
    backward: usize,
}

impl TriMeshData {
    /// Loads a mesh from an OBJ or STL file, chosen by the extension (case-insensitive).
    ///
    /// Arguments: `path`, the mesh file. Its coordinates are taken as metres.
    ///
    /// Returns the merged mesh of every object in the file, with bitwise-identical vertices
    /// merged into one. The mesh is not required to be closed or outward-oriented here: use
    /// [`TriMeshData::check_closed`] and [`TriMeshData::orient_outward`] where that matters.
    ///
    /// # Errors
    /// An [`Error::Input`] naming `path` when the file cannot be read (with the OS error), the
    /// extension is neither `.obj` nor `.stl`, the parser rejects the file (with its message),
    /// the mesh has no triangles, a vertex coordinate is not finite, a triangle index is out of
    /// range, or some triangles have (near-)zero area relative to the mesh size.
    pub fn load(path: &Path) -> Result<Self> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        let is_obj = match ext.as_deref() {
            Some("obj") => true,
            Some("stl") => false,
            Some(other) => {
                return Err(Error::file(
                    path,
                    format!("unsupported mesh format `.{other}`; {SUPPORTED}"),
                ));
            }
            None => {
                return Err(Error::file(
                    path,
                    format!("mesh file has no extension; {SUPPORTED}"),
                ));
            }
        };
        let bytes = crate::input::read(path, crate::input::InputKind::Mesh)
            .map_err(|e| Error::file(path, format!("cannot read mesh file: {e}")))?;
        let raw = if is_obj {
            parse_obj(&bytes)
        } else {
            parse_stl(&bytes)
        };
        raw.and_then(|(vertices, triangles)| build(&vertices, &triangles))
            .map_err(|msg| Error::file(path, msg))
    }

    /// The number of undirected edges that are not shared by exactly two triangles traversing
    /// it in opposite directions: boundary edges (one triangle), non-manifold edges (three or
    /// more) and edges whose two triangles are inconsistently oriented.
    ///
    /// Returns 0 for a closed, consistently oriented surface.
    pub fn open_edges(&self) -> usize {
        self.bad_edges().len()
    }

    /// Whether the mesh is a closed, consistently oriented surface: it has triangles and every
    /// undirected edge belongs to exactly two triangles that traverse it in opposite directions.
    pub fn is_closed(&self) -> bool {
        !self.triangles.is_empty() && self.open_edges() == 0
    }

    /// Checks that the mesh is closed (see [`TriMeshData::is_closed`]).
    ///
    /// Arguments: `path`, the file the mesh came from, for the error message.
    ///
    /// # Errors
    /// An [`Error::Input`] naming `path` and one offending edge (vertex indices, 0-based, smaller
    /// first) when the mesh is empty, open, non-manifold or inconsistently oriented.
    pub fn check_closed(&self, path: &Path) -> Result<()> {
        const WHY: &str = "a closed surface is needed to tell inside from outside";
        if self.triangles.is_empty() {
            return Err(Error::file(
                path,
                format!("empty mesh: no triangles; {WHY}"),
            ));
        }
        let bad = self.bad_edges();
        let Some(first) = bad.iter().min_by_key(|b| b.edge) else {
            return Ok(());
        };
        let (a, b) = first.edge;
        let n = first.forward + first.backward;
        let what = match n {
            1 => format!("open mesh: edge ({a}, {b}) belongs to 1 triangle"),
            2 => format!(
                "inconsistently oriented mesh: edge ({a}, {b}) is traversed in the same \
                 direction by both of its 2 triangles"
            ),
            _ => format!("non-manifold mesh: edge ({a}, {b}) belongs to {n} triangles"),
        };
        let others = match bad.len() - 1 {
            0 => String::new(),
            k => format!(" ({k} more bad edges)"),
        };
        Err(Error::file(path, format!("{what}{others}; {WHY}")))
    }

    /// The signed volume enclosed by the mesh (m^3), by the divergence theorem.
    ///
    /// Returns a positive value for a closed mesh whose triangles are counter-clockwise seen
    /// from outside, a negative one when they are all flipped. Meaningless for an open mesh.
    ///
    /// # Panics
    /// If a triangle index is out of range, which never happens for a mesh from
    /// [`TriMeshData::load`].
    pub fn signed_volume(&self) -> f64 {
        // Measure from the box centre to keep the sum well conditioned far from the origin.
        let (lo, hi) = self.aabb();
        let c = (lo + hi) * 0.5;
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, d] = t.map(|i| self.vertices[i as usize] - c);
                a.dot(&b.cross(&d))
            })
            .sum::<f64>()
            / 6.0
    }

    /// Flips every triangle when [`TriMeshData::signed_volume`] is negative, so that a closed
    /// mesh ends up with outward normals. Does nothing otherwise.
    pub fn orient_outward(&mut self) {
        if self.signed_volume() < 0.0 {
            for t in &mut self.triangles {
                t.swap(1, 2);
            }
        }
    }

    /// The mesh scaled per axis in its own frame, then moved by `pose`:
    /// `p' = pose * (scale ⊙ p)`.
    ///
    /// Arguments: `scale`, the per-axis scale factors (unitless; the file's units times
    /// `scale` must give metres); `pose`, the pose of the mesh frame in the target frame.
    ///
    /// Returns the transformed copy. When `scale` mirrors the mesh (an odd number of negative
    /// factors) every triangle is flipped too, so that outward normals stay outward. A zero
    /// factor flattens the mesh; callers should reject it.
    pub fn transformed(&self, scale: &Vec3, pose: &Iso3) -> TriMeshData {
        let vertices = self
            .vertices
            .iter()
            .map(|v| pose.rotation * v.component_mul(scale) + pose.translation.vector)
            .collect();
        let mirrored = scale.x * scale.y * scale.z < 0.0;
        let triangles = self
            .triangles
            .iter()
            .map(|&[a, b, c]| if mirrored { [a, c, b] } else { [a, b, c] })
            .collect();
        TriMeshData {
            vertices,
            triangles,
        }
    }

    /// The axis-aligned bounding box of the vertices (m).
    ///
    /// Returns `(min, max)` corners; both are the origin for a mesh without vertices.
    pub fn aabb(&self) -> (Vec3, Vec3) {
        let Some(first) = self.vertices.first() else {
            return (Vec3::zeros(), Vec3::zeros());
        };
        self.vertices
            .iter()
            .fold((*first, *first), |(lo, hi), v| (lo.inf(v), hi.sup(v)))
    }

    /// The undirected edges that break closedness, in no particular order.
    fn bad_edges(&self) -> Vec<BadEdge> {
        let mut uses: HashMap<(u32, u32), (usize, usize)> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let entry = uses.entry((a.min(b), a.max(b))).or_default();
                if a <= b {
                    entry.0 += 1;
                } else {
                    entry.1 += 1;
                }
            }
        }
        uses.into_iter()
            .filter(|&(_, (f, b))| (f, b) != (1, 1))
            .map(|(edge, (forward, backward))| BadEdge {
                edge,
                forward,
                backward,
            })
            .collect()
    }
}

/// Vertex positions and triangles as read from a file, before any checks.
type RawMesh = (Vec<[f64; 3]>, Vec<[usize; 3]>);

/// Reads every model of an OBJ file, triangulated, into one raw mesh.
fn parse_obj(bytes: &[u8]) -> std::result::Result<RawMesh, String> {
    // Triangulated, one index per vertex, points and lines skipped (and no feature-gated
    // merging or reordering, whatever features other crates enable).
    let options = tobj::GPU_LOAD_OPTIONS;
    // Materials do not matter for collision geometry: never open the referenced .mtl files.
    let (models, _materials) = tobj::load_obj_buf(&mut BufReader::new(bytes), &options, |_| {
        Ok(Default::default())
    })
    .map_err(|e| match e {
        tobj::LoadError::FaceVertexOutOfBounds => {
            "triangle index out of range: a face refers to a vertex that does not exist".to_string()
        }
        e => format!("cannot parse OBJ: {e}"),
    })?;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for model in &models {
        let mesh = &model.mesh;
        let offset = vertices.len();
        vertices.extend(
            mesh.positions
                .chunks_exact(3)
                .map(|p| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]),
        );
        if mesh.indices.len() % 3 != 0 {
            return Err(format!(
                "cannot parse OBJ: object `{}` has {} face indices, not a multiple of 3",
                model.name,
                mesh.indices.len()
            ));
        }
        triangles.extend(
            mesh.indices
                .chunks_exact(3)
                .map(|t| [0, 1, 2].map(|k| offset + t[k] as usize)),
        );
    }
    Ok((vertices, triangles))
}

/// Reads an ASCII or binary STL file into a raw mesh.
fn parse_stl(bytes: &[u8]) -> std::result::Result<RawMesh, String> {
    if bytes.is_empty() {
        return Err("empty mesh: the file is empty".to_string());
    }
    let mesh =
        stl_io::read_stl(&mut Cursor::new(bytes)).map_err(|e| format!("cannot parse STL: {e}"))?;
    // A binary file holds its triangle count at bytes 80..84 and 50 bytes a triangle after:
    // a count below what the file holds would drop the rest without a word.
    if let Some(n) = bytes
        .get(80..84)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    {
        let held = (bytes.len() - 84) / 50;
        if mesh.faces.len() == n as usize && held > n as usize {
            return Err(format!(
                "binary STL header says {n} triangles, but the file holds {held}: truncated \
                 count (a broken export?)"
            ));
        }
    }
    let vertices = mesh.vertices.iter().map(|v| v.0.map(f64::from)).collect();
    let triangles = mesh.faces.iter().map(|f| f.vertices).collect();
    Ok((vertices, triangles))
}

/// Checks a raw mesh, merges bitwise-identical vertices and rejects degenerate triangles.
fn build(
    vertices: &[[f64; 3]],
    triangles: &[[usize; 3]],
) -> std::result::Result<TriMeshData, String> {
    if triangles.is_empty() {
        return Err("empty mesh: the file has no triangles".to_string());
    }
    for (t, tri) in triangles.iter().enumerate() {
        for &i in tri {
            let Some(p) = vertices.get(i) else {
                return Err(format!(
                    "triangle index out of range: triangle {t} refers to vertex {i}, but the \
                     mesh has {} vertices",
                    vertices.len()
                ));
            };
            if !p.iter().all(|x| x.is_finite()) {
                return Err(format!(
                    "non-finite vertex coordinate: vertex {i} = ({}, {}, {}), used by triangle {t}",
                    p[0], p[1], p[2]
                ));
            }
        }
    }

    // Merge vertices by bit pattern (with -0.0 folded into 0.0), keeping first-use order and
    // dropping vertices no triangle uses.
    let mut index_of: HashMap<[u64; 3], u32> = HashMap::new();
    let mut merged: Vec<Vec3> = Vec::new();
    let mut out = Vec::with_capacity(triangles.len());
    for tri in triangles {
        let mut new = [0u32; 3];
        for (slot, &i) in new.iter_mut().zip(tri) {
            let p = vertices[i];
            let key = p.map(|x| (x + 0.0).to_bits());
            *slot = match index_of.get(&key) {
                Some(&j) => j,
                None => {
                    let j = u32::try_from(merged.len())
                        .map_err(|_| "too many vertices: more than 2^32 - 1".to_string())?;
                    merged.push(Vec3::new(p[0], p[1], p[2]));
                    index_of.insert(key, j);
                    j
                }
            };
        }
        out.push(new);
    }
    let mesh = TriMeshData {
        vertices: merged,
        triangles: out,
    };

    let (lo, hi) = mesh.aabb();
    let min_area = DEGENERATE_REL_AREA * (hi - lo).norm_squared();
    let mut degenerate = mesh.triangles.iter().enumerate().filter(|(_, t)| {
        let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
        let area = 0.5 * (b - a).cross(&(c - a)).norm();
        area.is_nan() || area <= min_area
    });
    if let Some((first, _)) = degenerate.next() {
        let count = 1 + degenerate.count();
        return Err(format!(
            "degenerate mesh: {count} of {} triangles have zero area (below {DEGENERATE_REL_AREA:e} \
             x bounding-box diagonal^2), the first is triangle {first} (0-based, in file order)",
            mesh.triangles.len()
        ));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicUsize, Ordering};

    const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/meshes/fixture.obj");

    /// A file in the temp directory with a unique name, removed on drop.
    struct TempFile(PathBuf);

    impl TempFile {
        fn new(name: &str, contents: &[u8]) -> Self {
            static NEXT: AtomicUsize = AtomicUsize::new(0);
            let n = NEXT.fetch_add(1, Ordering::Relaxed);
            let path =
                std::env::temp_dir().join(format!("apf_mesh_{}_{n}_{name}", std::process::id()));
            std::fs::write(&path, contents).unwrap();
            TempFile(path)
        }

        fn name(&self) -> String {
            self.0.file_name().unwrap().to_string_lossy().into_owned()
        }
    }

    impl Drop for TempFile {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }

    /// The unit cube [0, 1]^3, vertex `x + 2y + 4z`, outward-oriented.
    fn cube() -> TriMeshData {
        let vertices = (0..8)
            .map(|i| Vec3::new(f64::from(i & 1), f64::from((i >> 1) & 1), f64::from(i >> 2)))
            .collect();
        let triangles = vec![
            [0, 2, 3],
            [0, 3, 1], // z = 0
            [4, 5, 7],
            [4, 7, 6], // z = 1
            [0, 1, 5],
            [0, 5, 4], // y = 0
            [2, 6, 7],
            [2, 7, 3], // y = 1
            [0, 4, 6],
            [0, 6, 2], // x = 0
            [1, 3, 7],
            [1, 7, 5], // x = 1
        ];
        TriMeshData {
            vertices,
            triangles,
        }
    }

    fn obj_text(m: &TriMeshData) -> String {
        let mut s = String::from("# test mesh\n");
        for v in &m.vertices {
            s += &format!("v {} {} {}\n", v.x, v.y, v.z);
        }
        for t in &m.triangles {
            s += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
        }
        s
    }

    /// Triangles as coordinate triples, each rotated to start at its smallest corner (keeping
    /// its orientation), sorted: equal for meshes that differ only in vertex numbering.
    fn canonical(m: &TriMeshData) -> Vec<[[i64; 3]; 3]> {
        let mut tris: Vec<_> = m
            .triangles
            .iter()
            .map(|t| {
                let c = t.map(|i| {
                    m.vertices[i as usize]
                        .map(|x| (x * 1e6).round() as i64)
                        .into()
                });
                let k = (0..3).min_by_key(|&k| c[k]).unwrap();
                [c[k], c[(k + 1) % 3], c[(k + 2) % 3]]
            })
            .collect();
        tris.sort();
        tris
    }

    fn assert_vec_near(a: Vec3, b: Vec3, tol: f64) {
        assert!((a - b).amax() <= tol, "{a:?} != {b:?} (tol {tol})");
    }

    /// Loads `contents` written to a temp file `name`, expects an input error naming the file,
    /// returns its message.
    fn load_err(name: &str, contents: &[u8]) -> String {
        let f = TempFile::new(name, contents);
        let e = TriMeshData::load(&f.0).expect_err("load should fail");
        let msg = e.to_string();
        assert!(
            msg.contains(&f.name()),
            "message does not name the file: {msg}"
        );
        assert!(!msg.contains('\n'), "message is not one line: {msg}");
        assert!(matches!(e, crate::Error::Input { .. }), "{e:?}");
        msg
    }

    #[test]
    fn fixture_is_a_closed_outward_part_of_the_documented_size() {
        let path = Path::new(FIXTURE);
        let m = TriMeshData::load(path).unwrap();
        assert!(
            (200..=800).contains(&m.triangles.len()),
            "{}",
            m.triangles.len()
        );
        assert_eq!(m.open_edges(), 0);
        assert!(m.is_closed());
        m.check_closed(path).unwrap();

        // Origin at the centre of the base, 0.14 m across, 0.20 m high.
        let (lo, hi) = m.aabb();
        assert_vec_near(lo, Vec3::new(-0.07, -0.07, 0.0), 1e-6);
        assert_vec_near(hi, Vec3::new(0.07, 0.07, 0.2), 1e-6);

        // Independent estimate: the (r, z) profile in the file header, revolved as a stack of
        // regular 32-gon frustums, V = k h / 3 (r1^2 + r1 r2 + r2^2) with k = n/2 sin(2 pi/n).
        let profile = [
            (0.070, 0.000),
            (0.070, 0.022),
            (0.064, 0.028),
            (0.030, 0.028),
            (0.030, 0.135),
            (0.045, 0.140),
            (0.045, 0.158),
            (0.036, 0.162),
            (0.036, 0.190),
            (0.028, 0.200),
        ];
        let n = 32.0;
        let k = n / 2.0 * (std::f64::consts::TAU / n).sin();
        let expect: f64 = profile
            .windows(2)
            .map(|w| {
                let ((r1, z1), (r2, z2)) = (w[0], w[1]);
                k * (z2 - z1) / 3.0 * (r1 * r1 + r1 * r2 + r2 * r2)
            })
            .sum();
        let v = m.signed_volume();
        assert!(v > 0.0);
        assert!((v - expect).abs() < 1e-4 * expect, "volume {v} vs {expect}");

        // Already outward: orient_outward changes nothing.
        let mut o = m.clone();
        o.orient_outward();
        assert_eq!(o, m);
    }

    #[test]
    fn binary_stl_round_trips_to_the_same_closed_cube() {
        let c = cube();
        let tris: Vec<stl_io::Triangle> = c
            .triangles
            .iter()
            .map(|t| stl_io::Triangle {
                normal: stl_io::Normal::new([0.0; 3]),
                vertices: t.map(|i| {
                    let v = c.vertices[i as usize];
                    stl_io::Vertex::new([v.x as f32, v.y as f32, v.z as f32])
                }),
            })
            .collect();
        let mut bytes = Vec::new();
        stl_io::write_stl(&mut bytes, tris.iter()).unwrap();
        let f = TempFile::new("cube.stl", &bytes);
        let m = TriMeshData::load(&f.0).unwrap();
        assert_eq!(m.vertices.len(), 8, "identical corners must be merged");
        assert_eq!(m.triangles.len(), 12);
        assert!(m.is_closed());
        assert_eq!(canonical(&m), canonical(&c));
        assert!((m.signed_volume() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ascii_stl_and_upper_case_extensions_load() {
        let c = cube();
        let mut s = String::from("solid cube\n");
        for t in &c.triangles {
            s += "facet normal 0 0 0\nouter loop\n";
            for &i in t {
                let v = c.vertices[i as usize];
                s += &format!("vertex {} {} {}\n", v.x, v.y, v.z);
            }
            s += "endloop\nendfacet\n";
        }
        s += "endsolid cube\n";
        let f = TempFile::new("cube.STL", s.as_bytes());
        let m = TriMeshData::load(&f.0).unwrap();
        assert_eq!(m.vertices.len(), 8);
        assert_eq!(canonical(&m), canonical(&c));

        let f = TempFile::new("cube.Obj", obj_text(&c).as_bytes());
        let m = TriMeshData::load(&f.0).unwrap();
        assert!(m.is_closed());
        assert_eq!(canonical(&m), canonical(&c));
    }

    #[test]
    fn obj_objects_are_merged_and_welded() {
        // Two objects, each with its own copy of the cube's corners and half its faces.
        let c = cube();
        let mut s = String::new();
        for (o, half) in c.triangles.chunks(6).enumerate() {
            s += &format!("o part{o}\n");
            for v in &c.vertices {
                s += &format!("v {} {} {}\n", v.x, v.y, v.z);
            }
            for t in half {
                let [a, b, c] = t.map(|i| i64::from(i) - 8);
                s += &format!("f {a} {b} {c}\n");
            }
        }
        let f = TempFile::new("two_parts.obj", s.as_bytes());
        let m = TriMeshData::load(&f.0).unwrap();
        assert_eq!(m.vertices.len(), 8);
        assert!(m.is_closed());
        assert_eq!(canonical(&m), canonical(&c));
    }

    #[test]
    fn missing_file_is_an_input_error_with_the_os_error() {
        let path =
            std::env::temp_dir().join(format!("apf_mesh_{}_missing.obj", std::process::id()));
        let e = TriMeshData::load(&path).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("apf_mesh_") && msg.contains("missing.obj"),
            "{msg}"
        );
        assert!(
            msg.contains("cannot read") && msg.contains("os error"),
            "{msg}"
        );
        assert!(matches!(e, crate::Error::Input { .. }), "{e:?}");
    }

    #[test]
    fn unknown_extension_lists_the_supported_ones() {
        let msg = load_err("cube.ply", b"ply\n");
        assert!(
            msg.contains(".ply") && msg.contains(".obj") && msg.contains(".stl"),
            "{msg}"
        );
        let msg = load_err("cube", b"");
        assert!(msg.contains("no extension"), "{msg}");
    }

    #[test]
    fn empty_meshes_are_rejected() {
        let msg = load_err("empty.obj", b"# nothing but a point\nv 0 0 0\n");
        assert!(msg.contains("empty mesh"), "{msg}");
        let mut stl = vec![0u8; 84]; // header + zero triangles
        stl[..5].copy_from_slice(b"bin  ");
        let msg = load_err("empty.stl", &stl);
        assert!(msg.contains("empty mesh"), "{msg}");
    }

    #[test]
    fn parse_errors_carry_the_parser_message() {
        let msg = load_err("bad.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 x 3\n");
        assert!(msg.contains("cannot parse OBJ: face parse error"), "{msg}");
        let mut stl = vec![0u8; 84 + 20];
        stl[80] = 5; // claims 5 triangles, holds less than one
        let msg = load_err("short.stl", &stl);
        assert!(msg.contains("cannot parse STL"), "{msg}");
    }

    #[test]
    fn a_binary_stl_count_below_its_triangles_is_an_error() {
        let tri = |z: f32| {
            let mut t = vec![0u8; 12]; // normal
            for v in [[0.0, 0.0, z], [1.0, 0.0, z], [0.0, 1.0, z]] {
                for c in v {
                    t.extend_from_slice(&f32::to_le_bytes(c));
                }
            }
            t.extend_from_slice(&[0, 0]);
            t
        };
        let stl = |count: u8| {
            let mut b = vec![0u8; 84];
            b[..3].copy_from_slice(b"bin");
            b[80] = count;
            b.extend(tri(0.0));
            b.extend(tri(1.0));
            b
        };
        let f = TempFile::new("two.stl", &stl(2));
        assert_eq!(TriMeshData::load(&f.0).unwrap().triangles.len(), 2);
        let msg = load_err("one-of-two.stl", &stl(1));
        assert!(
            msg.contains("says 1 triangles, but the file holds 2"),
            "{msg}"
        );
    }

    #[test]
    fn degenerate_triangles_are_counted_and_located() {
        let mut text = obj_text(&cube());
        // Two zero-area triangles after the cube's 12: collinear corners, and a repeated one.
        text += "v 0.5 0 0\nf 1 9 2\nf 3 3 4\n";
        let msg = load_err("flat.obj", text.as_bytes());
        assert!(msg.contains("degenerate"), "{msg}");
        assert!(msg.contains("2 of 14 triangles"), "{msg}");
        assert!(msg.contains("triangle 12"), "{msg}");
    }

    #[test]
    fn non_finite_vertex_is_named() {
        let msg = load_err("nan.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
        assert!(msg.contains("non-finite vertex coordinate"), "{msg}");
        assert!(msg.contains("vertex 1 = (NaN, 0, 0)"), "{msg}");
    }

    #[test]
    fn out_of_range_index_is_rejected() {
        let msg = load_err("range.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
        assert!(msg.contains("index out of range"), "{msg}");
        // And directly, for indices that no parser checked.
        let e = build(&[[0.0; 3]; 3], &[[0, 1, 7]]).unwrap_err();
        assert!(e.contains("triangle 0 refers to vertex 7"), "{e}");
    }

    #[test]
    fn open_and_misoriented_meshes_fail_check_closed() {
        let path = Path::new("meshes/open_cube.obj");
        let mut open = cube();
        open.triangles.drain(2..4); // remove the top face
        assert_eq!(open.open_edges(), 4);
        assert!(!open.is_closed());
        let msg = open.check_closed(path).unwrap_err().to_string();
        assert!(
            msg.starts_with("meshes/open_cube.obj: open mesh: edge (4, 5) belongs to 1 triangle"),
            "{msg}"
        );
        assert!(
            msg.contains("3 more bad edges") && msg.contains("inside from outside"),
            "{msg}"
        );

        // The same from a file: the message names it.
        let f = TempFile::new("open_cube.obj", obj_text(&open).as_bytes());
        let m = TriMeshData::load(&f.0).unwrap();
        let msg = m.check_closed(&f.0).unwrap_err().to_string();
        assert!(
            msg.contains(&f.name()) && msg.contains("open mesh: edge ("),
            "{msg}"
        );

        let mut mis = cube();
        mis.triangles[0].swap(1, 2);
        assert!(!mis.is_closed());
        assert_eq!(mis.open_edges(), 3);
        let msg = mis.check_closed(path).unwrap_err().to_string();
        assert!(msg.contains("same direction"), "{msg}");

        assert!(
            !TriMeshData {
                vertices: vec![],
                triangles: vec![]
            }
            .is_closed()
        );
        cube().check_closed(path).unwrap();
    }

    #[test]
    fn orient_outward_fixes_a_flipped_mesh() {
        let c = cube();
        assert!((c.signed_volume() - 1.0).abs() < 1e-12);
        let mut flipped = c.clone();
        for t in &mut flipped.triangles {
            t.swap(0, 1);
        }
        assert!((flipped.signed_volume() + 1.0).abs() < 1e-12);
        flipped.orient_outward();
        assert!((flipped.signed_volume() - 1.0).abs() < 1e-12);
        assert!(flipped.is_closed());
        assert_eq!(canonical(&flipped), canonical(&c));
    }

    #[test]
    fn transformed_scales_then_moves() {
        let pose = Iso3::from_parts(
            nalgebra::Translation3::new(1.0, 2.0, 3.0),
            crate::math::Rot3::from_axis_angle(&Vec3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let m = cube().transformed(&Vec3::new(2.0, 3.0, 0.5), &pose);
        // [0,2]x[0,3]x[0,0.5], turned 90 deg about z: x in [-3,0], y in [0,2]; then moved.
        let (lo, hi) = m.aabb();
        assert_vec_near(lo, Vec3::new(-2.0, 2.0, 3.0), 1e-12);
        assert_vec_near(hi, Vec3::new(1.0, 4.0, 3.5), 1e-12);
        assert!((m.signed_volume() - 3.0).abs() < 1e-12);

        // A mirror keeps the normals outward.
        let m = cube().transformed(&Vec3::new(-1.0, 1.0, 1.0), &Iso3::identity());
        assert!((m.signed_volume() - 1.0).abs() < 1e-12);
        assert_vec_near(m.aabb().0, Vec3::new(-1.0, 0.0, 0.0), 0.0);
    }

    proptest! {
        #[test]
        fn transformed_keeps_closedness_and_scales_volume(
            axis_angle in prop::array::uniform3(-3.0f64..3.0),
            t in prop::array::uniform3(-5.0f64..5.0),
            s in prop::array::uniform3(prop_oneof![-3.0f64..-0.1, 0.1f64..3.0]),
        ) {
            let pose = Iso3::new(Vec3::from(t), Vec3::from(axis_angle));
            let scale = Vec3::from(s);
            let m = cube().transformed(&scale, &pose);
            prop_assert!(m.is_closed());
            let expect = (s[0] * s[1] * s[2]).abs();
            prop_assert!((m.signed_volume() - expect).abs() < 1e-9 * expect.max(1.0));
            let centre = pose * nalgebra::Point3::from(scale * 0.5);
            let (lo, hi) = m.aabb();
            prop_assert!(((lo + hi) * 0.5 - centre.coords).amax() < 1e-9);
        }
    }
}
