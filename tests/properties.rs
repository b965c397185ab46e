//! Property tests of hostile input and numerical safety.
//!
//! (a) Whatever bytes a scenario file holds (random bytes, or a shipped scenario with random
//!     edits), loading it returns `Ok` or an input error, never a panic.
//! (b) Random valid scenarios (balls and boxes in front of the robot, random start and goal
//!     within the joint limits) never panic in plan (every planner, small iteration caps),
//!     kinematic execution or the exact check, and every number they produce is finite.
//! (c) A planner driven into overflow ends with `numerical_error` and a finite path, in
//!     `plan` and in a study's trial records.
//!
//! Case counts are kept small so that the file runs in seconds in the test profile.

use apf_arm::math::Joints;
use apf_arm::metrics::path_metrics;
use apf_arm::planner::{self, PlanStatus, Problem};
use apf_arm::planning_model::PlanningModel;
use apf_arm::robot::RobotModel;
use apf_arm::run::Judge;
use apf_arm::scenario::Scenario;
use apf_arm::sim::execute::Mode;
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

const SCENARIOS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios");
const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/");

/// A file in the temp dir with a unique name, removed on drop.
struct TempFile(PathBuf);

impl TempFile {
    fn new(name: &str, bytes: &[u8]) -> TempFile {
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let p =
            std::env::temp_dir().join(format!("apf-arm-props-{}-{n}-{name}", std::process::id()));
        std::fs::write(&p, bytes).expect("write a temp file");
        TempFile(p)
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The shipped scenarios' texts, with their relative asset paths made absolute so that a
/// mutant written to the temp dir still finds its meshes.
fn shipped() -> Vec<String> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(SCENARIOS)
        .expect("scenarios/")
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 5, "{files:?}");
    files
        .iter()
        .map(|p| {
            std::fs::read_to_string(p)
                .expect("read a shipped scenario")
                .replace("\"../assets/", &format!("\"{ASSETS}"))
        })
        .collect()
}

/// Load `bytes` as a scenario file: it must not panic, and an error must be a one-line
/// input error naming the file (exit code 2). `Ok(None)` for a refused file.
fn load_bytes(bytes: &[u8]) -> Result<Option<Scenario>, TestCaseError> {
    let f = TempFile::new("s.toml", bytes);
    match Scenario::load(&f.0) {
        Ok(s) => Ok(Some(s)),
        Err(e) => {
            let msg = e.to_string();
            prop_assert!(matches!(e, apf_arm::Error::Input { .. }), "{}", msg);
            prop_assert!(!msg.contains('\n'), "not one line: {}", msg);
            let name = f.0.file_name().unwrap().to_string_lossy().into_owned();
            prop_assert!(msg.contains(&name), "does not name the file: {}", msg);
            Ok(None)
        }
    }
}

/// One edit of a scenario text.
#[derive(Debug, Clone)]
enum Edit {
    /// Replace `len` bytes at fraction `at` of the text with `with`.
    Replace { at: f64, len: usize, with: String },
    /// Duplicate the line at fraction `at`.
    DuplicateLine { at: f64 },
}

/// Tokens that make TOML interesting to a loader.
const TOKENS: [&str; 24] = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "1e-320",
    "99999999999999999999",
    "[",
    "]",
    "{",
    "}",
    "\"",
    "'''",
    "=",
    ",",
    "\n",
    "[[obstacles]]\n",
    "[randomize]\n",
    "#",
    "\u{e9}",
    "true",
    "\"mesh\"",
];

fn edit() -> impl Strategy<Value = Edit> {
    let with = prop_oneof![
        prop::sample::select(TOKENS.to_vec()).prop_map(String::from),
        "[ -~]{0,8}",
        Just(String::new()),
    ];
    prop_oneof![
        4 => (0.0f64..1.0, 0usize..12, with).prop_map(|(at, len, with)| Edit::Replace { at, len, with }),
        1 => (0.0f64..1.0).prop_map(|at| Edit::DuplicateLine { at }),
    ]
}

