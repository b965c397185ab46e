//! Study outputs: `trials.jsonl`, `trials.csv`, `summary.json`, `study.log` (OMPL's benchmark
//! log format, for `ompl_benchmark_statistics.py` and Planner Arena). Every file is written
//! atomically.

use crate::error::{Error, Result};
use crate::output::write_atomic;
use crate::study::ompl_log::{OmplLog, OmplPlanner, PropType, PropValue};
use crate::study::summary::StudySummary;
use crate::study::trial::{Outcome, TrialRecord};
use std::path::Path;

/// Sort records by trial, then by the planners' report order.
pub fn sort_records(records: &mut [TrialRecord], planners: &[String]) {
    let rank = |p: &str| planners.iter().position(|x| x == p).unwrap_or(usize::MAX);
    records.sort_by(|a, b| {
        a.trial
            .cmp(&b.trial)
            .then(rank(&a.planner).cmp(&rank(&b.planner)))
    });
}

/// `trials.jsonl` text: one record per line.
pub fn jsonl(records: &[TrialRecord]) -> Result<String> {
    let mut s = String::new();
    for r in records {
        s.push_str(&serde_json::to_string(r)?);
        s.push('\n');
    }
    Ok(s)
}

/// Read a `trials.jsonl`: every line a record. Written whole and renamed into place, it has
/// no torn line: a line cut short (the file truncated) or any other bad line is an error
/// naming the file and the line.
pub fn read_jsonl(path: &Path) -> Result<Vec<TrialRecord>> {
    let text = crate::input::read_to_string(path, crate::input::InputKind::Records)
        .map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
    Ok(records_of(path, &text, 0, false)?
        .into_iter()
        .map(|(_, r)| r)
        .collect())
}

/// Records, each with its line number in its file (1-based).
pub type NumberedRecords = Vec<(usize, TrialRecord)>;

/// The records of the JSON-lines text `text` of the file `path` from its line `skip + 1` on,
/// each with its line number (1-based); blank lines are skipped. A last line without its
/// newline that is not a record (an interrupted append) is dropped when `torn_ok` (a
/// journal), an error otherwise.
pub(crate) fn records_of(
    path: &Path,
    text: &str,
    skip: usize,
    torn_ok: bool,
) -> Result<NumberedRecords> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::with_capacity(lines.len());
    for (i, l) in lines.iter().enumerate().skip(skip) {
        if l.trim().is_empty() {
            continue;
        }
        let torn = i + 1 == lines.len() && !text.ends_with('\n');
        match serde_json::from_str::<TrialRecord>(l) {
            Ok(r) => out.push((i + 1, r)),
            Err(_) if torn && torn_ok => break,
            Err(e) => {
                let cut = if torn {
                    " (the line is cut short: the file is incomplete)"
                } else {
                    ""
                };
                return Err(Error::input(
                    path,
                    format!("line {}", i + 1),
                    format!("not a trial record{cut}: {e}"),
                ));
            }
        }
    }
    Ok(out)
}

fn opt<T: ToString>(v: &Option<T>) -> String {
    v.as_ref().map_or(String::new(), |x| x.to_string())
}

