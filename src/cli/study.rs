//! `apf-arm study SCENARIO --trials N --seed S ...`: a Monte-Carlo study over randomized
//! conveyor picks; and `--resume DIR` to finish an interrupted one.

use super::Outcome;
use crate::error::{Error, Result};
use crate::output::{ensure_dir, write_atomic};
use crate::planner;
use crate::robot::ik::IkSolver;
use crate::scenario::Scenario;
use crate::sim::check::RobotCollisionModel;
use crate::sim::execute::{ExecutionSettings, Mode};
use crate::study::export::{read_jsonl, sort_records, write_all};
use crate::study::summary::{StudyMeta, Timing, host, summarize, table};
use crate::study::trial::{StudyContext, TrialRecord};
use clap::Args;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Which trials get an MCAP log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum McapMode {
    /// None.
    None,
    /// Every (trial, planner) that did not succeed.
    Failures,
    /// Every (trial, planner).
    All,
}

/// `study`.
#[derive(Debug, Args)]
pub struct StudyArgs {
    /// The scenario file (TOML, with a [randomize] table). Not needed with --resume.
    #[arg(required_unless_present = "resume")]
    pub scenario: Option<PathBuf>,
    /// Number of trials (all shards together), at most 100,000,000.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=100_000_000), required_unless_present = "resume")]
    pub trials: Option<u64>,
    /// Study seed: trial i draws only from the stream (seed, i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: every CPU; at most 4096). Results do not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=4096))]
    pub threads: Option<u64>,
    /// Planners to compare on the same trials, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "improved-apf")]
    pub planners: Vec<String>,
    /// Execute kinematically (the trajectory itself, no dynamics) instead of in physics.
    #[arg(long)]
    pub kinematic: bool,
    /// Output directory: trials.jsonl, trials.csv, summary.json, study.log.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run only shard K of N (trials i with i mod N = K - 1), e.g. 2/8.
    #[arg(long)]
    pub shard: Option<String>,
    /// MCAP logs under OUT/mcap/: none, failures, all.
    #[arg(long, value_enum, default_value_t = McapMode::None)]
    pub mcap: McapMode,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Print summary.json on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Continue the interrupted study in DIR (its settings are read from DIR/study.json;
    /// the flags that define a study may not be given again).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["scenario", "out", "shard", "trials", "seed", "planners", "kinematic"])]
    pub resume: Option<PathBuf>,
}

/// What is stored in `DIR/study.json` so that a study can be resumed or merged.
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
    /// MCAP mode.
    pub mcap: McapMode,
}

/// Parse `K/N`.
pub fn parse_shard(s: &str) -> Result<(u64, u64)> {
    let bad = || {
        Error::usage(format!(
            "--shard {s}: expected K/N with 1 <= K <= N, e.g. 2/8"
        ))
    };
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (u64, u64) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if k == 0 || n == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

/// The trial indices of a (possibly sharded) study.
pub fn shard_indices(trials: u64, shard: Option<(u64, u64)>) -> Vec<u64> {
    (0..trials)
        .filter(|i| shard.is_none_or(|(k, n)| i % n == k - 1))
        .collect()
}

/// Build the study context: scenario, planners, IK, the robot's collision model.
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
            return Err(Error::usage(format!(
                "--planners: {p:?} is listed twice (each planner runs once per trial)"
            )));
        }
        if !planner::AVAILABLE.contains(&p.as_str()) {
            return Err(Error::usage(format!(
                "--planners: unknown planner {p:?} (available: {})",
                planner::AVAILABLE.join(", ")
            )));
        }
        planners.push(planner::from_scenario(p, &scenario)?);
    }
    let mut execution = ExecutionSettings::from_table(&scenario.file, scenario.execution.as_ref())?;
    if settings.kinematic {
        execution.mode = Mode::Kinematic;
    }
    let ik = IkSolver::new(&scenario.robot)?;
    let collision = Arc::new(RobotCollisionModel::new(scenario.robot.clone()));
    Ok(StudyContext {
        scenario,
        planners,
        ik,
        collision,
        execution,
        seed: settings.seed,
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
        execution: ctx.execution.mode.as_str().into(),
        version: env!("CARGO_PKG_VERSION").into(),
        shard: settings.shard.map(|(k, n)| format!("{k}/{n}")),
    }
}

