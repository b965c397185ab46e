//! A [`Reproduction`] as tables: Markdown for `report.md`, aligned text for the terminal.
//! Pure functions of the results; no I/O.

use super::{ExperimentResult, PlannerResult, Reproduction};
use crate::planner::PlanStatus;
use std::fmt::Write as _;

/// Where and how a report was produced (printed at its head).
#[derive(Debug, Clone, Default)]
pub struct Provenance {
    /// The command line.
    pub command: String,
    /// Crate version.
    pub version: String,
    /// Host name.
    pub host: String,
    /// CPU model.
    pub cpu: String,
    /// Date and time, as text.
    pub date: String,
}

/// A table with a header row.
#[derive(Debug, Clone, Default)]
pub struct Table {
    /// Column headings.
    pub header: Vec<String>,
    /// Rows (as many cells as headings).
    pub rows: Vec<Vec<String>>,
}

impl Table {
    fn new(header: &[&str]) -> Table {
        Table {
            header: header.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// As a Markdown (GitHub) table.
    pub fn markdown(&self) -> String {
        let mut s = format!("| {} |\n", self.header.join(" | "));
        s += &format!("|{}\n", "---|".repeat(self.header.len()));
        for r in &self.rows {
            s += &format!("| {} |\n", r.join(" | "));
        }
        s
    }

    /// As aligned plain text for a terminal.
    pub fn text(&self) -> String {
        let n = self.header.len();
        let mut w = vec![0usize; n];
        for r in std::iter::once(&self.header).chain(&self.rows) {
            for (i, c) in r.iter().enumerate().take(n) {
                w[i] = w[i].max(c.chars().count());
            }
        }
        let line = |r: &Vec<String>| {
            let cells: Vec<String> = r
                .iter()
                .enumerate()
                .map(|(i, c)| format!("{c:<width$}", width = w[i]))
                .collect();
            format!("  {}\n", cells.join("  ").trim_end())
        };
        let mut s = line(&self.header);
        s += &format!("  {}\n", "-".repeat(w.iter().sum::<usize>() + 2 * (n - 1)));
        for r in &self.rows {
            s += &line(r);
        }
        s
    }
}

fn dash() -> String {
    "–".to_string()
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.filter(|x| x.is_finite()).map_or_else(dash, f)
}

/// Seconds in the unit that reads best (us, ms or s).
pub fn fmt_time(s: f64) -> String {
    if !s.is_finite() {
        dash()
    } else if s < 1e-3 {
        format!("{:.1} us", s * 1e6)
    } else if s < 1.0 {
        format!("{:.2} ms", s * 1e3)
    } else {
        format!("{s:.3} s")
    }
}

fn fmt_ratio(r: f64) -> String {
    if !r.is_finite() {
        dash()
    } else if r >= 100.0 {
        format!("{r:.0}x")
    } else {
        format!("{r:.2}x")
    }
}

/// "reached", or the status with the planner's note.
fn status(p: &PlannerResult) -> String {
    p.status.as_str().to_string()
}

/// The paper's Table 3 or 6 beside ours: joint angle increment and tool path length.
pub fn metrics_table(e: &ExperimentResult) -> Table {
    let paper = e.paper();
    let mut t = Table::new(&[
        "planner",
        "status",
        "joint increment (rad)",
        "paper (rad)",
        "path length (mm)",
        "paper (mm)",
    ]);
    for p in &e.planners {
        let pm = paper.metrics(&p.planner);
        t.rows.push(vec![
            p.planner.clone(),
            status(p),
            format!("{:.4}", p.metrics.joint_increment_rad),
            opt(pm.map(|m| m.joint_increment_rad), |x| format!("{x:.4}")),
            format!("{:.1}", p.metrics.ee_path_length_m * 1e3),
            opt(pm.map(|m| m.path_length_mm), |x| format!("{x:.1}")),
        ]);
    }
    t
}

/// The paper's Table 4 or 7 beside ours: counts, median plan time, ratios to the improved APF.
pub fn times_table(e: &ExperimentResult) -> Table {
    let paper = e.paper();
    let base_paper = paper.time_s("improved-apf");
    let mut t = Table::new(&[
        "planner",
        "status",
        "iterations",
        "field evaluations",
        "plan time (median)",
        "p95",
        "/ improved",
        "evaluations / improved",
        "paper (MATLAB)",
        "paper / improved",
    ]);
    for p in &e.planners {
        let r = e.ratios.iter().find(|r| r.planner == p.planner);
        let is_base = p.planner == "improved-apf";
        let pt = paper.time_s(&p.planner);
        t.rows.push(vec![
            p.planner.clone(),
            status(p),
            p.iterations.to_string(),
            p.field_evaluations.to_string(),
            fmt_time(p.plan_time.p50),
            fmt_time(p.plan_time.p95),
            if is_base {
                "1x".into()
            } else {
                opt(r.map(|r| r.time_ratio), fmt_ratio)
            },
            if is_base {
                "1x".into()
            } else {
                opt(r.map(|r| r.evaluation_ratio), fmt_ratio)
            },
            opt(pt, |x| format!("{x:.4} s")),
            opt(pt.zip(base_paper).map(|(a, b)| a / b), fmt_ratio),
        ]);
    }
    t
}

/// Clearance and the exact check of the executed plans.
pub fn executed_table(e: &ExperimentResult) -> Table {
    let mut t = Table::new(&[
        "planner",
        "status",
        "planning clearance (mm)",
        "executed",
        "exact clearance (mm)",
        "tracking error (rad)",
        "motion (s)",
    ]);
    for p in &e.planners {
        let x = p.executed.as_ref();
        t.rows.push(vec![
            p.planner.clone(),
            status(p),
            opt(Some(p.metrics.min_clearance_m), |c| {
                format!("{:.1}", c * 1e3)
            }),
            match x {
                None => "not executed".into(),
                Some(x) if x.collision => format!("{}: COLLISION", x.mode),
                Some(x) => format!("{}: clear", x.mode),
            },
            opt(x.map(|x| x.min_clearance_m), |c| format!("{:.1}", c * 1e3)),
            opt(x.map(|x| x.max_tracking_error_rad), |c| format!("{c:.4}")),
            opt(x.map(|x| x.duration_s), |c| format!("{c:.2}")),
        ]);
    }
    t
}

/// Sentences drawn from the results: the evaluation-count reading of the times, and why
/// each planner that did not reach stopped.
pub fn findings(e: &ExperimentResult) -> Vec<String> {
    let mut out = Vec::new();
    let base = e.planner("improved-apf");
    for r in &e.ratios {
        let Some(p) = e.planner(&r.planner) else {
            continue;
        };
        if !matches!(r.planner.as_str(), "sampling-apf" | "numerical-apf") {
            continue;
        }
        let per_eval = r.time_ratio / r.evaluation_ratio;
        out.push(format!(
            "{}: {} the improved APF's median plan time for {} its field evaluations \
             ({} evaluations per iteration over {} iterations, against {} over {}); time per \
             evaluation {} the improved APF's.{}",
            r.planner,
            fmt_ratio(r.time_ratio),
            fmt_ratio(r.evaluation_ratio),
            p.field_evaluations / p.iterations.max(1),
            p.iterations,
            base.map_or(0, |b| b.field_evaluations / b.iterations.max(1)),
            base.map_or(0, |b| b.iterations),
            fmt_ratio(per_eval),
            r.paper_time_ratio
                .map(|x| format!(" The paper measured {} in MATLAB.", fmt_ratio(x)))
                .unwrap_or_default(),
        ));
    }
    for p in &e.planners {
        if p.status != PlanStatus::Reached {
            out.push(format!(
                "{} ended with `{}`{}.",
                p.planner,
                p.status,
                p.message
                    .as_ref()
                    .map(|m| format!(": {m}"))
                    .unwrap_or_default()
            ));
        } else if let Some(x) = p.executed.as_ref().filter(|x| x.collision) {
            out.push(format!(
                "{} reached in the planning model but collided as executed ({}): the sphere \
                 envelope or the tracking let the real geometry touch.",
                p.planner,
                x.first_contact.as_deref().unwrap_or("contact")
            ));
        }
    }
    if let (Some(b), Some(g)) = (base, e.planner("genetic"))
        && b.status == PlanStatus::Reached
        && g.status == PlanStatus::Reached
    {
        out.push(format!(
            "Joint travel: improved APF {:.4} rad, genetic {:.4} rad ({}); the paper had {:.4} \
             and {:.4} rad.",
            b.metrics.joint_increment_rad,
            g.metrics.joint_increment_rad,
            if b.metrics.joint_increment_rad <= g.metrics.joint_increment_rad {
                "the improved APF moves the joints less"
            } else {
                "here the genetic algorithm moves the joints less"
            },
            e.paper().improved.joint_increment_rad,
            e.paper().genetic.joint_increment_rad,
        ));
    }
    out
}

fn mm(p: [f64; 3]) -> String {
    format!("({:.1}, {:.1}, {:.1})", p[0] * 1e3, p[1] * 1e3, p[2] * 1e3)
}

fn experiment_title(e: &ExperimentResult) -> String {
    let p = e.paper();
    format!(
        "{} (paper {}, {}, {})",
        match e.experiment {
            super::Experiment::Sphere => "Sphere",
            super::Experiment::Beam => "Beam",
        },
        p.setup_table,
        p.metrics_table,
        p.times_table
    )
}

/// The terminal version: the three tables per experiment and the findings.
pub fn text(r: &Reproduction) -> String {
    let mut s = String::new();
    for e in &r.experiments {
        let p = e.paper();
        let _ = writeln!(s, "{}", experiment_title(e));
        let _ = writeln!(
            s,
            "scenario {} ({}); {} timed runs per planner, median",
            e.scenario, e.scenario_file, r.repeat
        );
        let _ = writeln!(
            s,
            "\nJoint angle increment and path length ({}):",
            p.metrics_table
        );
        s += &metrics_table(e).text();
        let _ = writeln!(s, "\nRun time ({}):", p.times_table);
        s += &times_table(e).text();
        let _ = writeln!(s, "\nAs executed (exact check of the real link geometry):");
        s += &executed_table(e).text();
        for f in findings(e) {
            let _ = writeln!(s, "- {f}");
        }
        s.push('\n');
    }
    s
}

/// The Markdown report, with the figures `figures` (file names relative to the report)
/// placed under each experiment (`(experiment or "", file, caption)`).
pub fn markdown(
    r: &Reproduction,
    prov: &Provenance,
    figures: &[(String, String, String)],
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Chen et al. 2023, Section 4, reproduced\n");
    let _ = writeln!(
        s,
        "The improved artificial potential field in joint space (Chen, Chen, Ding and Liu, \
         *Appl. Sci.* 2023, 13, 6973) and its baselines, on the paper's two experiments: a \
         ROCR6 arm carries a part from a conveyor pick to a place pose past a sphere (Tables \
         2-4) or a beam (Tables 5-7). Every planner sees the same sphere envelopes and the \
         same start and goal. The paper's numbers stand beside ours.\n"
    );
    let _ = writeln!(s, "- command: `{}`", prov.command);
    let _ = writeln!(
        s,
        "- apf-arm {}, {} timed runs per planner (round-robin, median reported), seed {}",
        prov.version, r.repeat, r.seed
    );
    let _ = writeln!(s, "- host: {} ({}), {}", prov.host, prov.cpu, prov.date);
    let _ = writeln!(
        s,
        "- units: joint angles in rad, lengths in mm, times in the unit shown. Joint angle \
         increment = total joint travel, sum over steps and joints of |dq|; path length = \
         length of the tool's path; planning clearance = smallest arm-point-to-envelope \
         distance; exact clearance = smallest distance between the real link geometry and \
         the true obstacle along the executed motion (physics, continuous check).\n"
    );
    let _ = writeln!(
        s,
        "The paper's times are MATLAB's on an unstated machine; ours are Rust's on the host \
         above. Absolute times do not compare; the ratios to the improved APF do, since each \
         method's time is its count of field evaluations times the cost of one.\n"
    );
    for e in &r.experiments {
        let p = e.paper();
        let _ = writeln!(s, "## {}\n", experiment_title(e));
        let _ = writeln!(
            s,
            "Scenario `{}` (`{}`, sha256 `{}`).\n",
            e.scenario,
            e.scenario_file,
            &e.scenario_hash[..e.scenario_hash.len().min(12)]
        );
        let _ = writeln!(s, "| | ours: tool (mm) | paper (mm) |\n|---|---|---|");
        let _ = writeln!(
            s,
            "| start | {} | ({:.0}, {:.0}, {:.0}) |",
            mm(e.start_tool_m),
            p.start_mm[0],
            p.start_mm[1],
            p.start_mm[2]
        );
        let _ = writeln!(
            s,
            "| goal | {} | ({:.0}, {:.0}, {:.0}) |\n",
            mm(e.goal_tool_m),
            p.goal_mm[0],
            p.goal_mm[1],
            p.goal_mm[2]
        );
        let _ = writeln!(
            s,
            "Start (rad) `{}`, goal (rad) `{}`.\n",
            crate::math::fmt_vec(&e.start, 4),
            crate::math::fmt_vec(&e.goal, 4)
        );
        let _ = writeln!(
            s,
            "### Joint angle increment and path length ({})\n",
            p.metrics_table
        );
        s += &metrics_table(e).markdown();
        let _ = writeln!(s, "\n### Run time ({})\n", p.times_table);
        s += &times_table(e).markdown();
        let _ = writeln!(s, "\n### As executed\n");
        s += &executed_table(e).markdown();
        let _ = writeln!(s, "\n### What the numbers say\n");
        for f in findings(e) {
            let _ = writeln!(s, "- {f}");
        }
        s.push('\n');
        for (exp, file, caption) in figures {
            if exp == e.experiment.as_str() {
                let _ = writeln!(s, "![{caption}]({file})\n\n*{caption}*\n");
            }
        }
    }
    let general: Vec<_> = figures.iter().filter(|(e, _, _)| e.is_empty()).collect();
    if !general.is_empty() {
        let _ = writeln!(s, "## Both experiments\n");
        for (_, file, caption) in general {
            let _ = writeln!(s, "![{caption}]({file})\n\n*{caption}*\n");
        }
    }
    let _ = writeln!(s, "## Parameters\n");
    for e in &r.experiments {
        let _ = writeln!(s, "{} (`{}`):\n", e.experiment.as_str(), e.scenario_file);
        for p in &e.planners {
            let _ = writeln!(s, "- `{}`: `{}`", p.planner, p.params);
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "\nFull results (every number above, and the paths): `results.json`."
    );
    s
}
