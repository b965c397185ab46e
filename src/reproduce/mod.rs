//! Reproduction of the paper's sphere and beam experiments (Section 4, Tables 2-7): every
//! planner on the same problem, timed side by side, with the paper's numbers beside ours.
//!
//! This module computes; it does no I/O. [`report`] turns a [`Reproduction`] into Markdown
//! and text tables, [`plots`] into PNG images, and `apf-arm reproduce` writes them.
//!
//! Timing: the planners are run round-robin (`repeat` rounds, each planner once per round),
//! so that a noisy, shared machine slows them alike; the median of the rounds is reported.
//! A planner faster than [`WARM_UP_BELOW_S`] runs once untimed before each timed run, so that
//! its microseconds do not measure the caches the previous planner left cold.
//! The timed runs collect no diagnostics; one extra run per planner does, for the plots and
//! the MCAP log.

pub mod paper;
pub mod plots;
pub mod report;

use crate::math::Joints;
use crate::metrics::PathMetrics;
use crate::planner::{IterationDiag, PlanStatus, Planner, Problem};
use crate::planning_model::PlanningModel;
use crate::robot::kinematics::{KinematicsData, forward_kinematics};
use crate::run::{ExecutionReport, Judge, JudgedWorld, Run, RunExecution, execute_plan, touched};
use crate::scenario::Scenario;
use crate::stats::Summary;
use paper::PaperExperiment;
use serde::Serialize;

/// Planners whose last timed run was shorter than this (s) get one untimed run before each
/// timed one.
pub const WARM_UP_BELOW_S: f64 = 1e-3;

/// The paper's experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Experiment {
    /// A sphere between the pick and the place pose (Tables 2, 3, 4).
    Sphere,
    /// A beam standing on the floor between them (Tables 5, 6, 7).
    Beam,
}

impl Experiment {
    /// Both, in the paper's order.
    pub const ALL: [Experiment; 2] = [Experiment::Sphere, Experiment::Beam];

    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Experiment::Sphere => "sphere",
            Experiment::Beam => "beam",
        }
    }

    /// The scenario file, relative to the scenario directory.
    pub fn scenario_file(self) -> &'static str {
        match self {
            Experiment::Sphere => "sphere.toml",
            Experiment::Beam => "beam.toml",
        }
    }

    /// The paper's numbers.
    pub fn paper(self) -> &'static PaperExperiment {
        match self {
            Experiment::Sphere => &paper::SPHERE,
            Experiment::Beam => &paper::BEAM,
        }
    }
}

/// Settings of a reproduction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Timed runs per planner (the median is reported).
    pub repeat: usize,
    /// Seed of the randomized planners (genetic, RRT-Connect).
    pub seed: u64,
    /// Execute the reached plans and check them exactly.
    pub execute: bool,
}

/// What the exact check of the executed plan found (from its [`ExecutionReport`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExecutionResult {
    /// `physics` or `kinematic`.
    pub mode: String,
    /// Any contact with an obstacle, the floor or the arm itself.
    pub collision: bool,
    /// Smallest distance between the real link geometry and the true obstacles, m.
    pub min_clearance_m: f64,
    /// Largest tracking error, rad.
    pub max_tracking_error_rad: f64,
    /// Duration of the executed motion, s.
    pub duration_s: f64,
    /// What touched what first, if anything did.
    pub first_contact: Option<String>,
}

impl ExecutionResult {
    /// The reproduction's view of an execution report.
    pub fn of(r: &ExecutionReport) -> ExecutionResult {
        ExecutionResult {
            mode: r.mode.to_string(),
            collision: r.collision,
            min_clearance_m: r.min_clearance_m.unwrap_or(f64::INFINITY),
            max_tracking_error_rad: r.max_tracking_error_rad,
            duration_s: r.duration_s,
            first_contact: r.first_contact.as_ref().map(touched),
        }
    }
}