/// Today's date and time (UTC) for logs.
pub fn now_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Run `study`.
pub fn run(a: StudyArgs) -> Result<Outcome> {
    let (settings, out) = match &a.resume {
        Some(dir) => {
            let p = dir.join("study.json");
            let text = std::fs::read_to_string(&p).map_err(|e| {
                Error::file(&p, format!("cannot read (is this a study directory?): {e}"))
            })?;
            let s: StudySettings = serde_json::from_str(&text)
                .map_err(|e| Error::file(&p, format!("not a study settings file: {e}")))?;
            (s, Some(dir.clone()))
        }
        None => {
            let scenario = a
                .scenario
                .clone()
                .ok_or_else(|| Error::usage("a scenario file is needed"))?;
            let shard = a.shard.as_deref().map(parse_shard).transpose()?;
            let hash = Scenario::load(&scenario)?.hash;
            let s = StudySettings {
                scenario_absolute: std::path::absolute(&scenario).ok(),
                scenario,
                scenario_hash: hash,
                trials: a.trials.unwrap_or(1),
                seed: a.seed,
                planners: a.planners.clone(),
                kinematic: a.kinematic,
                shard,
                mcap: a.mcap,
            };
            (s, a.out.clone())
        }
    };
    if settings.mcap != McapMode::None && out.is_none() {
        return Err(Error::usage("--mcap needs --out DIR"));
    }
    let ctx = context(&settings)?;
    if ctx.scenario.randomize.is_none() {
        eprintln!(
            "warning: {} has no [randomize] table: every trial is the same problem",
            settings.scenario.display()
        );
    }
    let threads = a.threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |t| t as usize,
    );
    let mut done: Vec<TrialRecord> = Vec::new();
    let journal_path = out.as_ref().map(|d| d.join("journal.jsonl"));
    if let Some(dir) = &out {
        ensure_dir(dir)?;
        let sj = serde_json::to_string_pretty(&settings)
            .map_err(|e| Error::runtime(format!("JSON: {e}")))?;
        if a.resume.is_none() {
            write_atomic(&dir.join("study.json"), (sj + "\n").as_bytes())?;
            let _ = std::fs::remove_file(dir.join("journal.jsonl"));
        } else if let Some(j) = &journal_path
            && j.exists()
        {
            done = read_jsonl(j)?;
        } else if dir.join("trials.jsonl").exists() {
            done = read_jsonl(&dir.join("trials.jsonl"))?;
        }
    }
    // A trial counts as done when every planner has its record.
    let per_trial = settings.planners.len();
    let mut counts = std::collections::BTreeMap::<u64, usize>::new();
    for r in &done {
        *counts.entry(r.trial).or_default() += 1;
    }
    let finished: BTreeSet<u64> = counts
        .iter()
        .filter(|(_, c)| **c >= per_trial)
        .map(|(t, _)| *t)
        .collect();
    done.retain(|r| finished.contains(&r.trial));
    let todo: Vec<u64> = shard_indices(settings.trials, settings.shard)
        .into_iter()
        .filter(|i| !finished.contains(i))
        .collect();
    if let Some(dir) = &a.resume {
        eprintln!(
            "resuming {}: {} of {} trials already finished, {} to run",
            dir.display(),
            finished.len(),
            finished.len() + todo.len(),
            todo.len()
        );
    }
    let journal = match &journal_path {
        Some(p) => {
            let mut f = std::fs::OpenOptions::new()
                .create(true)
                .write(true)
                .truncate(true)
                .open(p)
                .map_err(|source| Error::Output {
                    path: p.clone(),
                    source,
                })?;
            // Rewrite the complete trials first (drops a torn line of an interrupted write).
            f.write_all(crate::study::export::jsonl(&done)?.as_bytes())
                .map_err(|source| Error::Output {
                    path: p.clone(),
                    source,
                })?;
            Some(Mutex::new(std::io::BufWriter::new(f)))
        }
        None => None,
    };
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\ninterrupted: finishing the trials in progress (Ctrl-C again to quit at once)");
    });
    let bar = if a.quiet || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(todo.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} trials  {per_sec}  ETA {eta}  {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::runtime(format!("thread pool: {e}")))?;
    let t0 = Instant::now();
    let journal_err: Mutex<Option<Error>> = Mutex::new(None);
    let new: Vec<Vec<TrialRecord>> = pool.install(|| {
        todo.par_iter()
            .map(|&i| {
                if INTERRUPTED.load(Ordering::SeqCst) {
                    return Vec::new();
                }
                let run = ctx.run_trial(i);
                if let (Some(dir), true) = (&out, settings.mcap != McapMode::None) {
                    crate::cli::mcap::log_trial(&ctx, dir, &run, settings.mcap);
                }
                if let (Some(j), Some(p)) = (&journal, &journal_path)
                    && let Ok(text) = crate::study::export::jsonl(&run.records)
                    && let Ok(mut w) = j.lock()
                    && let Err(source) = w.write_all(text.as_bytes()).and_then(|_| w.flush())
                    && let Ok(mut slot) = journal_err.lock()
                {
                    *slot = Some(Error::Output {
                        path: p.clone(),
                        source,
                    });
                }
                bar.inc(1);
                run.records
            })
            .collect()
    });
    bar.finish_and_clear();
    if let Some(e) = journal_err.into_inner().ok().flatten() {
        return Err(e);
    }
    let wall = t0.elapsed().as_secs_f64();
    let ran: usize = new.iter().filter(|v| !v.is_empty()).count();
    let mut records = done;
    records.extend(new.into_iter().flatten());
    if INTERRUPTED.load(Ordering::SeqCst) {
        let total = shard_indices(settings.trials, settings.shard).len();
        let have = records.len() / per_trial.max(1);
        match &out {
            Some(dir) => eprintln!(
                "stopped after {have} of {total} trials; finish with: apf-arm study --resume {}",
                dir.display()
            ),
            None => eprintln!("stopped after {have} of {total} trials (no --out: nothing kept)"),
        }
        return Ok(Outcome::Interrupted);
    }
    sort_records(&mut records, &settings.planners);
    let timing = Timing {
        wall_time_s: wall,
        trials_per_s: if wall > 0.0 { ran as f64 / wall } else { 0.0 },
        threads,
        trials_run: ran as u64,
    };
    let summary = summarize(meta(&ctx, &settings), &records, timing, host());
    if let Some(dir) = &out {
        write_all(dir, &summary, &records, &now_utc())?;
        if let Some(j) = &journal_path {
            let _ = std::fs::remove_file(j);
        }
    }
    if a.json {
        super::print_json(
            &serde_json::to_value(&summary).map_err(|e| Error::runtime(format!("JSON: {e}")))?,
        )?;
    } else {
        print!("{}", table(&summary));
        if let Some(dir) = &out {
            println!(
                "wrote {}/{{trials.jsonl, trials.csv, summary.json, study.log}}",
                dir.display()
            );
        }
    }
    Ok(Outcome::Ok)
}

/// Read a study directory's settings.
pub fn read_settings(dir: &Path) -> Result<StudySettings> {
    let p = dir.join("study.json");
    let text =
        std::fs::read_to_string(&p).map_err(|e| Error::file(&p, format!("cannot read: {e}")))?;
    serde_json::from_str(&text)
        .map_err(|e| Error::file(&p, format!("not a study settings file: {e}")))
}
