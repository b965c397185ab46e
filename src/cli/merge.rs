//! `apf-arm merge DIR... --out DIR`: combine the shards of a study into exactly what an
//! unsharded run writes (apart from timing and host fields).

use super::Outcome;
use super::study::{StudySettings, context, meta, now_utc, read_settings, shard_indices};
use crate::error::{Error, Result};
use crate::output::{ensure_dir, write_atomic};
use crate::study::export::{read_jsonl, sort_records, write_all};
use crate::study::summary::{Timing, host, summarize, table};
use clap::Args;
use std::collections::BTreeSet;
use std::path::PathBuf;

/// `merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard directories (each written by `study --shard K/N --out DIR`).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where to write the merged study.
    #[arg(long)]
    pub out: PathBuf,
}

/// Run `merge`.
pub fn run(a: MergeArgs) -> Result<Outcome> {
    let mut base: Option<StudySettings> = None;
    let mut shards = BTreeSet::new();
    let mut records = Vec::new();
    let mut wall = 0.0;
    let mut run = 0;
    for d in &a.dirs {
        let s = read_settings(d)?;
        if d.join("journal.jsonl").exists() {
            return Err(Error::file(
                d,
                "this shard was interrupted: finish it with `apf-arm study --resume` first",
            ));
        }
        let unsharded = StudySettings {
            shard: None,
            ..s.clone()
        };
        match &base {
            None => base = Some(unsharded),
            Some(b) if *b != unsharded => {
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
        records.extend(read_jsonl(&d.join("trials.jsonl"))?);
        if let Ok(text) = std::fs::read_to_string(d.join("summary.json"))
            && let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
        {
            wall += v["timing"]["wall_time_s"].as_f64().unwrap_or(0.0);
            run += v["timing"]["trials_run"].as_u64().unwrap_or(0);
        }
    }
    let settings = base.ok_or_else(|| Error::usage("no shard directories given"))?;
    let n = shards.iter().next().map_or(0, |s| s.1);
    if shards.iter().any(|s| s.1 != n) || shards.len() as u64 != n {
        let have: Vec<String> = shards.iter().map(|(k, n)| format!("{k}/{n}")).collect();
        return Err(Error::usage(format!(
            "incomplete set of shards: have {}, need all {n} of {n}",
            have.join(", ")
        )));
    }
    let expected: BTreeSet<u64> = shard_indices(settings.trials, None).into_iter().collect();
    let got: BTreeSet<u64> = records.iter().map(|r| r.trial).collect();
    if expected != got {
        return Err(Error::usage(format!(
            "the shards hold {} trials, the study has {}",
            got.len(),
            expected.len()
        )));
    }
    let ctx = context(&settings)?;
    sort_records(&mut records, &settings.planners);
    let timing = Timing {
        wall_time_s: wall,
        trials_per_s: if wall > 0.0 { run as f64 / wall } else { 0.0 },
        threads: 0,
        trials_run: run,
    };
    let summary = summarize(meta(&ctx, &settings), &records, timing, host());
    ensure_dir(&a.out)?;
    let sj = serde_json::to_string_pretty(&settings)
        .map_err(|e| Error::runtime(format!("JSON: {e}")))?;
    write_atomic(&a.out.join("study.json"), (sj + "\n").as_bytes())?;
    write_all(&a.out, &summary, &records, &now_utc())?;
    print!("{}", table(&summary));
    println!("merged {} shards into {}", n, a.out.display());
    Ok(Outcome::Ok)
}
