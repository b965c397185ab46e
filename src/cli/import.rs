//! `apf-arm import mbm ARCHIVE --robot URDF [--srdf F] --out DIR [--force]`: other tools'
//! problem sets as scenario files; see [`apf_arm::import`].

use super::Exit;
use apf_arm::error::Result;
use apf_arm::import::mbm::{self, Settings};
use apf_arm::robot::{srdf, urdf};
use clap::{Args, Subcommand};
use std::path::PathBuf;

/// The importers, one per source format.
#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// MotionBenchMaker's problem archive (problems.tar.bz2: MoveIt planning scenes and
    /// motion-plan requests per set) into one scenario per problem, DIR/<set>/<set>-NNNN.toml,
    /// and DIR/index.json.
    Mbm(MbmArgs),
}

/// `import mbm`.
#[derive(Debug, Args)]
pub struct MbmArgs {
    /// The archive (.tar.bz2), read as it is (not unpacked).
    #[arg(value_name = "ARCHIVE")]
    pub archive: PathBuf,
    /// The robot the problems were made for (URDF): its six revolute joints are looked up by
    /// name in the requests. The scenarios refer to it by a path relative to themselves.
    #[arg(long, value_name = "URDF")]
    pub robot: PathBuf,
    /// The robot's SRDF: its disabled collision pairs are the self pairs not checked.
    #[arg(long, value_name = "SRDF")]
    pub srdf: Option<PathBuf>,
    /// Where to write the scenarios and index.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Replace an earlier import in DIR: the set directories its index.json lists (and those
    /// of this import) are removed before the new ones are written, so DIR holds this import
    /// only. A non-empty DIR without an index.json of `import` is refused.
    #[arg(long)]
    pub force: bool,
}

/// Run `import`.
pub fn run(c: ImportCommand) -> Result<Exit> {
    match c {
        ImportCommand::Mbm(a) => run_mbm(a),
    }
}

fn run_mbm(a: MbmArgs) -> Result<Exit> {
    let robot = urdf::load(&a.robot)?;
    if let Some(p) = &a.srdf {
        // refuse an SRDF that does not fit the robot now, not when each scenario is loaded
        let links: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        let s = srdf::load(p)?;
        s.check_robot(&robot.name)?;
        s.link_pairs(&links)?;
    }
    let settings = Settings {
        arm_joints: robot.joints.iter().map(|j| j.name.clone()).collect(),
        robot: a.robot.clone(),
        srdf: a.srdf.clone(),
        force: a.force,
    };
    let done = mbm::import(&a.archive, &settings, &a.out)?;
    for s in &done.sets {
        println!("{}: {} scenarios", s.set, s.problems);
    }
    if !done.ignored.is_empty() {
        println!(
            "ignored {} archive entries that are neither scene nor request (listed in {})",
            done.ignored.len(),
            mbm::INDEX_FILE
        );
    }
    let meshes = match done.meshes {
        0 => String::new(),
        1 => ", 1 mesh file".to_string(),
        n => format!(", {n} mesh files"),
    };
    println!(
        "imported {} problems in {} sets{meshes} into {} (index: {})",
        done.problems.len(),
        done.sets.len(),
        a.out.display(),
        done.index.display()
    );
    Ok(Exit::Ok)
}
