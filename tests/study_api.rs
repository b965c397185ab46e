//! A study through the library (no command line): the observer sees every trial with the
//! runs kept for logs, the MCAP logs are those very runs, and a cancelled study says so.

use apf_arm::study::runner::{
    CancelToken, Observer, RunOptions, Start, StudyOutput, StudySettings, run,
};
use apf_arm::study::trial::{McapMode, Outcome, TrialRun};
use std::path::{Path, PathBuf};

fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml"))
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("study-api-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Checks every finished trial and counts what the study should have logged.
#[derive(Default)]
struct Check {
    start: Option<Start>,
    trials: usize,
    kept: Vec<String>,
    failures: usize,
}

impl Observer for Check {
    fn started(&mut self, s: &Start) {
        self.start = Some(*s);
    }

    fn trial_finished(&mut self, t: &TrialRun) {
        self.trials += 1;
        assert_eq!(t.runs.len(), t.records.len());
        for (r, kept) in t.records.iter().zip(&t.runs) {
            let failed = r.outcome != Outcome::Success && r.outcome != Outcome::Invalid;
            self.failures += failed as usize;
            assert_eq!(kept.is_some(), failed, "trial {}: {:?}", r.trial, r.outcome);
            let Some(run) = kept else { continue };
            // The run kept is the one the record describes.
            assert_eq!(run.planner, r.planner);
            assert_eq!(run.plan.status.as_str(), r.status);
            assert_eq!(Some(run.plan.stats.iterations as u64), r.iterations);
            assert!(run.plan.diagnostics.is_some(), "planned with diagnostics");
            if let Some(x) = run.executed() {
                assert_eq!(Some(x.verdict.collision), r.collision);
                assert_eq!(Some(x.execution.duration_s), r.exec_duration_s);
            }
            self.kept
                .push(format!("trial-{}-{}.mcap", r.trial, r.planner));
        }
    }

    fn warning(&mut self, message: &str) {
        panic!("unexpected warning: {message}");
    }
}

#[test]
fn mcap_logs_hold_the_runs_the_records_describe() {
    let out = scratch("mcap");
    let settings = StudySettings::new(
        scenario("conveyor-beam"),
        24,
        3,
        vec!["improved-apf".into()],
        true,
        None,
        McapMode::Failures,
    )
    .unwrap();
    let mut check = Check::default();
    let options = RunOptions {
        threads: 2,
        out: Some(out.clone()),
        ..Default::default()
    };
    let StudyOutput::Finished { records, .. } = run(&settings, &options, &mut check).unwrap()
    else {
        panic!("the study was not cancelled")
    };
    assert_eq!(
        check.start,
        Some(Start {
            total: 24,
            finished_before: 0,
            to_run: 24
        })
    );
    assert_eq!((check.trials, records.len()), (24, 24));
    assert!(check.failures > 0, "conveyor-beam has failures to log");
    let mut kept = check.kept;
    kept.sort();
    let mut files: Vec<String> = std::fs::read_dir(out.join("mcap"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(files, kept, "one log per failed run, nothing else");
    for f in &files {
        let bytes = std::fs::read(out.join("mcap").join(f)).unwrap();
        assert!(
            bytes.starts_with(b"\x89MCAP0\r\n"),
            "{f} is not an MCAP file"
        );
    }
    assert!(out.join("summary.json").is_file() && !out.join("journal.jsonl").exists());
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn a_cancelled_study_runs_no_trial_and_keeps_its_journal() {
    let out = scratch("cancel");
    let settings = StudySettings::new(
        scenario("conveyor-sphere"),
        10,
        1,
        vec!["improved-apf".into()],
        true,
        None,
        McapMode::None,
    )
    .unwrap();
    let cancel = CancelToken::new();
    cancel.cancel();
    let options = RunOptions {
        threads: 1,
        out: Some(out.clone()),
        cancel,
        ..Default::default()
    };
    match run(&settings, &options, &mut ()).unwrap() {
        StudyOutput::Interrupted { finished, total } => assert_eq!((finished, total), (0, 10)),
        StudyOutput::Finished { .. } => panic!("a cancelled study finished"),
    }
    assert!(out.join("journal.jsonl").is_file() && !out.join("summary.json").exists());
    // and it resumes to the whole study
    let options = RunOptions {
        threads: 1,
        out: Some(out.clone()),
        resume: true,
        ..Default::default()
    };
    let StudyOutput::Finished { records, .. } = run(&settings, &options, &mut ()).unwrap() else {
        panic!("not cancelled")
    };
    assert_eq!(records.len(), 10);
    std::fs::remove_dir_all(&out).ok();
}

/// A kinematic trial run with no log to write records only the first and last states of
/// its executions; the same trial kept for a log holds them all, and its records are the
/// same apart from the plan time.
#[test]
fn a_kinematic_run_kept_for_a_log_holds_every_state() {
    let settings = StudySettings::new(
        scenario("conveyor-sphere"),
        1,
        5,
        vec!["improved-apf".into(), "rrt-connect".into()],
        true,
        None,
        McapMode::All,
    )
    .unwrap();
    let ctx = apf_arm::study::runner::context(&settings).unwrap();
    let logged = ctx.run_trial_keeping(0, McapMode::All);
    let unlogged = ctx.run_trial_keeping(0, McapMode::None);
    assert!(unlogged.runs.iter().all(Option::is_none));
    let mut executed = 0;
    for (run, (a, b)) in logged
        .runs
        .iter()
        .zip(logged.records.iter().zip(&unlogged.records))
    {
        let (mut a, mut b) = (a.clone(), b.clone());
        (a.plan_time_s, b.plan_time_s) = (None, None);
        assert_eq!(a, b);
        let x = run.as_ref().unwrap().executed().unwrap();
        let states = &x.execution.states;
        assert!(states.len() > 100, "{} states", states.len());
        assert!(states.windows(2).all(|w| w[1].t - w[0].t < 0.01));
        executed += 1;
    }
    assert_eq!(executed, 2);
}

/// Cancels the study once its first trial is finished.
struct CancelAfterFirst(CancelToken);

impl Observer for CancelAfterFirst {
    fn trial_finished(&mut self, _t: &TrialRun) {
        self.0.cancel();
    }
}

/// A study of 20 trials of `scenario` with `seed` into a fresh `name`, interrupted after its
/// first trial (`some`) or before any: its directory and settings.
fn interrupted(name: &str, scenario_name: &str, seed: u64, some: bool) -> (PathBuf, StudySettings) {
    let out = scratch(name);
    let settings = StudySettings::new(
        scenario(scenario_name),
        20,
        seed,
        vec!["improved-apf".into()],
        true,
        None,
        McapMode::None,
    )
    .unwrap();
    let cancel = CancelToken::new();
    if !some {
        cancel.cancel();
    }
    let options = RunOptions {
        threads: 1,
        out: Some(out.clone()),
        cancel: cancel.clone(),
        ..Default::default()
    };
    let ran = run(&settings, &options, &mut CancelAfterFirst(cancel)).unwrap();
    assert!(matches!(ran, StudyOutput::Interrupted { .. }), "{name}");
    (out, settings)
}

fn resume(out: &Path, settings: &StudySettings) -> apf_arm::error::Result<StudyOutput> {
    let options = RunOptions {
        threads: 1,
        out: Some(out.to_path_buf()),
        resume: true,
        ..Default::default()
    };
    run(settings, &options, &mut ())
}

#[test]
fn a_resume_refuses_a_journal_of_another_study_naming_the_line() {
    let (x, xs) = interrupted("journal-x", "conveyor-sphere", 0, true);
    let (y, ys) = interrupted("journal-y", "conveyor-sphere", 5, false);
    let (z, zs) = interrupted("journal-z", "conveyor-beam", 0, false);
    let journal = std::fs::read_to_string(x.join("journal.jsonl")).unwrap();
    let (head, records) = journal.split_once('\n').unwrap();
    assert!(head.starts_with("{\"journal\":1,"), "{head}");
    assert!(records.starts_with("{\"trial\":0,\"planner\":\"improved-apf\","));
    let refused = |dir: &Path, settings: &StudySettings, text: &str| {
        let j = dir.join("journal.jsonl");
        std::fs::write(&j, text).unwrap();
        let e = resume(dir, settings).unwrap_err().to_string();
        let prefix = format!("{}: ", j.display());
        assert!(e.starts_with(&prefix), "{e}");
        e[prefix.len()..].to_string()
    };
    // another seed, another scenario: the header says so
    assert_eq!(
        refused(&y, &ys, &journal),
        "line 1: the journal belongs to another study: its seed is 0, this study's 5"
    );
    let e = refused(&z, &zs, &journal);
    assert!(
        e.starts_with("line 1: the journal belongs to another study: its scenario_hash is"),
        "{e}"
    );
    // without a header (as written before headers were), the records tell the seed
    let e = refused(&y, &ys, records);
    assert!(
        e.starts_with("line 1: not a record of this study: planner_seed ")
            && e.ends_with("is not derived from its seed 5"),
        "{e}"
    );
    // a trial the study does not run, a planner it does not have
    let e = refused(
        &x,
        &xs,
        &journal.replacen("{\"trial\":0,", "{\"trial\":99,", 1),
    );
    assert_eq!(
        e,
        "line 2: not a record of this study: trial 99 is not one of the 20 it runs"
    );
    let e = refused(
        &x,
        &xs,
        &journal.replacen("\"planner\":\"improved-apf\"", "\"planner\":\"genetic\"", 1),
    );
    assert!(
        e.starts_with("line 2: not a record of this study: planner \"genetic\""),
        "{e}"
    );
    // its own journal resumes to the whole study
    std::fs::write(x.join("journal.jsonl"), &journal).unwrap();
    let StudyOutput::Finished { records, .. } = resume(&x, &xs).unwrap() else {
        panic!("not cancelled")
    };
    assert_eq!(records.len(), 20);
    for d in [x, y, z] {
        std::fs::remove_dir_all(d).ok();
    }
}