/// `trials.csv` text.
pub fn csv(records: &[TrialRecord]) -> Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let header = [
        "trial",
        "planner",
        "outcome",
        "status",
        "pick_x_m",
        "pick_y_m",
        "pick_z_m",
        "pick_yaw_rad",
        "goal_index",
        "planner_seed",
        "start_1",
        "start_2",
        "start_3",
        "start_4",
        "start_5",
        "start_6",
        "goal_1",
        "goal_2",
        "goal_3",
        "goal_4",
        "goal_5",
        "goal_6",
        "plan_time_s",
        "iterations",
        "field_evaluations",
        "joint_increment_rad",
        "ee_path_length_m",
        "planned_min_clearance_m",
        "collision",
        "first_contact_t_s",
        "first_contact_link",
        "first_contact_obstacle",
        "first_contact_depth_m",
        "contact_intervals",
        "contact_time_s",
        "max_penetration_m",
        "max_penetration_t_s",
        "max_penetration_link",
        "max_penetration_obstacle",
        "uncertified_pieces",
        "min_clearance_m",
        "min_clearance_certified_m",
        "min_floor_clearance_m",
        "min_self_clearance_m",
        "max_tracking_error_rad",
        "exec_duration_s",
        "message",
        "obstacles",
    ];
    let err = |e: csv::Error| Error::Csv(e.to_string());
    w.write_record(header).map_err(err)?;
    for r in records {
        let mut row: Vec<String> = vec![
            r.trial.to_string(),
            r.planner.clone(),
            r.outcome.as_str().into(),
            r.status.clone(),
        ];
        row.extend(r.pick.iter().map(|x| x.to_string()));
        row.extend([
            opt(&r.pick_yaw_rad),
            opt(&r.goal_index),
            opt(&r.planner_seed),
        ]);
        match r.start {
            Some(q) => row.extend(q.iter().map(|x| x.to_string())),
            None => row.extend(std::iter::repeat_n(String::new(), 6)),
        }
        row.extend(r.goal.iter().map(|x| x.to_string()));
        row.extend([
            opt(&r.plan_time_s),
            opt(&r.iterations),
            opt(&r.field_evaluations),
            opt(&r.joint_increment_rad),
            opt(&r.ee_path_length_m),
            opt(&r.planned_min_clearance_m),
            opt(&r.collision),
            opt(&r.first_contact_t),
            opt(&r.first_contact_link),
            opt(&r.first_contact_obstacle),
            opt(&r.first_contact_depth_m),
            opt(&r.contact_intervals),
            opt(&r.contact_time_s),
            opt(&r.max_penetration_m),
            opt(&r.max_penetration_t_s),
            opt(&r.max_penetration_link),
            opt(&r.max_penetration_obstacle),
            opt(&r.uncertified_pieces),
            opt(&r.min_clearance_m),
            opt(&r.min_clearance_certified_m),
            opt(&r.min_floor_clearance_m),
            opt(&r.min_self_clearance_m),
            opt(&r.max_tracking_error_rad),
            opt(&r.exec_duration_s),
            opt(&r.message),
            match &r.obstacles {
                Some(o) => serde_json::to_string(o).map_err(|e| Error::Csv(e.to_string()))?,
                None => String::new(),
            },
        ]);
        w.write_record(&row).map_err(err)?;
    }
    let bytes = w.into_inner().map_err(|e| Error::Csv(e.to_string()))?;
    String::from_utf8(bytes).map_err(|e| Error::Csv(e.to_string()))
}

/// The OMPL benchmark log of a study: one "planner" per planner, one run per valid trial.
pub fn ompl_log(summary: &StudySummary, records: &[TrialRecord], date: &str) -> OmplLog {
    let mut log = OmplLog::new(
        format!(
            "apf-arm_{}",
            summary.meta.scenario.replace(char::is_whitespace, "_")
        ),
        date,
    );
    log.library = "apf-arm".into();
    log.version = summary.meta.version.clone();
    log.host = summary.host.hostname.clone();
    log.cpu = summary.host.cpu.clone();
    log.seed = summary.seed;
    log.run_count = summary.valid_trials;
    log.total_time_s = summary.timing.wall_time_s;
    let props: Vec<(String, PropType)> = vec![
        ("time".into(), PropType::Real),
        ("solved".into(), PropType::Boolean),
        ("success".into(), PropType::Boolean),
        ("collision".into(), PropType::Boolean),
        ("iterations".into(), PropType::Integer),
        ("field evaluations".into(), PropType::Integer),
        ("joint increment".into(), PropType::Real),
        ("path length".into(), PropType::Real),
        ("clearance".into(), PropType::Real),
        ("trial".into(), PropType::Integer),
    ];
    for name in &summary.meta.planners {
        let mut runs = Vec::new();
        for r in records
            .iter()
            .filter(|r| &r.planner == name && r.outcome != Outcome::Invalid)
        {
            runs.push(vec![
                r.plan_time_s.map(PropValue::Real),
                Some(PropValue::Bool(r.status == "reached")),
                Some(PropValue::Bool(r.outcome == Outcome::Success)),
                r.collision.map(PropValue::Bool),
                r.iterations.map(|x| PropValue::Int(x as i64)),
                r.field_evaluations.map(|x| PropValue::Int(x as i64)),
                r.joint_increment_rad.map(PropValue::Real),
                r.ee_path_length_m.map(PropValue::Real),
                r.min_clearance_m.map(PropValue::Real),
                Some(PropValue::Int(r.trial as i64)),
            ]);
        }
        log.planners.push(OmplPlanner {
            name: name.clone(),
            common: Vec::new(),
            properties: props.clone(),
            runs,
        });
    }
    log
}

/// Write every output of a study into `dir`.
pub fn write_all(
    dir: &Path,
    summary: &StudySummary,
    records: &[TrialRecord],
    date: &str,
) -> Result<()> {
    write_atomic(&dir.join("trials.jsonl"), jsonl(records)?.as_bytes())?;
    write_atomic(&dir.join("trials.csv"), csv(records)?.as_bytes())?;
    let s = serde_json::to_string_pretty(summary)?;
    write_atomic(&dir.join("summary.json"), (s + "\n").as_bytes())?;
    let log = ompl_log(summary, records, date)
        .to_log_string()
        .map_err(|e| Error::OmplLog(format!("{e:?}")))?;
    write_atomic(&dir.join("study.log"), log.as_bytes())?;
    Ok(())
}
