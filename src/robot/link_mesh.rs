//! Mesh collision geometry of robot links: where a URDF `<mesh filename>` points
//! ([`resolve`]: `package://`, `file://`, plain paths), the mesh loaded with its `scale`
//! ([`LinkMesh`]), and what is built from it once and shared: the parry `TriMesh` with its BVH
//! (the physics collider and the exact checker's shape), the convex hull's vertices (the
//! lowest point, for the floor), the bounding sphere, and the sphere coverings of the planning
//! model per tolerance.
//!
//! Loaded meshes are kept in a process-wide cache keyed by file, modification time and scale,
//! so that a suite of hundreds of scenarios over one robot reads and builds each mesh once.
//!
//! A closed mesh (every edge shared by two triangles, consistently oriented) is a solid:
//! a shape inside it is in collision. An open mesh (many CAD exports of grippers are) is a
//! surface: contacts are found where surfaces meet, and its covering spheres cover the surface.
//! Units: metres (the file's coordinates times `scale`).

use crate::convex_hull::ConvexHull;
use crate::envelope::Sphere;
use crate::math::{Vec3, to_glam};
use crate::mesh::TriMeshData;
use parry3d_f64::shape::{SharedShape, TriMeshFlags};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock, RwLock};

/// The mesh of one link collision element, in the element's frame (its `<origin>`), scaled.
pub struct LinkMesh {
    /// The `filename` as the URDF writes it.
    pub uri: String,
    /// The file it was read from.
    pub file: PathBuf,
    /// The URDF's `<mesh scale>` (unitless, per axis).
    pub scale: Vec3,
    /// Vertices (m) and triangles; outward-oriented when closed.
    pub data: TriMeshData,
    /// Whether the surface is closed (a solid; see the module docs).
    pub closed: bool,
    /// The vertices of the convex hull (m).
    pub hull: Vec<Vec3>,
    /// Centre of a sphere holding the mesh (the bounding box's centre, m).
    pub center: Vec3,
    /// Radius of that sphere (m).
    pub radius: f64,
    /// Axis-aligned bounds (m).
    pub aabb: (Vec3, Vec3),
    collider: SharedShape,
    convex: Option<Arc<ConvexHull>>,
    covers: Mutex<Vec<(f64, Arc<Vec<Sphere>>)>>,
}

impl PartialEq for LinkMesh {
    fn eq(&self, other: &Self) -> bool {
        self.file == other.file && self.scale == other.scale && self.data == other.data
    }
}

impl std::fmt::Debug for LinkMesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "LinkMesh({}, {} triangles, {})",
            self.file.display(),
            self.data.triangles.len(),
            if self.closed { "closed" } else { "open" }
        )
    }
}

/// Directories searched for `package://` URIs after a scenario's own `packages` (set by the
/// command line's `--package-path`).
static PACKAGE_PATH: RwLock<Vec<PathBuf>> = RwLock::new(Vec::new());

/// Set the directories searched for `package://` URIs after a scenario's own (the command
/// line's `--package-path`). Each is a package directory or a directory holding packages.
pub fn set_package_path(dirs: Vec<PathBuf>) {
    if let Ok(mut p) = PACKAGE_PATH.write() {
        *p = dirs;
    }
}

/// Where a URDF mesh `uri` points, as a file that exists:
/// - `package://PKG/REST`: for each directory `D` of `packages`, then of `--package-path`
///   ([`set_package_path`]), then the URDF's directory and each of its ancestors, then
///   `ROS_PACKAGE_PATH`: `D/REST` when `D` is named `PKG`, else `D/PKG/REST`; the first file
///   that exists;
/// - `file:///abs/path` or `file://rel/path` (relative to the URDF's directory);
/// - a plain path, relative to the URDF's directory unless absolute.
///
/// # Errors
/// A message listing the places tried when none holds the file.
pub fn resolve(uri: &str, urdf_dir: &Path, packages: &[PathBuf]) -> Result<PathBuf, String> {
    if let Some(rest) = uri.strip_prefix("package://") {
        let (pkg, rel) = rest.split_once('/').unwrap_or((rest, ""));
        let mut bases: Vec<PathBuf> = packages.to_vec();
        if let Ok(p) = PACKAGE_PATH.read() {
            bases.extend(p.iter().cloned());
        }
        bases.extend(urdf_dir.ancestors().map(Path::to_path_buf));
        if let Some(ros) = std::env::var_os("ROS_PACKAGE_PATH") {
            bases.extend(std::env::split_paths(&ros));
        }
        let mut tried = Vec::new();
        for b in bases {
            let named = b.file_name().is_some_and(|n| n == pkg);
            let candidate = if named {
                b.join(rel)
            } else {
                b.join(pkg).join(rel)
            };
            if candidate.is_file() {
                return Ok(candidate);
            }
            tried.push(candidate.display().to_string());
        }
        return Err(format!(
            "cannot resolve {uri:?}: no file at {} (add the package's directory to the scenario's `packages` or to --package-path)",
            tried.join(", ")
        ));
    }
    let path = match uri.strip_prefix("file://") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(uri),
    };
    let path = if path.is_absolute() {
        path
    } else {
        urdf_dir.join(path)
    };
    if path.is_file() {
        Ok(path)
    } else {
        Err(format!("mesh file {} not found", path.display()))
    }
}

