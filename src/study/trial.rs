//! One trial of a study: sample it, then for every planner plan, execute and check.
//!
//! Success = the planner reached the goal and the executed motion touched nothing (no contact
//! with an obstacle, the floor or itself, by the exact checker). Trials whose pick is
//! unreachable by IK or whose start or goal is in collision are `invalid`: counted and
//! reported, never mixed with planner failures.

use crate::planner::{PlanStatus, Planner, Problem};
use crate::planning_model::PlanningModel;
use crate::robot::ik::IkSolver;
use crate::run::{Judge, JudgedWorld, Run, RunExecution, finite, plan_execute_check, touched};
use crate::scenario::Scenario;
use crate::scenario::sample::{Trial, sample_trial};
use crate::sim::execute::ExecError;
use serde::{Deserialize, Serialize};

/// How a (trial, planner) pair ended. Lower-case in JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Reached, and the executed motion touched nothing.
    Success,
    /// The planner stalled in a local minimum.
    LocalMinimum,
    /// The planner hit its iteration cap.
    IterationLimit,
    /// The planner stalled against a joint limit.
    JointLimit,
    /// The Jacobian became singular (Cartesian APF).
    Singular,
    /// The planner found the start invalid in its planning model.
    InvalidStart,
    /// The planner found the goal invalid in its planning model.
    InvalidGoal,
    /// The planner ran out of time.
    Timeout,
    /// The planner itself drove the arm into an envelope sphere (the Cartesian APF, which
    /// repels only the tool).
    PlanCollision,
    /// Reached, but the executed motion touched something although the plan was clear in the
    /// planning model (the gap between the sphere model and the true geometry, or tracking).
    Collision,
    /// Reached, the executed motion touched something, and the plan itself was not clear in
    /// the planning model.
    CollisionPlanned,
    /// A non-finite number in planning or execution.
    NumericalError,
    /// The path could not be executed (time parameterization or world building failed).
    ExecutionError,
    /// A panic inside the trial (a bug), caught and recorded.
    InternalError,
    /// The trial itself is invalid (pick unreachable, start or goal in collision).
    Invalid,
}

impl Outcome {
    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::LocalMinimum => "local_minimum",
            Outcome::IterationLimit => "iteration_limit",
            Outcome::JointLimit => "joint_limit",
            Outcome::Singular => "singular",
            Outcome::InvalidStart => "invalid_start",
            Outcome::InvalidGoal => "invalid_goal",
            Outcome::Timeout => "timeout",
            Outcome::PlanCollision => "plan_collision",
            Outcome::Collision => "collision",
            Outcome::CollisionPlanned => "collision_planned",
            Outcome::NumericalError => "numerical_error",
            Outcome::ExecutionError => "execution_error",
            Outcome::InternalError => "internal_error",
            Outcome::Invalid => "invalid",
        }
    }

    /// Every failure category, in report order.
    pub const FAILURES: [Outcome; 13] = [
        Outcome::LocalMinimum,
        Outcome::IterationLimit,
        Outcome::JointLimit,
        Outcome::Singular,
        Outcome::InvalidStart,
        Outcome::InvalidGoal,
        Outcome::Timeout,
        Outcome::PlanCollision,
        Outcome::Collision,
        Outcome::CollisionPlanned,
        Outcome::NumericalError,
        Outcome::ExecutionError,
        Outcome::InternalError,
    ];

    fn from_plan(s: PlanStatus) -> Outcome {
        match s {
            PlanStatus::Reached => Outcome::Success,
            PlanStatus::LocalMinimum => Outcome::LocalMinimum,
            PlanStatus::IterationLimit => Outcome::IterationLimit,
            PlanStatus::JointLimit => Outcome::JointLimit,
            PlanStatus::Singular => Outcome::Singular,
            PlanStatus::InvalidStart => Outcome::InvalidStart,
            PlanStatus::InvalidGoal => Outcome::InvalidGoal,
            PlanStatus::Timeout => Outcome::Timeout,
            PlanStatus::NumericalError => Outcome::NumericalError,
            PlanStatus::Collision => Outcome::PlanCollision,
        }
    }
}

