//! `import mbm` end to end: a small MotionBenchMaker-style `.tar.bz2` (2 sets x 2 problems,
//! the ROCR6's joint names plus a gripper joint) is built in a temporary directory, imported
//! through the library, and every written scenario is loaded with the scenario loader and
//! compared with the scene's world poses and dimensions and the request's joints. Then the
//! binary: exit code 2 for a missing archive, and the lines it prints.

use apf_arm::import::mbm::{self, Settings};
use apf_arm::math::{Iso3, Quat, Vec3};
use apf_arm::scenario::Scenario;
use apf_arm::scene::ObstacleShape;
use serde_json::Value;
use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};

mod common;

/// ROCR6 joints in scrambled order, with a gripper joint the importer must ignore.
fn request(start: [f64; 6], goal: [f64; 6]) -> String {
    let order = [3, 0, 5, 1, 4, 2];
    let names: Vec<String> = order.iter().map(|i| format!("joint{}", i + 1)).collect();
    let positions: Vec<String> = order.iter().map(|&i| format!("{:?}", start[i])).collect();
    let mut s = format!(
        "group_name: manipulator\nstart_state:\n  joint_state:\n    name: [gripper_joint, {}]\n    \
         position: [0.04, {}]\ngoal_constraints:\n  - joint_constraints:\n",
        names.join(", "),
        positions.join(", ")
    );
    for i in [5, 2, 0, 4, 1, 3] {
        s.push_str(&format!(
            "      - joint_name: joint{}\n        position: {:?}\n",
            i + 1,
            goal[i]
        ));
    }
    s.push_str("      - {joint_name: gripper_joint, position: 0.0}\n");
    s
}

const SHELF_1: &str = r#"
robot_model_name: rocr6
world:
  collision_objects:
    - id: board
      pose:
        position: [0.6, 0.0, 0.3]
        orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]
      primitives:
        - type: box
          dimensions: [0.4, 0.2, 0.02]
      primitive_poses:
        - position: [0.1, 0, 0]
          orientation: [0, 0, 0, 1]
    - id: can
      primitives:
        - type: cylinder
          dimensions: [0.3, 0.05]
      primitive_poses:
        - position: {x: 0.5, y: -0.4, z: 0.2}
          orientation: {x: 0.7071067811865476, y: 0, z: 0, w: 0.7071067811865476}
"#;

const SHELF_2: &str = r#"
world:
  collision_objects:
    - id: ball
      primitives: [{type: sphere, dimensions: [0.1]}]
      primitive_poses: [{position: [0.5, 0.5, 0.5], orientation: [0, 0, 0, 1]}]
    - id: post
      pose: {position: [-0.5, 0, 0], orientation: [0, 0, 0, 1]}
      primitives:
        - {type: box, dimensions: [0.1, 0.1, 0.6]}
        - {type: box, dimensions: [0.3, 0.3, 0.02]}
      primitive_poses:
        - {position: [0, 0, 0.3], orientation: [0, 0, 0, 1]}
        - {position: [0, 0, 0.61], orientation: [0, 0, 0, 1]}
"#;

