//! A suite: fixed problems, one scenario file each, in sets (the sub-directories of the suite
//! directory; files directly in it form a set named after the directory), every planner on
//! each problem, executed and checked as a study's trials are ([`StudyContext::run_sampled`]
//! on the scenario's own start, goal and obstacles), on the same thread pool, journal and
//! outputs as a study (`runner::run_batch`, [`super::export::write_all`]).
//!
//! Problem `i` of the suite (in the sorted order of [`discover`]) is trial `i` of its records,
//! with `problem = "<set>/<name>"`; a problem whose start or goal collides in the true
//! geometry is `invalid`, counted apart. The suite directory gets `suite.json` (its settings),
//! the journal while it runs, and what a study writes (`trials.jsonl`, `trials.csv`,
//! `summary.json`, `study.log`) for all problems, and the same per set under `sets/<set>/`.
//! Results do not depend on the thread count: each problem's planners draw from
//! `(seed, i, planner)`.

use crate::error::{Error, Result};
use crate::output::ensure_dir;
use crate::study::export::write_all;
use crate::study::runner::{
    Batch, Observer, Ran, RunOptions, StudySettings, check_common, context, meta, now_utc,
    resolve_threads, run_batch, shard_indices,
};
use crate::study::summary::{StudySummary, host, summarize};
use crate::study::trial::{McapMode, StudyContext, TrialRecord};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One problem of a suite.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SuiteProblem {
    /// Its set (the sub-directory's name).
    pub set: String,
    /// Its name (the file name without `.toml`).
    pub name: String,
    /// The scenario file.
    pub path: PathBuf,
}

impl SuiteProblem {
    /// `<set>/<name>`.
    pub fn id(&self) -> String {
        format!("{}/{}", self.set, self.name)
    }
}

/// The scenario files of the suite in `dir`: `dir/<set>/*.toml` for every sub-directory
/// (`dir/*.toml` form a set named after `dir`), sorted by set, then name. Sub-directories
/// without scenario files (e.g. the outputs' `sets/`) are skipped; so is `index.json` and
/// every other non-TOML file.
///
/// # Errors
/// When `dir` cannot be read, or holds no scenario file.
pub fn discover(dir: &Path) -> Result<Vec<SuiteProblem>> {
    let read = |d: &Path| -> Result<Vec<PathBuf>> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(d)
            .map_err(|e| Error::file(d, format!("cannot read the suite directory: {e}")))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        v.sort();
        Ok(v)
    };
    let toml = |p: &PathBuf| p.is_file() && p.extension().is_some_and(|e| e == "toml");
    let stem = |p: &Path| {
        p.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let mut out = Vec::new();
    let entries = read(dir)?;
    let top = std::path::absolute(dir)
        .ok()
        .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "suite".into());
    for p in entries.iter().filter(|p| toml(p)) {
        out.push(SuiteProblem {
            set: top.clone(),
            name: stem(p),
            path: p.clone(),
        });
    }
    for d in entries.iter().filter(|p| p.is_dir()) {
        let inside = read(d)?;
        for p in inside.iter().filter(|p| toml(p)) {
            out.push(SuiteProblem {
                set: stem(d),
                name: stem(p),
                path: p.clone(),
            });
        }
        // (scenarios deeper down would be left out without a word)
        for sub in inside.iter().filter(|p| p.is_dir()) {
            if read(sub)?.iter().any(toml) {
                return Err(Error::file(
                    sub,
                    format!(
                        "holds scenario files (*.toml) below a set: a suite's sets are the \
                         sub-directories of {} and nothing deeper is read; move them into a \
                         set, or run the suite on {}",
                        dir.display(),
                        d.display()
                    ),
                ));
            }
        }
    }
    if out.is_empty() {
        return Err(Error::file(
            dir,
            "no scenario files (*.toml) in it or in its sub-directories",
        ));
    }
    Ok(out)
}

/// The settings that define a suite, stored in `DIR/suite.json` so that it can be resumed.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SuiteSettings {
    /// The suite directory (as given).
    pub dir: PathBuf,
    /// Its problems, in order (what `trial` indexes).
    pub problems: Vec<SuiteProblem>,
    /// Seed of the planners' random streams.
    pub seed: u64,
    /// Planners.
    pub planners: Vec<String>,
    /// Kinematic execution.
    pub kinematic: bool,
    /// Shard `(k, n)`, 1-based k: problems `i` with `i mod n = k - 1`.
    pub shard: Option<(u64, u64)>,
    /// Which runs get an MCAP log.
    pub mcap: McapMode,
    /// Time budget of every plan, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan_time_limit_s: Option<f64>,
}