/// One (trial, planner) record: a line of `trials.jsonl` and a row of `trials.csv`.
/// Lengths in metres, angles in radians, times in seconds. `None` where not applicable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Trial index (in a suite: the problem's index in the suite).
    pub trial: u64,
    /// In a suite: the problem, `<set>/<name>` (none in a study).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub problem: Option<String>,
    /// Planner name.
    pub planner: String,
    /// How it ended.
    pub outcome: Outcome,
    /// The planner's status (`reached`, `local_minimum`, ...), or `invalid`.
    pub status: String,
    /// Details (invalid reason, planner message, contact, panic message).
    pub message: Option<String>,
    /// Pick position (tool, world).
    pub pick: [f64; 3],
    /// Pick yaw about the vertical (the tool points down).
    #[serde(default)]
    pub pick_yaw_rad: Option<f64>,
    /// Which of `[randomize] goals` was drawn (0-based; none: the scenario's goal).
    #[serde(default)]
    pub goal_index: Option<u64>,
    /// The planner's seed on this trial (from the study seed, the trial and the planner's
    /// name): what a randomized planner drew from.
    #[serde(default)]
    pub planner_seed: Option<u64>,
    /// The obstacles as placed in this trial (after `obstacle_jitter`), in the scenario's
    /// order.
    #[serde(default)]
    pub obstacles: Option<Vec<PlacedObstacle>>,
    /// Start configuration.
    pub start: Option<[f64; 6]>,
    /// Goal configuration.
    pub goal: [f64; 6],
    /// Plan wall time.
    pub plan_time_s: Option<f64>,
    /// Planner iterations.
    pub iterations: Option<u64>,
    /// Field evaluations (APF) or validity checks (GA, RRT).
    pub field_evaluations: Option<u64>,
    /// Total joint travel of the plan.
    pub joint_increment_rad: Option<f64>,
    /// Tool path length of the plan.
    pub ee_path_length_m: Option<f64>,
    /// Minimum clearance of the plan in the planning model.
    pub planned_min_clearance_m: Option<f64>,
    /// The executed motion touched something.
    pub collision: Option<bool>,
    /// Time of the first contact.
    pub first_contact_t: Option<f64>,
    /// Robot shape of the first contact.
    pub first_contact_link: Option<String>,
    /// What it touched.
    pub first_contact_obstacle: Option<String>,
    /// Penetration depth of the first contact (at the first touch: near 0 as a rule).
    pub first_contact_depth_m: Option<f64>,
    /// Contact intervals of the executed motion (one per pair and interval).
    #[serde(default)]
    pub contact_intervals: Option<u64>,
    /// Time in contact, summed over the intervals (first touch to last observed contact).
    #[serde(default)]
    pub contact_time_s: Option<f64>,
    /// The deepest observed penetration over the executed motion (a lower bound of the
    /// deepest between checked times).
    #[serde(default)]
    pub max_penetration_m: Option<f64>,
    /// When it was met.
    #[serde(default)]
    pub max_penetration_t_s: Option<f64>,
    /// The robot shape there.
    #[serde(default)]
    pub max_penetration_link: Option<String>,
    /// What it penetrated.
    #[serde(default)]
    pub max_penetration_obstacle: Option<String>,
    /// Pieces of the executed motion the continuous check could not certify (0 as a rule).
    #[serde(default)]
    pub uncertified_pieces: Option<u64>,
    /// Minimum clearance to the obstacles as executed (true geometry), over the states the
    /// check computed a distance for: an upper bound of the minimum over the motion.
    pub min_clearance_m: Option<f64>,
    /// A certified lower bound of the minimum over the whole executed motion: the true
    /// minimum lies between it and `min_clearance_m` (within the touching tolerance).
    #[serde(default)]
    pub min_clearance_certified_m: Option<f64>,
    /// Minimum clearance to the floor as executed.
    pub min_floor_clearance_m: Option<f64>,
    /// Minimum self-clearance as executed.
    pub min_self_clearance_m: Option<f64>,
    /// Largest tracking error of the execution.
    pub max_tracking_error_rad: Option<f64>,
    /// Duration of the executed motion.
    pub exec_duration_s: Option<f64>,
}

/// An obstacle as placed in a trial: its pose (a ball's centre with the identity rotation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlacedObstacle {
    /// Its name in the scenario.
    pub name: String,
    /// Position (world, m).
    pub position: [f64; 3],
    /// Orientation as a unit quaternion `[x, y, z, w]` (world).
    pub quaternion: [f64; 4],
    /// The jitter that placed it: the move (m, world) after ...
    pub jitter_offset_m: [f64; 3],
    /// ... a turn about the vertical through its reference point (rad). Applied to the
    /// scenario's obstacle, these rebuild it exactly (`plan --from-study`).
    pub jitter_yaw_rad: f64,
}

