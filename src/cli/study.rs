//! `apf-arm study SCENARIO --trials N --seed S ...`: a Monte-Carlo study over randomized
//! conveyor picks; and `--resume DIR` to finish an interrupted one. The study itself is
//! [`apf_arm::study::runner::run`]; this file parses, shows progress, handles Ctrl-C and
//! prints.

use super::{Exit, planner_flag, print_json, usage};
use apf_arm::error::Result;
use apf_arm::study::runner::{
    CancelToken, MAX_TRIALS, Observer, RunOptions, Start, StudyOutput, StudySettings,
    run as run_study,
};
use apf_arm::study::summary::table;
use apf_arm::study::trial::{self, TrialRun};
use clap::Args;
use std::io::IsTerminal;
use std::path::PathBuf;

/// Which trials get an MCAP log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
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
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=MAX_TRIALS), required_unless_present = "resume")]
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
    /// Output directory: study.json, the journal while it runs, then trials.jsonl,
    /// trials.csv, summary.json, study.log (mcap/). It must be new or empty, or hold only an
    /// earlier study's files, which are removed before this study starts; a directory with an
    /// unfinished study (journal.jsonl: continue it with --resume, or remove it) or with other
    /// files is refused.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run only shard K of N (trials i with i mod N = K - 1), e.g. 2/8.
    #[arg(long)]
    pub shard: Option<String>,
    /// Time budget of every plan, s: a plan still running then ends as `timeout` (a
    /// planner's own `max_time_s` applies when shorter). With a budget the results depend on
    /// the machine's speed.
    #[arg(long, value_name = "SECONDS")]
    pub plan_time_limit: Option<f64>,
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
    #[arg(long, value_name = "DIR", conflicts_with_all = ["scenario", "out", "shard", "trials", "seed", "planners", "kinematic", "plan_time_limit"])]
    pub resume: Option<PathBuf>,
}

impl From<McapMode> for trial::McapMode {
    fn from(m: McapMode) -> Self {
        match m {
            McapMode::None => trial::McapMode::None,
            McapMode::Failures => trial::McapMode::Failures,
            McapMode::All => trial::McapMode::All,
        }
    }
}

/// Check `--plan-time-limit` as a study's settings are checked
/// ([`apf_arm::study::runner::MAX_PLAN_TIME_LIMIT_S`]).
pub fn plan_time_limit_arg(t: Option<f64>) -> Result<Option<f64>> {
    let max = apf_arm::study::runner::MAX_PLAN_TIME_LIMIT_S;
    match t {
        Some(t) if !(t.is_finite() && t > 0.0 && t <= max) => Err(usage(format!(
            "--plan-time-limit {}: expected seconds > 0 and at most {}",
            apf_arm::error::number(t),
            apf_arm::error::number(max)
        ))),
        t => Ok(t),
    }
}

