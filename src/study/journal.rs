//! The journal of a running study, `DIR/journal.jsonl`: every finished trial's records, one
//! line each, appended and flushed as the trial finishes, so that an interrupted study can be
//! resumed (`study --resume DIR`) without running its finished trials again. It is removed
//! when the study completes (then `trials.jsonl` holds everything).
//!
//! On resume the journal is rewritten with the complete trials only (a torn line of an
//! interrupted write, or a trial missing some planner's record, is dropped): written whole to
//! a temporary file and renamed over the old one, so a crash during the rewrite loses nothing.

use crate::error::{Error, Result};
use crate::output::write_atomic;
use crate::study::export::{jsonl, read_jsonl};
use crate::study::trial::TrialRecord;
use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The journal's file name in a study directory.
pub const JOURNAL_FILE: &str = "journal.jsonl";

/// The trials finished before: complete trials only (every planner's record present).
#[derive(Debug, Clone, Default)]
pub struct Finished {
    /// Their records.
    pub records: Vec<TrialRecord>,
    /// Their trial indices.
    pub trials: BTreeSet<u64>,
}

/// What a study directory holds of finished trials: its journal, or (a study that finished
/// and is resumed anyway) its `trials.jsonl`; nothing for a new directory. A trial counts as
/// finished when every one of `planners` has its record.
pub fn finished_trials(dir: &Path, planners: usize) -> Result<Finished> {
    let journal = dir.join(JOURNAL_FILE);
    let trials = dir.join("trials.jsonl");
    let mut records = if journal.exists() {
        read_jsonl(&journal)?
    } else if trials.exists() {
        read_jsonl(&trials)?
    } else {
        Vec::new()
    };
    let mut counts = BTreeMap::<u64, usize>::new();
    for r in &records {
        *counts.entry(r.trial).or_default() += 1;
    }
    let done: BTreeSet<u64> = counts
        .iter()
        .filter(|(_, c)| **c >= planners)
        .map(|(t, _)| *t)
        .collect();
    records.retain(|r| done.contains(&r.trial));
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
    /// Start the journal of `dir` holding exactly `finished` (written atomically), open for
    /// appending.
    pub fn start(dir: &Path, finished: &[TrialRecord]) -> Result<Journal> {
        let path = dir.join(JOURNAL_FILE);
        // (what a crash during an earlier rewrite left: the journal itself is whole)
        crate::output::remove_stale_temps(&path);
        write_atomic(&path, jsonl(finished)?.as_bytes())?;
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
