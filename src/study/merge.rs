//! Merging the shards of a study (each run with `--shard K/N` into its own directory) into
//! exactly what an unsharded run writes (apart from timing and host fields).
//!
//! The merge reads only the shard directories: the scenario file need not be at hand (nor at
//! the same path as on the machines that ran the shards); the shards must agree on its
//! SHA-256, the seed, the trial count, the planners and the execution mode, and be the
//! complete set of one shard count, each shard's `trials.jsonl` whole (one record of each
//! planner for each of its trials: a file cut short is refused, naming the shard's file).
//! The output directory may not be one of the shards.

use crate::error::{Error, Result};
use crate::output::ensure_dir;
use crate::study::export::{records_of, sort_records, write_all};
use crate::study::journal::JOURNAL_FILE;
use crate::study::runner::{StudySettings, now_utc, shard_indices};
use crate::study::summary::{StudyMeta, StudySummary, Timing, host, summarize};
use crate::study::trial::TrialRecord;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// What a shard's `summary.json` holds that the merge needs.
#[derive(serde::Deserialize)]
struct ShardSummary {
    meta: StudyMeta,
    #[serde(default)]
    timing: Timing,
}

/// A merged study.
#[derive(Debug, Clone)]
pub struct Merged {
    /// Its settings (as an unsharded study's).
    pub settings: StudySettings,
    /// Its summary.
    pub summary: StudySummary,
    /// Every record, sorted.
    pub records: Vec<TrialRecord>,
    /// How many shards were merged.
    pub shards: u64,
}

/// The records of a shard's `trials.jsonl` (`path`), checked against its settings `s`:
/// exactly one record of each of its planners for each of its trials.
///
/// # Errors
/// An [`Error::Input`] naming the file (and the line) when a line is not a record (a line
/// cut short included), a record is of another trial or planner or appears twice, or
/// records are missing.
fn shard_records(path: &Path, s: &StudySettings) -> Result<Vec<TrialRecord>> {
    let text = crate::input::read_to_string(path, crate::input::InputKind::Records)
        .map_err(|e| Error::file(path, format!("cannot read (did the shard finish?): {e}")))?;
    let lines = records_of(path, &text, 0, false)?;
    let trials: BTreeSet<u64> = s.indices().into_iter().collect();
    let shard = s
        .shard
        .map_or(String::new(), |(k, n)| format!("shard {k}/{n}"));
    let mut seen = BTreeSet::new();
    for (line, r) in &lines {
        let bad = |msg: String| Error::input(path, format!("line {line}"), msg);
        if !trials.contains(&r.trial) {
            return Err(bad(format!("trial {} is not one of {shard}'s", r.trial)));
        }
        if !s.planners.contains(&r.planner) {
            return Err(bad(format!(
                "planner {:?} is not one of the study's ({})",
                r.planner,
                s.planners.join(", ")
            )));
        }
        if !seen.insert((r.trial, r.planner.as_str())) {
            return Err(bad(format!(
                "a second record of trial {} and {}",
                r.trial, r.planner
            )));
        }
    }
    let want = trials.len() * s.planners.len();
    if lines.len() != want {
        return Err(Error::file(
            path,
            format!(
                "{} records, where {shard} has {} trials of {} planner(s): {want} records \
                 (is the file cut short?)",
                lines.len(),
                trials.len(),
                s.planners.len()
            ),
        ));
    }
    Ok(lines.into_iter().map(|(_, r)| r).collect())
}