fn apply(text: &str, edits: &[Edit]) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    for e in edits {
        match e {
            Edit::Replace { at, len, with } => {
                let i = ((b.len() as f64 * at) as usize).min(b.len());
                let j = (i + len).min(b.len());
                b.splice(i..j, with.bytes());
            }
            Edit::DuplicateLine { at } => {
                let i = ((b.len() as f64 * at) as usize).min(b.len());
                let start = b[..i]
                    .iter()
                    .rposition(|&c| c == b'\n')
                    .map_or(0, |k| k + 1);
                let end = b[i..]
                    .iter()
                    .position(|&c| c == b'\n')
                    .map_or(b.len(), |k| i + k + 1);
                let line = b[start..end].to_vec();
                b.splice(end..end, line);
            }
        }
    }
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, max_global_rejects: 100_000, ..ProptestConfig::default() })]

    /// (a) Random bytes never panic the loader.
    #[test]
    fn random_bytes_never_panic_the_loader(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        load_bytes(&bytes)?;
    }

    /// (a) Random printable text shaped a little like TOML never panics the loader.
    #[test]
    fn random_toml_like_text_never_panics_the_loader(text in "([a-z_\\[\\]={}\",. 0-9-]{0,30}\n){0,12}") {
        load_bytes(text.as_bytes())?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 160, max_global_rejects: 100_000, ..ProptestConfig::default() })]

    /// (a) Random edits of the shipped scenarios never panic the loader; what loads is
    /// checked (finite, positive radii).
    #[test]
    fn mutated_shipped_scenarios_never_panic_the_loader(
        pick in any::<prop::sample::Index>(),
        edits in prop::collection::vec(edit(), 1..4),
    ) {
        let texts = shipped();
        let text = &texts[pick.index(texts.len())];
        if let Some(s) = load_bytes(&apply(text, &edits))? {
            prop_assert!(all_finite(s.start.q.as_slice()) && all_finite(s.goal.q.as_slice()));
            for (_, sp) in s.envelope_spheres() {
                prop_assert!(all_finite(sp.center.as_slice()) && sp.radius.is_finite() && sp.radius > 0.0);
            }
        }
    }
}