/// The settings file's name in a suite's output directory.
pub const SETTINGS_FILE: &str = "suite.json";

/// What a suite writes into its output directory besides
/// [`crate::study::runner::RUN_OUTPUTS`] and the journal: what a new suite there removes
/// first, with those.
pub const SUITE_OUTPUTS: [&str; 2] = [SETTINGS_FILE, "sets"];

impl SuiteSettings {
    /// Read a suite output directory's settings, checked as the command line checks its
    /// flags (at least one problem and one planner, a shard `(k, n)` with `1 <= k <= n`, a
    /// plan time limit in range).
    pub fn read(dir: &Path) -> Result<SuiteSettings> {
        let p = dir.join(SETTINGS_FILE);
        let text =
            crate::input::read_to_string(&p, crate::input::InputKind::Text).map_err(|e| {
                Error::file(&p, format!("cannot read (is this a suite directory?): {e}"))
            })?;
        let s: SuiteSettings = serde_json::from_str(&text)
            .map_err(|e| Error::file(&p, format!("not a suite settings file: {e}")))?;
        if s.problems.is_empty() {
            return Err(Error::input(
                &p,
                "problems",
                "no problem: at least one is needed",
            ));
        }
        check_common(&s.planners, s.shard, s.plan_time_limit_s)
            .map_err(|(key, msg)| Error::input(&p, key, msg))?;
        Ok(s)
    }

    /// What identifies the suite's results, stated in its journal's header: its problems
    /// (a SHA-256 of their `<set>/<name>` in order, and their count), the seed, the planners,
    /// the execution, the shard, the plan time limit.
    pub fn identity(&self) -> serde_json::Value {
        use sha2::Digest;
        let mut h = sha2::Sha256::new();
        for p in &self.problems {
            h.update(p.id().as_bytes());
            h.update(b"\n");
        }
        let problems: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
        serde_json::json!({
            "problems_sha256": problems,
            "problems": self.problems.len(),
            "seed": self.seed,
            "planners": self.planners,
            "kinematic": self.kinematic,
            "shard": self.shard,
            "plan_time_limit_s": self.plan_time_limit_s,
        })
    }

    fn write(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)?;
        crate::output::write_atomic(&dir.join(SETTINGS_FILE), (text + "\n").as_bytes())
    }

    /// The study settings of problem `i`: one trial of its scenario.
    fn problem_settings(&self, i: usize) -> Result<StudySettings> {
        let mut s = StudySettings::new(
            self.problems[i].path.clone(),
            1,
            self.seed,
            self.planners.clone(),
            self.kinematic,
            None,
            self.mcap,
        )?;
        s.plan_time_limit_s = self.plan_time_limit_s;
        Ok(s)
    }
}

/// How a suite ended.
#[derive(Debug, Clone)]
pub enum SuiteOutput {
    /// Every problem ran.
    Finished {
        /// All problems together.
        overall: Box<StudySummary>,
        /// Per set, in set order.
        sets: Vec<(String, StudySummary)>,
    },
    /// Cancelled; what finished is in the journal (with an output directory).
    Interrupted {
        /// Problems finished (before and now).
        finished: usize,
        /// Problems of the suite (or shard).
        total: usize,
    },
}

/// Observers are told of each loaded problem too.
pub trait SuiteObserver: Observer {
    /// The problems' scenarios are loaded (`n` of them).
    fn loaded(&mut self, _n: usize) {}
}

impl SuiteObserver for () {}