impl PlacedObstacle {
    /// How `o` is placed, by `jitter`.
    pub fn of(
        o: &crate::scene::Obstacle,
        jitter: crate::scenario::sample::Jitter,
    ) -> PlacedObstacle {
        let p = crate::scenario::sample::placed_pose(o);
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&p.rotation)
            .into_inner()
            .coords;
        PlacedObstacle {
            name: o.name.clone(),
            position: p.translation.vector.into(),
            quaternion: [q.x, q.y, q.z, q.w],
            jitter_offset_m: jitter.offset.into(),
            jitter_yaw_rad: jitter.yaw,
        }
    }

    /// The jitter it records.
    pub fn jitter(&self) -> crate::scenario::sample::Jitter {
        crate::scenario::sample::Jitter {
            offset: self.jitter_offset_m.into(),
            yaw: self.jitter_yaw_rad,
        }
    }

    /// The pose as an isometry.
    pub fn pose(&self) -> crate::math::Iso3 {
        let [x, y, z, w] = self.quaternion;
        crate::math::Iso3::from_parts(
            nalgebra::Translation3::from(crate::math::Vec3::from(self.position)),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
                .to_rotation_matrix(),
        )
    }
}

/// Everything a study needs that does not change between trials.
pub struct StudyContext {
    /// The scenario.
    pub scenario: Scenario,
    /// Planners, in report order.
    pub planners: Vec<Box<dyn Planner>>,
    /// IK for the picks.
    pub ik: IkSolver,
    /// The execution settings and the robot's collision model (shared).
    pub judge: Judge,
    /// The study seed.
    pub seed: u64,
    /// Time budget of every plan (`--plan-time-limit`), if any.
    pub plan_time_limit: Option<std::time::Duration>,
}

/// A planner's seed for one trial, derived from the study seed, the trial and the planner's
/// name (its configured name, e.g. `apf-paper`), so a planner's result on trial i is the same
/// whichever planners run beside it and in whatever order (SplitMix64 finalizer over the
/// seed, the trial and the name's FNV-1a hash).
pub fn planner_seed(seed: u64, trial: u64, planner: &str) -> u64 {
    let name = planner.bytes().fold(0xCBF2_9CE4_8422_2325_u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3)
    });
    let mut z =
        seed ^ trial.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ name.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Which (trial, planner) runs of a study get an MCAP log: a trial keeps those runs whole
/// (the plan with its per-iteration diagnostics, the execution, the verdict) beside their
/// records, and the study writes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum McapMode {
    /// None (`none`).
    #[default]
    None,
    /// Every (trial, planner) that did not succeed (invalid trials excepted).
    Failures,
    /// Every (trial, planner) of a valid trial.
    All,
}

impl McapMode {
    /// Whether a run that ended with `outcome` is kept.
    pub fn keeps(self, outcome: Outcome) -> bool {
        match self {
            McapMode::None => false,
            McapMode::Failures => outcome != Outcome::Success && outcome != Outcome::Invalid,
            McapMode::All => outcome != Outcome::Invalid,
        }
    }
}

/// What a trial produced, with what the logs need.
pub struct TrialRun {
    /// One record per planner.
    pub records: Vec<TrialRecord>,
    /// The sampled trial.
    pub trial: Trial,
    /// The planning models of the trial, one per kind its planners plan in (none when the
    /// trial was invalid).
    pub models: Vec<PlanningModel>,
    /// The runs kept (per planner, as asked by [`McapMode`]): the very runs the records describe.
    pub runs: Vec<Option<Run>>,
}

impl StudyContext {
    /// Sample trial `index`.
    pub fn sample(&self, index: u64) -> Trial {
        match &self.scenario.randomize {
            Some(r) => sample_trial(&self.scenario, r, &self.ik, self.seed, index),
            None => Trial {
                index,
                start_pose: crate::robot::kinematics::tool_pose(
                    &self.scenario.robot,
                    &self.scenario.start.q,
                ),
                pick_yaw: 0.0,
                goal_index: None,
                start: Some(self.scenario.start.q),
                goal: self.scenario.goal.q,
                obstacles: self.scenario.obstacles.clone(),
                jitters: Vec::new(),
                invalid: None,
            },
        }
    }

    /// Run trial `index` with every planner. Panics inside are caught per planner.
    pub fn run_trial(&self, index: u64) -> TrialRun {
        self.run_trial_keeping(index, McapMode::None)
    }