#[test]
fn unedited_shipped_scenarios_load() {
    // The mutation property above starts from valid files: check that they are.
    for t in shipped() {
        let f = TempFile::new("shipped.toml", t.as_bytes());
        Scenario::load(&f.0).unwrap_or_else(|e| panic!("{e}"));
    }
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Small iteration caps for every planner, so that a property case stays quick.
const CAPS: &str = r#"
[planner.improved-apf]
max_iterations = 300
[planner.cartesian-apf]
max_iterations = 300
[planner.sampling-apf]
max_iterations = 100
[planner.numerical-apf]
max_iterations = 150
[planner.genetic]
population = 12
generations = 6
samples_per_segment = 10
[planner.rrt-connect]
max_iterations = 300
"#;

/// An obstacle in front of the robot, clear of its base column (file units: m).
#[derive(Debug, Clone)]
enum Obs {
    Ball {
        c: [f64; 3],
        r: f64,
    },
    Cuboid {
        c: [f64; 3],
        size: [f64; 3],
        yaw: f64,
    },
}

fn obstacle() -> impl Strategy<Value = Obs> {
    let centre = (0.3f64..0.75, -1.2f64..1.2, 0.05f64..0.8).prop_map(|(d, a, z)| {
        let (s, c) = a.sin_cos();
        [d * c, d * s, z]
    });
    prop_oneof![
        (centre.clone(), 0.02f64..0.12).prop_map(|(c, r)| Obs::Ball { c, r }),
        (centre, prop::array::uniform3(0.02f64..0.25), -3.1f64..3.1)
            .prop_map(|(c, size, yaw)| Obs::Cuboid { c, size, yaw }),
    ]
}

fn joints_within(robot: &RobotModel) -> impl Strategy<Value = [f64; 6]> + use<> {
    let r: Vec<(f64, f64)> = robot.joints.iter().map(|j| (j.lower, j.upper)).collect();
    prop::array::uniform6(0.0f64..1.0)
        .prop_map(move |u| std::array::from_fn(|i| r[i].0 + u[i] * (r[i].1 - r[i].0)))
}

fn scenario_text(obstacles: &[Obs], start: &[f64; 6], goal: &[f64; 6]) -> String {
    let v = |a: &[f64]| {
        let parts: Vec<String> = a.iter().map(|x| format!("{x:?}")).collect();
        format!("[{}]", parts.join(", "))
    };
    let mut s = format!(
        "name = \"random\"\n[start]\njoints = {}\n[goal]\njoints = {}\n",
        v(start),
        v(goal)
    );
    for (i, o) in obstacles.iter().enumerate() {
        s += &format!("[[obstacles]]\nname = \"o{i}\"\n");
        match o {
            Obs::Ball { c, r } => {
                s += &format!("shape = \"ball\"\ncenter = {}\nradius = {r:?}\n", v(c));
            }
            Obs::Cuboid { c, size, yaw } => {
                s += &format!(
                    "shape = \"cuboid\"\ncenter = {}\nsize = {}\nrpy = [0.0, 0.0, {yaw:?}]\n",
                    v(c),
                    v(size)
                );
            }
        }
    }
    s + CAPS
}

fn random_case() -> impl Strategy<Value = (Vec<Obs>, [f64; 6], [f64; 6])> {
    let robot = RobotModel::rocr6().expect("the ROCR6");
    (
        prop::collection::vec(obstacle(), 0..4),
        joints_within(&robot),
        joints_within(&robot),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, max_global_rejects: 10_000, ..ProptestConfig::default() })]

    /// (b) Random valid scenarios: every planner, then kinematic execution and the exact
    /// check of what reached, all finite.
    #[test]
    fn random_valid_scenarios_plan_execute_and_check_finitely(case in random_case()) {
        let (obstacles, start, goal) = case;
        let text = scenario_text(&obstacles, &start, &goal);
        let s = match Scenario::from_str(&text, Path::new("random.toml")) {
            Ok(s) => s,
            // An obstacle may still touch the base: not a case of this property.
            Err(e) => {
                prop_assert!(e.to_string().contains("overlaps the robot base"), "{}\n{}", e, text);
                return Err(TestCaseError::reject("obstacle on the base"));
            }
        };
        let model = PlanningModel::from_scenario(&s);
        for name in planner::AVAILABLE {
            let p = planner::from_scenario(name, &s).expect("the caps are valid parameters");
            let o = p.plan(&Problem { seed: 7, ..Problem::new(&model, s.start.q, s.goal.q) });
            prop_assert!(!o.path.is_empty(), "{}: empty path ({})", name, o.status);
            for q in &o.path {
                prop_assert!(all_finite(q.as_slice()), "{}: {:?}", name, q);
                prop_assert!(s.robot.within_limits(q, 1e-9), "{}: {:?} outside the limits", name, q);
            }
            let m = path_metrics(&model, &o.path);
            prop_assert!(m.joint_increment_rad.is_finite() && m.ee_path_length_m.is_finite(), "{}: {:?}", name, m);
            prop_assert!(!m.min_clearance_m.is_nan(), "{}: {:?}", name, m);
            if let Some(c) = o.stats.worst_condition {
                prop_assert!(!c.is_nan(), "{}", name);
            }
            if o.status != PlanStatus::Reached {
                continue;
            }
            prop_assert_eq!(o.path.last(), Some(&s.goal.q), "{} reached elsewhere", name);
            let judge = Judge::new(&s, Some(Mode::Kinematic)).map_err(|e| TestCaseError::fail(format!("{name}: {e}")))?;
            let checker = judge.checker(&s.obstacles).map_err(|e| TestCaseError::fail(format!("{name}: {e}")))?;
            let x = judge.execute_and_check(&checker, &s.obstacles, &o.path).map_err(|e| TestCaseError::fail(format!("{name}: {e}")))?;
            let (x, v) = (x.execution, x.verdict);
            prop_assert!(!x.states.is_empty());
            for st in &x.states {
                prop_assert!(st.t.is_finite() && all_finite(st.q.as_slice()), "{}: {:?}", name, st);
            }
            prop_assert!(x.duration_s.is_finite() && x.max_tracking_error_rad.is_finite());
            for d in [v.min_clearance_m, v.min_floor_clearance_m, v.min_self_clearance_m] {
                prop_assert!(!d.is_nan(), "{}: {:?}", name, v);
            }
            if let Some(c) = &v.first_contact {
                prop_assert!(c.t.is_finite() && c.depth_m.is_finite(), "{}: {:?}", name, c);
            }
        }
    }
}

