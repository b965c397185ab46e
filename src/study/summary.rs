//! The summary of a study: per planner, success rate with a Wilson 95 % interval, a failure
//! taxonomy, percentiles of plan time and path metrics; paired comparisons of the planners on
//! the same trials (difference of success rates with Newcombe's interval, McNemar's exact
//! test); and what it takes to rerun it (seed, scenario hash, version).
//!
//! # What varies between runs of the same study
//!
//! Exactly these fields of `summary.json` depend on the run rather than on the scenario and
//! seed, and nothing else does (whatever the thread count, sharding or resumption):
//!
//! - `timing` (wall time, trials per second, threads, trials run by this invocation),
//! - `host` (host name, CPU model, logical CPUs),
//! - `planners[].plan_time_s` (percentiles of the planners' measured wall time).
//!
//! In `trials.jsonl` and `trials.csv` only `plan_time_s` varies; in `study.log` the host
//! (`Running on`), the date (`Starting at`), the CPU block, the seconds spent collecting the
//! data and the `time` property of each run.

use crate::stats::{Summary, Z_95, mcnemar, paired_difference_counts, wilson_interval};
use crate::study::trial::{Outcome, TrialRecord};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A sample summary in JSON (the keys `p50`, `p95`, `p99`, `max`, `mean`, `n`).
pub type Dist = Option<Summary>;

/// One planner's results.
#[derive(Debug, Clone, Serialize)]
pub struct PlannerSummary {
    /// Planner name.
    pub planner: String,
    /// Valid trials it ran on.
    pub trials: u64,
    /// Successes: reached and nothing touched as executed.
    pub successes: u64,
    /// `successes / trials`.
    pub success_rate: f64,
    /// Wilson 95 % interval of the success rate.
    pub ci95: [f64; 2],
    /// Failures by category (every category listed, zeros included).
    pub failures: BTreeMap<String, u64>,
    /// Plan time, s (a timing field: varies between runs).
    pub plan_time_s: Dist,
    /// Iterations.
    pub iterations: Dist,
    /// Field evaluations (APF) or validity checks.
    pub field_evaluations: Dist,
    /// Joint increment of reached plans, rad.
    pub joint_increment_rad: Dist,
    /// Tool path length of reached plans, m.
    pub ee_path_length_m: Dist,
    /// Minimum clearance as executed of reached plans, m.
    pub min_clearance_m: Dist,
    /// Largest tracking error of executed plans, rad.
    pub max_tracking_error_rad: Dist,
    /// Executed runs whose continuous check left a piece of the motion uncertified (see
    /// `uncertified_pieces` in the records; 0 as a rule).
    pub runs_uncertified: u64,
    /// Deepest observed penetration of the runs that collided, m.
    pub max_penetration_m: Dist,
}

/// Two planners on the same valid trials.
#[derive(Debug, Clone, Serialize)]
pub struct Pairwise {
    /// First planner.
    pub a: String,
    /// Second planner.
    pub b: String,
    /// Trials both succeeded on.
    pub both: u64,
    /// Trials only `a` succeeded on.
    pub only_a: u64,
    /// Trials only `b` succeeded on.
    pub only_b: u64,
    /// Trials neither succeeded on.
    pub neither: u64,
    /// Success rate of `a` minus that of `b`.
    pub difference: f64,
    /// Newcombe's 95 % interval of the difference (paired, method 10).
    pub difference_ci95: [f64; 2],
    /// McNemar's exact two-sided p-value on the discordant trials.
    pub mcnemar_p: f64,
}

/// The study's identity: what it takes to rerun it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyMeta {
    /// Scenario name.
    pub scenario: String,
    /// Scenario file as given.
    pub scenario_file: String,
    /// SHA-256 of the scenario file.
    pub scenario_hash: String,
    /// Study seed.
    pub seed: u64,
    /// Trials requested (all shards together).
    pub trials_requested: u64,
    /// Planners, in report order.
    pub planners: Vec<String>,
    /// `physics` or `kinematic`.
    pub execution: String,
    /// apf-arm version.
    pub version: String,
    /// `K/N` when this is one shard, None for a whole study.
    pub shard: Option<String>,
}

/// Timing fields (vary between runs).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct Timing {
    /// Wall time of the study, s (of this invocation; of all shards together after a merge).
    pub wall_time_s: f64,
    /// Trials per second (`trials_run / wall_time_s`).
    pub trials_per_s: f64,
    /// Worker threads (after a merge, the sum over the shards: the threads that ran the
    /// study at once if the shards ran side by side).
    pub threads: usize,
    /// Trials run by this invocation: fewer than `trials` when `--resume` found some
    /// finished (after a merge, the sum over the shards of the trials run by the invocation
    /// that finished each shard).
    #[serde(default)]
    pub trials_run: u64,
    /// After a merge, how many shards were merged (absent otherwise): `wall_time_s`,
    /// `threads` and `trials_run` are then sums over them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shards_merged: Option<u64>,
}