/// One planner on one experiment.
#[derive(Debug, Clone, Serialize)]
pub struct PlannerResult {
    /// The planner's name.
    pub planner: String,
    /// How the plan ended.
    pub status: PlanStatus,
    /// The planner's note on the ending.
    pub message: Option<String>,
    /// Iterations of the plan.
    pub iterations: usize,
    /// Field evaluations (APF) or validity checks (genetic, RRT-Connect).
    pub field_evaluations: usize,
    /// Virtual obstacle activations (improved APF).
    pub virtual_activations: usize,
    /// Worst Jacobian condition number met (Cartesian APF).
    pub worst_condition: Option<f64>,
    /// Median plan wall time over the timed runs, s.
    pub plan_time_s: f64,
    /// Plan wall time over the timed runs (median, percentiles, n), s.
    pub plan_time: Summary,
    /// Metrics of the returned path (the paper's Tables 3 and 6): joint_increment_rad,
    /// ee_path_length_m, min_clearance_m (planning model), max_joint_step_rad, waypoints.
    #[serde(flatten)]
    pub metrics: PathMetrics,
    /// The paper's numbers for this planner and experiment, where it gives any.
    pub paper: Option<PaperValues>,
    /// The executed plan's exact check, when it reached and was executed.
    pub executed: Option<ExecutionResult>,
    /// The parameters used.
    pub params: serde_json::Value,
    /// The joint path (rad).
    #[serde(skip)]
    pub path: Vec<Joints>,
    /// The tool positions along the path (m).
    pub tool_path: Vec<[f64; 3]>,
    /// Per-iteration diagnostics (from the untimed run).
    #[serde(skip)]
    pub diagnostics: Option<Vec<IterationDiag>>,
}

impl PlannerResult {
    /// The plan reached its goal and, if executed, touched nothing.
    pub fn success(&self) -> bool {
        self.status == PlanStatus::Reached && self.executed.as_ref().is_none_or(|e| !e.collision)
    }
}

/// The paper's numbers for one planner on one experiment (SI: the paper's mm converted).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperValues {
    /// Joint angle increment (Table 3 / 6), rad.
    pub joint_increment_rad: Option<f64>,
    /// End-effector path length (Table 3 / 6), m.
    pub ee_path_length_m: Option<f64>,
    /// Run time (Table 4 / 7, MATLAB), s.
    pub time_s: Option<f64>,
}

impl PaperValues {
    /// What the paper gives for `planner` in `paper`, `None` if nothing.
    pub fn of(paper: &PaperExperiment, planner: &str) -> Option<PaperValues> {
        let m = paper.metrics(planner);
        let t = paper.time_s(planner);
        (m.is_some() || t.is_some()).then(|| PaperValues {
            joint_increment_rad: m.map(|m| m.joint_increment_rad),
            ee_path_length_m: m.map(|m| m.path_length_mm * 1e-3),
            time_s: t,
        })
    }
}

/// A ratio of a baseline to the improved APF, measured in one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ratio {
    /// The baseline.
    pub planner: String,
    /// Median plan time of the baseline over the improved APF's.
    pub time_ratio: f64,
    /// Field evaluations of the baseline over the improved APF's.
    pub evaluation_ratio: f64,
    /// Iterations of the baseline over the improved APF's.
    pub iteration_ratio: f64,
    /// The paper's time ratio, where the paper gives both times.
    pub paper_time_ratio: Option<f64>,
}

