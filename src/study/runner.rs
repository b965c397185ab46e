//! Running a study: the trials of a (possibly sharded) study on a thread pool, every planner
//! on each trial ([`StudyContext::run_trial_keeping`]), with an [`Observer`] told of each
//! finished trial, a [`CancelToken`] that stops it between trials, and (given an output
//! directory) `study.json`, the journal that makes an interrupted study resumable, the MCAP
//! logs of the runs asked for, and the outputs of [`crate::study::export`].
//!
//! Results do not depend on the thread count or the order in which trials finish: trial `i`
//! draws only from `(seed, i)`, and the records are sorted before they are summarized.
//!
//! A small study through the library, with an observer that counts the finished trials:
//!
//! ```
//! use apf_arm::study::runner::{Observer, RunOptions, StudyOutput, StudySettings, run};
//! use apf_arm::study::trial::{McapMode, TrialRun};
//!
//! struct Count(usize);
//! impl Observer for Count {
//!     fn trial_finished(&mut self, _run: &TrialRun) {
//!         self.0 += 1;
//!     }
//! }
//! let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/conveyor-sphere.toml");
//! let settings = StudySettings::new(
//!     scenario.into(),
//!     12,   // trials
//!     7,    // seed
//!     vec!["improved-apf".into(), "rrt-connect".into()],
//!     true, // kinematic execution
//!     None, // the whole study, not a shard
//!     McapMode::None,
//! )?;
//! let mut count = Count(0);
//! let options = RunOptions { threads: 2, ..Default::default() };
//! let StudyOutput::Finished { summary, records } = run(&settings, &options, &mut count)? else {
//!     panic!("not cancelled, so it finishes");
//! };
//! assert_eq!(count.0, 12);
//! assert_eq!(records.len(), 12 * 2);
//! assert_eq!(summary.planners[0].planner, "improved-apf");
//! println!("improved APF: {:.0}% success", 100.0 * summary.planners[0].success_rate);
//! # Ok::<(), apf_arm::Error>(())
//! ```

use crate::error::{Error, Result};
use crate::output::ensure_dir;
use crate::planner;
use crate::record::run::{RunScene, write_run};
use crate::robot::ik::IkSolver;
use crate::run::Judge;
use crate::scenario::Scenario;
use crate::sim::execute::Mode;
use crate::study::export::{sort_records, write_all};
use crate::study::journal::{Expected, JOURNAL_FILE, Journal, finished_trials};
use crate::study::summary::{StudyMeta, StudySummary, Timing, host, summarize};
use crate::study::trial::{McapMode, StudyContext, TrialRecord, TrialRun};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// The settings that define a study, stored in `DIR/study.json` so that it can be resumed or
/// merged.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct StudySettings {
    /// Scenario file (as given; resolved against the working directory).
    pub scenario: PathBuf,
    /// The scenario file as an absolute path when the study started: `--resume` falls back
    /// to it when `scenario` does not resolve from the working directory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario_absolute: Option<PathBuf>,
    /// SHA-256 of the scenario file when the study started.
    pub scenario_hash: String,
    /// Trials (all shards).
    pub trials: u64,
    /// Seed.
    pub seed: u64,
    /// Planners.
    pub planners: Vec<String>,
    /// Kinematic execution.
    pub kinematic: bool,
    /// Shard `(k, n)`, 1-based k.
    pub shard: Option<(u64, u64)>,
    /// Which runs get an MCAP log.
    pub mcap: McapMode,
    /// Time budget of every plan, s (`--plan-time-limit`; none when absent). With a budget
    /// the results depend on the machine's speed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan_time_limit_s: Option<f64>,
    /// The judge's rules as the study ran them (written for readers; derived from the
    /// scenario, not read back): the touching tolerance and the self pairs checked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checker: Option<CheckerRules>,
}

/// The exact checker's rules: what a reader needs to check the same things.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckerRules {
    /// Touching tolerance, m (`[execution] contact_tolerance`).
    pub contact_tolerance_m: f64,
    /// The robot shapes' pairs checked for self-collision (`link/shape`).
    pub self_pairs: Vec<[String; 2]>,
}

/// The settings file's name in a study directory.
pub const SETTINGS_FILE: &str = "study.json";

/// The most trials a study may have (`--trials`, and `trials` of `study.json`): its trial
/// list is held in memory.
pub const MAX_TRIALS: u64 = 100_000_000;

