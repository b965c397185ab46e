//! Monte-Carlo studies: trials over randomized conveyor picks, every planner on the same
//! trials, executed and checked, summarized with intervals and a failure taxonomy.
//!
//! - [`trial`]: one trial (sample it, then plan, execute and check with every planner) and
//!   its records;
//! - [`runner`]: a whole study on a thread pool, with an observer, cancellation, the journal
//!   ([`journal`]) that makes it resumable, and MCAP logs of the runs asked for;
//! - [`summary`]: success rates with Wilson intervals, the failure taxonomy, paired
//!   comparisons;
//! - [`export`]: `trials.jsonl`, `trials.csv`, `summary.json`, `study.log` (OMPL's
//!   benchmark log, [`ompl_log`]);
//! - [`merge`]: the shards of a study into what one run writes;
//! - [`suite`]: fixed problems (one scenario file each, in sets), every planner on each, on
//!   the same pool, journal and outputs as a study (a study is a suite whose problems are
//!   sampled).

pub mod export;
pub mod journal;
pub mod merge;
pub mod ompl_log;
pub mod replay;
pub mod runner;
pub mod suite;
pub mod summary;
pub mod trial;
