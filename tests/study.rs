//! Monte-Carlo studies end to end, running the real binary: the same seed gives the same
//! study whatever the thread count, however it is sharded and merged, and however often it
//! is interrupted and resumed; summary.json has the documented keys; study.log follows
//! OMPL's benchmark log grammar.
//!
//! "The same" means: equal apart from exactly the fields documented as varying between runs
//! (`apf_arm::study::summary`): in summary.json `timing`, `host` and `planners[].plan_time_s`;
//! in trials.jsonl and trials.csv `plan_time_s`; in study.log the host, date, CPU block,
//! collection time and the `time` of each run.

use serde_json::Value;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const SCENARIO: &str = "scenarios/conveyor-sphere.toml";
const TRIALS: u64 = 100;
const SEED: &str = "11";
/// Two planners, so that the pairing and the pairwise comparison are exercised too;
/// RRT-Connect draws from its per-(trial, planner) stream.
const PLANNERS: [&str; 2] = ["improved-apf", "rrt-connect"];

mod common;
use common::apf_arm as bin;

/// A fresh scratch directory under the target directory.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("study-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `study SCENARIO` with the common settings, writing into `out`.
fn study_cmd(out: &Path, extra: &[&str]) -> Command {
    let mut c = bin();
    c.args(["study", SCENARIO, "--trials"])
        .arg(TRIALS.to_string())
        .args(["--seed", SEED, "--kinematic", "--quiet", "--planners"])
        .arg(PLANNERS.join(","))
        .arg("--out")
        .arg(out)
        .args(extra);
    c
}

fn ok(mut c: Command) -> Output {
    let o = c.output().expect("run apf-arm");
    assert!(
        o.status.success(),
        "{c:?}: exit {:?}\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The unsharded, uninterrupted reference study on one thread (shared by the tests).
fn reference() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = scratch("reference");
        ok(study_cmd(&d, &["--threads", "1"]));
        d
    })
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.join(file).display()))
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&read(dir, "summary.json")).unwrap()
}

/// Remove `key` from a JSON object, insisting that it is there (so that what is stripped is
/// exactly what is documented, and a renamed field makes the test fail).
fn strip(v: &mut Value, key: &str) {
    let o = v.as_object_mut().expect("an object");
    assert!(o.remove(key).is_some(), "no key {key:?} to strip in {o:?}");
}

/// summary.json without its timing and host fields.
fn summary_sans_timing(dir: &Path) -> Value {
    let mut v = summary(dir);
    strip(&mut v, "timing");
    strip(&mut v, "host");
    for p in v["planners"].as_array_mut().unwrap() {
        strip(p, "plan_time_s");
    }
    v
}

/// trials.jsonl without `plan_time_s`.
fn jsonl_sans_timing(dir: &Path) -> Vec<Value> {
    read(dir, "trials.jsonl")
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).unwrap();
            strip(&mut v, "plan_time_s");
            v
        })
        .collect()
}

/// trials.csv without the `plan_time_s` column.
fn csv_sans_timing(dir: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(dir.join("trials.csv")).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let t = header
        .iter()
        .position(|h| h == "plan_time_s")
        .expect("a plan_time_s column");
    let mut rows = vec![header];
    for rec in r.records() {
        rows.push(rec.unwrap().iter().map(String::from).collect());
    }
    for row in &mut rows {
        row.remove(t);
    }
    rows
}

/// A study.log as read by the grammar of `ompl_benchmark_statistics.py` (see
/// `apf_arm::study::ompl_log`): every line where the grammar puts it, or a panic.
#[derive(Debug, PartialEq)]
struct Log {
    library: String,
    version: String,
    experiment: String,
    experiment_properties: Vec<String>,
    host: String,
    date: String,
    setup: String,
    cpu: String,
    seed: String,
    time_limit: String,
    memory_limit: String,
    run_count: String,
    total_time: String,
    enums: Vec<String>,
    planners: Vec<LogPlanner>,
}

#[derive(Debug, PartialEq)]
struct LogPlanner {
    name: String,
    common: Vec<String>,
    /// (name, type)
    properties: Vec<(String, String)>,
    runs: Vec<Vec<String>>,
}

impl LogPlanner {
    fn column(&self, name: &str) -> usize {
        self.properties
            .iter()
            .position(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("no run property {name:?}"))
    }
}