/// A closed tetrahedron, 0.2 m on a side.
const TABLE_1: &str = r#"
world:
  collision_objects:
    - id: wedge
      pose: {position: [0.6, 0, 0], orientation: [0, 0, 0, 1]}
      meshes:
        - vertices: [[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0], [0, 0, 0.2]]
          triangles: [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
      mesh_poses:
        - {position: [0, 0, 0.1], orientation: [0, 0, 0, 1]}
"#;

/// No world: no obstacles.
const TABLE_2: &str = "robot_model_name: rocr6\n";

fn joints(k: f64) -> ([f64; 6], [f64; 6]) {
    (
        [0.1 * k, -0.2, 0.3, -0.4, 0.5, -0.6],
        [1.0, -0.9 - 0.1 * k, 0.8, 0.7, -1.3, 0.25 + 0.1 * k],
    )
}

/// The archive's entries: (name, text).
/// [`entries`] with `from` replaced by `to` in the entry `name`.
fn edited(name: &str, from: &str, to: &str) -> Vec<(String, String)> {
    let mut es = entries();
    let e = es.iter_mut().find(|(n, _)| n == name).unwrap();
    e.1 = e.1.replace(from, to);
    es
}

fn entries() -> Vec<(String, String)> {
    let mut out = Vec::new();
    for (dir, n, scene, k) in [
        ("shelf_rocr6", "0001", SHELF_1, 1.0),
        ("shelf_rocr6", "0002", SHELF_2, 2.0),
        ("table_rocr6", "0001", TABLE_1, 3.0),
        ("table_rocr6", "0002", TABLE_2, 4.0),
    ] {
        let (s, g) = joints(k);
        out.push((format!("problems/{dir}/scene{n}.yaml"), scene.to_string()));
        out.push((format!("problems/{dir}/request{n}.yaml"), request(s, g)));
    }
    out
}

/// A `.tar.bz2` of `entries` (name, text), with the directories first as tar writes them.
fn tar_bz2(entries: &[(String, String)]) -> Vec<u8> {
    let enc = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::default());
    let mut b = tar::Builder::new(enc);
    for dir in [
        "problems/",
        "problems/shelf_rocr6/",
        "problems/table_rocr6/",
    ] {
        let mut h = tar::Header::new_gnu();
        h.set_entry_type(tar::EntryType::Directory);
        h.set_size(0);
        h.set_mode(0o755);
        b.append_data(&mut h, dir, &[][..]).unwrap();
    }
    // table before shelf and requests before scenes: the output must not depend on it
    for (name, text) in entries.iter().rev() {
        let mut h = tar::Header::new_gnu();
        h.set_size(text.len() as u64);
        h.set_mode(0o644);
        b.append_data(&mut h, name, text.as_bytes()).unwrap();
    }
    b.into_inner().unwrap().finish().unwrap()
}

struct Fixture {
    _tmp: tempfile::TempDir,
    root: PathBuf,
    archive: PathBuf,
    settings: Settings,
}

fn fixture(entries: &[(String, String)]) -> Fixture {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().canonicalize().unwrap();
    let archive = root.join("data").join("problems.tar.bz2");
    std::fs::create_dir_all(archive.parent().unwrap()).unwrap();
    std::fs::write(&archive, tar_bz2(entries)).unwrap();
    let robot = root.join("robot").join("rocr6.urdf");
    std::fs::create_dir_all(robot.parent().unwrap()).unwrap();
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/rocr6.urdf");
    std::fs::copy(urdf, &robot).unwrap();
    let srdf = root.join("robot").join("rocr6.srdf");
    let links = [
        "base_link",
        "link1",
        "link2",
        "link3",
        "link4",
        "link5",
        "link6",
    ];
    let mut s = String::from("<?xml version=\"1.0\"?>\n<robot name=\"rocr6\">\n");
    for w in links.windows(2) {
        s.push_str(&format!(
            "  <disable_collisions link1=\"{}\" link2=\"{}\" reason=\"Adjacent\"/>\n",
            w[0], w[1]
        ));
    }
    s.push_str("</robot>\n");
    std::fs::write(&srdf, s).unwrap();
    let model = apf_arm::robot::urdf::load(&robot).unwrap();
    let settings = Settings {
        arm_joints: model.joints.iter().map(|j| j.name.clone()).collect(),
        robot,
        srdf: Some(srdf),
        force: false,
    };
    Fixture {
        _tmp: tmp,
        root,
        archive,
        settings,
    }
}

fn assert_pose(x: &Iso3, p: [f64; 3], q: Quat, what: &str) {
    let want = Iso3::from_parts(Vec3::from(p).into(), q.to_rotation_matrix());
    let d = (x.to_homogeneous() - want.to_homogeneous()).abs().max();
    assert!(d < 1e-12, "{what}: {x} vs {want}");
}

fn about(axis: Vec3, angle: f64) -> Quat {
    Quat::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle)
}