/// Merge the shard directories `dirs` into `out`: check that they are the complete set of
/// shards of one study, each with its records whole, then write what an unsharded run
/// writes. `out` may not be one of `dirs` (the merge would overwrite a shard).
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Merged> {
    if let Ok(o) = std::fs::canonicalize(out)
        && let Some(d) = dirs
            .iter()
            .find(|d| std::fs::canonicalize(d).is_ok_and(|d| d == o))
    {
        return Err(Error::invalid_argument(format!(
            "--out {}: is the shard directory {} (merging into it would overwrite the shard); \
             merge into another directory",
            out.display(),
            d.display()
        )));
    }
    // (settings and meta with the shard and the scenario path blanked, as the shards must agree)
    let mut base: Option<(StudySettings, StudyMeta)> = None;
    let mut first: Option<((u64, u64), StudySettings, StudyMeta)> = None;
    let mut shards = BTreeSet::new();
    // the first shard's directory and (k, n): every shard has its n
    let mut count: Option<(&PathBuf, (u64, u64))> = None;
    let mut records = Vec::new();
    let (mut wall, mut run, mut threads) = (0.0, 0, 0);
    for d in dirs {
        let s = StudySettings::read(d)?;
        if d.join(JOURNAL_FILE).exists() {
            return Err(Error::file(
                d,
                "this shard was interrupted: finish it with `apf-arm study --resume` first",
            ));
        }
        let sp = d.join("summary.json");
        let text = crate::input::read_to_string(&sp, crate::input::InputKind::Text)
            .map_err(|e| Error::file(&sp, format!("cannot read (did the shard finish?): {e}")))?;
        let summary: ShardSummary = serde_json::from_str(&text)
            .map_err(|e| Error::file(&sp, format!("not a study summary: {e}")))?;
        let key = (
            StudySettings {
                shard: None,
                scenario: Default::default(),
                scenario_absolute: None,
                ..s.clone()
            },
            StudyMeta {
                shard: None,
                scenario_file: String::new(),
                ..summary.meta.clone()
            },
        );
        match &base {
            None => base = Some(key),
            Some(b) if *b != key => {
                return Err(Error::file(
                    d,
                    "not a shard of the same study (scenario, seed, trials, planners or execution differ)",
                ));
            }
            _ => {}
        }
        let shard = s
            .shard
            .ok_or_else(|| Error::file(d, "not a shard (no --shard K/N)"))?;
        if !shards.insert(shard) {
            return Err(Error::file(
                d,
                format!("shard {}/{} given twice", shard.0, shard.1),
            ));
        }
        if let Some((d0, (k0, n0))) = &count
            && *n0 != shard.1
        {
            return Err(Error::file(
                d,
                format!(
                    "shard {}/{}, where {} is shard {k0}/{n0}: the shards have different shard \
                     counts (shards of one study have the same N)",
                    shard.0,
                    shard.1,
                    d0.display()
                ),
            ));
        }
        count.get_or_insert((d, shard));
        if first.as_ref().is_none_or(|(f, _, _)| shard < *f) {
            first = Some((shard, s.clone(), summary.meta.clone()));
        }
        records.extend(shard_records(&d.join("trials.jsonl"), &s)?);
        wall += summary.timing.wall_time_s;
        run += summary.timing.trials_run;
        threads += summary.timing.threads;
    }
    // The merged study is described as shard 1 (the lowest given) describes it.
    let (_, settings, meta) =
        first.ok_or_else(|| Error::invalid_argument("no shard directories given"))?;
    let settings = StudySettings {
        shard: None,
        ..settings
    };
    let meta = StudyMeta {
        shard: None,
        ..meta
    };
    let n = shards.iter().next().map_or(0, |s| s.1);
    if shards.iter().any(|s| s.1 != n) || shards.len() as u64 != n {
        let have: Vec<String> = shards.iter().map(|(k, n)| format!("{k}/{n}")).collect();
        return Err(Error::invalid_argument(format!(
            "incomplete set of shards: have {}, need all {n} of {n}",
            have.join(", ")
        )));
    }
    let expected: BTreeSet<u64> = shard_indices(settings.trials, None).into_iter().collect();
    let got: BTreeSet<u64> = records.iter().map(|r| r.trial).collect();
    if expected != got || records.len() != expected.len() * settings.planners.len() {
        return Err(Error::invalid_argument(format!(
            "the shards hold {} records of {} trials, the study has {} trials of {} planner(s)",
            records.len(),
            got.len(),
            expected.len(),
            settings.planners.len()
        )));
    }
    sort_records(&mut records, &settings.planners);
    let timing = Timing {
        wall_time_s: wall,
        trials_per_s: if wall > 0.0 { run as f64 / wall } else { 0.0 },
        threads,
        trials_run: run,
        shards_merged: Some(n),
    };
    let summary = summarize(meta, &records, timing, host());
    // (as a new study's: never into an unfinished study or over files not a study's)
    crate::study::runner::prepare_output_dir(out, &crate::study::runner::STUDY_OUTPUTS, "study")?;
    ensure_dir(out)?;
    settings.write(out)?;
    write_all(out, &summary, &records, &now_utc())?;
    Ok(Merged {
        settings,
        summary,
        records,
        shards: n,
    })
}
