//! The journal of a running study, `DIR/journal.jsonl`: every finished trial's records, one
//! line each, appended and flushed as the trial finishes, so that an interrupted study can be
//! resumed (`study --resume DIR`) without running its finished trials again. It is removed
//! when the study completes (then `trials.jsonl` holds everything).
//!
//! Its first line is a header, `{"journal": 1, "study": {...}}`: what identifies the study
//! (or suite) the records belong to ([`crate::study::runner::StudySettings::identity`]). On
//! resume the header must agree with the study being resumed (keys missing on either side,
//! as in a journal written before the key was added, are not compared), and every record
//! must be one of its trials: a trial it runs, one of its planners, the planner's seed
//! derived from its seed, in a suite its problem. A journal of another study is refused,
//! naming the journal and the line. A journal without a header (written before headers
//! were) is read with the record checks only.
//!
//! On resume the journal is rewritten with the header and the complete trials only (a torn
//! line of an interrupted write, or a trial missing some planner's record, is dropped):
//! written whole to a temporary file and renamed over the old one, so a crash during the
//! rewrite loses nothing.

use crate::error::{Error, Result};
use crate::output::write_atomic;
use crate::study::export::{NumberedRecords, jsonl, records_of};
use crate::study::trial::{TrialRecord, planner_seed};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The journal's file name in a study directory.
pub const JOURNAL_FILE: &str = "journal.jsonl";

/// The format of the journal's header (its `journal` key).
pub const JOURNAL_FORMAT: u64 = 1;

/// The trials finished before: complete trials only (every planner's record present).
#[derive(Debug, Clone, Default)]
pub struct Finished {
    /// Their records.
    pub records: Vec<TrialRecord>,
    /// Their trial indices.
    pub trials: BTreeSet<u64>,
}

/// What the records of a study directory must be to belong to the study resuming it.
#[derive(Debug, Clone, Copy)]
pub struct Expected<'a> {
    /// The study's identity, as its journal's header states it.
    pub identity: &'a Value,
    /// The trials (or problems) it runs, ascending.
    pub all: &'a [u64],
    /// Its planners.
    pub planners: &'a [String],
    /// The seed the planners' seeds derive from ([`planner_seed`]).
    pub seed: u64,
    /// In a suite: each problem's `<set>/<name>`, by index.
    pub problems: Option<&'a [String]>,
}

/// The header line of a journal of the study `identity`.
fn header(identity: &Value) -> Result<String> {
    let h = serde_json::json!({ "journal": JOURNAL_FORMAT, "study": identity });
    Ok(serde_json::to_string(&h)? + "\n")
}

/// A journal: the identity its header states (none without a header) and its records, each
/// with its line number; a torn last line (an interrupted append) is dropped.
pub fn read_journal(path: &Path) -> Result<(Option<Value>, NumberedRecords)> {
    let text = crate::input::read_to_string(path, crate::input::InputKind::Records)
        .map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
    let first = text.lines().next().unwrap_or_default();
    let identity = match serde_json::from_str::<Value>(first) {
        Ok(Value::Object(mut h)) if h.contains_key("journal") => {
            Some(h.remove("study").unwrap_or(Value::Null))
        }
        _ => None,
    };
    let skip = usize::from(identity.is_some());
    Ok((identity, records_of(path, &text, skip, true)?))
}

/// Check the header's `identity` (line 1 of `path`) against the study's `want`.
fn check_identity(path: &Path, identity: &Value, want: &Value) -> Result<()> {
    let foreign = |msg: String| {
        Error::input(
            path,
            "line 1",
            format!("the journal belongs to another study: {msg}"),
        )
    };
    let (Some(have), Some(want)) = (identity.as_object(), want.as_object()) else {
        return Err(foreign(format!("its header states {identity}")));
    };
    for (k, w) in want {
        if let Some(h) = have.get(k)
            && h != w
        {
            return Err(foreign(format!("its {k} is {h}, this study's {w}")));
        }
    }
    Ok(())
}