fn parse_log(text: &str) -> Log {
    let mut lines = text.lines();
    let mut next = || lines.next().expect("log ends early");
    // "<k> <words...>": the count and the words after it must be `what`
    fn count(line: &str, what: &str) -> usize {
        let (n, rest) = line.split_once(' ').unwrap_or_else(|| panic!("{line:?}"));
        assert_eq!(rest, what, "{line:?}");
        n.parse()
            .unwrap_or_else(|_| panic!("{line:?}: not a count"))
    }
    fn value(line: &str, what: &str) -> String {
        line.strip_suffix(what)
            .unwrap_or_else(|| panic!("{line:?}: expected \"... {what}\""))
            .trim()
            .to_string()
    }
    let head: Vec<&str> = next().split(' ').collect();
    assert!(head.len() == 3 && head[1] == "version", "{head:?}");
    let (library, version) = (head[0].to_string(), head[2].to_string());
    let experiment = next()
        .strip_prefix("Experiment ")
        .expect("Experiment line")
        .to_string();
    assert!(!experiment.contains(char::is_whitespace));
    let k = count(next(), "experiment properties");
    let experiment_properties = (0..k).map(|_| next().to_string()).collect();
    let host = next()
        .strip_prefix("Running on ")
        .expect("Running on line")
        .to_string();
    assert!(!host.contains(char::is_whitespace), "{host:?}");
    let date = next()
        .strip_prefix("Starting at ")
        .expect("Starting at line")
        .to_string();
    let mut text_block = || {
        assert_eq!(next(), "<<<|");
        let mut s = String::new();
        loop {
            let l = next();
            if l.starts_with("|>>>") {
                break s;
            }
            s.push_str(l);
            s.push('\n');
        }
    };
    let setup = text_block();
    let cpu = text_block();
    let seed = value(next(), "is the random seed");
    let time_limit = value(next(), "seconds per run");
    let memory_limit = value(next(), "MB per run");
    let run_count = value(next(), "runs per planner");
    let total_time = value(next(), "seconds spent to collect the data");
    let l = next();
    let e = count(
        l,
        if l.ends_with("types") {
            "enum types"
        } else {
            "enum type"
        },
    );
    let enums = (0..e).map(|_| next().to_string()).collect();
    let p = count(next(), "planners");
    let mut planners = Vec::new();
    for _ in 0..p {
        let name = next().to_string();
        let c = count(next(), "common properties");
        let common = (0..c).map(|_| next().to_string()).collect();
        let k = count(next(), "properties for each run");
        let properties: Vec<(String, String)> = (0..k)
            .map(|_| {
                let l = next();
                let (n, ty) = l.rsplit_once(' ').unwrap();
                assert!(
                    ["BOOLEAN", "INTEGER", "REAL", "ENUM"].contains(&ty),
                    "{l:?}"
                );
                (n.to_string(), ty.to_string())
            })
            .collect();
        let r = count(next(), "runs");
        let runs = (0..r)
            .map(|_| {
                let l = next();
                // every value is followed by "; ", so the last piece is empty
                let mut v: Vec<String> = l.split("; ").map(String::from).collect();
                assert_eq!(v.pop().as_deref(), Some(""), "{l:?}");
                assert_eq!(v.len(), k, "{l:?}");
                v
            })
            .collect();
        assert_eq!(next(), ".");
        planners.push(LogPlanner {
            name,
            common,
            properties,
            runs,
        });
    }
    assert_eq!(lines.next(), None, "text after the last planner");
    Log {
        library,
        version,
        experiment,
        experiment_properties,
        host,
        date,
        setup,
        cpu,
        seed,
        time_limit,
        memory_limit,
        run_count,
        total_time,
        enums,
        planners,
    }
}

/// study.log without the host, date, CPU, collection time and run times.
fn log_sans_timing(dir: &Path) -> Log {
    let mut log = parse_log(&read(dir, "study.log"));
    for s in [
        &mut log.host,
        &mut log.date,
        &mut log.cpu,
        &mut log.total_time,
    ] {
        s.clear();
    }
    for p in &mut log.planners {
        let t = p.column("time");
        for run in &mut p.runs {
            assert!(run[t].parse::<f64>().unwrap() >= 0.0);
            run[t].clear();
        }
    }
    log
}

/// Every output of `dir` equals the reference's, apart from the varying fields.
fn assert_same_study(dir: &Path, what: &str) {
    let r = reference();
    assert_eq!(
        summary_sans_timing(dir),
        summary_sans_timing(r),
        "{what}: summary.json"
    );
    assert_eq!(
        jsonl_sans_timing(dir),
        jsonl_sans_timing(r),
        "{what}: trials.jsonl"
    );
    assert_eq!(
        csv_sans_timing(dir),
        csv_sans_timing(r),
        "{what}: trials.csv"
    );
    assert_eq!(
        log_sans_timing(dir),
        log_sans_timing(r),
        "{what}: study.log"
    );
}