#[test]
fn import_writes_scenarios_that_load_with_the_scene_and_request() {
    let f = fixture(&entries());
    let out = f.root.join("out");
    let done = mbm::import(&f.archive, &f.settings, &out).unwrap();
    let names: Vec<String> = done.problems.iter().map(|p| p.name()).collect();
    assert_eq!(
        names,
        ["shelf-0001", "shelf-0002", "table-0001", "table-0002"]
    );
    assert_eq!(done.meshes, 1);

    let load = |name: &str| {
        let set = name.split('-').next().unwrap();
        let path = out.join(set).join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&path).unwrap();
        // the robot and SRDF are referred to relative to the scenario
        assert!(
            text.contains("robot = \"../../robot/rocr6.urdf\""),
            "{text}"
        );
        assert!(text.contains("srdf = \"../../robot/rocr6.srdf\""), "{text}");
        let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.name, name);
        assert_eq!(
            s.srdf.as_deref().map(|p| p.canonicalize().unwrap()),
            f.settings.srdf.clone()
        );
        assert_eq!(s.robot.joints[0].name, "joint1");
        s
    };
    for (k, name) in [
        (1.0, "shelf-0001"),
        (2.0, "shelf-0002"),
        (3.0, "table-0001"),
        (4.0, "table-0002"),
    ] {
        let s = load(name);
        let (start, goal) = joints(k);
        // exactly the request's numbers, in the arm's order
        assert_eq!(s.start.q.as_slice(), start, "{name} start");
        assert_eq!(s.goal.q.as_slice(), goal, "{name} goal");
        let number = &name[name.len() - 4..];
        assert!(
            s.description.contains(&format!("scene{number}.yaml"))
                && s.description.contains(&format!("request{number}.yaml")),
            "{}",
            s.description
        );
    }

    // shelf-0001: pose x primitive pose, quaternion [x, y, z, w], cylinder [height, radius]
    let s = load("shelf-0001");
    assert_eq!(s.obstacles.len(), 2);
    assert_eq!(s.obstacles[0].name, "board");
    match &s.obstacles[0].shape {
        ObstacleShape::Cuboid { pose, half_extents } => {
            assert_pose(pose, [0.6, 0.1, 0.3], about(Vec3::z(), FRAC_PI_2), "board");
            assert!((half_extents - Vec3::new(0.2, 0.1, 0.01)).norm() < 1e-15);
        }
        other => panic!("board: {other:?}"),
    }
    assert_eq!(s.obstacles[1].name, "can");
    match &s.obstacles[1].shape {
        ObstacleShape::Cylinder {
            pose,
            radius,
            length,
        } => {
            assert_pose(pose, [0.5, -0.4, 0.2], about(Vec3::x(), FRAC_PI_2), "can");
            assert_eq!((*radius, *length), (0.05, 0.3));
        }
        other => panic!("can: {other:?}"),
    }

    // shelf-0002: a sphere is a ball; an object of two primitives is two obstacles
    let s = load("shelf-0002");
    let names: Vec<&str> = s.obstacles.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["ball", "post#0", "post#1"]);
    match &s.obstacles[0].shape {
        ObstacleShape::Ball { center, radius } => {
            assert_eq!((*center, *radius), (Vec3::new(0.5, 0.5, 0.5), 0.1));
        }
        other => panic!("ball: {other:?}"),
    }
    match &s.obstacles[2].shape {
        ObstacleShape::Cuboid { pose, half_extents } => {
            assert_pose(pose, [-0.5, 0.0, 0.61], Quat::identity(), "post#1");
            assert!((half_extents - Vec3::new(0.15, 0.15, 0.01)).norm() < 1e-15);
        }
        other => panic!("post#1: {other:?}"),
    }

    // table-0001: the mesh, written beside the scenario, in the world at pose x mesh pose
    let s = load("table-0001");
    assert_eq!(s.obstacles.len(), 1);
    let obj = out.join("table/meshes/table-0001-wedge.obj");
    assert!(obj.is_file());
    match &s.obstacles[0].shape {
        ObstacleShape::Mesh {
            mesh, pose, file, ..
        } => {
            assert_pose(pose, [0.6, 0.0, 0.1], Quat::identity(), "wedge");
            assert_eq!(file.canonicalize().unwrap(), obj);
            assert_eq!(mesh.triangles.len(), 4);
            let (lo, hi) = mesh.aabb();
            assert!((lo - Vec3::new(0.6, 0.0, 0.1)).norm() < 1e-6, "{lo}");
            assert!((hi - Vec3::new(0.8, 0.2, 0.3)).norm() < 1e-6, "{hi}");
        }
        other => panic!("wedge: {other:?}"),
    }
    assert!(load("table-0002").obstacles.is_empty());

    // the index
    let index: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("index.json")).unwrap()).unwrap();
    use sha2::Digest;
    let sha: String = sha2::Sha256::digest(std::fs::read(&f.archive).unwrap())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(index["archive_sha256"], sha.as_str());
    assert_eq!(index["archive"], f.archive.to_str().unwrap());
    assert_eq!(index["robot"], f.settings.robot.to_str().unwrap());
    assert_eq!(
        index["srdf"],
        f.settings.srdf.as_ref().unwrap().to_str().unwrap()
    );
    let sets = index["sets"].as_array().unwrap();
    assert_eq!(sets.len(), 2);
    assert_eq!(sets[0]["set"], "shelf");
    assert_eq!(sets[0]["directory"], "shelf_rocr6");
    assert_eq!(sets[0]["problems"], 2);
    assert_eq!(sets[0]["obstacles"], 5);
    assert_eq!(sets[1]["set"], "table");
    assert_eq!(sets[1]["obstacles"], 1);
    let ps = index["problems"].as_array().unwrap();
    assert_eq!(ps.len(), 4);
    assert_eq!(ps[1]["name"], "shelf-0002");
    assert_eq!(ps[1]["set"], "shelf");
    assert_eq!(ps[1]["scenario"], "shelf/shelf-0002.toml");
    assert_eq!(ps[1]["scene"], "problems/shelf_rocr6/scene0002.yaml");
    assert_eq!(ps[1]["request"], "problems/shelf_rocr6/request0002.yaml");
    assert_eq!(ps[1]["obstacles"], 3);
    for p in ps {
        assert!(out.join(p["scenario"].as_str().unwrap()).is_file());
    }
}

