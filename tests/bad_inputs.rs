//! Hostile input through the real binary: every malformed scenario, URDF, mesh and flag
//! must end with exit code 2 and one clear `error:` line that names the file and the key
//! path (or the flag) and says what is wrong, never with a panic.
//!
//! Each case writes its files into a fresh directory of its own under the system temp dir
//! and runs `apf-arm` there, so that messages carry the short relative names (`s.toml`,
//! `r.urdf`, `m.obj`). The unmodified base files are checked to be accepted, so that each
//! case's one change is what the binary refuses.

use std::path::{Path, PathBuf};
use std::process::Output;

/// A valid scenario (the paper's sphere task given as joints, with a conveyor study table);
/// every scenario case changes one thing in it.
const BASE: &str = r#"name = "bad-inputs-base"
units = "mm"

[start]
joints = [-0.0130, -1.0585, -0.6853, -0.1730, -1.5780, 1.5578]

[goal]
joints = [-1.1953, -1.0796, -0.6122, -0.1210, -1.5780, 0.3755]

[[obstacles]]
name = "sphere"
shape = "ball"
center = [250, -300, 112]
radius = 75

[randomize]
conveyor = { from = [590, -300, 112], to = [590, 50, 112], width = 80 }
height = [0, 40]
yaw = [2.8416, 3.4416]
obstacle_jitter = [20, 20, 0]
"#;

/// The ball obstacle of [`BASE`], replaced by the mesh cases.
const BALL: &str = r#"[[obstacles]]
name = "sphere"
shape = "ball"
center = [250, -300, 112]
radius = 75
"#;

/// A mesh obstacle standing where the ball was (the file is in metres).
const MESH: &str = r#"[[obstacles]]
name = "block"
shape = "mesh"
file = "m.obj"
file_units = "m"
position = [250, -300, 0]
"#;

const URDF: &str = include_str!("../assets/rocr6.urdf");

/// A fresh directory for one case, removed when the case ends.
struct Case {
    dir: PathBuf,
}

impl Case {
    fn new(name: &str) -> Case {
        let dir =
            std::env::temp_dir().join(format!("apf-arm-bad-inputs-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create the case directory");
        Case { dir }
    }

    /// A case with `s.toml` holding `text`.
    fn scenario(name: &str, text: &str) -> Case {
        let c = Case::new(name);
        c.write("s.toml", text.as_bytes());
        c
    }

    fn write(&self, file: &str, bytes: &[u8]) -> &Case {
        std::fs::write(self.dir.join(file), bytes).expect("write a case file");
        self
    }

    fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }

    fn run(&self, args: &[&str]) -> Output {
        run_in(&self.dir, args)
    }

    /// Run `args` and expect a clean refusal: exit 2, no panic, the first stderr line is
    /// the error and holds every one of `needles`. Returns that line.
    fn refuses(&self, args: &[&str], needles: &[&str]) -> String {
        refuses_in(&self.dir, args, needles)
    }
}

impl Drop for Case {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

mod common;
use common::run_in;

fn refuses_in(dir: &Path, args: &[&str], needles: &[&str]) -> String {
    let o = run_in(dir, args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{args:?}: expected exit 2\nstderr: {err}\nstdout: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    for bad in ["panicked", "internal error", "RUST_BACKTRACE"] {
        assert!(!err.contains(bad), "{args:?}: {bad} in stderr: {err}");
    }
    let first = err.lines().next().unwrap_or_default().to_string();
    assert!(
        first.starts_with("error: ") && first.len() > "error: ".len() + 10,
        "{args:?}: the first stderr line is not a clear error: {err}"
    );
    for n in needles {
        assert!(
            first.contains(n),
            "{args:?}: {n:?} missing from the error line: {first}"
        );
    }
    // Anything after the error line is clap's indented detail and its hint, nothing else.
    let rest: Vec<&str> = err
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty() && !l.starts_with("  "))
        .collect();
    assert!(
        rest.is_empty() || (rest.len() == 1 && rest[0].starts_with("For more information")),
        "{args:?}: more than one error line: {err}"
    );
    first
}

/// `BASE` with `from` replaced by `to` (which must be there: the case must change something).
fn base_with(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "{from:?} is not in the base scenario");
    BASE.replacen(from, to, 1)
}

/// A closed, outward 0.1 m cube as OBJ text.
fn cube_obj() -> String {
    let mut s = String::new();
    for i in 0..8 {
        let c = |b: i32| if (i >> b) & 1 == 1 { 0.05 } else { -0.05 };
        s += &format!("v {} {} {}\n", c(0), c(1), c(2) + 0.05);
    }
    for f in [
        [1, 3, 4],
        [1, 4, 2],
        [5, 6, 8],
        [5, 8, 7],
        [1, 2, 6],
        [1, 6, 5],
        [3, 7, 8],
        [3, 8, 4],
        [1, 5, 7],
        [1, 7, 3],
        [2, 4, 8],
        [2, 8, 6],
    ] {
        s += &format!("f {} {} {}\n", f[0], f[1], f[2]);
    }
    s
}

