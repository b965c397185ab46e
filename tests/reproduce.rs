//! `apf-arm reproduce`: the paper's experiments end to end, as a user runs them.
//!
//! No assertion here is on time (the machine is shared): the counts that the times stand
//! for are checked instead, exactly.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::run;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("apf-arm-reproduce-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Width and height of a PNG file, decoding it whole (so a truncated file fails).
fn png_size(path: &Path) -> (u32, u32) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let decoder = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = decoder.read_info().expect("PNG header");
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut buf).expect("PNG data");
    // not blank: a drawn figure has many colours
    let distinct: std::collections::HashSet<&[u8]> = buf.chunks(3).collect();
    assert!(distinct.len() > 20, "{} looks blank", path.display());
    (info.width, info.height)
}

fn planner<'a>(e: &'a Value, name: &str) -> &'a Value {
    e["planners"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["planner"] == name)
        .unwrap_or_else(|| panic!("no {name}"))
}

#[test]
fn reproduce_all_writes_the_report_the_tables_and_the_figures() {
    let out = temp_dir("all");
    let o = run(&[
        "reproduce",
        "all",
        "--out",
        out.to_str().unwrap(),
        "--repeat",
        "2",
        "--quiet",
        "--mcap",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{}\n{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    // the terminal tables name the paper's tables and carry its numbers
    for needle in [
        "Table 3", "Table 4", "Table 6", "Table 7", "2.9510", "4.1690", "260.3108",
    ] {
        assert!(stdout.contains(needle), "stdout lacks {needle}");
    }
    let results: Value =
        serde_json::from_slice(&std::fs::read(out.join("results.json")).unwrap()).unwrap();
    let exps = results["experiments"].as_array().unwrap();
    assert_eq!(exps.len(), 2);
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for e in exps {
        let name = e["name"].as_str().unwrap();
        let improved = planner(e, "improved-apf");
        assert_eq!(improved["status"], "reached", "{name}");
        // one field evaluation per cycle; 3^6 and 2n for the baselines: the counts that the
        // paper's time ratios stand for
        let it = |p: &Value| p["iterations"].as_u64().unwrap();
        let ev = |p: &Value| p["field_evaluations"].as_u64().unwrap();
        assert_eq!(ev(improved), it(improved), "{name}");
        let sampling = planner(e, "sampling-apf");
        assert_eq!(ev(sampling), 729 * it(sampling), "{name}");
        let numerical = planner(e, "numerical-apf");
        assert_eq!(ev(numerical), 12 * it(numerical), "{name}");
        let ratio = e["ratios"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["planner"] == "sampling-apf")
            .unwrap();
        let expect = 729.0 * it(sampling) as f64 / it(improved) as f64;
        assert!((ratio["evaluation_ratio"].as_f64().unwrap() - expect).abs() < 1e-9);
        assert!((ratio["paper_time_ratio"].as_f64().unwrap() - 731.6).abs() < 1.0);
        // the improved APF was executed in physics and checked
        assert_eq!(improved["executed"]["mode"], "physics", "{name}");
        assert_eq!(improved["executed"]["collision"], false, "{name}");
        // the report holds our joint increment as printed in its table
        let inc = improved["joint_increment_rad"].as_f64().unwrap();
        assert!(
            report.contains(&format!("| {inc:.4} |")),
            "{name}: {inc:.4}"
        );
        // the JSON shape users script against
        for p in e["planners"].as_array().unwrap() {
            for key in [
                "planner",
                "status",
                "iterations",
                "field_evaluations",
                "plan_time_s",
                "joint_increment_rad",
                "ee_path_length_m",
                "min_clearance_m",
                "paper",
            ] {
                assert!(p.get(key).is_some(), "{name}: {key} missing in {p}");
            }
            assert!(p["plan_time_s"].as_f64().unwrap() > 0.0);
        }
        assert!(improved["paper"]["joint_increment_rad"].as_f64().is_some());
        assert!(planner(e, "rrt-connect")["paper"].is_null());
        for f in [
            format!("paths-{name}.png"),
            format!("field-{name}.png"),
            format!("joints-{name}.png"),
        ] {
            let (w, h) = png_size(&out.join(&f));
            assert!(w >= 800 && h >= 500, "{f}: {w}x{h}");
            assert!(report.contains(&format!("]({f})")), "report lacks {f}");
        }
        for p in e["planners"].as_array().unwrap() {
            let f = out
                .join("mcap")
                .join(format!("{name}-{}.mcap", p["planner"].as_str().unwrap()));
            let bytes = std::fs::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            assert!(bytes.starts_with(b"\x89MCAP0\r\n"), "{}", f.display());
        }
    }
    for f in ["times.png", "ratios.png", "metrics.png"] {
        png_size(&out.join(f));
        assert!(report.contains(&format!("]({f})")), "report lacks {f}");
    }
    // no temp files left behind
    let leftovers: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn reproduce_json_is_deterministic_but_for_the_times() {
    let args = [
        "reproduce",
        "sphere",
        "--json",
        "--repeat",
        "1",
        "--no-execute",
        "--quiet",
        "--planners",
        "improved-apf,genetic,rrt-connect",
        "--seed",
        "7",
    ];
    let strip = |o: Output| -> Value {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut v: Value = serde_json::from_slice(&o.stdout).unwrap();
        for e in v["experiments"].as_array_mut().unwrap() {
            for p in e["planners"].as_array_mut().unwrap() {
                p.as_object_mut().unwrap().remove("plan_time_s");
                p.as_object_mut().unwrap().remove("plan_time");
            }
            for r in e["ratios"].as_array_mut().unwrap() {
                r.as_object_mut().unwrap().remove("time_ratio");
            }
        }
        v
    };
    let a = strip(run(&args));
    let b = strip(run(&args));
    assert_eq!(a, b);
    assert_eq!(a["seed"], 7);
    assert!(
        a["experiments"][0]["planners"][0]["executed"].is_null(),
        "--no-execute"
    );
}

#[test]
fn reproduce_refuses_bad_flags_with_exit_2() {
    let o = run(&["reproduce", "sphere", "--scenarios", "/nonexistent/dir"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--scenarios") && err.contains("/nonexistent/dir"),
        "{err}"
    );
    let o = run(&["reproduce", "sphere", "--mcap"]);
    assert_eq!(o.status.code(), Some(2), "--mcap needs --out");
    let o = run(&["reproduce", "cube"]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["reproduce", "sphere", "--planners", "improved-apf,nope"]);
    assert_eq!(o.status.code(), Some(2));
}