#[test]
fn summary_has_the_documented_keys_and_agrees_with_the_trials() {
    let dir = reference();
    let s = summary(dir);
    for k in ["trials", "valid_trials", "invalid_trials", "seed"] {
        assert!(s[k].is_u64(), "{k}: {}", s[k]);
    }
    assert_eq!(s["trials"], TRIALS);
    assert_eq!(s["seed"].to_string(), SEED);
    assert_eq!(
        s["valid_trials"].as_u64().unwrap() + s["invalid_trials"].as_u64().unwrap(),
        TRIALS
    );
    let valid = s["valid_trials"].as_u64().unwrap();
    assert!(valid > 0);
    // identity: the scenario file's SHA-256, the version
    use sha2::Digest;
    let text = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join(SCENARIO)).unwrap();
    let hash: String = sha2::Sha256::digest(&text)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(s["meta"]["scenario_hash"], hash.as_str());
    assert_eq!(s["meta"]["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(s["meta"]["execution"], "kinematic");
    assert!(!s["host"]["hostname"].as_str().unwrap().is_empty());
    assert!(!s["host"]["cpu"].as_str().unwrap().is_empty());
    assert!(s["timing"]["wall_time_s"].as_f64().unwrap() > 0.0);
    assert_eq!(s["timing"]["threads"], 1);
    assert_eq!(s["timing"]["trials_run"], TRIALS);

    let records: Vec<Value> = read(dir, "trials.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len() as u64, TRIALS * PLANNERS.len() as u64);
    let planners = s["planners"].as_array().unwrap();
    assert_eq!(planners.len(), PLANNERS.len());
    let mut successes = Vec::new();
    for (p, name) in planners.iter().zip(PLANNERS) {
        assert_eq!(p["planner"], name);
        let mine: Vec<&Value> = records
            .iter()
            .filter(|r| r["planner"] == name && r["outcome"] != "invalid")
            .collect();
        let n = mine.len() as u64;
        assert_eq!(p["trials"], n);
        assert_eq!(n, valid);
        let k = p["successes"].as_u64().unwrap();
        assert_eq!(
            k,
            mine.iter().filter(|r| r["outcome"] == "success").count() as u64
        );
        let rate = p["success_rate"].as_f64().unwrap();
        assert_eq!(rate, k as f64 / n as f64);
        let ci = p["ci95"].as_array().unwrap();
        assert_eq!(ci.len(), 2);
        let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
        assert!(0.0 <= lo && lo <= rate && rate <= hi && hi <= 1.0, "{ci:?}");
        assert!(lo < hi);
        // the failure taxonomy: every category named by the issue, zeros included, and
        // every non-success counted in exactly one
        let f = p["failures"].as_object().unwrap();
        for c in [
            "local_minimum",
            "iteration_limit",
            "joint_limit",
            "singular",
            "collision",
            "numerical_error",
            "internal_error",
        ] {
            assert!(f[c].is_u64(), "failures.{c}");
        }
        let failed: u64 = f.values().map(|v| v.as_u64().unwrap()).sum();
        assert_eq!(failed + k, n, "{f:?}");
        for (c, v) in f {
            let count = mine.iter().filter(|r| r["outcome"] == c.as_str()).count();
            assert_eq!(v.as_u64().unwrap(), count as u64, "failures.{c}");
        }
        let t = &p["plan_time_s"];
        let q: Vec<f64> = ["p50", "p95", "p99", "max"]
            .iter()
            .map(|k| t[k].as_f64().unwrap_or_else(|| panic!("plan_time_s.{k}")))
            .collect();
        assert!(
            q[0] > 0.0 && q.windows(2).all(|w| w[0] <= w[1]),
            "plan_time_s {q:?}"
        );
        let max = mine
            .iter()
            .map(|r| r["plan_time_s"].as_f64().unwrap())
            .fold(0.0, f64::max);
        assert_eq!(q[3], max);
        successes.push(k);
    }
    let pw = s["pairwise"].as_array().unwrap();
    assert_eq!(pw.len(), 1);
    let pw = &pw[0];
    assert_eq!(pw["a"], PLANNERS[0]);
    assert_eq!(pw["b"], PLANNERS[1]);
    let cell = |k: &str| pw[k].as_u64().unwrap();
    assert_eq!(
        cell("both") + cell("only_a") + cell("only_b") + cell("neither"),
        valid
    );
    assert_eq!(cell("both") + cell("only_a"), successes[0]);
    assert_eq!(cell("both") + cell("only_b"), successes[1]);
    let d = pw["difference"].as_f64().unwrap();
    assert!((d - (successes[0] as f64 - successes[1] as f64) / valid as f64).abs() < 1e-12);
    let p = pw["mcnemar_p"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&p));
}

#[test]
fn study_log_follows_the_ompl_grammar_and_matches_the_trials() {
    let dir = reference();
    let s = summary(dir);
    let log = parse_log(&read(dir, "study.log"));
    assert_eq!(log.library, "apf-arm");
    assert_eq!(log.version, env!("CARGO_PKG_VERSION"));
    assert_eq!(log.seed, SEED);
    assert_eq!(log.run_count, s["valid_trials"].to_string());
    assert!(log.cpu.contains(s["host"]["cpu"].as_str().unwrap()));
    let records: Vec<Value> = read(dir, "trials.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let names: Vec<&str> = log.planners.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, PLANNERS);
    for p in &log.planners {
        // OMPL's script needs `time REAL` and `solved BOOLEAN`
        assert_eq!(p.properties[p.column("time")].1, "REAL");
        assert_eq!(p.properties[p.column("solved")].1, "BOOLEAN");
        let mine: Vec<&Value> = records
            .iter()
            .filter(|r| r["planner"] == p.name.as_str() && r["outcome"] != "invalid")
            .collect();
        assert_eq!(p.runs.len(), mine.len());
        let (trial, success, time) = (p.column("trial"), p.column("success"), p.column("time"));
        for (run, r) in p.runs.iter().zip(&mine) {
            assert_eq!(run[trial], r["trial"].to_string());
            let ok = r["outcome"] == "success";
            assert_eq!(run[success], if ok { "1" } else { "0" });
            assert_eq!(
                run[time].parse::<f64>().unwrap(),
                r["plan_time_s"].as_f64().unwrap()
            );
        }
    }
}

#[test]
fn thread_count_does_not_change_the_study() {
    let d = scratch("threads2");
    ok(study_cmd(&d, &["--threads", "2"]));
    assert_eq!(summary(&d)["timing"]["threads"], 2);
    assert_same_study(&d, "--threads 2 vs --threads 1");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn physics_execution_does_not_depend_on_the_thread_count() {
    let run = |name: &str, threads: &str| {
        let d = scratch(name);
        let mut c = bin();
        c.args([
            "study", SCENARIO, "--trials", "12", "--seed", SEED, "--quiet",
        ])
        .args(["--planners", PLANNERS[0], "--threads", threads, "--out"])
        .arg(&d);
        ok(c);
        d
    };
    let (one, two) = (run("physics1", "1"), run("physics2", "2"));
    assert_eq!(summary(&one)["meta"]["execution"], "physics");
    assert_eq!(summary_sans_timing(&one), summary_sans_timing(&two));
    assert_eq!(jsonl_sans_timing(&one), jsonl_sans_timing(&two));
    // physics tracks with an error, which the records carry
    assert!(jsonl_sans_timing(&one).iter().any(|r| {
        r["max_tracking_error_rad"]
            .as_f64()
            .is_some_and(|e| e > 0.0)
    }));
    for d in [one, two] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn two_shards_merged_equal_the_unsharded_study() {
    let (s1, s2, m) = (scratch("shard1"), scratch("shard2"), scratch("merged"));
    ok(study_cmd(&s1, &["--shard", "1/2", "--threads", "1"]));
    ok(study_cmd(&s2, &["--shard", "2/2", "--threads", "1"]));
    for (d, k, parity) in [(&s1, "1/2", 0), (&s2, "2/2", 1)] {
        let s = summary(d);
        assert_eq!(s["meta"]["shard"], k);
        assert_eq!(s["trials"], TRIALS / 2);
        let trials: Vec<u64> = jsonl_sans_timing(d)
            .iter()
            .map(|r| r["trial"].as_u64().unwrap())
            .collect();
        assert!(!trials.is_empty() && trials.iter().all(|t| t % 2 == parity));
    }
    // an incomplete set of shards is refused
    let err = merge_refused(&[&s2], &m);
    assert!(err.contains("incomplete set of shards"), "{err}");
    assert!(!m.join("summary.json").exists());

    // a shard of another study (another seed) is refused
    let other = scratch("shard-other");
    let mut c = bin();
    c.args([
        "study",
        SCENARIO,
        "--trials",
        "4",
        "--seed",
        "12",
        "--kinematic",
        "--quiet",
    ])
    .arg("--planners")
    .arg(PLANNERS.join(","))
    .args(["--shard", "2/2", "--out"])
    .arg(&other);
    ok(c);
    let err = merge_refused(&[&s1, &other], &m);
    assert!(err.contains("not a shard of the same study"), "{err}");
    assert!(err.contains("shard-other"), "{err}");

    // Given in either order, merged elsewhere: the merge needs neither the scenario file nor
    // the working directory the shards ran in.
    let o = ok({
        let mut c = bin();
        c.current_dir(env!("CARGO_TARGET_TMPDIR"))
            .arg("merge")
            .arg(&s2)
            .arg(&s1)
            .arg("--out")
            .arg(&m);
        c
    });
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("merged 2 shards"), "{table}");
    assert!(
        table.contains("trials/s on 2 thread(s), summed over the 2 shards"),
        "{table}"
    );
    let s = summary(&m);
    assert_eq!(s["meta"]["shard"], Value::Null);
    assert_eq!(s["timing"]["trials_run"], TRIALS);
    assert_eq!(s["timing"]["threads"], 2, "one thread in each shard");
    assert_eq!(s["timing"]["shards_merged"], 2);
    assert_same_study(&m, "2 shards merged vs unsharded");
    assert_eq!(read(&m, "study.json"), read(reference(), "study.json"));
    for d in [s1, s2, m, other] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// `apf-arm merge DIRS --out OUT`, which must fail with exit code 2: its error output.
fn merge_refused(dirs: &[&Path], out: &Path) -> String {
    let o = bin()
        .arg("merge")
        .args(dirs)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Complete record lines of the journal (its header line, `{"journal": ...}`, left out).
fn journal_lines(dir: &Path) -> Vec<String> {
    let mut text = String::new();
    if let Ok(mut f) = std::fs::File::open(dir.join("journal.jsonl")) {
        let _ = f.read_to_string(&mut text);
    }
    let complete = text.rfind('\n').map_or("", |i| &text[..=i]);
    complete
        .lines()
        .filter(|l| !l.starts_with("{\"journal\":"))
        .map(String::from)
        .collect()
}

#[test]
fn an_interrupted_study_resumes_to_the_same_study_without_redoing_trials() {
    let d = scratch("interrupted");
    let (journal, k) = interrupt_study(&d);

    // Resumed from elsewhere: the scenario was given relative to the first working directory.
    let mut c = bin();
    c.current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args(["study", "--resume"])
        .arg(&d)
        .args(["--threads", "2", "--quiet"]);
    let o = ok(c);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!(
            "{k} of {TRIALS} trials already finished, {} to run",
            TRIALS - k
        )),
        "{err}"
    );
    assert_eq!(summary(&d)["timing"]["trials_run"], TRIALS - k);
    assert!(!d.join("journal.jsonl").exists());
    // The finished trials were kept as they were, plan times included (a rerun would have
    // measured new ones).
    let trials = read(&d, "trials.jsonl");
    let kept: std::collections::BTreeSet<&str> = trials.lines().collect();
    for l in &journal {
        assert!(kept.contains(l.as_str()), "trial redone or changed: {l}");
    }
    assert_same_study(&d, "interrupted and resumed vs uninterrupted");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_resume_killed_while_it_rewrites_the_journal_loses_nothing() {
    let d = scratch("killed-resume");
    let (journal, k) = interrupt_study(&d);
    // The resume dies after writing the journal's temporary file, before the rename.
    let o = bin()
        .args(["study", "--resume"])
        .arg(&d)
        .args(["--threads", "1", "--quiet"])
        .env("APF_ARM_FAULT", "abort-before-rename:journal.jsonl")
        .output()
        .unwrap();
    assert!(!o.status.success(), "the fault hook did not fire");
    let temps: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert_eq!(
        temps.len(),
        1,
        "the crash leaves the rewrite's temporary file"
    );
    assert_eq!(journal_lines(&d), journal, "the journal is untouched");
    // Resumed again: the same trials are found finished, and the study completes.
    let mut c = bin();
    c.args(["study", "--resume"])
        .arg(&d)
        .args(["--threads", "2", "--quiet"]);
    let o = ok(c);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("{k} of {TRIALS} trials already finished")),
        "{err}"
    );
    assert_same_study(&d, "interrupted, resume killed, resumed vs uninterrupted");
    let left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp") || n == "journal.jsonl")
        .collect();
    assert!(left.is_empty(), "{left:?}");
    let _ = std::fs::remove_dir_all(&d);
}

/// Start the common study into `d` and interrupt it (SIGINT) once its journal holds a
/// finished trial: the journal's lines and the number of finished trials in it.
fn interrupt_study(d: &Path) -> (Vec<String>, u64) {
    let mut child = study_cmd(d, &["--threads", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Interrupt once the journal holds a finished trial (every planner's record of it).
    let t0 = Instant::now();
    loop {
        if journal_lines(d).len() >= PLANNERS.len() {
            break;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the study ended ({status}) before it could be interrupted");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no trial finished in 2 minutes"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    // SAFETY: sending a signal to our own child process.
    assert_eq!(
        unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) },
        0
    );
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("--resume"), "{err}");
    assert!(!d.join("summary.json").exists() && !d.join("trials.jsonl").exists());
    let journal = journal_lines(d);
    let finished: std::collections::BTreeSet<u64> = journal
        .iter()
        .map(|l| {
            serde_json::from_str::<Value>(l).unwrap()["trial"]
                .as_u64()
                .unwrap()
        })
        .collect();
    let k = finished.len() as u64;
    assert_eq!(journal.len() as u64, k * PLANNERS.len() as u64);
    assert!(
        (1..TRIALS).contains(&k),
        "{k} of {TRIALS} trials in the journal"
    );
    (journal, k)
}

#[test]
fn a_planners_records_do_not_depend_on_the_planners_beside_it() {
    let run = |name: &str, planners: &str| {
        let d = scratch(name);
        let mut c = bin();
        c.args([
            "study",
            SCENARIO,
            "--trials",
            "40",
            "--seed",
            SEED,
            "--kinematic",
            "--quiet",
            "--threads",
            "2",
        ])
        .args(["--planners", planners, "--out"])
        .arg(&d);
        ok(c);
        d
    };
    let alone = run("rrt-alone", "rrt-connect");
    let beside = run("rrt-beside", "genetic,rrt-connect,improved-apf");
    let of = |d: &Path, planner: &str| -> Vec<Value> {
        jsonl_sans_timing(d)
            .into_iter()
            .filter(|r| r["planner"] == planner)
            .collect()
    };
    let a = of(&alone, "rrt-connect");
    assert_eq!(a.len(), 40);
    assert_eq!(a, of(&beside, "rrt-connect"));
    // and the stochastic planners draw from streams of their own: the GA's seeds differ
    // from RRT-Connect's on the same trial
    assert_ne!(
        apf_arm::study::trial::planner_seed(11, 3, "rrt-connect"),
        apf_arm::study::trial::planner_seed(11, 3, "genetic")
    );
    for d in [alone, beside] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_plan_time_limit_ends_slow_plans_as_timeouts_and_the_study_finishes() {
    let d = scratch("time-limit");
    let mut c = bin();
    c.args([
        "study",
        "scenarios/conveyor-beam.toml",
        "--trials",
        "6",
        "--seed",
        "1",
        "--kinematic",
        "--quiet",
        "--planners",
        "genetic,rrt-connect",
        "--plan-time-limit",
        "0.0001",
        "--out",
    ])
    .arg(&d);
    ok(c);
    let s = summary(&d);
    for p in s["planners"].as_array().unwrap() {
        let timeouts = p["failures"]["timeout"].as_u64().unwrap();
        assert!(timeouts > 0, "{}: no timeout", p["planner"]);
    }
    let settings: Value = serde_json::from_str(&read(&d, "study.json")).unwrap();
    assert_eq!(settings["plan_time_limit_s"], 0.0001);
    assert!(jsonl_sans_timing(&d).iter().any(|r| {
        r["outcome"] == "timeout"
            && r["message"]
                .as_str()
                .unwrap()
                .contains("time budget of 0.0001 s")
    }));
    // a resume keeps the limit of the study (it may not be given again)
    let o = bin()
        .args(["study", "--resume"])
        .arg(&d)
        .args(["--plan-time-limit", "1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    // and a limit must be a positive number of seconds
    let o = bin()
        .args(["study", SCENARIO, "--trials", "1", "--plan-time-limit", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--plan-time-limit 0"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_trial_replayed_from_its_record_reproduces_it_exactly() {
    let d = scratch("replay");
    let mut c = bin();
    c.args([
        "study",
        "scenarios/conveyor-beam.toml",
        "--trials",
        "24",
        "--seed",
        "1",
        "--quiet",
        "--planners",
        "apf-paper,improved-apf",
        "--out",
    ])
    .arg(&d);
    ok(c);
    let records = jsonl_sans_timing(&d);
    // every record carries what rebuilds its trial
    for r in &records {
        let obstacles = r["obstacles"].as_array().unwrap();
        assert_eq!(obstacles.len(), 1, "{r}");
        assert_eq!(obstacles[0]["name"], "beam");
        assert!(obstacles[0]["jitter_offset_m"].as_array().unwrap().len() == 3);
        assert!(
            r["pick_yaw_rad"].is_f64() && r["planner_seed"].is_u64(),
            "{r}"
        );
    }
    let collided: Vec<&Value> = records
        .iter()
        .filter(|r| r["outcome"] == "collision")
        .collect();
    let clear: Vec<&Value> = records
        .iter()
        .filter(|r| r["outcome"] == "success")
        .collect();
    assert!(!collided.is_empty() && !clear.is_empty());
    for r in collided.iter().take(2).chain(clear.iter().take(2)) {
        let trial = r["trial"].as_u64().unwrap().to_string();
        let planner = r["planner"].as_str().unwrap();
        let mut c = bin();
        c.args(["plan", "--from-study"]).arg(&d).args([
            "--trial",
            &trial,
            "--planner",
            planner,
            "--json",
        ]);
        let o = ok(c);
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(
            v["identical"], true,
            "trial {trial} {planner}: {}",
            v["differences"]
        );
        assert_eq!(v["record"]["outcome"], r["outcome"]);
        assert_eq!(v["record"]["first_contact_t"], r["first_contact_t"]);
        assert_eq!(v["record"]["min_clearance_m"], r["min_clearance_m"]);
    }
    // a record that was tampered with is reported, with exit 1
    let text = read(&d, "trials.jsonl");
    let first: Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    let mut changed = first.clone();
    changed["obstacles"][0]["jitter_offset_m"][0] = serde_json::json!(0.2);
    let text = text.replacen(text.lines().next().unwrap(), &changed.to_string(), 1);
    std::fs::write(d.join("trials.jsonl"), text).unwrap();
    let o = bin()
        .args(["plan", "--from-study"])
        .arg(&d)
        .args([
            "--trial",
            "0",
            "--planner",
            first["planner"].as_str().unwrap(),
        ])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(out.contains("DIFFERS from the record"), "{out}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_checkers_rules_are_stated_and_set() {
    // plan --json states the tolerance and the self pairs checked
    let o = ok({
        let mut c = bin();
        c.args([
            "plan",
            "scenarios/sphere.toml",
            "--execute",
            "--kinematic",
            "--json",
        ]);
        c
    });
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["checker"]["contact_tolerance_m"], 1e-5);
    let pairs = v["checker"]["self_pairs"].as_array().unwrap();
    assert!(!pairs.is_empty());
    assert!(pairs.iter().all(|p| p.as_array().unwrap().len() == 2));
    // the same list in a study's study.json
    let d = scratch("rules");
    ok(study_cmd(&d, &[]));
    let s: Value = serde_json::from_str(&read(&d, "study.json")).unwrap();
    assert_eq!(s["checker"]["contact_tolerance_m"], 1e-5);
    assert!(!s["checker"]["self_pairs"].as_array().unwrap().is_empty());
    // [execution] contact_tolerance sets it, and is checked
    let file = d.join("s.toml");
    let base = std::fs::read_to_string("scenarios/sphere.toml").unwrap();
    let with = |t: &str| {
        let text = if base.contains("[execution]") {
            base.replace(
                "[execution]",
                &format!("[execution]\ncontact_tolerance = {t}"),
            )
        } else {
            format!("{base}\n[execution]\ncontact_tolerance = {t}\n")
        };
        std::fs::write(&file, text).unwrap();
        bin()
            .args(["plan"])
            .arg(&file)
            .args(["--execute", "--kinematic", "--json"])
            .output()
            .unwrap()
    };
    let o = with("1e-4");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["checker"]["contact_tolerance_m"], 1e-4);
    for bad in ["0.01", "-1"] {
        let o = with(bad);
        assert_eq!(o.status.code(), Some(2));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("execution.contact_tolerance"), "{err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// A small finished study into a fresh `name`: 6 trials (or a shard of them), seed 5,
/// improved APF alone, kinematic; `extra` flags appended.
fn small_study(name: &str, extra: &[&str]) -> PathBuf {
    let d = scratch(name);
    small_study_into(&d, extra);
    d
}

fn small_study_into(d: &Path, extra: &[&str]) -> Output {
    ok(small_study_cmd(d, extra))
}

fn small_study_cmd(d: &Path, extra: &[&str]) -> Command {
    let mut c = bin();
    c.args(["study", SCENARIO, "--trials", "6", "--seed", "5"])
        .args([
            "--kinematic",
            "--quiet",
            "--planners",
            "improved-apf",
            "--out",
        ])
        .arg(d)
        .args(extra);
    c
}

/// Run `c`, which must fail with exit code 2: its error output.
fn refused(mut c: Command) -> String {
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{c:?}: {err}");
    err
}

#[test]
fn a_resume_checks_study_json_as_the_command_line_does() {
    let d = small_study("resume-settings", &[]);
    let original = read(&d, "study.json");
    let resume_with = |key: &str, value: Value| {
        let mut s: Value = serde_json::from_str(&original).unwrap();
        s[key] = value;
        std::fs::write(d.join("study.json"), s.to_string()).unwrap();
        let mut c = bin();
        c.args(["study", "--resume"]).arg(&d).arg("--quiet");
        refused(c)
    };
    let file = d.join("study.json").display().to_string();
    for (key, value, want) in [
        (
            "trials",
            serde_json::json!(1_000_000_000_000u64),
            "trials: 1000000000000: expected 1 to 100000000",
        ),
        ("trials", serde_json::json!(0), "trials: 0: expected 1 to"),
        (
            "shard",
            serde_json::json!([5, 2]),
            "shard: [5, 2]: expected [K, N] with 1 <= K <= N",
        ),
        (
            "planners",
            serde_json::json!([]),
            "planners: no planner: at least one is needed",
        ),
    ] {
        let err = resume_with(key, value);
        assert!(
            err.starts_with(&format!("error: {file}: {want}")),
            "{key}: {err}"
        );
    }
    // fewer trials than the records hold: the records are not this study's
    let err = resume_with("trials", serde_json::json!(2));
    assert!(
        err.contains(
            "trials.jsonl: line 3: not a record of this study: trial 2 is not one of the 2 it runs"
        ),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_new_study_never_mixes_with_what_its_directory_held() {
    // an unfinished study is refused, its journal kept
    let d = scratch("out-unfinished");
    std::fs::write(d.join("study.json"), "{}").unwrap();
    std::fs::write(d.join("journal.jsonl"), "284 trials\n").unwrap();
    let err = refused(small_study_cmd(&d, &[]));
    assert!(
        err.contains("journal.jsonl: the directory holds an unfinished study: continue it with `apf-arm study --resume"),
        "{err}"
    );
    assert_eq!(read(&d, "journal.jsonl"), "284 trials\n");

    // a directory with files that are not a study's is refused, untouched
    let n = scratch("out-not-a-study");
    std::fs::write(n.join("notes.txt"), "mine").unwrap();
    std::fs::write(n.join("summary.json"), "mine too").unwrap();
    let err = refused(small_study_cmd(&n, &[]));
    assert!(
        err.contains("holds files that are not a study's (notes.txt)"),
        "{err}"
    );
    assert_eq!(read(&n, "summary.json"), "mine too");

    // over a finished study, a new one killed at its start leaves nothing of the old one
    let f = small_study("out-finished", &[]);
    let mut c = bin();
    c.args([
        "study",
        SCENARIO,
        "--trials",
        "3",
        "--seed",
        "9",
        "--kinematic",
        "--quiet",
    ])
    .arg("--out")
    .arg(&f)
    .env("APF_ARM_FAULT", "abort-before-rename:journal.jsonl");
    let o = c.output().unwrap();
    assert!(!o.status.success(), "the fault hook did not fire");
    let mut left: Vec<String> = std::fs::read_dir(&f)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.ends_with(".tmp"))
        .collect();
    left.sort();
    assert_eq!(left, ["study.json"], "only the new study's settings");
    let s: Value = serde_json::from_str(&read(&f, "study.json")).unwrap();
    assert_eq!(s["seed"], 9);
    // and what it left is replaced by the next new study
    small_study_into(&f, &[]);
    assert_eq!(summary(&f)["seed"], 5);
    assert!(!f.join("journal.jsonl").exists());
    for d in [d, n, f] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A copy of the shard directory `from` (what a merge reads) as `name`, with its
/// trials.jsonl replaced by `trials`.
fn shard_copy(from: &Path, name: &str, trials: &str) -> PathBuf {
    let d = scratch(name);
    for f in ["study.json", "summary.json"] {
        std::fs::copy(from.join(f), d.join(f)).unwrap();
    }
    std::fs::write(d.join("trials.jsonl"), trials).unwrap();
    d
}

#[test]
fn a_merge_names_the_shard_whose_records_are_wrong_and_never_writes_over_a_shard() {
    let s1 = small_study("merge-s1", &["--shard", "1/3"]);
    let s2 = small_study("merge-s2", &["--shard", "2/3"]);
    let s3 = small_study("merge-s3", &["--shard", "3/3"]);
    let s2of2 = small_study("merge-s2of2", &["--shard", "2/2"]);
    let merge = |dirs: &[&Path], out: &Path| {
        let mut c = bin();
        c.arg("merge").args(dirs).arg("--out").arg(out);
        c
    };
    // the output is one of the shards
    let before = read(&s1, "summary.json");
    let err = refused(merge(
        &[&s1, &s2, &s3],
        &s1.join("..").join("study-merge-s1"),
    ));
    assert!(err.contains("is the shard directory"), "{err}");
    assert_eq!(read(&s1, "summary.json"), before, "shard 1 untouched");
    // shards of different shard counts
    let m = scratch("merge-out");
    let err = refused(merge(&[&s1, &s2, &s2of2], &m));
    assert!(
        err.contains("study-merge-s2of2: shard 2/2, where ")
            && err.contains("is shard 1/3: the shards have different shard counts"),
        "{err}"
    );
    // a shard's records cut short, missing or one too many: that shard's file is named
    let t2 = read(&s2, "trials.jsonl");
    let second = t2.find('\n').unwrap() + 1;
    let cut = shard_copy(&s2, "merge-cut", &t2[..second + 50]);
    let err = refused(merge(&[&s1, &cut, &s3], &m));
    assert!(
        err.contains(&format!(
            "{}: line 2: not a trial record (the line is cut short: the file is incomplete)",
            cut.join("trials.jsonl").display()
        )),
        "{err}"
    );
    let empty = shard_copy(&s2, "merge-empty", "");
    let err = refused(merge(&[&s1, &empty, &s3], &m));
    assert!(
        err.contains(&format!(
            "{}: 0 records, where shard 2/3 has 2 trials of 1 planner(s): 2 records",
            empty.join("trials.jsonl").display()
        )),
        "{err}"
    );
    let extra = shard_copy(&s2, "merge-extra", &format!("{t2}{}", &t2[..second]));
    let err = refused(merge(&[&s1, &extra, &s3], &m));
    assert!(
        err.contains(
            "merge-extra/trials.jsonl: line 3: a second record of trial 1 and improved-apf"
        ),
        "{err}"
    );
    let t1 = read(&s1, "trials.jsonl");
    let foreign = shard_copy(&s2, "merge-foreign", &format!("{t2}{t1}"));
    let err = refused(merge(&[&s1, &foreign, &s3], &m));
    assert!(
        err.contains("merge-foreign/trials.jsonl: line 3: trial 0 is not one of shard 2/3's"),
        "{err}"
    );
    assert!(!m.join("summary.json").exists());
    // never into an unfinished study, nor over files not a study's
    let busy = scratch("merge-busy");
    std::fs::write(busy.join("journal.jsonl"), "").unwrap();
    let err = refused(merge(&[&s1, &s2, &s3], &busy));
    assert!(err.contains("holds an unfinished study"), "{err}");
    std::fs::remove_file(busy.join("journal.jsonl")).unwrap();
    std::fs::write(busy.join("k.txt"), "mine").unwrap();
    let err = refused(merge(&[&s1, &s2, &s3], &busy));
    assert!(err.contains("k.txt"), "{err}");
    assert!(!busy.join("summary.json").exists());
    // the whole set merges (and merges again over its own output)
    ok(merge(&[&s1, &s2, &s3], &m));
    ok(merge(&[&s1, &s2, &s3], &m));
    assert_eq!(summary(&m)["trials"], 6);
    let _ = std::fs::remove_dir_all(busy);
    for d in [s1, s2, s3, s2of2, m, cut, empty, extra, foreign] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A study whose every sampled task is invalid (a conveyor out of the arm's reach) measured
/// nothing: it writes its outputs, then ends with exit 1 and says why.
#[test]
fn a_study_without_a_valid_trial_fails() {
    let dir = scratch("no-valid");
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/conveyor-sphere.toml"),
    )
    .unwrap()
    .replace(
        "conveyor = { from = [590, -300, 112], to = [590, 50, 112]",
        "conveyor = { from = [5900, -300, 112], to = [5900, 50, 112]",
    );
    assert!(text.contains("5900"), "the conveyor line changed");
    let s = dir.join("far.toml");
    std::fs::write(&s, text).unwrap();
    let o = bin()
        .args(["study"])
        .arg(&s)
        .args(["--trials", "4", "--kinematic", "--quiet", "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("error: no valid trial: all 4 sampled tasks were invalid"),
        "{err}"
    );
    assert!(dir.join("out/summary.json").is_file());
}
