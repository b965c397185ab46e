//! The command line: one file per subcommand, each parsing its arguments, calling the library
//! and printing; each returns an [`Exit`] (or an error) that `main` maps to the exit code
//! (0 ok, 1 runtime failure, 2 bad input or usage, 130 interrupted).
//!
//! The subcommand files import this file's shared helpers; `suite` also reuses `study`'s
//! shard and MCAP flags.

pub mod import;
pub mod inspect;
pub mod merge;
pub mod plan;
pub mod reproduce;
pub mod robot;
pub mod study;
pub mod suite;

use apf_arm::error::{Error, Result};
use apf_arm::math::{DOF, Joints};
use clap::{Parser, Subcommand};

/// apf-arm: evaluate real-time obstacle avoidance of a 6-DOF arm (the improved joint-space
/// APF of Chen et al. 2023, its baselines, RRT-Connect) in a headless physics world.
///
/// Units: metres and radians on the command line and in JSON output.
#[derive(Debug, Parser)]
#[command(name = "apf-arm", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// Directories searched for the URDF's `package://` mesh URIs after a scenario's own
    /// `packages` (each a package directory or a directory holding packages; repeat the flag
    /// or separate with `:`).
    #[arg(long, global = true, value_delimiter = ':', value_name = "DIR")]
    pub package_path: Vec<std::path::PathBuf>,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Robot kinematics: forward (fk) and inverse (ik).
    #[command(subcommand)]
    Robot(robot::RobotCommand),
    /// Show a scenario as resolved: configurations after IK, obstacles, sphere envelopes.
    Inspect(inspect::InspectArgs),
    /// Plan a scenario with one planner and report status, counts, time and path metrics.
    Plan(plan::PlanArgs),
    /// Reproduce the paper's experiments (sphere, beam): every planner timed side by side,
    /// the paper's tables beside ours; --out DIR writes a report with figures.
    Reproduce(reproduce::ReproduceArgs),
    /// Monte-Carlo study: randomized conveyor picks, paired planners, success rates.
    Study(study::StudyArgs),
    /// Combine the shards of a study into what an unsharded run writes.
    Merge(merge::MergeArgs),
    /// Fixed problems (one scenario file each, sets = sub-directories, e.g. an imported
    /// MotionBenchMaker set): every planner on each, executed and checked, summarized.
    Suite(suite::SuiteArgs),
    /// Turn another tool's problem set into scenario files (mbm: MotionBenchMaker).
    #[command(subcommand)]
    Import(import::ImportCommand),
}

/// How a command ended, when it did not fail with an [`Error`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Done (exit 0).
    Ok,
    /// Ran, but the result is a failure the user should see in the exit code (exit 1):
    /// a plan that did not reach its goal, a study with no valid trial.
    Failed,
    /// Stopped by Ctrl-C; finished work was kept (exit 130).
    Interrupted,
}

impl Exit {
    /// The process exit code.
    pub fn code(self) -> u8 {
        match self {
            Exit::Ok => 0,
            Exit::Failed => 1,
            Exit::Interrupted => 130,
        }
    }
}

/// The process exit code of an error: 2 for bad input, bad arguments and outputs that cannot
/// be written (the user's to fix), 1 for a failure while running.
pub fn error_code(e: &Error) -> u8 {
    match e {
        Error::Input { .. }
        | Error::UnknownPlanner { .. }
        | Error::DuplicatePlanner(_)
        | Error::InvalidArgument(_)
        | Error::Output { .. } => 2,
        Error::Json(_)
        | Error::Csv(_)
        | Error::OmplLog(_)
        | Error::Plot(_)
        | Error::Recorder(_)
        | Error::Internal(_) => 1,
    }
}

/// A usage error (bad flag or argument): exit code 2.
pub fn usage(msg: impl Into<String>) -> Error {
    Error::InvalidArgument(msg.into())
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> Result<Exit> {
    apf_arm::robot::link_mesh::set_package_path(cli.package_path);
    match cli.command {
        Command::Robot(c) => robot::run(c),
        Command::Inspect(a) => inspect::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Reproduce(a) => reproduce::run(a),
        Command::Study(a) => study::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Suite(a) => suite::run(a),
        Command::Import(c) => import::run(c),
    }
}

/// Check a comma-separated list of numbers given to `flag` and turn it into a joint vector.
pub fn joints_arg(flag: &str, v: &[f64]) -> Result<Joints> {
    let a: [f64; DOF] = fixed_arg(flag, v, "one angle per joint, rad")?;
    Ok(Joints::from(a))
}

/// Check a comma-separated list of `N` finite numbers given to `flag`.
pub fn fixed_arg<const N: usize>(flag: &str, v: &[f64], what: &str) -> Result<[f64; N]> {
    if v.len() != N {
        return Err(usage(format!(
            "{flag}: expected {N} comma-separated numbers ({what}), got {}",
            v.len()
        )));
    }
    let mut out = [0.0; N];
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(usage(format!(
                "{flag}: value {} is not a finite number",
                i + 1
            )));
        }
        out[i] = *x;
    }
    Ok(out)
}

/// Print `value` as pretty JSON on stdout.
pub fn print_json(value: &serde_json::Value) -> Result<()> {
    let s = serde_json::to_string_pretty(value)?;
    println!("{s}");
    Ok(())
}

/// An error about the planners named by `flag`, as a usage error naming the flag.
pub fn planner_flag(flag: &str, e: Error) -> Error {
    match e {
        Error::UnknownPlanner { .. } | Error::DuplicatePlanner(_) => usage(format!("{flag}: {e}")),
        e => e,
    }
}