/// Run the suite `settings` with `options` (`out`: the output directory, `resume`: continue
/// the suite there).
///
/// # Errors
/// A problem's scenario that does not load (its file and field named), an unknown planner,
/// outputs that cannot be written.
pub fn run(
    settings: &SuiteSettings,
    options: &RunOptions,
    observer: &mut impl SuiteObserver,
) -> Result<SuiteOutput> {
    let out = options.out.as_deref();
    if settings.mcap != McapMode::None && out.is_none() {
        return Err(Error::InvalidArgument(
            "MCAP logs need an output directory".into(),
        ));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(resolve_threads(options.threads))
        .build()
        .map_err(|e| Error::Internal(format!("thread pool: {e}")))?;
    let all = shard_indices(settings.problems.len() as u64, settings.shard);
    // every problem's scenario is loaded (and checked) before any runs
    let contexts: Vec<(u64, StudyContext)> = pool.install(|| {
        all.par_iter()
            .map(|&i| {
                let s = settings.problem_settings(i as usize)?;
                Ok((i, context(&s)?))
            })
            .collect::<Result<Vec<_>>>()
    })?;
    observer.loaded(contexts.len());
    let per = settings.planners.len();
    let ctx_of = |i: u64| {
        contexts
            .binary_search_by_key(&i, |(k, _)| *k)
            .ok()
            .map(|k| &contexts[k].1)
    };
    let work = |i: u64| {
        let Some(ctx) = ctx_of(i) else {
            unreachable!("every problem to run has a context");
        };
        let mut trial = ctx.sample(0);
        trial.index = i;
        let mut run = ctx.run_sampled(trial, settings.mcap);
        let id = settings.problems[i as usize].id();
        for r in &mut run.records {
            r.problem = Some(id.clone());
        }
        (ctx, run)
    };
    let ids: Vec<String> = settings.problems.iter().map(SuiteProblem::id).collect();
    let batch = Batch {
        all: &all,
        planners: &settings.planners,
        mcap: settings.mcap,
        identity: settings.identity(),
        seed: settings.seed,
        problems: Some(&ids),
        outputs: &SUITE_OUTPUTS,
        command: "suite",
    };
    let done = match run_batch(&batch, options, observer, |dir| settings.write(dir), work)? {
        Ran::Finished(done) => done,
        Ran::Interrupted { finished, total } => {
            return Ok(SuiteOutput::Interrupted { finished, total });
        }
    };
    let (records, timing) = (done.records, done.timing);
    let Some((_, first)) = contexts.first() else {
        return Err(Error::InvalidArgument(
            "the suite (or shard) has no problems".into(),
        ));
    };
    let first_meta = meta(first, &settings.problem_settings(all[0] as usize)?);
    let suite_meta = |name: &str, file: String, n: usize| {
        let mut m = first_meta.clone();
        m.scenario = name.to_string();
        m.scenario_file = file;
        m.scenario_hash = String::new();
        m.trials_requested = n as u64;
        m.seed = settings.seed;
        m.shard = settings.shard.map(|(k, n)| format!("{k}/{n}"));
        m
    };
    let dir_name = settings.dir.display().to_string();
    let overall = summarize(
        suite_meta("suite", dir_name.clone(), all.len()),
        &records,
        timing.clone(),
        host(),
    );
    let mut sets: Vec<(String, StudySummary)> = Vec::new();
    let mut set_names: Vec<&str> = all
        .iter()
        .map(|&i| settings.problems[i as usize].set.as_str())
        .collect();
    set_names.dedup();
    let date = now_utc();
    for set in set_names {
        let of_set: Vec<TrialRecord> = records
            .iter()
            .filter(|r| {
                r.problem
                    .as_deref()
                    .and_then(|p| p.split_once('/'))
                    .map(|p| p.0)
                    == Some(set)
            })
            .cloned()
            .collect();
        let n = of_set.len() / per.max(1);
        let s = summarize(
            suite_meta(set, format!("{dir_name}/{set}"), n),
            &of_set,
            timing.clone(),
            host(),
        );
        if let Some(dir) = out {
            let d = dir.join("sets").join(set);
            ensure_dir(&d)?;
            write_all(&d, &s, &of_set, &date)?;
        }
        sets.push((set.to_string(), s));
    }
    if let Some(dir) = out {
        write_all(dir, &overall, &records, &date)?;
        if let Some(j) = done.journal {
            j.remove();
        }
    }
    Ok(SuiteOutput::Finished {
        overall: Box::new(overall),
        sets,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discovery_reads_the_top_and_its_sets_and_refuses_scenarios_deeper_down() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir_all(d.join("a/meshes")).unwrap();
        for f in ["top.toml", "a/one.toml", "a/two.toml", "a/meshes/m.obj"] {
            std::fs::write(d.join(f), "").unwrap();
        }
        let found: Vec<(String, String)> = discover(d)
            .unwrap()
            .into_iter()
            .map(|p| (p.set, p.name))
            .collect();
        assert_eq!(found.len(), 3);
        assert!(found.contains(&("a".into(), "two".into())), "{found:?}");
        std::fs::create_dir_all(d.join("a/deeper")).unwrap();
        std::fs::write(d.join("a/deeper/three.toml"), "").unwrap();
        let e = discover(d).unwrap_err().to_string();
        assert!(e.contains("deeper") && e.contains("below a set"), "{e}");
    }
}
