//! URDF -> [`RobotModel`] (urdf-rs), with the checks urdf-rs does not make.
//!
//! urdf-rs fills a missing `<limit>` with `[0, 0]` and a missing `<axis>` with `(1, 0, 0)`;
//! both are errors here, found by a first pass over the XML (roxmltree). Then the joint tree
//! is checked: one root, every parent and child link defined, no link with two parents, no
//! cycle, exactly six revolute joints forming one chain, only revolute and fixed joints.

use crate::error::{Error, Result, number};
use crate::math::{DOF, Iso3, Vec3, iso_from_xyz_rpy};
use crate::robot::link_mesh;
use crate::robot::model::{
    CollisionShape, Inertial, Joint, Link, LinkJoint, RobotModel, ShapeKind,
};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Where the default robot (the ROCR6) lives in the repository.
pub const DEFAULT_URDF: &str = "assets/rocr6.urdf";

/// The largest length a URDF may give (m): a joint origin's offset, a primitive's size, a
/// scaled mesh's extent. A 6-DOF arm's links are a few metres at most; larger numbers are a
/// unit mistake (millimetres for metres), and the exact checker's coverings of link geometry
/// grow with the size.
pub const MAX_LENGTH_M: f64 = 20.0;

/// The largest magnitude of a joint limit (rad; about 16 turns).
pub const MAX_JOINT_LIMIT_RAD: f64 = 100.0;

/// The slowest joint velocity limit accepted (rad/s): a trajectory's duration, and with it the
/// samples of its check, grow as its inverse.
pub const MIN_JOINT_VELOCITY: f64 = 1e-3;

/// The ROCR6 URDF, embedded in the binary so that it works from any directory.
pub const ROCR6_URDF: &str = include_str!("../../assets/rocr6.urdf");

/// Load a URDF file. The default path ([`DEFAULT_URDF`]) resolves to the embedded copy
/// when the file is not found relative to the working directory.
pub fn load(path: &Path) -> Result<RobotModel> {
    load_with(path, &[])
}

/// [`load`], with `packages`: directories searched first for `package://` mesh URIs (see
/// [`crate::robot::link_mesh::resolve`]).
pub fn load_with(path: &Path, packages: &[PathBuf]) -> Result<RobotModel> {
    match crate::input::read_to_string(path, crate::input::InputKind::Text) {
        Ok(text) => from_str_with(&text, path, packages),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && path == Path::new(DEFAULT_URDF) => {
            from_str(ROCR6_URDF, path)
        }
        Err(e) => Err(Error::file(path, format!("cannot read URDF: {e}"))),
    }
}

/// Build a model from URDF text; `path` is used in error messages and anchors relative mesh
/// paths.
pub fn from_str(text: &str, path: &Path) -> Result<RobotModel> {
    from_str_with(text, path, &[])
}

/// [`from_str`], with the `packages` of [`load_with`].
pub fn from_str_with(text: &str, path: &Path, packages: &[PathBuf]) -> Result<RobotModel> {
    precheck_xml(text, path)?;
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| Error::file(path, format!("invalid URDF: {e}")))?;
    build(&robot, text, path, packages)
}

fn attr_f64(node: roxmltree::Node, name: &str, path: &Path, key: &str) -> Result<Option<f64>> {
    match node.attribute(name) {
        None => Ok(None),
        Some(s) => match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(Error::input(
                path,
                format!("{key}.{name}"),
                format!("expected a finite number, got {s:?}"),
            )),
        },
    }
}

/// Parse `text` as XML whose root element is `<robot>` (a URDF's or an SRDF's; `what`, e.g.
/// " (an SRDF)", is added to the error), or an input error naming `path`.
pub(crate) fn robot_document<'a>(
    text: &'a str,
    path: &Path,
    what: &str,
) -> Result<roxmltree::Document<'a>> {
    let doc = roxmltree::Document::parse(text)
        .map_err(|e| Error::file(path, format!("invalid XML: {e}")))?;
    let root = doc.root_element().tag_name().name();
    if root != "robot" {
        return Err(Error::file(
            path,
            format!("root element is <{root}>, expected <robot>{what}"),
        ));
    }
    Ok(doc)
}

/// `Err` naming `key` unless `node` has at most one child `<tag>`.
fn at_most_one(node: roxmltree::Node, tag: &str, path: &Path, key: &str) -> Result<()> {
    if node.children().filter(|n| n.has_tag_name(tag)).count() > 1 {
        return Err(Error::input(path, format!("{key}.{tag}"), "given twice"));
    }
    Ok(())
}