/// The longest time budget of a plan, s (`--plan-time-limit`, `plan_time_limit_s`).
pub const MAX_PLAN_TIME_LIMIT_S: f64 = 1e6;

/// The files and directories every run (a study, a suite) writes into its directory besides
/// its settings file and the journal: what a new run there removes first ([`run`]).
pub const RUN_OUTPUTS: [&str; 5] = [
    "trials.jsonl",
    "trials.csv",
    "summary.json",
    "study.log",
    "mcap",
];

/// What a study writes besides [`RUN_OUTPUTS`] and the journal.
pub const STUDY_OUTPUTS: [&str; 1] = [SETTINGS_FILE];

/// Check the settings a study and a suite share, as the command line checks its flags:
/// `Err((key, what is wrong))`.
pub(crate) fn check_common(
    planners: &[String],
    shard: Option<(u64, u64)>,
    plan_time_limit_s: Option<f64>,
) -> std::result::Result<(), (&'static str, String)> {
    if planners.is_empty() {
        return Err(("planners", "no planner: at least one is needed".into()));
    }
    if let Some((k, n)) = shard
        && !(1 <= k && k <= n)
    {
        return Err((
            "shard",
            format!("[{k}, {n}]: expected [K, N] with 1 <= K <= N"),
        ));
    }
    if let Some(t) = plan_time_limit_s
        && !(t.is_finite() && t > 0.0 && t <= MAX_PLAN_TIME_LIMIT_S)
    {
        return Err((
            "plan_time_limit_s",
            format!("{t}: expected seconds > 0 and at most {MAX_PLAN_TIME_LIMIT_S}"),
        ));
    }
    Ok(())
}

impl StudySettings {
    /// The settings of a new study of the scenario file `scenario` (read now for its hash).
    pub fn new(
        scenario: PathBuf,
        trials: u64,
        seed: u64,
        planners: Vec<String>,
        kinematic: bool,
        shard: Option<(u64, u64)>,
        mcap: McapMode,
    ) -> Result<StudySettings> {
        let hash = Scenario::load(&scenario)?.hash;
        Ok(StudySettings {
            scenario_absolute: std::path::absolute(&scenario).ok(),
            scenario,
            scenario_hash: hash,
            trials,
            seed,
            planners,
            kinematic,
            shard,
            mcap,
            plan_time_limit_s: None,
            checker: None,
        })
    }

    /// Read a study directory's settings, checked as the command line checks its flags
    /// ([`StudySettings::check`]).
    pub fn read(dir: &Path) -> Result<StudySettings> {
        let p = dir.join(SETTINGS_FILE);
        let text =
            crate::input::read_to_string(&p, crate::input::InputKind::Text).map_err(|e| {
                Error::file(&p, format!("cannot read (is this a study directory?): {e}"))
            })?;
        let s: StudySettings = serde_json::from_str(&text)
            .map_err(|e| Error::file(&p, format!("not a study settings file: {e}")))?;
        s.check().map_err(|(key, msg)| Error::input(&p, key, msg))?;
        Ok(s)
    }

    /// Check what the command line checks of its flags (unknown or repeated planners are
    /// checked when the study's context is built): 1 to [`MAX_TRIALS`] trials, at least one
    /// planner, a shard `(k, n)` with `1 <= k <= n`, a plan time limit in (0,
    /// [`MAX_PLAN_TIME_LIMIT_S`]]. `Err((key, what is wrong))`.
    pub fn check(&self) -> std::result::Result<(), (&'static str, String)> {
        if !(1..=MAX_TRIALS).contains(&self.trials) {
            return Err((
                "trials",
                format!("{}: expected 1 to {MAX_TRIALS}", self.trials),
            ));
        }
        check_common(&self.planners, self.shard, self.plan_time_limit_s)
    }

    /// What identifies the study's results, stated in its journal's header so that a
    /// journal of another study is not taken for its own: the scenario's SHA-256, the trials,
    /// the seed, the planners, the execution, the shard, the plan time limit.
    pub fn identity(&self) -> serde_json::Value {
        serde_json::json!({
            "scenario_hash": self.scenario_hash,
            "trials": self.trials,
            "seed": self.seed,
            "planners": self.planners,
            "kinematic": self.kinematic,
            "shard": self.shard,
            "plan_time_limit_s": self.plan_time_limit_s,
        })
    }