/// Every file under `dir`, relative, with its bytes.
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn import_is_deterministic_and_a_non_empty_dir_needs_force() {
    let f = fixture(&entries());
    let a = f.root.join("a");
    let b = f.root.join("b");
    mbm::import(&f.archive, &f.settings, &a).unwrap();
    mbm::import(&f.archive, &f.settings, &b).unwrap();
    let ta = tree(&a);
    assert_eq!(
        ta.len(),
        6,
        "{:?}",
        ta.iter().map(|t| &t.0).collect::<Vec<_>>()
    );
    assert!(ta == tree(&b), "two imports of one archive differ");

    let e = mbm::import(&f.archive, &f.settings, &a).unwrap_err();
    assert!(
        matches!(e, apf_arm::Error::InvalidArgument(_)) && e.to_string().contains("--force"),
        "{e}"
    );
    let mut forced = f.settings.clone();
    forced.force = true;
    mbm::import(&f.archive, &forced, &a).unwrap();
    assert!(ta == tree(&a));
}

#[test]
fn import_of_a_bad_document_names_archive_entry_and_field() {
    let es = edited(
        "problems/shelf_rocr6/scene0001.yaml",
        "[0.4, 0.2, 0.02]",
        "[0.4, 0.2]",
    );
    let f = fixture(&es);
    let out = f.root.join("out");
    let e = mbm::import(&f.archive, &f.settings, &out)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!(
            "{}: problems/shelf_rocr6/scene0001.yaml: world.collision_objects[0].primitives[0].\
             dimensions: expected 3 numbers for a box [x, y, z], got 2",
            f.archive.display()
        )
    );
    assert!(!out.exists(), "nothing is written for a bad archive");

    // a request without one of the arm's joints
    let es = edited(
        "problems/table_rocr6/request0002.yaml",
        "joint_name: joint5",
        "joint_name: joint7",
    );
    let f = fixture(&es);
    let e = mbm::import(&f.archive, &f.settings, &f.root.join("out"))
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with(
            "problems/table_rocr6/request0002.yaml: goal_constraints[0].joint_constraints: no \
             constraint on the arm's joint \"joint5\" (joint 5 of the robot)"
        ),
        "{e}"
    );
}

