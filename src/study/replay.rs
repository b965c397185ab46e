//! Rebuilding one trial of a study from its record, not from the random stream (`apf-arm plan
//! --from-study DIR --trial N`): the scenario of the study (its SHA-256 checked), the start
//! and goal configurations, the obstacles placed by the jitters the record holds, and the
//! planner's seed; then the trial is run through the same code as in the study and its new
//! record compared field by field with the old (timing fields apart).

use crate::error::{Error, Result};
use crate::math::{Iso3, Joints, Vec3};
use crate::scenario::sample::{Jitter, Trial, place};
use crate::study::export::read_jsonl;
use crate::study::journal::{JOURNAL_FILE, read_journal};
use crate::study::runner::{StudySettings, context};
use crate::study::trial::{McapMode, StudyContext, TrialRecord, TrialRun};
use std::path::Path;

/// A trial rebuilt from its record and run again.
pub struct Replay {
    /// The study's context, with the one planner replayed.
    pub context: StudyContext,
    /// The record as the study wrote it.
    pub recorded: TrialRecord,
    /// The trial run again: its record and its run (for logs).
    pub run: TrialRun,
    /// The fields whose values differ between the two records (timing fields excluded):
    /// `(field, recorded, replayed)`, as JSON text.
    pub differences: Vec<(String, String, String)>,
}

/// The record of trial `trial` and planner `planner` (default: the study's first planner) in
/// the study directory `dir` (`trials.jsonl`, or the journal of an unfinished study).
pub fn find_record(
    dir: &Path,
    settings: &StudySettings,
    trial: u64,
    planner: Option<&str>,
) -> Result<TrialRecord> {
    let planner = planner.unwrap_or_else(|| settings.planners[0].as_str());
    if !settings.planners.iter().any(|p| p == planner) {
        return Err(Error::invalid_argument(format!(
            "--planner {planner}: the study ran {}",
            settings.planners.join(", ")
        )));
    }
    let path = [dir.join("trials.jsonl"), dir.join(JOURNAL_FILE)]
        .into_iter()
        .find(|p| p.exists())
        .ok_or_else(|| {
            Error::file(
                dir,
                "no trials.jsonl or journal.jsonl: not a study directory",
            )
        })?;
    let records = if path.ends_with(JOURNAL_FILE) {
        read_journal(&path)?.1.into_iter().map(|(_, r)| r).collect()
    } else {
        read_jsonl(&path)?
    };
    records
        .into_iter()
        .find(|r| r.trial == trial && r.planner == planner)
        .ok_or_else(|| {
            Error::invalid_argument(format!(
                "--trial {trial}: no record of planner {planner} in {}",
                path.display()
            ))
        })
}

/// Rebuild the trial of `record` in `ctx`'s scenario.
pub fn rebuild(ctx: &StudyContext, record: &TrialRecord) -> Result<Trial> {
    let bad = |why: String| Error::invalid_argument(format!("trial {}: {why}", record.trial));
    let start = record.start.map(Joints::from).ok_or_else(|| {
        bad(format!(
            "the trial was invalid ({}): nothing to replay",
            record.message.as_deref().unwrap_or("no start")
        ))
    })?;
    let placed = record.obstacles.as_ref().ok_or_else(|| {
        bad("the record holds no obstacle placements (written before they were recorded)".into())
    })?;
    let scene = &ctx.scenario.obstacles;
    if placed.len() != scene.len() {
        return Err(bad(format!(
            "the record places {} obstacles, the scenario has {}",
            placed.len(),
            scene.len()
        )));
    }
    let mut obstacles = Vec::with_capacity(scene.len());
    let mut jitters: Vec<Jitter> = Vec::with_capacity(scene.len());
    for (o, p) in scene.iter().zip(placed) {
        if o.name != p.name {
            return Err(bad(format!(
                "the record's obstacle {:?} is {:?} in the scenario",
                p.name, o.name
            )));
        }
        let j = p.jitter();
        obstacles.push(place(o, &j.motion(o)));
        jitters.push(j);
    }
    let yaw = record.pick_yaw_rad.unwrap_or(0.0);
    Ok(Trial {
        index: record.trial,
        start_pose: Iso3::from_parts(
            nalgebra::Translation3::from(Vec3::from(record.pick)),
            crate::robot::ik::down_rotation(yaw),
        ),
        pick_yaw: yaw,
        goal_index: record.goal_index.map(|k| k as usize),
        start: Some(start),
        goal: Joints::from(record.goal),
        obstacles,
        jitters,
        invalid: None,
    })
}

/// Replay trial `trial` of planner `planner` of the study in `dir`.
pub fn replay(dir: &Path, trial: u64, planner: Option<&str>, mcap: McapMode) -> Result<Replay> {
    let mut settings = StudySettings::read(dir)?;
    let recorded = find_record(dir, &settings, trial, planner)?;
    settings.planners = vec![recorded.planner.clone()];
    let context = context(&settings)?;
    let rebuilt = rebuild(&context, &recorded)?;
    let run = context.run_sampled(rebuilt, mcap);
    let replayed = run
        .records
        .first()
        .cloned()
        .ok_or_else(|| Error::Internal("the replay produced no record".into()))?;
    let differences = differences(&recorded, &replayed)?;
    Ok(Replay {
        context,
        recorded,
        run,
        differences,
    })
}

/// The fields (timing apart) whose values differ between two records.
pub fn differences(a: &TrialRecord, b: &TrialRecord) -> Result<Vec<(String, String, String)>> {
    let to = |r: &TrialRecord| serde_json::to_value(r).map_err(Error::Json);
    let (va, vb) = (to(a)?, to(b)?);
    let (Some(oa), Some(ob)) = (va.as_object(), vb.as_object()) else {
        return Ok(Vec::new());
    };
    Ok(oa
        .iter()
        .filter(|(k, _)| k.as_str() != "plan_time_s")
        .filter(|(k, v)| ob.get(*k) != Some(*v))
        .map(|(k, v)| {
            (
                k.clone(),
                v.to_string(),
                ob.get(k).map_or("(absent)".into(), |x| x.to_string()),
            )
        })
        .collect())
}
