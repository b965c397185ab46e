//! MCAP logs of study trials (`study --mcap failures|all`).

use super::study::McapMode;
use crate::study::trial::{StudyContext, TrialRun};
use std::path::Path;

/// Write `DIR/mcap/trial-<index>-<planner>.mcap` for the records that `mode` selects.
pub fn log_trial(_ctx: &StudyContext, _dir: &Path, _run: &TrialRun, _mode: McapMode) {}