/// One experiment, every planner.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentResult {
    /// Which one (`"sphere"` or `"beam"`).
    #[serde(rename = "name")]
    pub experiment: Experiment,
    /// The scenario's name.
    pub scenario: String,
    /// The scenario file.
    pub scenario_file: String,
    /// SHA-256 of the scenario file.
    pub scenario_hash: String,
    /// Start and goal (rad).
    pub start: Vec<f64>,
    /// Goal (rad).
    pub goal: Vec<f64>,
    /// Tool position at the start and at the goal (m).
    pub start_tool_m: [f64; 3],
    /// Tool position at the goal (m).
    pub goal_tool_m: [f64; 3],
    /// Every planner, in the order asked.
    pub planners: Vec<PlannerResult>,
    /// Each baseline against the improved APF (when the improved APF was run).
    pub ratios: Vec<Ratio>,
    /// The true obstacles, outlined (for the path plots).
    pub obstacles: Vec<ObstacleOutline>,
    /// The planning spheres (for the path plots).
    pub envelope: Vec<crate::envelope::Sphere>,
}

/// A true obstacle as the path plots draw it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObstacleOutline {
    /// Its name.
    pub name: String,
    /// `ball`, `cuboid` or `mesh`.
    pub kind: &'static str,
    /// Lower corner of its world-axis-aligned bounding box (m).
    pub aabb_min: [f64; 3],
    /// Upper corner (m).
    pub aabb_max: [f64; 3],
}

impl ExperimentResult {
    /// The result of `planner`, if it was run.
    pub fn planner(&self, planner: &str) -> Option<&PlannerResult> {
        self.planners.iter().find(|p| p.planner == planner)
    }

    /// The paper's numbers.
    pub fn paper(&self) -> &'static PaperExperiment {
        self.experiment.paper()
    }
}

/// A reproduction: the experiments run, with the settings used.
#[derive(Debug, Clone, Serialize)]
pub struct Reproduction {
    /// Timed runs per planner.
    pub repeat: usize,
    /// Seed of the randomized planners.
    pub seed: u64,
    /// The experiments.
    pub experiments: Vec<ExperimentResult>,
}

/// Receives each planner's run (the one with diagnostics, executed when asked) and the
/// planning model it was planned in, e.g. to log it.
pub type RunSink<'a> = dyn FnMut(&Run, &PlanningModel) -> crate::Result<()> + 'a;