    /// Run trial `index` with every planner and keep the runs `mcap` selects (planned with
    /// diagnostics when any may be kept). Panics inside are caught per planner.
    pub fn run_trial_keeping(&self, index: u64, mcap: McapMode) -> TrialRun {
        self.run_sampled(self.sample(index), mcap)
    }

    /// Run a trial already drawn (or rebuilt from its record: [`crate::study::replay`]) with
    /// every planner, keeping the runs `mcap` selects.
    pub fn run_sampled(&self, trial: Trial, mcap: McapMode) -> TrialRun {
        let index = trial.index;
        let checker = self.judge.checker(&trial.obstacles);
        let mut invalid = trial.invalid.clone();
        if invalid.is_none()
            && let (Some(start), Ok(ck)) = (trial.start, &checker)
        {
            let mut scratch = ck.scratch();
            if ck.state_in_contact(&start, &mut scratch) {
                invalid = Some("start in collision".into());
            } else if ck.state_in_contact(&trial.goal, &mut scratch) {
                invalid = Some("goal in collision".into());
            }
        }
        let base = |planner: &str| TrialRecord {
            trial: index,
            problem: None,
            planner: planner.to_string(),
            outcome: Outcome::Invalid,
            status: "invalid".into(),
            message: None,
            pick: trial.start_pose.translation.vector.into(),
            pick_yaw_rad: Some(trial.pick_yaw),
            goal_index: trial.goal_index.map(|k| k as u64),
            planner_seed: Some(planner_seed(self.seed, index, planner)),
            obstacles: Some(
                trial
                    .obstacles
                    .iter()
                    .enumerate()
                    .map(|(i, o)| {
                        PlacedObstacle::of(o, trial.jitters.get(i).copied().unwrap_or_default())
                    })
                    .collect(),
            ),
            start: trial.start.map(|q| q.into()),
            goal: trial.goal.into(),
            plan_time_s: None,
            iterations: None,
            field_evaluations: None,
            joint_increment_rad: None,
            ee_path_length_m: None,
            planned_min_clearance_m: None,
            collision: None,
            first_contact_t: None,
            first_contact_link: None,
            first_contact_obstacle: None,
            first_contact_depth_m: None,
            contact_intervals: None,
            contact_time_s: None,
            max_penetration_m: None,
            max_penetration_t_s: None,
            max_penetration_link: None,
            max_penetration_obstacle: None,
            uncertified_pieces: None,
            min_clearance_m: None,
            min_clearance_certified_m: None,
            min_floor_clearance_m: None,
            min_self_clearance_m: None,
            max_tracking_error_rad: None,
            exec_duration_s: None,
        };
        // a trial no planner runs on: one record per planner from `record`, no runs kept
        let unplanned = |record: &dyn Fn(&str) -> TrialRecord| -> Vec<TrialRecord> {
            self.planners.iter().map(|p| record(p.name())).collect()
        };
        if let Some(why) = invalid {
            let records = unplanned(&|name| TrialRecord {
                message: Some(why.clone()),
                ..base(name)
            });
            return self.unplanned_run(trial, records);
        }
        let checker = match checker {
            Ok(c) => c,
            Err(e) => {
                let records = unplanned(&|name| TrialRecord {
                    outcome: Outcome::ExecutionError,
                    status: "execution_error".into(),
                    message: Some(e.clone()),
                    ..base(name)
                });
                return self.unplanned_run(trial, records);
            }
        };
        let mut records = Vec::with_capacity(self.planners.len());
        let mut runs = Vec::with_capacity(self.planners.len());
        // one model per kind the planners plan in, built once
        let mut models: Vec<PlanningModel> = Vec::new();
        for p in &self.planners {
            let kind = p.model().unwrap_or(self.scenario.arm.model);
            if !models.iter().any(|m| m.kind == kind) {
                models.push(PlanningModel::of_kind(
                    &self.scenario,
                    &trial.obstacles,
                    kind,
                ));
            }
        }
        let start = trial.start.unwrap_or(self.scenario.start.q);
        // a kinematic execution's states in between are read by an MCAP log only
        let unlogged;
        let judge = if mcap == McapMode::None {
            unlogged = Judge {
                settings: crate::sim::execute::ExecutionSettings {
                    kinematic_states: false,
                    ..self.judge.settings
                },
                collision: self.judge.collision.clone(),
            };
            &unlogged
        } else {
            &self.judge
        };
        let world = JudgedWorld {
            judge,
            checker: &checker,
            obstacles: &trial.obstacles,
        };
        for p in &self.planners {
            let kind = p.model().unwrap_or(self.scenario.arm.model);
            let model = models.iter().find(|m| m.kind == kind).unwrap_or(&models[0]);
            let problem = Problem {
                seed: planner_seed(self.seed, index, p.name()),
                diagnostics: mcap != McapMode::None,
                time_limit: self.plan_time_limit,
                kinematic: self.judge.settings.mode == crate::sim::execute::Mode::Kinematic,
                ..Problem::new(model, start, trial.goal)
            };
            let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                let run = plan_execute_check(p.as_ref(), &problem, Some(world));
                (TrialRecord::of_run(&run, base(p.name())), run)
            }));
            match run {
                Ok((record, run)) => {
                    runs.push(mcap.keeps(record.outcome).then_some(run));
                    records.push(record);
                }
                Err(e) => {
                    let msg = e
                        .downcast_ref::<&str>()
                        .map(|s| s.to_string())
                        .or_else(|| e.downcast_ref::<String>().cloned())
                        .unwrap_or_else(|| "panic".into());
                    records.push(TrialRecord {
                        outcome: Outcome::InternalError,
                        status: "internal_error".into(),
                        message: Some(msg),
                        ..base(p.name())
                    });
                    runs.push(None);
                }
            }
        }
        TrialRun {
            records,
            trial,
            models,
            runs,
        }
    }
}