/// Parse `K/N`.
pub fn parse_shard(s: &str) -> Result<(u64, u64)> {
    let bad = || {
        usage(format!(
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

/// The progress bar on stderr and the messages of a study (or a suite: `items` names what
/// it counts, `trials` or `problems`).
pub struct Progress {
    /// The bar ([`progress_bar`]).
    pub bar: indicatif::ProgressBar,
    /// The directory being resumed, if any.
    pub resume: Option<PathBuf>,
    /// What the bar counts.
    pub items: &'static str,
}

/// A progress bar counting `items` on stderr; hidden with `quiet` or when stderr is not a
/// terminal.
pub fn progress_bar(quiet: bool, items: &str) -> indicatif::ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(0);
    b.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{bar:40}} {{pos}}/{{len}} {items}  {{per_sec}}  ETA {{eta}}  {{msg}}"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    b
}

/// A token the first Ctrl-C cancels (the `items` in progress finish); a second one exits
/// with 130 at once.
pub fn cancel_on_ctrl_c(items: &'static str) -> CancelToken {
    let cancel = CancelToken::new();
    let on_interrupt = cancel.clone();
    let _ = ctrlc::set_handler(move || {
        if on_interrupt.is_cancelled() {
            std::process::exit(130);
        }
        on_interrupt.cancel();
        eprintln!(
            "\ninterrupted: finishing the {items} in progress (Ctrl-C again to quit at once)"
        );
    });
    cancel
}

impl Observer for Progress {
    fn started(&mut self, s: &Start) {
        if let Some(dir) = &self.resume {
            eprintln!(
                "resuming {}: {} of {} {} already finished, {} to run",
                dir.display(),
                s.finished_before,
                s.finished_before + s.to_run,
                self.items,
                s.to_run
            );
        }
        self.bar.set_length(s.to_run as u64);
        self.bar.set_position(0);
        self.bar.set_message("");
    }

    fn trial_finished(&mut self, _run: &TrialRun) {
        self.bar.inc(1);
    }

    fn warning(&mut self, message: &str) {
        self.bar.suspend(|| eprintln!("warning: {message}"));
    }
}

/// Run `study`.
pub fn run(a: StudyArgs) -> Result<Exit> {
    let (settings, out) = match &a.resume {
        Some(dir) => (StudySettings::read(dir)?, Some(dir.clone())),
        None => {
            let scenario = a
                .scenario
                .clone()
                .ok_or_else(|| usage("a scenario file is needed"))?;
            let shard = a.shard.as_deref().map(parse_shard).transpose()?;
            plan_time_limit_arg(a.plan_time_limit)?;
            let mut s = StudySettings::new(
                scenario,
                a.trials.unwrap_or(1),
                a.seed,
                a.planners.clone(),
                a.kinematic,
                shard,
                a.mcap.into(),
            )?;
            s.plan_time_limit_s = a.plan_time_limit;
            (s, a.out.clone())
        }
    };
    if settings.mcap != trial::McapMode::None && out.is_none() {
        return Err(usage("--mcap needs --out DIR"));
    }
    let cancel = cancel_on_ctrl_c("trials");
    let bar = progress_bar(a.quiet, "trials");
    let options = RunOptions {
        threads: a.threads.map_or(0, |t| t as usize),
        out: out.clone(),
        resume: a.resume.is_some(),
        cancel,
    };
    let mut progress = Progress {
        bar,
        resume: a.resume.clone(),
        items: "trials",
    };
    let output = run_study(&settings, &options, &mut progress);
    progress.bar.finish_and_clear();
    let summary = match output.map_err(|e| planner_flag("--planners", e))? {
        StudyOutput::Interrupted { finished, total } => {
            match &out {
                Some(dir) => eprintln!(
                    "stopped after {finished} of {total} trials; finish with: apf-arm study --resume {}",
                    dir.display()
                ),
                None => {
                    eprintln!("stopped after {finished} of {total} trials (no --out: nothing kept)")
                }
            }
            return Ok(Exit::Interrupted);
        }
        StudyOutput::Finished { summary, .. } => summary,
    };
    if a.json {
        print_json(&serde_json::to_value(&summary)?)?;
    } else {
        print!("{}", table(&summary));
        if let Some(dir) = &out {
            println!(
                "wrote {}/{{trials.jsonl, trials.csv, summary.json, study.log}}",
                dir.display()
            );
        }
    }
    // A study none of whose tasks could be planned measured nothing (a conveyor out of reach,
    // say): a failure the exit code shows. A shard may be that small; its merge tells.
    if summary.valid_trials == 0 && settings.shard.is_none() {
        let reasons: Vec<String> = summary
            .invalid_reasons
            .iter()
            .map(|(r, n)| format!("{n} {r}"))
            .collect();
        eprintln!(
            "error: no valid trial: all {} sampled tasks were invalid ({}); check the \
             scenario's [randomize] table",
            summary.trials,
            reasons.join(", ")
        );
        return Ok(Exit::Failed);
    }
    Ok(Exit::Ok)
}