/// Run `planners` on `scenario` (one of the paper's experiments): `settings.repeat` timed
/// rounds, round-robin, then one run with diagnostics per planner, which is the run reported
/// (the planners are deterministic for a seed, so it plans what the timed runs planned) and,
/// when `settings.execute` is set and it reached, executed and checked by `judge`.
/// `progress` is called with a short description before each step; `sink` with every
/// reported run.
pub fn run_experiment(
    experiment: Experiment,
    scenario: &Scenario,
    planners: &[Box<dyn Planner>],
    settings: &Settings,
    judge: &Judge,
    progress: &mut dyn FnMut(&str),
    sink: &mut RunSink,
) -> crate::Result<ExperimentResult> {
    let model = PlanningModel::from_scenario(scenario);
    let problem = |diagnostics| Problem {
        seed: settings.seed,
        diagnostics,
        ..Problem::new(&model, scenario.start.q, scenario.goal.q)
    };
    let repeat = settings.repeat.max(1);
    let mut times: Vec<Vec<f64>> = vec![Vec::with_capacity(repeat); planners.len()];
    for round in 0..repeat {
        progress(&format!(
            "{}: timing round {}/{}",
            experiment.as_str(),
            round + 1,
            repeat
        ));
        for (k, p) in planners.iter().enumerate() {
            // a plan of microseconds would otherwise time the cache misses left by the
            // planner before it: warm it up with one untimed run
            if times[k].last().is_none_or(|t| *t < WARM_UP_BELOW_S) {
                p.plan(&problem(false));
            }
            let o = p.plan(&problem(false));
            times[k].push(o.stats.wall_time.as_secs_f64());
        }
    }
    let checker = if settings.execute {
        Some(
            judge
                .checker(&scenario.obstacles)
                .map_err(crate::Error::Internal)?,
        )
    } else {
        None
    };
    let mut results = Vec::with_capacity(planners.len());
    let mut kin = KinematicsData::new(&model.robot);
    for (k, p) in planners.iter().enumerate() {
        progress(&format!(
            "{}: {} diagnostics",
            experiment.as_str(),
            p.name()
        ));
        let problem = problem(true);
        let plan = p.plan(&problem);
        let world = checker.as_ref().map(|checker| JudgedWorld {
            judge,
            checker,
            obstacles: &scenario.obstacles,
        });
        if world.is_some() && plan.status == PlanStatus::Reached {
            progress(&format!("{}: executing {}", experiment.as_str(), p.name()));
        }
        let run = execute_plan(p.as_ref(), &problem, plan, world);
        let executed = match &run.execution {
            RunExecution::Executed(x) => Some(ExecutionResult::of(&x.report())),
            RunExecution::Failed(e) => {
                return Err(crate::Error::Internal(format!("{}: {e}", p.name())));
            }
            RunExecution::NotExecuted => None,
        };
        sink(&run, &model)?;
        let Run {
            plan: o, metrics, ..
        } = run;
        let tool_path = o
            .path
            .iter()
            .map(|q| tool_position(&model, &mut kin, q))
            .collect();
        let plan_time = Summary::of(&times[k])
            .ok_or_else(|| crate::Error::Internal("plan times are not finite".into()))?;
        results.push(PlannerResult {
            planner: p.name().to_string(),
            status: o.status,
            message: o.message.clone(),
            iterations: o.stats.iterations,
            field_evaluations: o.stats.field_evaluations,
            virtual_activations: o.stats.virtual_activations,
            worst_condition: o.stats.worst_condition,
            plan_time_s: plan_time.p50,
            plan_time,
            metrics,
            paper: PaperValues::of(experiment.paper(), p.name()),
            executed,
            params: p.params_json(),
            path: o.path,
            tool_path,
            diagnostics: o.diagnostics,
        });
    }
    let ratios = ratios(&results, experiment.paper());
    Ok(ExperimentResult {
        experiment,
        scenario: scenario.name.clone(),
        scenario_file: scenario.file.display().to_string(),
        scenario_hash: scenario.hash.clone(),
        start: scenario.start.q.as_slice().to_vec(),
        goal: scenario.goal.q.as_slice().to_vec(),
        start_tool_m: tool_position(&model, &mut kin, &scenario.start.q),
        goal_tool_m: tool_position(&model, &mut kin, &scenario.goal.q),
        planners: results,
        ratios,
        obstacles: scenario
            .obstacles
            .iter()
            .map(|o| {
                let (lo, hi) = o.shape.aabb();
                ObstacleOutline {
                    name: o.name.clone(),
                    kind: o.shape.kind(),
                    aabb_min: lo.into(),
                    aabb_max: hi.into(),
                }
            })
            .collect(),
        envelope: model.spheres.clone(),
    })
}

fn tool_position(model: &PlanningModel, kin: &mut KinematicsData, q: &Joints) -> [f64; 3] {
    forward_kinematics(&model.robot, kin, q);
    kin.x_wl[model.robot.tool_link].translation.vector.into()
}

/// Every other planner against the improved APF: time, evaluation and iteration ratios.
fn ratios(results: &[PlannerResult], paper: &PaperExperiment) -> Vec<Ratio> {
    let Some(base) = results.iter().find(|r| r.planner == "improved-apf") else {
        return Vec::new();
    };
    results
        .iter()
        .filter(|r| r.planner != base.planner)
        .map(|r| Ratio {
            planner: r.planner.clone(),
            time_ratio: r.plan_time_s / base.plan_time_s,
            evaluation_ratio: r.field_evaluations as f64 / base.field_evaluations.max(1) as f64,
            iteration_ratio: r.iterations as f64 / base.iterations.max(1) as f64,
            paper_time_ratio: paper
                .time_s(&r.planner)
                .zip(paper.time_s(&base.planner))
                .map(|(a, b)| a / b),
        })
        .collect()
}