impl StudyContext {
    /// A trial no planner ran on (invalid, or no checker for its world): its records only.
    fn unplanned_run(&self, trial: Trial, records: Vec<TrialRecord>) -> TrialRun {
        TrialRun {
            runs: vec![None; records.len()],
            records,
            trial,
            models: Vec::new(),
        }
    }
}

impl TrialRecord {
    /// The record of `run`, on top of `base` (the trial's own fields).
    pub fn of_run(run: &Run, base: TrialRecord) -> TrialRecord {
        let (o, m) = (&run.plan, &run.metrics);
        let mut r = TrialRecord {
            outcome: Outcome::from_plan(o.status),
            status: o.status.as_str().into(),
            message: o.message.clone(),
            plan_time_s: Some(o.stats.wall_time.as_secs_f64()),
            iterations: Some(o.stats.iterations as u64),
            field_evaluations: Some(o.stats.field_evaluations as u64),
            joint_increment_rad: finite(m.joint_increment_rad),
            ee_path_length_m: finite(m.ee_path_length_m),
            planned_min_clearance_m: finite(m.min_clearance_m),
            ..base
        };
        let x = match &run.execution {
            RunExecution::NotExecuted => return r,
            RunExecution::Failed(ExecError::NonFinite(t)) => {
                r.outcome = Outcome::NumericalError;
                r.message = Some(format!("non-finite state at t = {t:.4} s"));
                return r;
            }
            RunExecution::Failed(e) => {
                r.outcome = Outcome::ExecutionError;
                r.message = Some(e.to_string());
                return r;
            }
            RunExecution::Executed(x) => x.report(),
        };
        r.collision = Some(x.collision);
        r.min_clearance_m = x.min_clearance_m;
        r.min_clearance_certified_m = x.min_clearance_certified_m;
        r.min_floor_clearance_m = x.min_floor_clearance_m;
        r.min_self_clearance_m = x.min_self_clearance_m;
        r.max_tracking_error_rad = Some(x.max_tracking_error_rad);
        r.exec_duration_s = Some(x.duration_s);
        r.contact_intervals = Some(x.contacts.len() as u64);
        r.contact_time_s = Some(x.contact_time_s);
        r.uncertified_pieces = Some(x.uncertified_pieces as u64);
        if let Some(p) = &x.max_penetration {
            r.max_penetration_m = Some(p.depth_m);
            r.max_penetration_t_s = Some(p.t);
            r.max_penetration_link = Some(p.link.clone());
            r.max_penetration_obstacle = Some(p.obstacle.clone());
        }
        if let Some(c) = &x.first_contact {
            r.first_contact_t = Some(c.t);
            r.first_contact_link = Some(c.link.clone());
            r.first_contact_obstacle = Some(c.obstacle.clone());
            r.first_contact_depth_m = Some(c.depth_m);
            let planned_clear = m.min_clearance_m > 0.0;
            r.outcome = if planned_clear {
                Outcome::Collision
            } else {
                Outcome::CollisionPlanned
            };
            let deepest = x.max_penetration.as_ref().map_or(c.depth_m, |p| p.depth_m);
            r.message = Some(format!(
                "{} ({:.1} mm deep at most)",
                touched(c),
                deepest * 1e3
            ));
        }
        r
    }
}