    /// Write them into a study directory (atomically).
    pub fn write(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)?;
        crate::output::write_atomic(&dir.join(SETTINGS_FILE), (text + "\n").as_bytes())
    }

    /// The trial indices this study (or shard) runs.
    pub fn indices(&self) -> Vec<u64> {
        shard_indices(self.trials, self.shard)
    }
}

/// The trial indices of a (possibly sharded) study: `i` with `i mod n = k - 1` for shard
/// `(k, n)`.
pub fn shard_indices(trials: u64, shard: Option<(u64, u64)>) -> Vec<u64> {
    (0..trials)
        .filter(|i| shard.is_none_or(|(k, n)| i % n == k - 1))
        .collect()
}

/// Build the study context: scenario (checked against the hash in `settings`), planners, IK,
/// the judge (execution settings, the robot's collision model).
pub fn context(settings: &StudySettings) -> Result<StudyContext> {
    let path = match &settings.scenario_absolute {
        Some(abs) if !settings.scenario.exists() && abs.exists() => abs,
        _ => &settings.scenario,
    };
    let scenario = Scenario::load(path)?;
    if scenario.hash != settings.scenario_hash {
        return Err(Error::file(
            path,
            "the scenario file changed since the study started; resume or merge needs the same file",
        ));
    }
    let mut planners = Vec::new();
    for (i, p) in settings.planners.iter().enumerate() {
        if settings.planners[..i].contains(p) {
            return Err(Error::DuplicatePlanner(p.clone()));
        }
        planners.push(planner::from_scenario(p, &scenario)?);
    }
    let judge = Judge::new(&scenario, settings.kinematic.then_some(Mode::Kinematic))?;
    let ik = IkSolver::new(&scenario.robot)?;
    Ok(StudyContext {
        scenario,
        planners,
        ik,
        judge,
        seed: settings.seed,
        plan_time_limit: settings
            .plan_time_limit_s
            .map(std::time::Duration::from_secs_f64),
    })
}

/// Metadata of a study.
pub fn meta(ctx: &StudyContext, settings: &StudySettings) -> StudyMeta {
    StudyMeta {
        scenario: ctx.scenario.name.clone(),
        scenario_file: settings.scenario.display().to_string(),
        scenario_hash: ctx.scenario.hash.clone(),
        seed: settings.seed,
        trials_requested: settings.trials,
        planners: settings.planners.clone(),
        execution: ctx.judge.settings.mode.as_str().into(),
        version: env!("CARGO_PKG_VERSION").into(),
        shard: settings.shard.map(|(k, n)| format!("{k}/{n}")),
    }
}

/// The date and time now (UTC, to the second) as the study outputs write it:
/// `2026-12-15 20:07:53 UTC`.
pub fn now_utc() -> String {
    let t = humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
    format!("{} UTC", t.trim_end_matches('Z').replacen('T', " ", 1))
}

/// A flag that stops a study between trials (e.g. set from a Ctrl-C handler). Trials in
/// progress finish; clones share the flag.
#[derive(Debug, Clone, Default)]
pub struct CancelToken(Arc<AtomicBool>);

impl CancelToken {
    /// A token not yet cancelled.
    pub fn new() -> Self {
        Self::default()
    }

    /// Ask the study to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether it was asked to stop.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

/// How to run a study (what does not change its results).
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Worker threads (0: one per CPU).
    pub threads: usize,
    /// Output directory (study.json, the journal, the outputs, mcap/); `None`: nothing is
    /// written and an interruption keeps nothing. For a new study it must be missing, empty
    /// or an earlier study's (see [`run`]).
    pub out: Option<PathBuf>,
    /// Continue the study in `out` (its finished trials are read, not run again) instead of
    /// starting anew there.
    pub resume: bool,
    /// Stops the study between trials.
    pub cancel: CancelToken,
}

/// Where a study stands when its trials start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Start {
    /// Trials of this study (or shard).
    pub total: usize,
    /// Of those, finished before (a resumed study).
    pub finished_before: usize,
    /// Of those, to run now.
    pub to_run: usize,
}

/// Told of a study's progress. Every method is called on the thread that called [`run`], in
/// order; the default methods do nothing.
pub trait Observer {
    /// Before the first trial.
    fn started(&mut self, _start: &Start) {}
    /// A trial finished: every planner's record, and the runs kept for logs.
    fn trial_finished(&mut self, _run: &TrialRun) {}
    /// Something the user should know that does not stop the study (e.g. an MCAP log that
    /// could not be written).
    fn warning(&mut self, _message: &str) {}
}