/// `Err` naming `key.name` unless the attribute `name` of `node`, if there (or always, with
/// `required`), holds exactly `n` numbers.
fn numbers_attr(
    node: roxmltree::Node,
    name: &str,
    n: usize,
    required: bool,
    path: &Path,
    key: &str,
) -> Result<()> {
    let Some(v) = node.attribute(name) else {
        return match required {
            true => Err(Error::input(path, key, format!("missing attribute {name}"))),
            false => Ok(()),
        };
    };
    let parts: Vec<&str> = v.split_whitespace().collect();
    if parts.len() != n || parts.iter().any(|p| p.parse::<f64>().is_err()) {
        return Err(Error::input(
            path,
            format!("{key}.{name}"),
            format!("expected {n} numbers separated by spaces, got {v:?}"),
        ));
    }
    Ok(())
}

/// `Err` naming `key` when `node` has an attribute (without a namespace) not in `attrs`, or a
/// child element (without a namespace) not in `children`: a misspelling (`rpi` for `rpy`,
/// `<orign>`) that urdf-rs would read past, dropping what it was meant to say.
fn known_names(
    node: roxmltree::Node,
    attrs: &[&str],
    children: Option<&[&str]>,
    path: &Path,
    key: &str,
) -> Result<()> {
    if let Some(a) = node
        .attributes()
        .find(|a| a.namespace().is_none() && !attrs.contains(&a.name()))
    {
        return Err(Error::input(
            path,
            key,
            format!(
                "unknown attribute {} (known here: {})",
                a.name(),
                attrs.join(", ")
            ),
        ));
    }
    if let Some(children) = children
        && let Some(c) = node.children().find(|n| {
            n.is_element()
                && n.tag_name().namespace().is_none()
                && !children.contains(&n.tag_name().name())
        })
    {
        return Err(Error::input(
            path,
            key,
            format!(
                "unknown element <{}> (known here: {})",
                c.tag_name().name(),
                children.join(", ")
            ),
        ));
    }
    Ok(())
}

