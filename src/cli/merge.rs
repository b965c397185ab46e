//! `apf-arm merge DIR... --out DIR`: combine the shards of a study into exactly what an
//! unsharded run writes (apart from timing and host fields); see [`apf_arm::study::merge`].

use super::Exit;
use apf_arm::error::Result;
use apf_arm::study::merge::merge;
use apf_arm::study::summary::table;
use clap::Args;
use std::path::PathBuf;

/// `merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard directories (each written by `study --shard K/N --out DIR`).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where to write the merged study (not one of the shard directories).
    #[arg(long)]
    pub out: PathBuf,
}

/// Run `merge`.
pub fn run(a: MergeArgs) -> Result<Exit> {
    let m = merge(&a.dirs, &a.out)?;
    print!("{}", table(&m.summary));
    println!("merged {} shards into {}", m.shards, a.out.display());
    Ok(Exit::Ok)
}
