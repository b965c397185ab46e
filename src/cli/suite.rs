//! `apf-arm suite DIR ...`: every scenario under DIR (sets = sub-directories) with every
//! planner, executed and checked; `--resume D` finishes an interrupted one. The suite itself is
//! [`apf_arm::study::suite::run`]; this file parses, shows progress, handles Ctrl-C and prints.

use super::study::{McapMode, Progress, cancel_on_ctrl_c, progress_bar};
use super::{Exit, planner_flag, print_json, usage};
use apf_arm::error::Result;
use apf_arm::study::runner::RunOptions;
use apf_arm::study::suite::{
    SuiteObserver, SuiteOutput, SuiteSettings, discover, run as run_suite,
};
use apf_arm::study::summary::table;
use clap::Args;
use std::path::PathBuf;

/// `suite`.
#[derive(Debug, Args)]
pub struct SuiteArgs {
    /// The suite directory: one scenario file per problem, in sets (its sub-directories), e.g.
    /// what `apf-arm import mbm` writes. Not needed with --resume.
    #[arg(required_unless_present = "resume")]
    pub dir: Option<PathBuf>,
    /// Planners to run on every problem, comma-separated (built-in names or the scenarios'
    /// [planners.NAME]).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "improved-apf,rrt-connect"
    )]
    pub planners: Vec<String>,
    /// Execute kinematically (the trajectory itself, no dynamics) instead of in physics.
    #[arg(long)]
    pub kinematic: bool,
    /// Seed of the planners' random streams.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: every CPU; at most 4096). Results do not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=4096))]
    pub threads: Option<u64>,
    /// Run only shard K of N (problems i with i mod N = K - 1), e.g. 2/8.
    #[arg(long)]
    pub shard: Option<String>,
    /// Time budget of every plan, s (a plan still running then ends as `timeout`).
    #[arg(long, value_name = "SECONDS")]
    pub plan_time_limit: Option<f64>,
    /// Output directory: suite.json, trials.jsonl/.csv, summary.json, study.log (all
    /// problems) and sets/<set>/ (the same per set), mcap/. It must be new or empty, or hold
    /// only an earlier suite's outputs, which are removed before this suite starts; a
    /// directory with an unfinished suite (journal.jsonl: --resume it, or remove it) or with
    /// other files is refused.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// MCAP logs under OUT/mcap/: none, failures, all.
    #[arg(long, value_enum, default_value_t = McapMode::None)]
    pub mcap: McapMode,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Print the overall summary.json on stdout instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// Continue the interrupted suite whose output directory is DIR.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["dir", "out", "shard", "seed", "planners", "kinematic", "plan_time_limit"])]
    pub resume: Option<PathBuf>,
}

impl SuiteObserver for Progress {
    fn loaded(&mut self, n: usize) {
        self.bar.suspend(|| eprintln!("loaded {n} problem(s)"));
    }
}

/// Run `suite`.
pub fn run(a: SuiteArgs) -> Result<Exit> {
    let (settings, out) = match &a.resume {
        Some(dir) => (SuiteSettings::read(dir)?, Some(dir.clone())),
        None => {
            let dir = a
                .dir
                .clone()
                .ok_or_else(|| usage("a suite directory is needed"))?;
            let shard = a
                .shard
                .as_deref()
                .map(super::study::parse_shard)
                .transpose()?;
            super::study::plan_time_limit_arg(a.plan_time_limit)?;
            let problems = discover(&dir)?;
            (
                SuiteSettings {
                    dir,
                    problems,
                    seed: a.seed,
                    planners: a.planners.clone(),
                    kinematic: a.kinematic,
                    shard,
                    mcap: a.mcap.into(),
                    plan_time_limit_s: a.plan_time_limit,
                },
                a.out.clone(),
            )
        }
    };
    if settings.mcap != apf_arm::study::trial::McapMode::None && out.is_none() {
        return Err(usage("--mcap needs --out DIR"));
    }
    let cancel = cancel_on_ctrl_c("problems");
    let bar = progress_bar(a.quiet, "problems");
    bar.set_message("loading the scenarios");
    let options = RunOptions {
        threads: a.threads.map_or(0, |t| t as usize),
        out: out.clone(),
        resume: a.resume.is_some(),
        cancel,
    };
    let mut progress = Progress {
        bar,
        resume: a.resume.clone(),
        items: "problems",
    };
    let output = run_suite(&settings, &options, &mut progress);
    progress.bar.finish_and_clear();
    let (overall, sets) = match output.map_err(|e| planner_flag("--planners", e))? {
        SuiteOutput::Interrupted { finished, total } => {
            match &out {
                Some(dir) => eprintln!(
                    "stopped after {finished} of {total} problems; finish with: apf-arm suite --resume {}",
                    dir.display()
                ),
                None => eprintln!(
                    "stopped after {finished} of {total} problems (no --out: nothing kept)"
                ),
            }
            return Ok(Exit::Interrupted);
        }
        SuiteOutput::Finished { overall, sets } => (overall, sets),
    };
    if a.json {
        print_json(&serde_json::to_value(&overall)?)?;
    } else {
        for (name, s) in &sets {
            println!("== set {name}");
            print!("{}", table(s));
            println!();
        }
        match settings.shard {
            Some((k, n)) => println!(
                "== shard {k}/{n}: {} of {} problems",
                apf_arm::study::runner::shard_indices(
                    settings.problems.len() as u64,
                    settings.shard
                )
                .len(),
                settings.problems.len()
            ),
            None => println!("== all {} problems", settings.problems.len()),
        }
        print!("{}", table(&overall));
        if let Some(dir) = &out {
            println!(
                "wrote {}/{{suite.json, trials.jsonl, trials.csv, summary.json, study.log}} and sets/<set>/",
                dir.display()
            );
        }
    }
    Ok(Exit::Ok)
}