/// The structure urdf-rs reports without saying where (its messages name no link or joint):
/// names, one `<parent>` and `<child>` of each joint, at most one of each element that may
/// appear once, the counts of the numbers in `xyz`, `rpy`, `size` and `scale`, one shape in
/// each `<geometry>` with its attributes.
fn check_structure(root: roxmltree::Node, path: &Path) -> Result<()> {
    let origin = |node: roxmltree::Node, key: &str| -> Result<()> {
        at_most_one(node, "origin", path, key)?;
        if let Some(o) = node.children().find(|n| n.has_tag_name("origin")) {
            let okey = format!("{key}.origin");
            // (quat_xyzw: URDF 1.1's, which urdf-rs reads)
            known_names(o, &["xyz", "rpy", "quat_xyzw"], Some(&[]), path, &okey)?;
            numbers_attr(o, "xyz", 3, false, path, &okey)?;
            numbers_attr(o, "rpy", 3, false, path, &okey)?;
            numbers_attr(o, "quat_xyzw", 4, false, path, &okey)?;
        }
        Ok(())
    };
    for (i, link) in root
        .children()
        .filter(|n| n.has_tag_name("link"))
        .enumerate()
    {
        let Some(name) = link.attribute("name") else {
            return Err(Error::input(
                path,
                format!("link #{i}"),
                "missing attribute name",
            ));
        };
        let lkey = format!("link[{name}]");
        // (a link's own children and its inertial's names are not checked: real files carry
        // simulator extensions there, e.g. PyBullet's <contact>, and typos such as the UR5
        // of MotionBenchMaker's `iyx`; neither moves the geometry)
        at_most_one(link, "inertial", path, &lkey)?;
        if let Some(inertial) = link.children().find(|n| n.has_tag_name("inertial")) {
            let ikey = format!("{lkey}.inertial");
            origin(inertial, &ikey)?;
            for tag in ["mass", "inertia"] {
                at_most_one(inertial, tag, path, &ikey)?;
            }
        }
        for part in ["collision", "visual"] {
            for (j, c) in link.children().filter(|n| n.has_tag_name(part)).enumerate() {
                let ckey = format!("{lkey}.{part}[{j}]");
                let parts: &[&str] = match part {
                    "visual" => &["origin", "geometry", "material"],
                    _ => &["origin", "geometry"],
                };
                known_names(c, &["name"], Some(parts), path, &ckey)?;
                origin(c, &ckey)?;
                at_most_one(c, "geometry", path, &ckey)?;
                let gkey = format!("{ckey}.geometry");
                let Some(g) = c.children().find(|n| n.has_tag_name("geometry")) else {
                    return Err(Error::input(path, &ckey, "missing <geometry>"));
                };
                let shapes: Vec<_> = g.children().filter(|n| n.is_element()).collect();
                let [shape] = shapes[..] else {
                    return Err(Error::input(
                        path,
                        &gkey,
                        format!("expected one shape element, found {}", shapes.len()),
                    ));
                };
                let skey = format!("{gkey}.{}", shape.tag_name().name());
                let attrs: &[&str] = match shape.tag_name().name() {
                    "box" => &["size"],
                    "cylinder" | "capsule" => &["radius", "length"],
                    "sphere" => &["radius"],
                    "mesh" => &["filename", "scale"],
                    _ => &[],
                };
                if !attrs.is_empty() {
                    known_names(shape, attrs, None, path, &skey)?;
                }
                let required: &[&str] = match shape.tag_name().name() {
                    "box" => {
                        numbers_attr(shape, "size", 3, true, path, &skey)?;
                        &[]
                    }
                    "cylinder" | "capsule" => &["radius", "length"],
                    "sphere" => &["radius"],
                    "mesh" => {
                        numbers_attr(shape, "scale", 3, false, path, &skey)?;
                        &["filename"]
                    }
                    other => {
                        return Err(Error::input(
                            path,
                            &gkey,
                            format!(
                                "unknown shape <{other}> (known: box, cylinder, capsule, \
                                 sphere, mesh)"
                            ),
                        ));
                    }
                };
                for a in required {
                    if shape.attribute(*a).is_none() {
                        return Err(Error::input(path, &skey, format!("missing attribute {a}")));
                    }
                }
            }
        }
    }
    for (i, joint) in root
        .children()
        .filter(|n| n.has_tag_name("joint"))
        .enumerate()
    {
        let Some(name) = joint.attribute("name") else {
            return Err(Error::input(
                path,
                format!("joint #{i}"),
                "missing attribute name",
            ));
        };
        let key = format!("joint[{name}]");
        let parts = [
            "origin",
            "parent",
            "child",
            "axis",
            "calibration",
            "dynamics",
            "limit",
            "mimic",
            "safety_controller",
        ];
        known_names(joint, &["name", "type"], Some(&parts), path, &key)?;
        for (tag, attrs) in [
            ("parent", &["link"][..]),
            ("child", &["link"]),
            ("axis", &["xyz"]),
            // (acceleration, deceleration, jerk: URDF 1.2's, which urdf-rs reads)
            (
                "limit",
                &[
                    "lower",
                    "upper",
                    "effort",
                    "velocity",
                    "acceleration",
                    "deceleration",
                    "jerk",
                ],
            ),
            ("dynamics", &["damping", "friction"]),
        ] {
            for n in joint.children().filter(|n| n.has_tag_name(tag)) {
                known_names(n, attrs, None, path, &format!("{key}.{tag}"))?;
            }
        }
        origin(joint, &key)?;
        for tag in ["parent", "child"] {
            at_most_one(joint, tag, path, &key)?;
            match joint.children().find(|n| n.has_tag_name(tag)) {
                None => return Err(Error::input(path, &key, format!("missing <{tag}>"))),
                Some(n) if n.attribute("link").is_none() => {
                    return Err(Error::input(
                        path,
                        format!("{key}.{tag}"),
                        "missing attribute link",
                    ));
                }
                Some(_) => {}
            }
        }
        for tag in ["axis", "limit", "dynamics", "mimic"] {
            at_most_one(joint, tag, path, &key)?;
        }
        if let Some(axis) = joint.children().find(|n| n.has_tag_name("axis")) {
            numbers_attr(axis, "xyz", 3, false, path, &format!("{key}.axis"))?;
        }
    }
    Ok(())
}