// --- (c) numerical faults ---------------------------------------------------------------------

/// The paper's sphere task with improved-APF parameters so large that the step overflows.
fn overflowing() -> String {
    let base = std::fs::read_to_string(format!("{SCENARIOS}/sphere-joints.toml")).unwrap();
    base + "\n[planner.improved-apf]\nmu = 1e308\nf_att_max = 1e308\nstep_base = 1e308\n"
}

#[test]
fn an_overflowing_planner_ends_with_numerical_error_and_a_finite_path() {
    let s = Scenario::from_str(&overflowing(), Path::new("overflow.toml")).unwrap();
    let model = PlanningModel::from_scenario(&s);
    let p = planner::from_scenario("improved-apf", &s).unwrap();
    let o = p.plan(&Problem::new(&model, s.start.q, s.goal.q));
    assert_eq!(o.status, PlanStatus::NumericalError, "{:?}", o.message);
    assert!(o.message.as_deref().unwrap().contains("non-finite"));
    assert!(!o.path.is_empty() && o.path[0] == s.start.q);
    assert!(o.path.iter().all(|q: &Joints| all_finite(q.as_slice())));
    // The same parameters within reason reach the goal: the overflow is what failed.
    let sane = overflowing().replace("mu = 1e308\nf_att_max = 1e308\nstep_base = 1e308\n", "");
    let s = Scenario::from_str(&sane, Path::new("sane.toml")).unwrap();
    let o = planner::from_scenario("improved-apf", &s)
        .unwrap()
        .plan(&Problem::new(
            &PlanningModel::from_scenario(&s),
            s.start.q,
            s.goal.q,
        ));
    assert_eq!(o.status, PlanStatus::Reached);
}

#[test]
fn numerical_error_reaches_the_command_line_and_the_study_records() {
    let dir = std::env::temp_dir().join(format!("apf-arm-props-numerical-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("s.toml"), overflowing()).unwrap();
    let bin = env!("CARGO_BIN_EXE_apf-arm");
    let o = Command::new(bin)
        .args(["plan", "s.toml", "--json"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["status"], "numerical_error");
    for q in v["path"].as_array().unwrap() {
        // JSON has no NaN: a non-finite number would be null here.
        assert!(
            q.as_array()
                .unwrap()
                .iter()
                .all(|x| x.as_f64().is_some_and(f64::is_finite))
        );
    }
    let o = Command::new(bin)
        .args([
            "study",
            "s.toml",
            "--trials",
            "2",
            "--kinematic",
            "--quiet",
            "--out",
            "out",
        ])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let records = std::fs::read_to_string(dir.join("out/trials.jsonl")).unwrap();
    let outcomes: Vec<String> = records
        .lines()
        .map(|l| {
            let r: serde_json::Value = serde_json::from_str(l).unwrap();
            format!(
                "{}/{}",
                r["outcome"].as_str().unwrap(),
                r["status"].as_str().unwrap()
            )
        })
        .collect();
    assert_eq!(outcomes, ["numerical_error/numerical_error"; 2]);
    std::fs::remove_dir_all(&dir).ok();
}