/// An observer that ignores everything.
impl Observer for () {}

/// How a study ended.
#[derive(Debug, Clone)]
pub enum StudyOutput {
    /// Every trial ran.
    Finished {
        /// The summary (rates, intervals, taxonomy, timing).
        summary: Box<StudySummary>,
        /// Every record, sorted by trial and the planners' order.
        records: Vec<TrialRecord>,
    },
    /// Cancelled between trials; the finished trials are in the journal when there is an
    /// output directory.
    Interrupted {
        /// Trials finished (before and now).
        finished: usize,
        /// Trials of the study (or shard).
        total: usize,
    },
}

/// What a worker sends to the observing thread.
enum Message {
    Trial(Box<TrialRun>),
    Warning(String),
}

/// Run the study `settings` with `options`, telling `observer` of its progress.
///
/// A new study's output directory must be missing, empty, or hold only an earlier study's
/// files ([`STUDY_OUTPUTS`]): those are removed before this study writes anything, so that
/// old and new never mix. A directory holding a journal (an unfinished study: resume it or
/// remove it) or any other file is refused. A resumed study checks the records it reads
/// against its own settings ([`crate::study::journal`]).
///
/// # Errors
/// [`Error::InvalidArgument`] for settings outside what the command line accepts
/// ([`StudySettings::check`]); an [`Error::Input`] for an output directory refused as above,
/// a scenario that does not load or a journal of another study; an [`Error::Output`] when
/// an output cannot be written.
pub fn run(
    settings: &StudySettings,
    options: &RunOptions,
    observer: &mut impl Observer,
) -> Result<StudyOutput> {
    let out = options.out.as_deref();
    settings
        .check()
        .map_err(|(key, msg)| Error::invalid_argument(format!("{key}: {msg}")))?;
    if settings.mcap != McapMode::None && out.is_none() {
        return Err(Error::InvalidArgument(
            "MCAP logs need an output directory".into(),
        ));
    }
    let ctx = context(settings)?;
    if ctx.scenario.randomize.is_none() {
        observer.warning(&format!(
            "{} has no [randomize] table: every trial is the same problem",
            settings.scenario.display()
        ));
    }
    let write_settings = |dir: &Path| {
        let mut written = settings.clone();
        if let Ok(ck) = ctx.judge.checker(&ctx.scenario.obstacles) {
            written.checker = Some(CheckerRules {
                contact_tolerance_m: ck.tolerance(),
                self_pairs: ck.self_pairs(),
            });
        }
        written.write(dir)
    };
    let work = |i: u64| (&ctx, ctx.run_trial_keeping(i, settings.mcap));
    let batch = Batch {
        all: &settings.indices(),
        planners: &settings.planners,
        mcap: settings.mcap,
        identity: settings.identity(),
        seed: settings.seed,
        problems: None,
        outputs: &STUDY_OUTPUTS,
        command: "study",
    };
    let done = match run_batch(&batch, options, observer, write_settings, work)? {
        Ran::Finished(done) => done,
        Ran::Interrupted { finished, total } => {
            return Ok(StudyOutput::Interrupted { finished, total });
        }
    };
    let summary = summarize(meta(&ctx, settings), &done.records, done.timing, host());
    if let Some(dir) = out {
        write_all(dir, &summary, &done.records, &now_utc())?;
        if let Some(j) = done.journal {
            j.remove();
        }
    }
    Ok(StudyOutput::Finished {
        summary: Box::new(summary),
        records: done.records,
    })
}

/// Worker threads for `requested` (0: one per CPU).
pub(crate) fn resolve_threads(requested: usize) -> usize {
    match requested {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    }
}

/// The items of a study or suite run ([`run_batch`]).
pub(crate) struct Batch<'a> {
    /// Every item (trial or problem) index of this run (a shard's only).
    pub all: &'a [u64],
    /// The planners: one record per planner and item, sorted in this order.
    pub planners: &'a [String],
    /// Which runs get MCAP logs (under `OUT/mcap/`).
    pub mcap: McapMode,
    /// What identifies the run: its journal's header ([`crate::study::journal`]).
    pub identity: serde_json::Value,
    /// The seed the planners' seeds derive from (checked in the records resumed).
    pub seed: u64,
    /// In a suite: each problem's `<set>/<name>`, by index (checked in the records resumed).
    pub problems: Option<&'a [String]>,
    /// What the run writes into its directory besides the journal: what a new run there
    /// removes first, with [`RUN_OUTPUTS`] ([`prepare_output_dir`]).
    pub outputs: &'a [&'a str],
    /// The command that runs it (`study`, `suite`), for messages.
    pub command: &'static str,
}

