//! The command line as a user runs it: JSON shapes, exit codes, error lines.

use serde_json::Value;

mod common;
use common::run;

fn json(args: &[&str]) -> Value {
    let o = run(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

#[test]
fn robot_fk_json_lists_links_in_chain_order_and_the_tool() {
    let v = json(&[
        "robot",
        "fk",
        "--joints",
        "-0.013,-0.656,-1.432,0.517,-1.571,1.558",
        "--json",
    ]);
    assert_eq!(v["joints"].as_array().unwrap().len(), 6);
    let links = v["links"].as_array().unwrap();
    let names: Vec<&str> = links.iter().map(|l| l["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "base_link",
            "link1",
            "link2",
            "link3",
            "link4",
            "link5",
            "link6",
            "tool0"
        ]
    );
    for l in links {
        assert_eq!(l["position"].as_array().unwrap().len(), 3);
        let q: Vec<f64> = l["quaternion"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!((q.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-9);
    }
    assert_eq!(v["tool"]["name"], "tool0");
    // The IK solution of sphere.toml's start: the tool sits at the paper's start position.
    let p: Vec<f64> = v["tool"]["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        (p[0] - 0.590).abs() < 2e-3 && (p[1] + 0.131).abs() < 2e-3 && (p[2] - 0.112).abs() < 2e-3,
        "{p:?}"
    );
}

#[test]
fn robot_ik_json_round_trips_through_fk() {
    let v = json(&[
        "robot",
        "ik",
        "--position",
        "0.59,-0.131,0.112",
        "--down",
        "--yaw",
        "3.141592653589793",
        "--json",
    ]);
    let sols = v["solutions"].as_array().unwrap();
    assert!(!sols.is_empty() && sols.len() <= 8);
    assert!(v["reason"].is_null());
    let picked: Vec<String> = v["picked"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap().to_string())
        .collect();
    let fk = json(&["robot", "fk", "--joints", &picked.join(","), "--json"]);
    let p: Vec<f64> = fk["tool"]["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        (p[0] - 0.59).abs() < 1e-9 && (p[1] + 0.131).abs() < 1e-9 && (p[2] - 0.112).abs() < 1e-9
    );
}

#[test]
fn robot_ik_unreachable_gives_a_reason_and_exit_1() {
    let o = run(&["robot", "ik", "--position", "3,0,0", "--down", "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["solutions"].as_array().unwrap().is_empty());
    assert!(v["picked"].is_null());
    assert!(v["reason"].as_str().unwrap().contains("out of reach"));
}

#[test]
fn inspect_resolves_the_sphere_scenario() {
    let v = json(&["inspect", "scenarios/sphere.toml", "--json"]);
    assert_eq!(v["name"], "sphere");
    assert_eq!(v["start"]["source"], "ik");
    let p: Vec<f64> = v["start"]["tool_position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!((p[0] - 0.590).abs() < 1e-9 && (p[2] - 0.112).abs() < 1e-9);
    let obs = &v["obstacles"][0];
    assert_eq!(obs["shape"], "ball");
    assert!((obs["geometry"]["radius"].as_f64().unwrap() - 0.075).abs() < 1e-12);
    assert_eq!(obs["envelope"].as_array().unwrap().len(), 1);
    assert_eq!(v["units_in_file"], "mm");
    let text = run(&["inspect", "scenarios/sphere.toml"]);
    assert!(
        String::from_utf8_lossy(&text.stdout).contains("(the file is in mm)"),
        "{}",
        String::from_utf8_lossy(&text.stdout)
    );
    let beam = json(&["inspect", "scenarios/beam.toml", "--json"]);
    assert_eq!(
        beam["obstacles"][0]["envelope"].as_array().unwrap().len(),
        5
    );
}

#[test]
fn plan_reaches_on_sphere_and_beam() {
    for s in ["scenarios/sphere.toml", "scenarios/beam.toml"] {
        let v = json(&["plan", s, "--json", "--repeat", "3"]);
        assert_eq!(v["status"], "reached", "{s}");
        assert_eq!(v["planner"], "improved-apf");
        assert_eq!(v["iterations"], v["field_evaluations"]);
        for k in [
            "plan_time_s",
            "plan_time_p95_s",
            "joint_increment_rad",
            "ee_path_length_m",
            "min_clearance_m",
        ] {
            assert!(v[k].as_f64().unwrap() > 0.0, "{s}: {k}");
        }
        assert!(v["path"].as_array().unwrap().len() >= 2);
        assert!(v.get("diagnostics").is_none());
    }
    let v = json(&["plan", "scenarios/sphere.toml", "--json", "--diagnostics"]);
    assert_eq!(
        v["diagnostics"].as_array().unwrap().len() as u64,
        v["iterations"].as_u64().unwrap()
    );
}

/// A cylinder obstacle (a 150 mm post where the paper's ball stands, in a scenario written in
/// millimetres) from the file to the executed, exactly checked and recorded run.
#[test]
fn a_cylinder_obstacle_is_planned_around_executed_checked_and_recorded() {
    let sphere = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/sphere.toml"
    ))
    .unwrap();
    let ball = "name = \"sphere\"\nshape = \"ball\"\ncenter = [250, -300, 112]\nradius = 75";
    assert!(sphere.contains(ball));
    let post = "name = \"post\"\nshape = \"cylinder\"\ncenter = [250, -300, 112]\nradius = 60\nlength = 150";
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("post.toml");
    std::fs::write(&file, sphere.replace(ball, post)).unwrap();
    let file = file.to_str().unwrap();
    let v = json(&["inspect", file, "--json"]);
    let obs = &v["obstacles"][0];
    assert_eq!(obs["shape"], "cylinder");
    assert!((obs["geometry"]["radius"].as_f64().unwrap() - 0.06).abs() < 1e-12);
    assert!((obs["geometry"]["length"].as_f64().unwrap() - 0.15).abs() < 1e-12);
    // two slabs of 75 mm along the axis
    assert_eq!(obs["envelope"].as_array().unwrap().len(), 2);
    let mcap = dir.path().join("post.mcap");
    let v = json(&[
        "plan",
        file,
        "--json",
        "--execute",
        "--mcap",
        mcap.to_str().unwrap(),
    ]);
    assert_eq!(v["status"], "reached");
    let e = &v["executed"];
    assert_eq!(e["mode"], "physics");
    assert_eq!(e["collision"], false);
    assert_eq!(e["min_clearance_at"]["obstacle"], "post");
    let clearance = e["min_clearance_m"].as_f64().unwrap();
    assert!(clearance > 0.0 && clearance < 0.1, "{clearance}");
    assert!(std::fs::metadata(&mcap).unwrap().len() > 0);
}

#[test]
fn bad_input_is_one_line_with_exit_2() {
    let o = run(&["robot", "fk", "--joints", "1,2,3"]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--joints: expected 6"), "{e}");
    assert_eq!(e.trim().lines().count(), 1);
    let o = run(&["inspect", "scenarios/missing.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("scenarios/missing.toml"));
    let o = run(&["robot", "fk", "--joints", "a,b,c,d,e,f"]);
    assert_eq!(o.status.code(), Some(2));
}