/// The checks urdf-rs does not make: every revolute joint has an `<axis>` and a `<limit>`
/// with `lower`, `upper`, `velocity` and `effort`; and the structure it reports without
/// naming the element ([`check_structure`]).
fn precheck_xml(text: &str, path: &Path) -> Result<()> {
    let doc = robot_document(text, path, "")?;
    let root = doc.root_element();
    check_structure(root, path)?;
    let mut names = std::collections::HashSet::new();
    for joint in root.children().filter(|n| n.has_tag_name("joint")) {
        let name = joint.attribute("name").unwrap_or("?");
        let key = format!("joint[{name}]");
        if !names.insert(name) {
            // (urdf-rs keeps both: a scenario's joint values would go to the wrong joint)
            return Err(Error::input(path, &key, "joint defined twice"));
        }
        if joint.children().any(|n| n.has_tag_name("mimic")) {
            return Err(Error::input(
                path,
                format!("{key}.mimic"),
                "mimic joints are not supported (every revolute joint is planned independently)",
            ));
        }
        let ty = joint
            .attribute("type")
            .ok_or_else(|| Error::input(path, &key, "missing attribute type"))?;
        match ty {
            "revolute" => {}
            "fixed" => continue,
            other => {
                return Err(Error::input(
                    path,
                    format!("{key}.type"),
                    format!("unsupported joint type {other:?} (supported: revolute, fixed)"),
                ));
            }
        }
        let axis = joint
            .children()
            .find(|n| n.has_tag_name("axis"))
            .ok_or_else(|| {
                Error::input(
                    path,
                    &key,
                    "revolute joint without <axis> (urdf-rs would silently use x)",
                )
            })?;
        if axis.attribute("xyz").is_none() {
            return Err(Error::input(
                path,
                format!("{key}.axis"),
                "missing attribute xyz",
            ));
        }
        let limit = joint
            .children()
            .find(|n| n.has_tag_name("limit"))
            .ok_or_else(|| {
                Error::input(
                    path,
                    &key,
                    "revolute joint without <limit> (urdf-rs would silently use [0, 0])",
                )
            })?;
        let lkey = format!("{key}.limit");
        for a in ["lower", "upper", "velocity", "effort"] {
            if attr_f64(limit, a, path, &lkey)?.is_none() {
                return Err(Error::input(path, &lkey, format!("missing attribute {a}")));
            }
        }
    }
    Ok(())
}

/// Where `path`'s relative mesh paths start: its directory.
fn urdf_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn shape_from_geometry(
    g: &urdf_rs::Geometry,
    path: &Path,
    key: &str,
    packages: &[PathBuf],
) -> Result<ShapeKind> {
    // (`what`: the shape's attribute, named as the structure checks name it:
    // `<key>.geometry.<shape>.<attribute>`)
    let positive = |v: f64, what: &str| -> Result<f64> {
        let at = format!("{key}.geometry.{what}");
        if v.is_finite() && v > MAX_LENGTH_M {
            Err(Error::input(
                path,
                at,
                format!(
                    "{} m is too large (at most {MAX_LENGTH_M} m; a unit mistake?)",
                    number(v)
                ),
            ))
        } else if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(Error::input(
                path,
                at,
                format!("must be a finite number > 0, got {}", number(v)),
            ))
        }
    };
    Ok(match g {
        urdf_rs::Geometry::Cylinder { radius, length } => ShapeKind::Cylinder {
            radius: positive(*radius, "cylinder.radius")?,
            length: positive(*length, "cylinder.length")?,
        },
        urdf_rs::Geometry::Capsule { radius, length } => ShapeKind::Capsule {
            radius: positive(*radius, "capsule.radius")?,
            length: positive(*length, "capsule.length")?,
        },
        urdf_rs::Geometry::Sphere { radius } => ShapeKind::Sphere {
            radius: positive(*radius, "sphere.radius")?,
        },
        urdf_rs::Geometry::Box { size } => ShapeKind::Box {
            half_extents: Vec3::new(
                positive(size[0], "box.size")? * 0.5,
                positive(size[1], "box.size")? * 0.5,
                positive(size[2], "box.size")? * 0.5,
            ),
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let mkey = format!("{key}.geometry.mesh");
            let file = link_mesh::resolve(filename, &urdf_dir(path), packages)
                .map_err(|e| Error::input(path, format!("{mkey}.filename"), e))?;
            let scale = scale
                .as_ref()
                .map_or(Vec3::repeat(1.0), |s| Vec3::from(s.0));
            let m = link_mesh::LinkMesh::load(filename, &file, scale).map_err(|e| {
                let field = if e.starts_with("scale") {
                    "scale"
                } else {
                    "filename"
                };
                Error::input(path, format!("{mkey}.{field}"), e)
            })?;
            ShapeKind::Mesh(m)
        }
    })
}

fn pose(p: &urdf_rs::Pose, path: &Path, key: &str) -> Result<Iso3> {
    let (xyz, rpy) = (p.xyz.0, p.rpy.0);
    if !xyz.iter().chain(rpy.iter()).all(|v| v.is_finite()) {
        return Err(Error::input(
            path,
            format!("{key}.origin"),
            "non-finite xyz or rpy",
        ));
    }
    if let Some(v) = xyz.iter().find(|v| v.abs() > MAX_LENGTH_M) {
        return Err(Error::input(
            path,
            format!("{key}.origin.xyz"),
            format!(
                "{} m is too far (at most {MAX_LENGTH_M} m; a unit mistake?)",
                number(*v)
            ),
        ));
    }
    Ok(iso_from_xyz_rpy(xyz, rpy))
}