/// Make `dir` ready for a new run (not a resume) of `command` (`study`, `suite`; a merge
/// writes what a study writes), so that what an earlier run left never mixes with what this
/// one writes: a missing or empty directory is ready; one that holds only what a run writes
/// (`outputs`, [`RUN_OUTPUTS`], and the temporary files of interrupted writes) has those
/// removed; one with a journal (an unfinished run: resume it or remove it) or with anything
/// else is refused.
pub(crate) fn prepare_output_dir(dir: &Path, outputs: &[&str], command: &str) -> Result<()> {
    // missing, or not a directory (creating it reports that)
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    let temp_of = |name: &str, of: &str| {
        name.strip_prefix('.')
            .and_then(|n| n.strip_suffix(".tmp"))
            .is_some_and(|n| n.strip_prefix(of).is_some_and(|n| n.starts_with('.')))
    };
    let (mut ours, mut others) = (Vec::new(), Vec::new());
    for e in entries {
        let e = e.map_err(|source| Error::Output {
            path: dir.to_path_buf(),
            source,
        })?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name == JOURNAL_FILE {
            return Err(Error::file(
                e.path(),
                format!(
                    "the directory holds an unfinished {c}: continue it with `apf-arm {c} \
                     --resume {}`, or remove it",
                    dir.display(),
                    c = command
                ),
            ));
        }
        let of_ours = outputs.iter().chain(&RUN_OUTPUTS).any(|o| *o == name)
            || outputs
                .iter()
                .chain(&RUN_OUTPUTS)
                .chain([&JOURNAL_FILE])
                .any(|o| temp_of(&name, o))
            || name.starts_with(".apf-arm-write-test.");
        if of_ours {
            ours.push(e.path());
        } else {
            others.push(name);
        }
    }
    if !others.is_empty() {
        others.sort();
        return Err(Error::file(
            dir,
            format!(
                "holds files that are not a {}'s ({}): --out must be a new or empty directory, \
                 or an earlier {0}'s",
                command,
                others.join(", ")
            ),
        ));
    }
    for p in ours {
        crate::output::remove_path(&p)?;
    }
    Ok(())
}

/// A [`run_batch`] whose every item ran.
pub(crate) struct Done {
    /// The records, sorted.
    pub records: Vec<TrialRecord>,
    /// Its timing.
    pub timing: Timing,
    /// The journal, to remove once the outputs are written.
    pub journal: Option<Journal>,
}

/// How [`run_batch`] ended.
pub(crate) enum Ran {
    /// Every item ran.
    Finished(Done),
    /// Cancelled: items finished (before and now) of all.
    Interrupted { finished: usize, total: usize },
}

/// What a study and a suite share around [`run_pool`]: with an output directory, create it
/// and either read what an earlier run finished (`options.resume`) or `write_settings` into
/// it; tell `observer` where the run stands; keep the journal; run `work(item)` (the item's
/// context and run) on the rest, writing the MCAP logs of the runs it kept; time it; sort the
/// records.
pub(crate) fn run_batch<'c>(
    batch: &Batch,
    options: &RunOptions,
    observer: &mut impl Observer,
    write_settings: impl FnOnce(&Path) -> Result<()>,
    work: impl Fn(u64) -> (&'c StudyContext, TrialRun) + Sync,
) -> Result<Ran> {
    let out = options.out.as_deref();
    let threads = resolve_threads(options.threads);
    let per = batch.planners.len();
    let mut finished = Default::default();
    if let Some(dir) = out {
        if !options.resume {
            prepare_output_dir(dir, batch.outputs, batch.command)?;
        }
        ensure_dir(dir)?;
        if options.resume {
            let expected = Expected {
                identity: &batch.identity,
                all: batch.all,
                planners: batch.planners,
                seed: batch.seed,
                problems: batch.problems,
            };
            finished = finished_trials(dir, &expected)?;
        } else {
            write_settings(dir)?;
        }
    }
    let all = batch.all;
    let todo: Vec<u64> = all
        .iter()
        .copied()
        .filter(|i| !finished.trials.contains(i))
        .collect();
    observer.started(&Start {
        total: all.len(),
        finished_before: finished.trials.len(),
        to_run: todo.len(),
    });
    let mut journal = match out {
        Some(dir) => Some(Journal::start(dir, &batch.identity, &finished.records)?),
        None => None,
    };
    let mcap_dir = out
        .filter(|_| batch.mcap != McapMode::None)
        .map(|d| d.join("mcap"));
    if let Some(d) = &mcap_dir {
        ensure_dir(d)?;
    }
    let t0 = Instant::now();
    let (ran, mut records) = run_pool(
        threads,
        &todo,
        &options.cancel,
        journal.as_mut(),
        observer,
        finished.records,
        |i| {
            let (ctx, run) = work(i);
            let warnings = match mcap_dir.as_deref() {
                Some(dir) => write_logs(ctx, dir, &run),
                None => Vec::new(),
            };
            (run, warnings)
        },
    )?;
    let wall = t0.elapsed().as_secs_f64();
    if options.cancel.is_cancelled() && records.len() < all.len() * per {
        return Ok(Ran::Interrupted {
            finished: records.len() / per.max(1),
            total: all.len(),
        });
    }
    sort_records(&mut records, batch.planners);
    let timing = Timing {
        wall_time_s: wall,
        trials_per_s: if wall > 0.0 { ran as f64 / wall } else { 0.0 },
        threads,
        trials_run: ran as u64,
        shards_merged: None,
    };
    Ok(Ran::Finished(Done {
        records,
        timing,
        journal,
    }))
}