#[test]
fn import_cli_missing_archive_is_exit_2_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let missing = tmp.path().join("missing.tar.bz2");
    let o = common::run(&[
        "import",
        "mbm",
        missing.to_str().unwrap(),
        "--robot",
        "assets/rocr6.urdf",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(
        e.starts_with(&format!(
            "error: {}: cannot read the archive",
            missing.display()
        )),
        "{e}"
    );
    assert!(!out.exists());
}

#[test]
fn import_cli_prints_one_line_per_set_and_the_output_dir() {
    let f = fixture(&entries());
    let out = f.root.join("out");
    let o = common::run(&[
        "import",
        "mbm",
        f.archive.to_str().unwrap(),
        "--robot",
        f.settings.robot.to_str().unwrap(),
        "--srdf",
        f.settings.srdf.as_ref().unwrap().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines[..2], ["shelf: 2 scenarios", "table: 2 scenarios"]);
    assert!(
        lines[2].starts_with("imported 4 problems in 2 sets, 1 mesh file into ")
            && lines[2].contains(out.to_str().unwrap()),
        "{stdout}"
    );
    assert_eq!(lines.len(), 3);
    // a second run into the same directory is refused (exit 2) unless --force
    let o = import_cli(&f, &out);
    assert_eq!(o.status.code(), Some(2));
}

/// `import mbm` of the fixture's archive with its robot into `out`.
fn import_cli(f: &Fixture, out: &Path) -> std::process::Output {
    common::run(&[
        "import",
        "mbm",
        f.archive.to_str().unwrap(),
        "--robot",
        f.settings.robot.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

/// A `.tar.bz2` of `entries` (name, text) with the names written into the headers as they
/// are: the `tar` crate's builder refuses names with `..`, which an archive may still hold.
fn tar_bz2_raw(entries: &[(String, String)]) -> Vec<u8> {
    let enc = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::default());
    let mut b = tar::Builder::new(enc);
    for (name, text) in entries {
        let mut h = tar::Header::new_ustar();
        h.as_old_mut().name[..name.len()].copy_from_slice(name.as_bytes());
        h.set_size(text.len() as u64);
        h.set_mode(0o644);
        h.set_cksum();
        b.append(&h, text.as_bytes()).unwrap();
    }
    b.into_inner().unwrap().finish().unwrap()
}

#[test]
fn import_refuses_a_set_named_as_a_path_step_and_writes_nothing() {
    for dir in ["..", ".._ur5", "index.json_ur5"] {
        let (s, g) = joints(1.0);
        let es = vec![
            (
                format!("problems/{dir}/scene0001.yaml"),
                SHELF_2.to_string(),
            ),
            (format!("problems/{dir}/request0001.yaml"), request(s, g)),
        ];
        let f = fixture(&entries());
        std::fs::write(&f.archive, tar_bz2_raw(&es)).unwrap();
        let out = f.root.join("P").join("out");
        let o = import_cli(&f, &out);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{dir}: {e}");
        assert!(
            e.starts_with(&format!(
                "error: {}: problems/{dir}/scene0001.yaml: the set name",
                f.archive.display()
            )),
            "{e}"
        );
        assert!(!f.root.join("P").exists(), "{dir}: something was written");
    }
}

#[test]
fn a_forced_import_replaces_the_earlier_one_and_refuses_a_directory_that_holds_none() {
    let f = fixture(&entries());
    let out = f.root.join("out");
    mbm::import(&f.archive, &f.settings, &out).unwrap();
    assert_eq!(tree(&out).len(), 6);
    // one problem of one set, imported over the four of two sets
    let one: Vec<(String, String)> = entries()
        .into_iter()
        .filter(|(n, _)| n.starts_with("problems/table_rocr6/") && n.contains("0002"))
        .collect();
    let small = f.root.join("data").join("one.tar.bz2");
    std::fs::write(&small, tar_bz2(&one)).unwrap();
    let mut forced = f.settings.clone();
    forced.force = true;
    mbm::import(&small, &forced, &out).unwrap();
    let files: Vec<PathBuf> = tree(&out).into_iter().map(|t| t.0).collect();
    assert_eq!(
        files,
        [Path::new("index.json"), Path::new("table/table-0002.toml")],
        "exactly what the second import wrote"
    );
    assert!(!out.join("shelf").exists() && !out.join("table/meshes").exists());
    // what `suite` runs: one problem
    assert_eq!(apf_arm::study::suite::discover(&out).unwrap().len(), 1);

    // a non-empty directory that holds no import: refused, left as it was
    let other = f.root.join("other");
    std::fs::create_dir_all(other.join("shelf")).unwrap();
    std::fs::write(other.join("shelf/notes.toml"), "keep").unwrap();
    let e = mbm::import(&f.archive, &forced, &other).unwrap_err();
    assert!(
        matches!(e, apf_arm::Error::Input { .. })
            && e.to_string().starts_with(&format!(
                "{}: the output directory holds no earlier import",
                other.join("index.json").display()
            )),
        "{e}"
    );
    assert_eq!(tree(&other).len(), 1);
    // an index that names a set outside the directory: refused before anything is removed
    std::fs::write(
        other.join("index.json"),
        r#"{"importer": "mbm", "sets": [{"set": "shelf"}, {"set": ".."}]}"#,
    )
    .unwrap();
    let e = mbm::import(&f.archive, &forced, &other)
        .unwrap_err()
        .to_string();
    assert!(e.contains("index.json: sets[1].set: \"..\""), "{e}");
    assert!(other.join("shelf/notes.toml").is_file());
}