/// Host fields (vary between machines).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct Host {
    /// Host name.
    pub hostname: String,
    /// CPU model.
    pub cpu: String,
    /// Logical CPUs.
    pub cpus: usize,
}

/// `summary.json`. Everything except `timing`, `host` and `planners[].plan_time_s` is the
/// same for the same scenario and seed (see the module documentation).
#[derive(Debug, Clone, Serialize)]
pub struct StudySummary {
    /// Trials run (all, valid or not).
    pub trials: u64,
    /// Trials valid for planning.
    pub valid_trials: u64,
    /// Invalid trials.
    pub invalid_trials: u64,
    /// Invalid trials by reason.
    pub invalid_reasons: BTreeMap<String, u64>,
    /// Study seed.
    pub seed: u64,
    /// Identity.
    pub meta: StudyMeta,
    /// Per planner.
    pub planners: Vec<PlannerSummary>,
    /// Every pair of planners.
    pub pairwise: Vec<Pairwise>,
    /// Timing (varies).
    pub timing: Timing,
    /// Host (varies).
    pub host: Host,
}

fn dist<F: Fn(&TrialRecord) -> Option<f64>>(rs: &[&TrialRecord], f: F) -> Dist {
    let v: Vec<f64> = rs.iter().filter_map(|r| f(r)).collect();
    Summary::of(&v)
}

/// Summarize `records` (any order; sorted here by trial then planner order).
pub fn summarize(
    meta: StudyMeta,
    records: &[TrialRecord],
    timing: Timing,
    host: Host,
) -> StudySummary {
    let mut trials: BTreeMap<u64, Vec<&TrialRecord>> = BTreeMap::new();
    for r in records {
        trials.entry(r.trial).or_default().push(r);
    }
    let n_trials = trials.len() as u64;
    let mut invalid_reasons: BTreeMap<String, u64> = BTreeMap::new();
    let mut valid: Vec<u64> = Vec::new();
    for (t, rs) in &trials {
        if rs.iter().all(|r| r.outcome == Outcome::Invalid) {
            let why = rs
                .first()
                .and_then(|r| r.message.clone())
                .unwrap_or_else(|| "invalid".into());
            // Group by the reason's head ("pick unreachable: ..." -> "pick unreachable").
            let key = why
                .split(':')
                .next()
                .unwrap_or("invalid")
                .trim()
                .to_string();
            *invalid_reasons.entry(key).or_default() += 1;
        } else {
            valid.push(*t);
        }
    }
    let success = |planner: &str, t: u64| -> bool {
        trials[&t]
            .iter()
            .any(|r| r.planner == planner && r.outcome == Outcome::Success)
    };
    let mut planners = Vec::new();
    for name in &meta.planners {
        let rs: Vec<&TrialRecord> = valid
            .iter()
            .flat_map(|t| trials[t].iter().copied())
            .filter(|r| &r.planner == name)
            .collect();
        let n = rs.len() as u64;
        let successes = rs.iter().filter(|r| r.outcome == Outcome::Success).count() as u64;
        let (lo, hi) = wilson_interval(successes, n, Z_95);
        let mut failures = BTreeMap::new();
        for f in Outcome::FAILURES {
            failures.insert(
                f.as_str().to_string(),
                rs.iter().filter(|r| r.outcome == f).count() as u64,
            );
        }
        let reached: Vec<&TrialRecord> = rs
            .iter()
            .copied()
            .filter(|r| r.status == "reached")
            .collect();
        planners.push(PlannerSummary {
            planner: name.clone(),
            trials: n,
            successes,
            success_rate: if n > 0 {
                successes as f64 / n as f64
            } else {
                0.0
            },
            ci95: [lo, hi],
            failures,
            plan_time_s: dist(&rs, |r| r.plan_time_s),
            iterations: dist(&rs, |r| r.iterations.map(|x| x as f64)),
            field_evaluations: dist(&rs, |r| r.field_evaluations.map(|x| x as f64)),
            joint_increment_rad: dist(&reached, |r| r.joint_increment_rad),
            ee_path_length_m: dist(&reached, |r| r.ee_path_length_m),
            min_clearance_m: dist(&reached, |r| r.min_clearance_m),
            max_tracking_error_rad: dist(&reached, |r| r.max_tracking_error_rad),
            runs_uncertified: rs
                .iter()
                .filter(|r| r.uncertified_pieces.unwrap_or(0) > 0)
                .count() as u64,
            max_penetration_m: dist(&rs, |r| r.max_penetration_m),
        });
    }
    let mut pairwise = Vec::new();
    for i in 0..meta.planners.len() {
        for j in i + 1..meta.planners.len() {
            let (a, b) = (&meta.planners[i], &meta.planners[j]);
            let (mut both, mut only_a, mut only_b, mut neither) = (0, 0, 0, 0);
            for &t in &valid {
                match (success(a, t), success(b, t)) {
                    (true, true) => both += 1,
                    (true, false) => only_a += 1,
                    (false, true) => only_b += 1,
                    (false, false) => neither += 1,
                }
            }
            let d = paired_difference_counts(both, only_a, only_b, neither);
            pairwise.push(Pairwise {
                a: a.clone(),
                b: b.clone(),
                both,
                only_a,
                only_b,
                neither,
                difference: d.diff,
                difference_ci95: [d.ci95.0, d.ci95.1],
                mcnemar_p: mcnemar(only_a, only_b).p_value_exact,
            });
        }
    }
    StudySummary {
        trials: n_trials,
        valid_trials: valid.len() as u64,
        invalid_trials: n_trials - valid.len() as u64,
        invalid_reasons,
        seed: meta.seed,
        meta,
        planners,
        pairwise,
        timing,
        host,
    }
}