type CacheKey = (PathBuf, [u64; 3]);
type CacheEntry = (Option<std::time::SystemTime>, Arc<LinkMesh>);

fn cache() -> &'static Mutex<HashMap<CacheKey, CacheEntry>> {
    static CACHE: OnceLock<Mutex<HashMap<CacheKey, CacheEntry>>> = OnceLock::new();
    CACHE.get_or_init(Default::default)
}

impl LinkMesh {
    /// The mesh of `file` (already resolved from `uri`) scaled by `scale`, from the cache
    /// when the same file, unchanged, was loaded with the same scale before.
    ///
    /// # Errors
    /// A message when the file cannot be read or parsed ([`TriMeshData::load`]), a scale
    /// factor is zero or not finite, or parry cannot build the mesh.
    pub fn load(uri: &str, file: &Path, scale: Vec3) -> Result<Arc<LinkMesh>, String> {
        if !scale.iter().all(|s| s.is_finite() && *s != 0.0) {
            return Err(format!(
                "scale must be three finite non-zero numbers, got {scale:?}"
            ));
        }
        let key = (
            file.canonicalize().unwrap_or_else(|_| file.to_path_buf()),
            [scale.x.to_bits(), scale.y.to_bits(), scale.z.to_bits()],
        );
        let mtime = std::fs::metadata(file).and_then(|m| m.modified()).ok();
        if let Ok(c) = cache().lock()
            && let Some((t, m)) = c.get(&key)
            && *t == mtime
            && m.uri == uri
        {
            return Ok(m.clone());
        }
        let raw = TriMeshData::load(file).map_err(|e| e.to_string())?;
        let m = Arc::new(Self::build(uri, file, scale, &raw)?);
        if let Ok(mut c) = cache().lock() {
            c.insert(key, (mtime, m.clone()));
        }
        Ok(m)
    }

    /// Build from a mesh as loaded (file units), scaling it by `scale`.
    pub fn build(
        uri: &str,
        file: &Path,
        scale: Vec3,
        raw: &TriMeshData,
    ) -> Result<LinkMesh, String> {
        let mut data = raw.transformed(&scale, &crate::math::Iso3::identity());
        let (lo, hi) = data.aabb();
        let extent = (hi - lo).max();
        let max = crate::robot::urdf::MAX_LENGTH_M;
        if !(extent <= max && extent >= 1e-6) {
            return Err(format!(
                "scale {:?} makes the mesh {extent:e} m across (it must lie between 1 um and \
                 {max} m; a unit mistake?)",
                [scale.x, scale.y, scale.z]
            ));
        }
        // (the exact checker covers every link mesh at its own tolerance)
        let check_tolerance = crate::sim::check::CHECK_COVER_TOLERANCE;
        crate::scene::covering_within_budget(crate::scene::Coverable::Mesh(&data), check_tolerance)
            .map_err(|e| {
                format!(
                    "scale {:?}: the mesh is {extent:.3} m across; {e}",
                    [scale.x, scale.y, scale.z]
                )
            })?;
        let closed = data.is_closed();
        if closed {
            data.orient_outward();
        }
        let flags = if closed {
            TriMeshFlags::ORIENTED
        } else {
            TriMeshFlags::empty()
        };
        let tri = parry3d_f64::shape::TriMesh::with_flags(
            data.vertices.iter().map(to_glam).collect(),
            data.triangles.clone(),
            flags,
        )
        .map_err(|e| format!("cannot build the triangle mesh: {e:?}"))?;
        let pts: Vec<_> = data.vertices.iter().map(to_glam).collect();
        let convex = ConvexHull::of_points(&pts).map(Arc::new);
        // (a flat mesh: its vertices, whose extremes are its hull's)
        let hull: Vec<Vec3> = convex
            .as_ref()
            .map_or(&pts[..], |c| c.vertices())
            .iter()
            .map(|v| Vec3::new(v.x, v.y, v.z))
            .collect::<Vec<_>>();
        let aabb = data.aabb();
        let center = 0.5 * (aabb.0 + aabb.1);
        let radius = data
            .vertices
            .iter()
            .map(|v| (v - center).norm())
            .fold(0.0, f64::max);
        Ok(LinkMesh {
            uri: uri.to_string(),
            file: file.to_path_buf(),
            scale,
            data,
            closed,
            hull: if hull.is_empty() { vec![center] } else { hull },
            center,
            radius,
            aabb,
            collider: SharedShape::new(tri),
            convex,
            covers: Mutex::new(Vec::new()),
        })
    }

    /// The parry shape (a `TriMesh`, shared: cloning is cheap).
    pub fn collider(&self) -> SharedShape {
        self.collider.clone()
    }

    /// The convex hull as a support map (mesh frame; none for a flat or degenerate mesh): it
    /// holds the mesh, so its distance to a shape bounds the mesh's from below (the exact
    /// checker's cheap test before the triangles).
    pub fn convex_hull(&self) -> Option<&Arc<ConvexHull>> {
        self.convex.as_ref()
    }