/// Run `work` on each of `todo` on a pool of `threads`, in any order, until done or
/// cancelled: each result's records go to the journal (when there is one) and then to
/// `observer`, its warnings to `observer`, on the calling thread. Returns how many items ran
/// and `records` (those finished before) followed by the new ones, in the order they
/// finished. What a study and a suite share.
fn run_pool(
    threads: usize,
    todo: &[u64],
    cancel: &CancelToken,
    mut journal: Option<&mut Journal>,
    observer: &mut impl Observer,
    mut records: Vec<TrialRecord>,
    work: impl Fn(u64) -> (TrialRun, Vec<String>) + Sync,
) -> Result<(usize, Vec<TrialRecord>)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Internal(format!("thread pool: {e}")))?;
    // Stops the workers when the journal fails, without cancelling the caller's token.
    let failed = AtomicBool::new(false);
    let mut ran = 0usize;
    let mut journal_err: Option<Error> = None;
    let (tx, rx) = std::sync::mpsc::channel::<Message>();
    std::thread::scope(|s| {
        let (work, failed) = (&work, &failed);
        s.spawn(move || {
            pool.install(|| {
                todo.par_iter().for_each_with(tx, |tx, &i| {
                    if cancel.is_cancelled() || failed.load(Ordering::SeqCst) {
                        return;
                    }
                    let (run, warnings) = work(i);
                    for w in warnings {
                        let _ = tx.send(Message::Warning(w));
                    }
                    let _ = tx.send(Message::Trial(Box::new(run)));
                });
            });
        });
        for msg in rx {
            match msg {
                Message::Warning(w) => observer.warning(&w),
                Message::Trial(run) => {
                    if let Some(j) = journal.as_deref_mut()
                        && journal_err.is_none()
                        && let Err(e) = j.append(&run.records)
                    {
                        journal_err = Some(e);
                        failed.store(true, Ordering::SeqCst);
                    }
                    ran += 1;
                    observer.trial_finished(&run);
                    records.extend(run.records);
                }
            }
        }
    });
    match journal_err {
        Some(e) => Err(e),
        None => Ok((ran, records)),
    }
}

/// Write `DIR/trial-<index>-<planner>.mcap` for each run the trial kept; what could not be
/// written comes back as warnings.
fn write_logs(ctx: &StudyContext, dir: &Path, run: &TrialRun) -> Vec<String> {
    let mut warnings = Vec::new();
    let mut scenario: Option<Scenario> = None;
    for r in run.runs.iter().flatten() {
        let Some(model) = run.models.iter().find(|m| m.kind == r.model) else {
            continue;
        };
        let scenario = scenario.get_or_insert_with(|| Scenario {
            obstacles: run.trial.obstacles.clone(),
            ..ctx.scenario.clone()
        });
        let path = dir.join(format!("trial-{}-{}.mcap", run.trial.index, r.planner));
        let scene = RunScene {
            scenario,
            model,
            trial: Some(run.trial.index),
        };
        if let Err(e) = write_run(&path, scene, r) {
            warnings.push(e.to_string());
        }
    }
    warnings
}