/// A link's `<inertial>` (none for a massless link: no `<inertial>`, or mass 0), checked:
/// a finite mass >= 0, a finite inertia with non-negative moments, a finite origin.
fn inertial(u: &urdf_rs::Inertial, path: &Path, lkey: &str) -> Result<Option<Inertial>> {
    let key = format!("{lkey}.inertial");
    let mass = u.mass.value;
    if !(mass.is_finite() && mass >= 0.0) {
        return Err(Error::input(
            path,
            format!("{key}.mass.value"),
            format!("must be a finite number >= 0 (kg), got {mass}"),
        ));
    }
    let i = &u.inertia;
    let moments = [i.ixx, i.iyy, i.izz, i.ixy, i.ixz, i.iyz];
    let names = ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"];
    for (k, (name, v)) in names.iter().zip(moments).enumerate() {
        // (the first three are the principal moments)
        if !v.is_finite() || (k < 3 && v < 0.0) {
            return Err(Error::input(
                path,
                format!("{key}.inertia.{name}"),
                format!("must be a finite number (>= 0 for a moment, kg m^2), got {v}"),
            ));
        }
    }
    let x_li = pose(&u.origin, path, &key)?;
    Ok((mass > 0.0).then_some(Inertial {
        mass,
        com: x_li.translation.vector,
        x_li,
        inertia: moments,
    }))
}