    /// Distance from `p` (mesh frame) to the mesh (m), negative inside: for a closed mesh by
    /// parry's pseudo-normals; for an open one, inside by the winding of the first triangle a
    /// ray meets (the planning model's covering uses it; the exact checker treats an open
    /// mesh as a surface).
    pub fn signed_distance(&self, p: &Vec3) -> f64 {
        let pt = to_glam(p);
        let id = parry3d_f64::math::Pose::IDENTITY;
        if self.closed {
            let proj = self.collider.project_point(&id, pt, true);
            let d = (proj.point - pt).length();
            if proj.is_inside {
                let surface = self.collider.project_point(&id, pt, false);
                return -(surface.point - pt).length().max(d);
            }
            return d;
        }
        // an open mesh: the distance to the surface, negative where the triangles' winding
        // says the point is behind the surface it first meets (inside, for the nearly closed
        // surfaces CAD exports of grippers are)
        let d = (self.collider.project_point(&id, pt, false).point - pt).length();
        match self.collider.as_trimesh() {
            Some(tri) if crate::sim::exact_distance::inside_closed_mesh(tri, pt) => -d,
            _ => d,
        }
    }

    /// Spheres (mesh frame) covering the mesh within `tolerance` (m): its surface, and for a
    /// closed mesh its inside (see [`crate::covering::mesh::cover_surface`]). Built once per
    /// tolerance and shared.
    pub fn cover(&self, tolerance: f64) -> Arc<Vec<Sphere>> {
        if let Ok(c) = self.covers.lock()
            && let Some((_, s)) = c.iter().find(|(t, _)| *t == tolerance)
        {
            return s.clone();
        }
        // interior candidates every `tolerance`, and at most 100 across the largest extent
        let (lo, hi) = self.aabb;
        let grid = ((hi - lo).max() / 100.0).max(tolerance);
        let spheres = Arc::new(crate::covering::mesh::cover_surface(
            &self.data.vertices,
            &self.data.triangles,
            tolerance,
            grid,
            &|p| self.signed_distance(p),
        ));
        if let Ok(mut c) = self.covers.lock() {
            c.push((tolerance, spheres.clone()));
        }
        spheres
    }

    /// How far `spheres` (mesh frame) stick out beyond the mesh (m; estimated by sampling).
    pub fn excess(&self, spheres: &[Sphere]) -> f64 {
        crate::covering::mesh::excess_by_sampling(spheres, &|p| self.signed_distance(p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn package_uris_resolve_against_the_named_package_and_the_ancestors() {
        let dir = tempfile::tempdir().unwrap();
        let pkg = dir.path().join("my_robot");
        std::fs::create_dir_all(pkg.join("meshes")).unwrap();
        std::fs::write(pkg.join("meshes/a.stl"), "x").unwrap();
        let urdf_dir = pkg.join("urdf");
        std::fs::create_dir_all(&urdf_dir).unwrap();
        // an ancestor of the URDF's directory holds the package
        let found = resolve("package://my_robot/meshes/a.stl", &urdf_dir, &[]).unwrap();
        assert_eq!(found, dir.path().join("my_robot/meshes/a.stl"));
        // a `packages` entry that is the package itself, from elsewhere
        let other = tempfile::tempdir().unwrap();
        let found = resolve(
            "package://my_robot/meshes/a.stl",
            other.path(),
            std::slice::from_ref(&pkg),
        );
        assert_eq!(found.unwrap(), pkg.join("meshes/a.stl"));
        // a `packages` entry holding packages
        let found = resolve(
            "package://my_robot/meshes/a.stl",
            other.path(),
            &[dir.path().to_path_buf()],
        );
        assert_eq!(found.unwrap(), pkg.join("meshes/a.stl"));
        // plain relative and file:// paths
        assert_eq!(
            resolve("meshes/a.stl", &pkg, &[]).unwrap(),
            pkg.join("meshes/a.stl")
        );
        let abs = format!("file://{}", pkg.join("meshes/a.stl").display());
        assert_eq!(
            resolve(&abs, other.path(), &[]).unwrap(),
            pkg.join("meshes/a.stl")
        );
        // a miss names the places tried
        let e = resolve("package://nope/a.stl", other.path(), &[]).unwrap_err();
        assert!(
            e.contains("cannot resolve") && e.contains("nope/a.stl"),
            "{e}"
        );
        let e = resolve("missing.stl", other.path(), &[]).unwrap_err();
        assert!(e.contains("not found"), "{e}");
    }

    #[test]
    fn a_scale_that_makes_the_mesh_absurdly_large_or_small_is_an_error() {
        let file = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/meshes/fixture.obj"
        ));
        let raw = TriMeshData::load(file).unwrap();
        let build = |s: f64| LinkMesh::build("fixture.obj", file, Vec3::repeat(s), &raw);
        assert!(build(1.0).is_ok());
        for s in [1e3, 1e-200] {
            let e = build(s).expect_err("refused");
            assert!(
                e.starts_with("scale") && e.contains("a unit mistake"),
                "{e}"
            );
        }
    }
}