/// A case with the ball replaced by the mesh obstacle (plus `extra` keys) and `m.obj`.
fn mesh_case(name: &str, extra: &str, obj: Option<&[u8]>) -> Case {
    let c = Case::scenario(name, &base_with(BALL, &format!("{MESH}{extra}")));
    if let Some(bytes) = obj {
        c.write("m.obj", bytes);
    }
    c
}

/// A case whose scenario uses `r.urdf`, the ROCR6 with `from` replaced by `to`.
fn urdf_case(name: &str, from: &str, to: &str) -> Case {
    assert!(URDF.contains(from), "{from:?} is not in the URDF");
    let c = Case::scenario(
        name,
        &base_with("units = \"mm\"", "units = \"mm\"\nrobot = \"r.urdf\""),
    );
    c.write("r.urdf", URDF.replacen(from, to, 1).as_bytes());
    c
}

/// The block of joint `name` in the ROCR6 URDF (from `<joint` to `</joint>`).
fn joint_block(name: &str) -> &'static str {
    let start = URDF
        .find(&format!("<joint name=\"{name}\""))
        .expect("joint in the URDF");
    let end = start + URDF[start..].find("</joint>").expect("end of joint") + "</joint>".len();
    &URDF[start..end]
}

fn inspect(name: &str, text: &str, needles: &[&str]) -> String {
    Case::scenario(name, text).refuses(&["inspect", "s.toml"], needles)
}

// --- the base files are accepted ------------------------------------------------------------