fn build(
    robot: &urdf_rs::Robot,
    text: &str,
    path: &Path,
    packages: &[PathBuf],
) -> Result<RobotModel> {
    // Link table and parent relation.
    let mut by_name: HashMap<&str, usize> = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if by_name.insert(l.name.as_str(), i).is_some() {
            return Err(Error::input(
                path,
                format!("link[{}]", l.name),
                "link defined twice",
            ));
        }
    }
    if robot.links.is_empty() {
        return Err(Error::file(path, "no <link> in the URDF"));
    }
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        let key = format!("joint[{}]", j.name);
        let p = *by_name.get(j.parent.link.as_str()).ok_or_else(|| {
            Error::input(
                path,
                format!("{key}.parent"),
                format!("unknown link {:?}", j.parent.link),
            )
        })?;
        let c = *by_name.get(j.child.link.as_str()).ok_or_else(|| {
            Error::input(
                path,
                format!("{key}.child"),
                format!("unknown link {:?}", j.child.link),
            )
        })?;
        if p == c {
            return Err(Error::input(
                path,
                &key,
                "parent and child are the same link",
            ));
        }
        if let Some(other) = parent_joint[c] {
            return Err(Error::input(
                path,
                &key,
                format!(
                    "link {:?} already has parent joint {:?}",
                    j.child.link, robot.joints[other].name
                ),
            ));
        }
        parent_joint[c] = Some(ji);
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    if roots.is_empty() {
        // every link has a parent: follow the parents from the first link to a repeat
        let mut seen = vec![false; robot.links.len()];
        let (mut l, mut cycle) = (0, Vec::new());
        while !seen[l] {
            seen[l] = true;
            let ji = parent_joint[l].expect("every link has a parent joint");
            cycle.push(robot.joints[ji].name.as_str());
            l = by_name[robot.joints[ji].parent.link.as_str()];
        }
        return Err(Error::file(
            path,
            format!(
                "broken kinematic tree: no root link (every link is some joint's child); the \
                 joints {} form a cycle or lead into one",
                cycle.join(", ")
            ),
        ));
    }
    if roots.len() != 1 {
        let names: Vec<&str> = roots
            .iter()
            .map(|&i| robot.links[i].name.as_str())
            .collect();
        return Err(Error::file(
            path,
            format!(
                "broken kinematic tree: expected exactly one root link, found {} ({})",
                roots.len(),
                names.join(", ")
            ),
        ));
    }
    // Topological order by walking from the root.
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        children[by_name[j.parent.link.as_str()]].push(ji);
    }
    let mut order = vec![roots[0]];
    let mut k = 0;
    while k < order.len() {
        for &ji in &children[order[k]] {
            order.push(by_name[robot.joints[ji].child.link.as_str()]);
        }
        k += 1;
    }
    if order.len() != robot.links.len() {
        let reached: std::collections::HashSet<usize> = order.iter().copied().collect();
        let cut: Vec<&str> = (0..robot.links.len())
            .filter(|i| !reached.contains(i))
            .map(|i| robot.links[i].name.as_str())
            .collect();
        return Err(Error::file(
            path,
            format!(
                "broken kinematic tree: the links {} are not reached from the root {:?} (their \
                 joints form a cycle)",
                cut.join(", "),
                robot.links[roots[0]].name
            ),
        ));
    }
    let new_index: HashMap<usize, usize> = order.iter().enumerate().map(|(n, &o)| (o, n)).collect();

    let mut links = Vec::with_capacity(order.len());
    let mut joints: Vec<Joint> = Vec::new();
    for &li in &order {
        let ul = &robot.links[li];
        let lkey = format!("link[{}]", ul.name);
        let mut collision = Vec::new();
        for (ci, c) in ul.collision.iter().enumerate() {
            let ckey = format!("{lkey}.collision[{ci}]");
            collision.push(CollisionShape {
                name: c
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("{}#{ci}", ul.name)),
                kind: shape_from_geometry(&c.geometry, path, &ckey, packages)?,
                x_ls: pose(&c.origin, path, &ckey)?,
            });
        }
        let inertial = inertial(&ul.inertial, path, &lkey)?;
        let (parent, joint, joint_name, x_pj, num_ancestor_joints) = match parent_joint[li] {
            None => (None, LinkJoint::Root, String::new(), Iso3::identity(), 0),
            Some(ji) => {
                let uj = &robot.joints[ji];
                let jkey = format!("joint[{}]", uj.name);
                let parent = new_index[&by_name[uj.parent.link.as_str()]];
                let parent_link: &Link = &links[parent];
                let x_pj = pose(&uj.origin, path, &jkey)?;
                match uj.joint_type {
                    urdf_rs::JointType::Revolute => {
                        if parent_link.num_ancestor_joints != joints.len() {
                            return Err(Error::input(
                                path,
                                &jkey,
                                "revolute joints must form one serial chain (this one branches off it)",
                            ));
                        }
                        let a = Vec3::from(uj.axis.xyz.0);
                        if !(a.iter().all(|v| v.is_finite()) && a.norm() > 1e-9) {
                            return Err(Error::input(
                                path,
                                format!("{jkey}.axis.xyz"),
                                "axis must be a non-zero finite vector",
                            ));
                        }
                        let lim = &uj.limit;
                        if lim.lower >= lim.upper {
                            return Err(Error::input(
                                path,
                                format!("{jkey}.limit"),
                                format!(
                                    "lower ({}) must be below upper ({})",
                                    lim.lower, lim.upper
                                ),
                            ));
                        }
                        if lim.lower.abs().max(lim.upper.abs()) > MAX_JOINT_LIMIT_RAD {
                            return Err(Error::input(
                                path,
                                format!("{jkey}.limit"),
                                format!(
                                    "lower ({}) and upper ({}) must lie within +-{MAX_JOINT_LIMIT_RAD} rad",
                                    number(lim.lower),
                                    number(lim.upper)
                                ),
                            ));
                        }
                        if !(MIN_JOINT_VELOCITY..=1e3).contains(&lim.velocity) {
                            return Err(Error::input(
                                path,
                                format!("{jkey}.limit.velocity"),
                                format!(
                                    "must lie in [{MIN_JOINT_VELOCITY}, 1000] rad/s, got {}",
                                    number(lim.velocity)
                                ),
                            ));
                        }
                        if lim.effort < 0.0 {
                            return Err(Error::input(
                                path,
                                format!("{jkey}.limit.effort"),
                                format!("must be >= 0, got {}", lim.effort),
                            ));
                        }
                        let j = joints.len();
                        if j == DOF {
                            return Err(Error::input(
                                path,
                                &jkey,
                                format!(
                                    "more than {DOF} revolute joints (the crate models {DOF}-DOF arms)"
                                ),
                            ));
                        }
                        joints.push(Joint {
                            name: uj.name.clone(),
                            child_link: links.len(),
                            axis: a.normalize(),
                            axis_is_z: a.normalize() == Vec3::z(),
                            lower: lim.lower,
                            upper: lim.upper,
                            velocity: lim.velocity,
                            effort: lim.effort,
                        });
                        (
                            Some(parent),
                            LinkJoint::Revolute(j),
                            uj.name.clone(),
                            x_pj,
                            j + 1,
                        )
                    }
                    urdf_rs::JointType::Fixed => (
                        Some(parent),
                        LinkJoint::Fixed,
                        uj.name.clone(),
                        x_pj,
                        parent_link.num_ancestor_joints,
                    ),
                    ref other => {
                        return Err(Error::input(
                            path,
                            format!("{jkey}.type"),
                            format!("unsupported joint type {other:?}"),
                        ));
                    }
                }
            }
        };
        links.push(Link {
            name: ul.name.clone(),
            parent,
            joint,
            joint_name,
            x_pj,
            x_pj_axes: crate::robot::model::signed_permutation(&x_pj.rotation),
            num_ancestor_joints,
            collision,
            inertial,
        });
    }
    let n = joints.len();
    let joints: [Joint; DOF] = joints
        .try_into()
        .map_err(|_| Error::file(path, format!("expected {DOF} revolute joints, found {n}")))?;
    let last = joints[DOF - 1].child_link;
    let tool_link = match links.iter().position(|l| l.name == "tool0") {
        Some(t) => {
            if links[t].num_ancestor_joints != DOF {
                return Err(Error::input(
                    path,
                    "link[tool0]",
                    "tool0 must hang (through fixed joints) from the last revolute joint's link",
                ));
            }
            t
        }
        None => last,
    };
    Ok(RobotModel {
        name: robot.name.clone(),
        links,
        joints,
        tool_link,
        urdf_xml: text.to_string(),
        urdf_path: PathBuf::from(path),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("test.urdf")
    }

    #[test]
    fn rocr6_loads() {
        let m = from_str(ROCR6_URDF, Path::new(DEFAULT_URDF)).unwrap();
        assert_eq!(m.name, "rocr6");
        assert_eq!(m.links.len(), 8);
        assert_eq!(m.links[0].name, "base_link");
        assert_eq!(m.links[m.tool_link].name, "tool0");
        for (i, j) in m.joints.iter().enumerate() {
            assert_eq!(j.name, format!("joint{}", i + 1));
            assert!(j.lower < 0.0 && j.upper > 0.0 && j.velocity > 0.0);
        }
        for l in &m.links[..7] {
            assert!(
                !l.collision.is_empty(),
                "{} has no collision geometry",
                l.name
            );
            assert!(l.inertial.is_some());
        }
    }

    fn with_joint2(limit: &str, axis: &str) -> String {
        ROCR6_URDF.replace(
            r#"<joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <!-- RotX(pi/2) RotZ(-pi/2) -->
    <origin xyz="0 0 0" rpy="1.5707963267948966 1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543261909900767" upper="3.0543261909900767" effort="150" velocity="3.141592653589793"/>"#,
            &format!(
                r#"<joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 1.5707963267948966 0"/>
    {axis}
    {limit}"#
            ),
        )
    }

    #[test]
    fn missing_limit_and_axis_are_errors() {
        let ok = with_joint2(
            r#"<limit lower="-3" upper="3" effort="150" velocity="3"/>"#,
            r#"<axis xyz="0 0 1"/>"#,
        );
        assert!(ok != ROCR6_URDF);
        from_str(&ok, p()).unwrap();
        let e = from_str(&with_joint2("", r#"<axis xyz="0 0 1"/>"#), p())
            .unwrap_err()
            .to_string();
        assert!(e.contains("joint[joint2]") && e.contains("<limit>"), "{e}");
        let e = from_str(
            &with_joint2(
                r#"<limit lower="-3" upper="3" effort="1" velocity="3"/>"#,
                "",
            ),
            p(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("joint[joint2]") && e.contains("<axis>"), "{e}");
        let e = from_str(
            &with_joint2(
                r#"<limit lower="-3" upper="3" effort="1"/>"#,
                r#"<axis xyz="0 0 1"/>"#,
            ),
            p(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("velocity"), "{e}");
    }

    #[test]
    fn values_out_of_range_and_unsupported_elements_name_their_element() {
        let err = |from: &str, to: &str| {
            let text = ROCR6_URDF.replacen(from, to, 1);
            assert!(text != ROCR6_URDF, "{from:?} not found");
            from_str(&text, p()).unwrap_err().to_string()
        };
        let limit = r#"<limit lower="-2.792526803190927" upper="2.792526803190927" effort="150" velocity="3.141592653589793"/>"#;
        let with_limit = |l: &str, v: &str| {
            err(
                limit,
                &format!(r#"<limit lower="-{l}" upper="{l}" effort="150" velocity="{v}"/>"#),
            )
        };
        // (upper - lower overflowed to infinity at 1e308)
        let e = with_limit("1e308", "3");
        assert!(
            e.contains("joint[joint3].limit") && e.contains("100 rad"),
            "{e}"
        );
        let e = with_limit("3", "1e-6");
        assert!(e.contains("joint[joint3].limit.velocity"), "{e}");
        let e = err(r#"<joint name="joint3""#, r#"<joint name="joint2""#);
        assert!(
            e.contains("joint[joint2]") && e.contains("defined twice"),
            "{e}"
        );
        let e = err(
            r#"<axis xyz="0 0 1"/>
    <limit lower="-2.79"#,
            r#"<axis xyz="0 0 1"/>
    <mimic joint="joint2"/>
    <limit lower="-2.79"#,
        );
        assert!(e.contains("joint[joint3].mimic"), "{e}");
        let e = err(r#"<origin xyz="-0.270 0 0""#, r#"<origin xyz="-1e30 0 0""#);
        assert!(e.contains("joint[joint3].origin.xyz"), "{e}");
        let e = err(
            r#"<cylinder radius="0.07" length="0.10"/>"#,
            r#"<box size="100 100 100"/>"#,
        );
        assert!(
            e.contains("link[base_link].collision[0].geometry.box.size"),
            "{e}"
        );
        let e = err(r#"ixx="6.300e-3""#, r#"ixx="NaN""#);
        assert!(e.contains("link[link1].inertial.inertia.ixx"), "{e}");
        let e = err(r#"iyy="6.300e-3""#, r#"iyy="-1""#);
        assert!(e.contains("link[link1].inertial.inertia.iyy"), "{e}");
        let e = err(r#"<mass value="3.0"/>"#, r#"<mass value="-3"/>"#);
        assert!(e.contains("link[link1].inertial.mass.value"), "{e}");
        let e = err(
            r#"<origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass"#,
            r#"<origin xyz="NaN 0 0.05" rpy="0 0 0"/>
      <mass"#,
        );
        assert!(e.contains("link[base_link].inertial.origin"), "{e}");
    }

    #[test]
    fn structure_errors_name_their_element() {
        let err = |from: &str, to: &str| {
            let text = ROCR6_URDF.replacen(from, to, 1);
            assert!(text != ROCR6_URDF, "{from:?} not found");
            from_str(&text, p()).unwrap_err().to_string()
        };
        let cases = [
            (
                r#"<origin xyz="-0.270 0 0" rpy="0 0 0"/>"#,
                r#"<origin xyz="-0.270 0" rpy="0 0 0"/>"#,
                "joint[joint3].origin.xyz: expected 3 numbers separated by spaces",
            ),
            (
                r#"<origin xyz="-0.270 0 0" rpy="0 0 0"/>"#,
                r#"<origin xyz="-0.270 0 0"/><origin/>"#,
                "joint[joint3].origin: given twice",
            ),
            (
                r#"<cylinder radius="0.07" length="0.10"/>"#,
                r#"<cylinder length="0.10"/>"#,
                "link[base_link].collision[0].geometry.cylinder: missing attribute radius",
            ),
            (
                r#"<geometry><cylinder radius="0.07" length="0.10"/></geometry>"#,
                "<geometry/>",
                "link[base_link].collision[0].geometry: expected one shape element, found 0",
            ),
            (
                r#"<cylinder radius="0.07" length="0.10"/>"#,
                r#"<box size="0.1 0.1"/>"#,
                "link[base_link].collision[0].geometry.box.size: expected 3 numbers",
            ),
            (
                r#"<parent link="link2"/>"#,
                "",
                "joint[joint3]: missing <parent>",
            ),
            (
                r#"<origin xyz="-0.270 0 0" rpy="0 0 0"/>"#,
                r#"<origin xyz="-0.270 0 0" quat_xyzw="0 0 1"/>"#,
                "joint[joint3].origin.quat_xyzw: expected 4 numbers",
            ),
            // misspellings urdf-rs reads past, dropping what they say
            (
                r#"<origin xyz="-0.270 0 0" rpy="0 0 0"/>"#,
                r#"<origin xyz="-0.270 0 0" rpi="0 0 0"/>"#,
                "joint[joint3].origin: unknown attribute rpi (known here: xyz, rpy, quat_xyzw)",
            ),
            (
                r#"<origin xyz="-0.270 0 0" rpy="0 0 0"/>"#,
                r#"<orign xyz="-0.270 0 0" rpy="0 0 0"/>"#,
                "joint[joint3]: unknown element <orign>",
            ),
            (
                r#"<cylinder radius="0.07" length="0.10"/>"#,
                r#"<cylinder radius="0.07" lenght="0.10" length="0.10"/>"#,
                "link[base_link].collision[0].geometry.cylinder: unknown attribute lenght",
            ),
            (
                "</robot>",
                r#"<joint name="loop" type="fixed"><parent link="tool0"/><child link="base_link"/></joint></robot>"#,
                "no root link (every link is some joint's child); the joints ",
            ),
        ];
        for (from, to, needle) in cases {
            let e = err(from, to);
            assert!(e.contains(needle), "{to}: {e}");
        }
    }

    #[test]
    fn tree_errors() {
        let e = from_str(
            &ROCR6_URDF.replace(r#"<parent link="link3"/>"#, r#"<parent link="link9"/>"#),
            p(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("joint[joint4].parent") && e.contains("link9"),
            "{e}"
        );
        let e = from_str(
            &ROCR6_URDF.replace(r#"type="fixed""#, r#"type="prismatic""#),
            p(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("unsupported joint type"), "{e}");
        let e = from_str("<robot name='x'><link name='a'/></robot>", p())
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected 6 revolute joints, found 0"), "{e}");
        let e = from_str("not xml", p()).unwrap_err().to_string();
        assert!(e.starts_with("test.urdf: invalid XML"), "{e}");
    }
}