/// Check that `r` (line `line` of `path`) is a record of the study `e`.
fn check_record(path: &Path, line: usize, r: &TrialRecord, e: &Expected) -> Result<()> {
    let foreign = |msg: String| {
        Error::input(
            path,
            format!("line {line}"),
            format!("not a record of this study: {msg}"),
        )
    };
    if e.all.binary_search(&r.trial).is_err() {
        return Err(foreign(format!(
            "trial {} is not one of the {} it runs",
            r.trial,
            e.all.len()
        )));
    }
    if !e.planners.contains(&r.planner) {
        return Err(foreign(format!(
            "planner {:?} is not one of its planners ({})",
            r.planner,
            e.planners.join(", ")
        )));
    }
    if let Some(s) = r.planner_seed
        && s != planner_seed(e.seed, r.trial, &r.planner)
    {
        return Err(foreign(format!(
            "planner_seed {s} is not derived from its seed {}",
            e.seed
        )));
    }
    if let Some(ids) = e.problems {
        let want = ids.get(r.trial as usize);
        if r.problem.as_ref() != want {
            return Err(foreign(format!(
                "problem {:?}, where its trial {} is {:?}",
                r.problem.as_deref().unwrap_or_default(),
                r.trial,
                want.map(String::as_str).unwrap_or_default()
            )));
        }
    }
    Ok(())
}

/// What a study directory holds of finished trials: its journal, or (a study that finished
/// and is resumed anyway) its `trials.jsonl`; nothing for a new directory. A trial counts as
/// finished when every one of the planners has its record.
///
/// # Errors
/// An [`Error::Input`] naming the file and the line when a line is not a record, the
/// journal's header is another study's, or a record is not one of `expected`'s (or appears
/// twice).
pub fn finished_trials(dir: &Path, expected: &Expected) -> Result<Finished> {
    let journal = dir.join(JOURNAL_FILE);
    let trials = dir.join("trials.jsonl");
    let (path, lines) = if journal.exists() {
        let (identity, lines) = read_journal(&journal)?;
        if let Some(identity) = &identity {
            check_identity(&journal, identity, expected.identity)?;
        }
        (journal, lines)
    } else if trials.exists() {
        let text = crate::input::read_to_string(&trials, crate::input::InputKind::Records)
            .map_err(|e| Error::file(&trials, format!("cannot read: {e}")))?;
        let lines = records_of(&trials, &text, 0, false)?;
        (trials, lines)
    } else {
        return Ok(Finished::default());
    };
    let mut seen = BTreeMap::<(u64, &str), usize>::new();
    for (line, r) in &lines {
        check_record(&path, *line, r, expected)?;
        if let Some(first) = seen.insert((r.trial, r.planner.as_str()), *line) {
            return Err(Error::input(
                &path,
                format!("line {line}"),
                format!(
                    "trial {} of {} is recorded twice (first on line {first})",
                    r.trial, r.planner
                ),
            ));
        }
    }
    let mut counts = BTreeMap::<u64, usize>::new();
    for (trial, _) in seen.keys() {
        *counts.entry(*trial).or_default() += 1;
    }
    let done: BTreeSet<u64> = counts
        .iter()
        .filter(|(_, c)| **c >= expected.planners.len())
        .map(|(t, _)| *t)
        .collect();
    let records = lines
        .into_iter()
        .map(|(_, r)| r)
        .filter(|r| done.contains(&r.trial))
        .collect();
    Ok(Finished {
        records,
        trials: done,
    })
}

/// An open journal: appends each finished trial's records.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: BufWriter<File>,
}

impl Journal {
    /// Start the journal of `dir` holding exactly the header of the study `identity` and
    /// `finished` (written atomically), open for appending.
    pub fn start(dir: &Path, identity: &Value, finished: &[TrialRecord]) -> Result<Journal> {
        let path = dir.join(JOURNAL_FILE);
        // (what a crash during an earlier rewrite left: the journal itself is whole)
        crate::output::remove_stale_temps(&path);
        let text = header(identity)? + &jsonl(finished)?;
        write_atomic(&path, text.as_bytes())?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|source| Error::Output {
                path: path.clone(),
                source,
            })?;
        Ok(Journal {
            path,
            file: BufWriter::new(file),
        })
    }

    /// Append one trial's records and flush them to the file.
    pub fn append(&mut self, records: &[TrialRecord]) -> Result<()> {
        let text = jsonl(records)?;
        self.file
            .write_all(text.as_bytes())
            .and_then(|_| self.file.flush())
            .map_err(|source| Error::Output {
                path: self.path.clone(),
                source,
            })
    }

    /// The study completed: remove the journal.
    pub fn remove(self) {
        drop(self.file);
        let _ = std::fs::remove_file(&self.path);
    }
}