#[test]
fn the_unmodified_base_files_are_accepted() {
    let c = Case::scenario("base", BASE);
    for args in [
        &["inspect", "s.toml"][..],
        &["plan", "s.toml"],
        &["study", "s.toml", "--trials", "1", "--kinematic", "--quiet"],
    ] {
        let o = c.run(args);
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let m = mesh_case("base-mesh", "", Some(cube_obj().as_bytes()));
    let o = m.run(&["inspect", "s.toml"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let u = urdf_case("base-urdf", "<robot", "<robot");
    let o = u.run(&["inspect", "s.toml"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

// --- scenario files ---------------------------------------------------------------------------

#[test]
fn unknown_top_level_key() {
    let e = inspect(
        "unknown-top",
        &base_with("units = \"mm\"", "units = \"mm\"\nnmae = \"x\""),
        &["s.toml: nmae: line 3, column 1", "unknown field `nmae`"],
    );
    assert!(e.contains("expected one of"), "{e}");
}

#[test]
fn unknown_obstacle_key() {
    inspect(
        "unknown-obstacle-key",
        &base_with("radius = 75", "radus = 75"),
        &[
            "s.toml: obstacles[0].radus: line 14, column 1",
            "unknown field `radus`",
        ],
    );
}

#[test]
fn wrong_type_of_a_number() {
    inspect(
        "wrong-type-radius",
        &base_with("radius = 75", "radius = \"big\""),
        &[
            "s.toml: obstacles[0].radius: line 14",
            "invalid type: string",
        ],
    );
}

#[test]
fn wrong_type_of_a_joint_vector() {
    inspect(
        "wrong-type-joints",
        &base_with(
            "joints = [-0.0130, -1.0585, -0.6853, -0.1730, -1.5780, 1.5578]",
            "joints = \"home\"",
        ),
        &["s.toml: start.joints: line 5", "invalid type"],
    );
}

#[test]
fn missing_name() {
    inspect(
        "missing-name",
        &base_with("name = \"bad-inputs-base\"\n", ""),
        &["s.toml", "missing field `name`"],
    );
}

#[test]
fn missing_goal() {
    inspect(
        "missing-goal",
        &base_with(
            "[goal]\njoints = [-1.1953, -1.0796, -0.6122, -0.1210, -1.5780, 0.3755]\n",
            "",
        ),
        &["s.toml", "missing field `goal`"],
    );
}

#[test]
fn missing_obstacle_shape() {
    inspect(
        "missing-shape",
        &base_with("shape = \"ball\"\n", ""),
        &["s.toml: obstacles[0]", "missing field `shape`"],
    );
}

#[test]
fn missing_ball_radius() {
    inspect(
        "missing-radius",
        &base_with("radius = 75\n", ""),
        &["s.toml: obstacles[0].radius: missing (ball radius)"],
    );
}

#[test]
fn nan_radius() {
    inspect(
        "nan-radius",
        &base_with("radius = 75", "radius = nan"),
        &["s.toml: obstacles[0].radius: must be a finite number, got NaN"],
    );
}

#[test]
fn infinite_coordinate() {
    inspect(
        "inf-center",
        &base_with("center = [250, -300, 112]", "center = [250, -inf, 112]"),
        &["s.toml: obstacles[0].center[1]: must be a finite number, got -inf"],
    );
}

#[test]
fn absurdly_large_coordinate() {
    inspect(
        "huge-center",
        &base_with("center = [250, -300, 112]", "center = [1e300, -300, 112]"),
        &["s.toml: obstacles[0].center[0]: 1e300 is too large"],
    );
}

#[test]
fn negative_radius() {
    inspect(
        "negative-radius",
        &base_with("radius = 75", "radius = -75"),
        &["s.toml: obstacles[0].radius: must be > 0, got -75"],
    );
}

#[test]
fn zero_cuboid_size() {
    inspect(
        "zero-size",
        &base_with(
            "shape = \"ball\"\ncenter = [250, -300, 112]\nradius = 75",
            "shape = \"cuboid\"\ncenter = [250, -300, 112]\nsize = [100, 0, 50]",
        ),
        &["s.toml: obstacles[0].size[1]: must be > 0, got 0"],
    );
}

#[test]
fn cylinder_without_length() {
    inspect(
        "cylinder-no-length",
        &base_with("shape = \"ball\"", "shape = \"cylinder\""),
        &["s.toml: obstacles[0].length: missing (cylinder length)"],
    );
}

#[test]
fn zero_cylinder_radius() {
    inspect(
        "cylinder-zero-radius",
        &base_with(
            "shape = \"ball\"\ncenter = [250, -300, 112]\nradius = 75",
            "shape = \"cylinder\"\ncenter = [250, -300, 112]\nradius = 0\nlength = 200",
        ),
        &["s.toml: obstacles[0].radius: must be > 0, got 0"],
    );
}

#[test]
fn length_on_a_ball() {
    inspect(
        "ball-with-length",
        &base_with("radius = 75", "radius = 75\nlength = 200"),
        &["s.toml: obstacles[0].length: not allowed for shape = \"ball\""],
    );
}

#[test]
fn unknown_units() {
    inspect(
        "unknown-units",
        &base_with("units = \"mm\"", "units = \"inch\""),
        &["s.toml: units: line 2", "unknown variant `inch`"],
    );
}

#[test]
fn joint_vector_of_the_wrong_length() {
    inspect(
        "short-joints",
        &base_with(
            "joints = [-0.0130, -1.0585, -0.6853, -0.1730, -1.5780, 1.5578]",
            "joints = [-0.0130, -1.0585, -0.6853, -0.1730, -1.5780]",
        ),
        &["s.toml: start.joints: expected 6 numbers", "got 5"],
    );
}

#[test]
fn joints_outside_the_limits() {
    inspect(
        "joint-limit",
        &base_with("-1.1953, -1.0796,", "-1.1953, -4.0,"),
        &["s.toml: goal.joints[1]:", "outside the limits"],
    );
}

#[test]
fn start_equal_to_goal() {
    inspect(
        "start-is-goal",
        &base_with(
            "joints = [-1.1953, -1.0796, -0.6122, -0.1210, -1.5780, 0.3755]",
            "joints = [-0.0130, -1.0585, -0.6853, -0.1730, -1.5780, 1.5578]",
        ),
        &["s.toml: goal: equals the start configuration"],
    );
}

#[test]
fn obstacle_overlapping_the_robot_base() {
    inspect(
        "base-overlap",
        &base_with("center = [250, -300, 112]", "center = [0, 0, 50]"),
        &["s.toml: obstacles[0]: \"sphere\" overlaps the robot base"],
    );
}

#[test]
fn unknown_obstacle_shape() {
    inspect(
        "unknown-shape",
        &base_with("shape = \"ball\"", "shape = \"cone\""),
        &[
            "s.toml: obstacles[0].shape: line 12",
            "unknown variant `cone`",
        ],
    );
}

#[test]
fn key_that_does_not_belong_to_the_shape() {
    inspect(
        "ball-with-size",
        &base_with("radius = 75", "radius = 75\nsize = [1, 2, 3]"),
        &["s.toml: obstacles[0].size: not allowed for shape = \"ball\""],
    );
}

#[test]
fn duplicate_obstacle_names() {
    inspect(
        "duplicate-names",
        &base_with(
            BALL,
            &format!("{BALL}\n{}", BALL.replace("250, -300", "250, 300")),
        ),
        &["s.toml: obstacles[1].name: duplicate obstacle name \"sphere\""],
    );
}

#[test]
fn randomize_range_with_min_above_max() {
    inspect(
        "randomize-range",
        &base_with("height = [0, 40]", "height = [40, 0]"),
        &["s.toml: randomize.height: min (40) above max (0)"],
    );
}

#[test]
fn randomize_negative_jitter() {
    inspect(
        "randomize-jitter",
        &base_with(
            "obstacle_jitter = [20, 20, 0]",
            "obstacle_jitter = [20, -1, 0]",
        ),
        &["s.toml: randomize.obstacle_jitter[1]: must be >= 0, got -1"],
    );
}

#[test]
fn randomize_missing_conveyor() {
    inspect(
        "randomize-conveyor",
        &base_with(
            "conveyor = { from = [590, -300, 112], to = [590, 50, 112], width = 80 }\n",
            "",
        ),
        &["s.toml: randomize", "missing field `conveyor`"],
    );
}

#[test]
fn randomize_unknown_key() {
    inspect(
        "randomize-key",
        &base_with("height = [0, 40]", "height = [0, 40]\nspread = 3"),
        &[
            "s.toml: randomize.spread: line 19, column 1",
            "unknown field `spread`",
        ],
    );
}

#[test]
fn unknown_planner_table() {
    inspect(
        "planner-table",
        &format!("{BASE}\n[planner.improved-apff]\nk = 1\n"),
        &["s.toml: planner.improved-apff: unknown planner (known: improved-apf"],
    );
}

#[test]
fn unknown_planner_key_is_refused_by_inspect_too() {
    let c = Case::scenario(
        "planner-key",
        &format!("{BASE}\n[planner.improved-apf]\nd00 = 0.1\n"),
    );
    for cmd in ["inspect", "plan"] {
        c.refuses(
            &[cmd, "s.toml"],
            &["s.toml: planner.improved-apf.d00: unknown field `d00`"],
        );
    }
}

#[test]
fn planner_parameter_out_of_range() {
    inspect(
        "planner-value",
        &format!("{BASE}\n[planner.rrt-connect]\nmax_iterations = -5\n"),
        &["s.toml: planner.rrt-connect.max_iterations:", "-5"],
    );
}

#[test]
fn unknown_execution_key() {
    inspect(
        "execution-key",
        &format!("{BASE}\n[execution]\nmod = \"kinematic\"\n"),
        &["s.toml: execution.mod: unknown field `mod`"],
    );
}

#[test]
fn envelope_count_too_large() {
    inspect(
        "envelope-count",
        &base_with(
            "shape = \"ball\"\ncenter = [250, -300, 112]\nradius = 75",
            "shape = \"cuboid\"\ncenter = [250, -300, 112]\nsize = [100, 50, 50]\nenvelope = { count = 100000000000 }",
        ),
        &["s.toml: obstacles[0].envelope.count: must be at most 1000"],
    );
}

#[test]
fn arm_link_points_too_large() {
    inspect(
        "link-points",
        &format!("{BASE}\n[arm]\nmodel = \"paper\"\nlink_points = 4000000000\n"),
        &["s.toml: arm.link_points: must be at most 100"],
    );
}

#[test]
fn arm_keys_of_the_other_model() {
    inspect(
        "paper-key-in-spheres",
        &format!("{BASE}\n[arm]\nlink_points = 2\n"),
        &["s.toml: arm.link_points: only with model = \"paper\""],
    );
    inspect(
        "spheres-key-in-paper",
        &format!("{BASE}\n[arm]\nmodel = \"paper\"\ntolerance = 5\n"),
        &["s.toml: arm.tolerance: only with model = \"spheres\""],
    );
    inspect(
        "unknown-model",
        &format!("{BASE}\n[arm]\nmodel = \"voxels\"\n"),
        &["s.toml: arm.model: ", "unknown variant `voxels`"],
    );
    inspect(
        "zero-tolerance",
        &format!("{BASE}\n[arm]\ntolerance = 0\n"),
        &["s.toml: arm.tolerance: must be"],
    );
}

#[test]
fn envelope_tolerance_out_of_range() {
    inspect(
        "envelope-tolerance",
        &BASE.replace("radius = 75", "radius = 75\nenvelope = { tolerance = -1 }"),
        &["s.toml: obstacles[0].envelope.tolerance: must be"],
    );
}

#[test]
fn planner_configurations_are_checked() {
    inspect(
        "config-no-algorithm",
        &format!("{BASE}\n[planners.fast]\nmax_iterations = 10\n"),
        &["s.toml: planners.fast.algorithm: missing"],
    );
    inspect(
        "config-unknown-algorithm",
        &format!("{BASE}\n[planners.fast]\nalgorithm = \"dijkstra\"\n"),
        &["s.toml: planners.fast.algorithm: unknown planner \"dijkstra\""],
    );
    inspect(
        "config-unknown-key",
        &format!("{BASE}\n[planners.fast]\nalgorithm = \"improved-apf\"\nspeed = 2\n"),
        &["s.toml: planners.fast.speed: unknown field `speed`"],
    );
    inspect(
        "config-bad-model",
        &format!("{BASE}\n[planners.fast]\nalgorithm = \"improved-apf\"\nmodel = \"exact\"\n"),
        &["s.toml: planners.fast.model: must be \"paper\" or \"spheres\""],
    );
    inspect(
        "config-shadows-builtin",
        &format!("{BASE}\n[planners.genetic]\nalgorithm = \"genetic\"\n"),
        &["s.toml: planners.genetic: \"genetic\" is a built-in planner"],
    );
    inspect(
        "checker-unknown",
        &format!("{BASE}\n[planner.rrt-connect]\nchecker = \"voxels\"\n"),
        &["s.toml: planner.rrt-connect.checker: unknown variant `voxels`"],
    );
}

#[test]
fn arm_extra_point_on_an_unknown_link() {
    inspect(
        "extra-point-link",
        &format!("{BASE}\n[arm]\nextra_points = [{{ link = \"link9\" }}]\n"),
        &["s.toml: arm.extra_points[0].link: unknown link \"link9\""],
    );
}

#[test]
fn malformed_toml_unclosed_array() {
    inspect(
        "unclosed-array",
        &base_with("center = [250, -300, 112]", "center = [250, -300, 112"),
        &["s.toml: line 14, column 1", "expected `,`"],
    );
}

#[test]
fn malformed_toml_duplicate_key() {
    inspect(
        "duplicate-key",
        &base_with("radius = 75", "radius = 75\nradius = 80"),
        &["s.toml: line 15, column 1: duplicate key"],
    );
}

#[test]
fn scenario_that_is_not_text() {
    let c = Case::new("binary");
    c.write("s.toml", &[0xff, 0xfe, 0x00, 0x9c, b'n', b'a', 0x80]);
    c.refuses(
        &["inspect", "s.toml"],
        &["s.toml: cannot read scenario", "UTF-8"],
    );
}

#[test]
fn scenario_file_missing() {
    let c = Case::new("missing-scenario");
    c.refuses(
        &["plan", "nothere.toml"],
        &["nothere.toml: cannot read scenario", "No such file"],
    );
}

// --- URDF files -------------------------------------------------------------------------------

#[test]
fn urdf_missing_limit() {
    let j3 = joint_block("joint3");
    let limit = &j3[j3.find("<limit").unwrap()..];
    let limit = &limit[..limit.find("/>").unwrap() + 2];
    urdf_case("urdf-limit", j3, &j3.replace(limit, "")).refuses(
        &["inspect", "s.toml"],
        &["r.urdf: joint[joint3]: revolute joint without <limit>"],
    );
}

#[test]
fn urdf_missing_axis() {
    let j3 = joint_block("joint3");
    urdf_case("urdf-axis", j3, &j3.replace(r#"<axis xyz="0 0 1"/>"#, "")).refuses(
        &["inspect", "s.toml"],
        &["r.urdf: joint[joint3]: revolute joint without <axis>"],
    );
}

#[test]
fn urdf_limit_that_is_not_a_number() {
    let j3 = joint_block("joint3");
    let lower = &j3[j3.find("lower=\"").unwrap()..];
    let lower = &lower[..lower[7..].find('"').unwrap() + 8];
    urdf_case("urdf-lower", j3, &j3.replace(lower, "lower=\"-pi\"")).refuses(
        &["inspect", "s.toml"],
        &["r.urdf: joint[joint3].limit.lower: expected a finite number, got \"-pi\""],
    );
}

#[test]
fn urdf_unsupported_joint_type() {
    urdf_case(
        "urdf-prismatic",
        r#"<joint name="joint3" type="revolute">"#,
        r#"<joint name="joint3" type="prismatic">"#,
    )
    .refuses(
        &["inspect", "s.toml"],
        &["r.urdf: joint[joint3].type: unsupported joint type \"prismatic\""],
    );
}

#[test]
fn urdf_broken_parent_child_chain() {
    let j4 = joint_block("joint4");
    urdf_case("urdf-chain", j4, &j4.replace("link3", "link9")).refuses(
        &["inspect", "s.toml"],
        &["r.urdf: joint[joint4].parent: unknown link \"link9\""],
    );
}

#[test]
fn urdf_missing_joint() {
    urdf_case("urdf-no-joint4", joint_block("joint4"), "").refuses(
        &["inspect", "s.toml"],
        &["r.urdf: broken kinematic tree: expected exactly one root link, found 2"],
    );
}

#[test]
fn urdf_that_is_not_xml() {
    let c = urdf_case("urdf-not-xml", "<robot", "<robot");
    c.write("r.urdf", b"{\"robot\": \"json, not xml\"}");
    c.refuses(&["inspect", "s.toml"], &["r.urdf: invalid XML"]);
}

#[test]
fn urdf_file_missing() {
    let c = urdf_case("urdf-missing", "<robot", "<robot");
    std::fs::remove_file(c.path("r.urdf")).unwrap();
    c.refuses(
        &["inspect", "s.toml"],
        &["s.toml: robot: URDF file r.urdf not found"],
    );
}

// --- mesh files -------------------------------------------------------------------------------

#[test]
fn mesh_file_missing() {
    mesh_case("mesh-missing", "", None).refuses(
        &["inspect", "s.toml"],
        &["s.toml: obstacles[0].file: m.obj: cannot read mesh file"],
    );
}

#[test]
fn mesh_file_empty() {
    mesh_case("mesh-empty", "", Some(b"")).refuses(
        &["inspect", "s.toml"],
        &["s.toml: obstacles[0].file: m.obj: empty mesh"],
    );
}

#[test]
fn mesh_file_unreadable() {
    // A directory where the file should be: unreadable whoever runs the test.
    let c = mesh_case("mesh-dir", "", None);
    std::fs::create_dir(c.path("m.obj")).unwrap();
    c.refuses(
        &["inspect", "s.toml"],
        &["s.toml: obstacles[0].file: m.obj: cannot read mesh file"],
    );
}

#[test]
fn mesh_file_garbage() {
    let c = Case::scenario(
        "mesh-garbage",
        &base_with(BALL, &MESH.replace("m.obj", "m.stl")),
    );
    c.write("m.stl", &[7u8; 300]);
    c.refuses(
        &["inspect", "s.toml"],
        &["s.toml: obstacles[0].file: m.stl: cannot parse STL"],
    );
}

#[test]
fn mesh_with_degenerate_triangles() {
    let obj = cube_obj() + "v 0.0 -0.05 0.0\nf 1 9 2\n";
    mesh_case("mesh-degenerate", "", Some(obj.as_bytes())).refuses(
        &["inspect", "s.toml"],
        &[
            "s.toml: obstacles[0].file: m.obj: degenerate mesh: 1 of 13 triangles",
            "triangle 12",
        ],
    );
}

#[test]
fn open_mesh() {
    let obj = cube_obj().replacen("f 1 3 4\n", "", 1);
    mesh_case("mesh-open", "", Some(obj.as_bytes())).refuses(
        &["inspect", "s.toml"],
        &[
            "s.toml: obstacles[0].file: m.obj: open mesh: edge",
            "closed",
        ],
    );
}

#[test]
fn mesh_of_an_unsupported_format() {
    let c = Case::scenario(
        "mesh-ply",
        &base_with(BALL, &MESH.replace("m.obj", "m.ply")),
    );
    c.write("m.ply", b"ply\nformat ascii 1.0\n");
    c.refuses(
        &["inspect", "s.toml"],
        &["s.toml: obstacles[0].file: m.ply: unsupported mesh format `.ply`"],
    );
}

#[test]
fn mesh_zero_scale() {
    mesh_case(
        "mesh-scale",
        "scale = [1, 0, 1]\n",
        Some(cube_obj().as_bytes()),
    )
    .refuses(
        &["inspect", "s.toml"],
        &["s.toml: obstacles[0].scale[1]: must be > 0, got 0"],
    );
}

// --- command-line flags -----------------------------------------------------------------------

#[test]
fn joints_flag_of_the_wrong_length() {
    Case::new("fk-length").refuses(
        &["robot", "fk", "--joints", "0.1,0.2,0.3"],
        &["--joints: expected 6 comma-separated numbers", "got 3"],
    );
}

#[test]
fn joints_flag_not_numbers() {
    Case::new("fk-words").refuses(
        &["robot", "fk", "--joints", "a,b,c,d,e,f"],
        &["invalid value 'a' for '--joints"],
    );
}

#[test]
fn joints_flag_not_finite() {
    Case::new("fk-nan").refuses(
        &["robot", "fk", "--joints", "0,0,NaN,0,0,0"],
        &["--joints: value 3 is not a finite number"],
    );
}

#[test]
fn rpy_flag_of_the_wrong_length() {
    Case::new("ik-rpy").refuses(
        &["robot", "ik", "--position", "0.5,0,0.3", "--rpy", "0,3.14"],
        &["--rpy: expected 3 comma-separated numbers", "got 2"],
    );
}

#[test]
fn unwritable_mcap_file() {
    let c = Case::scenario("mcap", BASE);
    c.write("taken", b"x");
    c.refuses(
        &["plan", "s.toml", "--mcap", "taken/run.mcap"],
        &["cannot write taken/run.mcap", "Not a directory"],
    );
}

#[test]
fn urdf_flag_with_a_broken_file() {
    let c = Case::new("fk-urdf");
    c.write(
        "r.urdf",
        URDF.replacen(
            r#"<joint name="joint5" type="revolute">"#,
            r#"<joint name="joint5" type="floating">"#,
            1,
        )
        .as_bytes(),
    );
    c.refuses(
        &["robot", "fk", "--joints", "0,0,0,0,0,0", "--urdf", "r.urdf"],
        &["r.urdf: joint[joint5].type: unsupported joint type \"floating\""],
    );
}

#[test]
fn trials_zero() {
    Case::scenario("trials-0", BASE).refuses(
        &["study", "s.toml", "--trials", "0"],
        &["invalid value '0' for '--trials"],
    );
}

#[test]
fn trials_beyond_the_cap() {
    // Far more than a study can run; refused before any trial list is allocated.
    Case::scenario("trials-huge", BASE).refuses(
        &["study", "s.toml", "--trials", "1000000000000000"],
        &["invalid value '1000000000000000' for '--trials"],
    );
}

#[test]
fn threads_zero() {
    Case::scenario("threads-0", BASE).refuses(
        &["study", "s.toml", "--trials", "1", "--threads", "0"],
        &["invalid value '0' for '--threads"],
    );
}

#[test]
fn shard_beyond_its_count() {
    Case::scenario("shard-3-2", BASE).refuses(
        &["study", "s.toml", "--trials", "4", "--shard", "3/2"],
        &["--shard 3/2: expected K/N with 1 <= K <= N"],
    );
}

#[test]
fn shard_zero() {
    Case::scenario("shard-0-2", BASE).refuses(
        &["study", "s.toml", "--trials", "4", "--shard", "0/2"],
        &["--shard 0/2: expected K/N with 1 <= K <= N"],
    );
}

#[test]
fn shard_not_numbers() {
    Case::scenario("shard-words", BASE).refuses(
        &["study", "s.toml", "--trials", "4", "--shard", "two/8"],
        &["--shard two/8: expected K/N"],
    );
}

#[test]
fn unwritable_out_directory() {
    let c = Case::scenario("out", BASE);
    c.write("taken", b"a file, not a directory");
    c.refuses(
        &["study", "s.toml", "--trials", "1", "--out", "taken/study"],
        &["cannot write taken/study", "Not a directory"],
    );
    assert_eq!(
        std::fs::read(c.path("taken")).unwrap(),
        b"a file, not a directory"
    );
}

#[test]
fn unknown_planner_in_the_planners_list() {
    Case::scenario("planners-unknown", BASE).refuses(
        &[
            "study",
            "s.toml",
            "--trials",
            "1",
            "--planners",
            "improved-apf,rrt",
        ],
        &["--planners: unknown planner \"rrt\" (available: improved-apf"],
    );
}

#[test]
fn planner_listed_twice() {
    Case::scenario("planners-twice", BASE).refuses(
        &[
            "study",
            "s.toml",
            "--trials",
            "1",
            "--planners",
            "genetic,improved-apf,genetic",
        ],
        &["--planners: \"genetic\" is listed twice"],
    );
}

#[test]
fn unknown_planner_flag_of_plan() {
    Case::scenario("plan-planner", BASE).refuses(
        &["plan", "s.toml", "--planner", "dijkstra"],
        &["--planner: unknown planner \"dijkstra\" (available: improved-apf"],
    );
}

#[test]
fn resume_of_a_directory_that_is_no_study() {
    let c = Case::new("resume");
    c.refuses(
        &["study", "--resume", "."],
        &["study.json: cannot read (is this a study directory?)"],
    );
}

// --- inputs that cannot hang or flood ------------------------------------------------------

/// A FIFO, `/dev/zero` behind a symlink, a directory and a file over the cap, each given as
/// the scenario, the URDF and the mesh: refused at once (well within a second), exit 2,
/// naming the file and what it is.
#[cfg(unix)]
#[test]
fn special_and_oversized_input_files_are_refused_at_once() {
    fn fifo(path: &Path) {
        let c = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    }
    // each role's file name, and how a case puts it in place
    let roles: [(&str, &str, &str); 3] = [
        ("scenario", "x.toml", ""),
        ("urdf", "r.urdf", "cannot read URDF"),
        ("mesh", "m.obj", "cannot read mesh file"),
    ];
    for (role, file, _) in roles {
        for kind in ["fifo", "dev-zero", "directory", "oversized"] {
            let c = match role {
                "scenario" => Case::new(&format!("special-{role}-{kind}")),
                "urdf" => Case::scenario(
                    &format!("special-{role}-{kind}"),
                    &base_with("units = \"mm\"", "units = \"mm\"\nrobot = \"r.urdf\""),
                ),
                _ => mesh_case(&format!("special-{role}-{kind}"), "", None),
            };
            let p = c.path(file);
            match kind {
                "fifo" => fifo(&p),
                "dev-zero" => std::os::unix::fs::symlink("/dev/zero", &p).unwrap(),
                "directory" => std::fs::create_dir(&p).unwrap(),
                _ => std::fs::File::create(&p)
                    .unwrap()
                    .set_len(300 << 20)
                    .unwrap(),
            }
            let scenario = if role == "scenario" { file } else { "s.toml" };
            let what = match kind {
                "fifo" => "a FIFO",
                "dev-zero" => "a character device",
                "directory" => "a directory",
                _ => "cap",
            };
            let t = std::time::Instant::now();
            c.refuses(&["inspect", scenario], &[file, what]);
            assert!(
                t.elapsed().as_secs_f64() < 5.0,
                "{role} {kind}: {:?}",
                t.elapsed()
            );
        }
    }
}

// --- work that would run away: sizes and tolerances off by their units --------------------

#[test]
fn a_covering_of_too_many_spheres_is_refused_before_it_is_built() {
    // (each aborted with an out-of-memory error before the bound)
    inspect(
        "fine-tolerance",
        &base_with(
            "shape = \"ball\"\ncenter = [250, -300, 112]\nradius = 75",
            "shape = \"cuboid\"\ncenter = [250, -300, 150]\nsize = [60, 60, 300]\n\
             envelope = { tolerance = 0.01 }",
        ),
        &["s.toml: obstacles[0].envelope.tolerance: covering it within 0.01 mm"],
    );
    inspect(
        "huge-cuboid",
        &base_with(
            "shape = \"ball\"\ncenter = [250, -300, 112]\nradius = 75",
            "shape = \"cuboid\"\ncenter = [900000, 0, 0]\nsize = [100000, 100000, 100000]",
        ),
        &[
            "s.toml: obstacles[0]: covering it within 10 mm",
            "raise the tolerance",
        ],
    );
    mesh_case("huge-mesh", "scale = 1e5\n", Some(cube_obj().as_bytes())).refuses(
        &["inspect", "s.toml"],
        &[
            "s.toml: obstacles[0]: covering it within 10 mm",
            "surface samples",
        ],
    );
    inspect(
        "fine-arm-tolerance",
        &base_with("units = \"mm\"", "units = \"mm\"\n[arm]\ntolerance = 0.01"),
        &["s.toml: arm.tolerance: link1/turret: covering it within 0.01 mm"],
    );
}

#[test]
fn executions_whose_steps_would_run_away_are_refused() {
    for (key, value) in [
        ("check_dt", "1e-7"),
        ("kinematic_dt", "1e-12"),
        ("settle_s", "1e12"),
        ("acceleration", "1e20"),
        ("velocity_scale", "1e-300"),
    ] {
        inspect(
            &format!("execution-{key}"),
            &format!("{BASE}\n[execution]\n{key} = {value}\n"),
            &[&format!("s.toml: execution.{key}: must lie in")],
        );
    }
}

#[test]
fn a_urdf_link_box_of_100_m_is_refused() {
    urdf_case(
        "urdf-huge-box",
        r#"<cylinder radius="0.07" length="0.10"/>"#,
        r#"<box size="100 100 100"/>"#,
    )
    .refuses(
        &["inspect", "s.toml"],
        &[
            "r.urdf: link[base_link].collision[0].geometry.box.size",
            "at most 20 m",
        ],
    );
}

// --- more of the sweep's findings: names, caps, flags, SRDFs ------------------------------

#[test]
fn a_planner_configuration_name_that_is_no_plain_file_name() {
    // (it went into the MCAP file names: trial-0-../x.mcap)
    for name in ["\"../x\"", "\"a/b\"", "\".hidden\""] {
        inspect(
            "config-name",
            &format!("{BASE}\n[planners.{name}]\nalgorithm = \"improved-apf\"\n"),
            &["s.toml: planners.", "letters, digits and - _ . + only"],
        );
    }
}

#[test]
fn planner_counts_beyond_their_caps() {
    for (table, key, value, needle) in [
        ("genetic", "population", "100000000", "at most 100000"),
        ("genetic", "tournament", "50", "at most 40"),
        (
            "improved-apf",
            "max_iterations",
            "100000000000",
            "must lie in [1, 10000000]",
        ),
        (
            "rrt-connect",
            "max_iterations",
            "100000000000",
            "must lie in [1, 10000000]",
        ),
        (
            "sampling-apf",
            "goal_tolerance",
            "0.01",
            "the lattice's reach",
        ),
    ] {
        inspect(
            &format!("cap-{table}-{key}"),
            &format!("{BASE}\n[planner.{table}]\n{key} = {value}\n"),
            &[&format!("s.toml: planner.{table}.{key}:"), needle],
        );
    }
}

#[test]
fn flags_that_would_be_ignored_are_refused() {
    let c = Case::scenario("ignored-flags", BASE);
    for (args, needle) in [
        (
            &[
                "robot",
                "ik",
                "--position",
                "0.5,0,0.3",
                "--rpy",
                "0,3.14,0",
                "--yaw",
                "1",
            ][..],
            "cannot be used with",
        ),
        (&["plan", "s.toml", "--diagnostics"][..], "--json"),
        (&["plan", "s.toml", "--execute", "--states"][..], "--json"),
        (
            &["plan", "s.toml", "--trial", "3"][..],
            "--trial needs --from-study",
        ),
    ] {
        let o = c.run(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle) && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn an_srdf_with_a_misspelt_element_or_for_another_robot() {
    let srdf = |body: &str| format!("<robot name=\"rocr6\">{body}</robot>");
    let with_srdf = base_with("units = \"mm\"", "units = \"mm\"\nsrdf = \"r.srdf\"");
    let ok = Case::scenario("srdf-ok", &with_srdf);
    ok.write(
        "r.srdf",
        srdf(r#"<disable_collisions link1="link1" link2="link2" reason="Adjacent"/>"#).as_bytes(),
    );
    assert_eq!(ok.run(&["inspect", "s.toml"]).status.code(), Some(0));
    for (text, needle) in [
        (
            srdf(r#"<disable_colisions link1="link1" link2="link2"/>"#),
            "r.srdf: robot.disable_colisions: not an SRDF element",
        ),
        (URDF.to_string(), "not an SRDF element"),
        (
            "<robot name=\"other\"></robot>".to_string(),
            "r.srdf: robot.name: the SRDF is for robot \"other\"",
        ),
    ] {
        let c = Case::scenario("srdf-bad", &with_srdf);
        c.write("r.srdf", text.as_bytes());
        c.refuses(&["inspect", "s.toml"], &[needle]);
    }
    let c = Case::scenario("srdf-dir", &with_srdf);
    std::fs::create_dir(c.path("r.srdf")).unwrap();
    c.refuses(&["inspect", "s.toml"], &["s.toml: srdf:", "is a directory"]);
}

#[test]
fn along_sigma_without_a_normal_distribution() {
    inspect(
        "along-sigma",
        &format!("{BASE}along_sigma = 5\n"),
        &["s.toml: randomize.along_sigma: only with along = \"normal\""],
    );
}