/// This machine's host fields.
pub fn host() -> Host {
    let hostname = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    Host {
        hostname,
        cpu,
        cpus,
    }
}

/// The summary as a readable table (stdout).
pub fn table(s: &StudySummary) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "study {} (seed {}, {} execution): {} trials, {} valid, {} invalid",
        s.meta.scenario, s.seed, s.meta.execution, s.trials, s.valid_trials, s.invalid_trials
    );
    for (why, n) in &s.invalid_reasons {
        let _ = writeln!(out, "  invalid: {n} {why}");
    }
    let _ = writeln!(
        out,
        "{:<14} {:>8} {:>9} {:>17}  {:>10} {:>10} {:>10}  failures",
        "planner", "success", "rate", "95% CI (Wilson)", "time p50", "time p95", "clear p50"
    );
    for p in &s.planners {
        let ms = |d: &Dist, f: fn(&Summary) -> f64, scale: f64, unit: &str| {
            d.as_ref()
                .map_or("-".to_string(), |x| format!("{:.2}{unit}", f(x) * scale))
        };
        let fails: Vec<String> = p
            .failures
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        let _ = writeln!(
            out,
            "{:<14} {:>8} {:>8.1}% {:>7.1}%-{:>6.1}%  {:>10} {:>10} {:>10}  {}",
            p.planner,
            format!("{}/{}", p.successes, p.trials),
            p.success_rate * 100.0,
            p.ci95[0] * 100.0,
            p.ci95[1] * 100.0,
            ms(&p.plan_time_s, |x| x.p50, 1e3, "ms"),
            ms(&p.plan_time_s, |x| x.p95, 1e3, "ms"),
            ms(&p.min_clearance_m, |x| x.p50, 1e3, "mm"),
            if fails.is_empty() {
                "-".into()
            } else {
                fails.join(", ")
            }
        );
    }
    for p in s.planners.iter().filter(|p| p.runs_uncertified > 0) {
        let _ = writeln!(
            out,
            "  warning: {}: {} run(s) with pieces of the motion the continuous check could not certify (see uncertified_pieces in the records)",
            p.planner, p.runs_uncertified
        );
    }
    for pw in &s.pairwise {
        let _ = writeln!(
            out,
            "{} vs {}: difference {:+.1} points (95% CI {:+.1} to {:+.1}), only {} {}, only {} {}, McNemar p = {:.4}",
            pw.a,
            pw.b,
            pw.difference * 100.0,
            pw.difference_ci95[0] * 100.0,
            pw.difference_ci95[1] * 100.0,
            pw.a,
            pw.only_a,
            pw.b,
            pw.only_b,
            pw.mcnemar_p
        );
    }
    let t = &s.timing;
    let _ = match t.shards_merged {
        Some(n) => writeln!(
            out,
            "{:.1} s wall, {:.1} trials/s on {} thread(s), summed over the {n} shards, {}",
            t.wall_time_s, t.trials_per_s, t.threads, s.host.cpu
        ),
        None => writeln!(
            out,
            "{:.1} s wall, {:.1} trials/s on {} thread(s), {}",
            t.wall_time_s, t.trials_per_s, t.threads, s.host.cpu
        ),
    };
    out
}
