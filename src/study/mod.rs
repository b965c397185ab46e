//! Monte-Carlo studies: trials over randomized conveyor picks, every planner on the same
//! trials, executed and checked, summarized with intervals and a failure taxonomy.

pub mod export;
pub mod ompl_log;
pub mod summary;
pub mod trial;
