//! Executing a planned path: time-parameterize it ([`crate::trajectory`]), then either track
//! it with the PD motors of the physics world (default) or take the trajectory itself
//! (kinematic mode, for fast studies). The executed motion goes to the exact checker
//! ([`check_execution`]): a physics execution as the straight joint-space motion through its
//! states (the integrator's own model of a step), checked at every
//! [`ExecutionSettings::check_stride`]-th state; a kinematic one along the trajectory itself,
//! checked every [`ExecutionSettings::check_dt`] seconds. Either way the continuous check
//! certifies the motion between the checked states, so a contact is found whatever the stride
//! or period; they only trade the resolution of the reported minimum clearances for speed.

use crate::math::Joints;
use crate::params::{CheckParams, CheckResult, ParamError, in_range, parse_table, positive};
use crate::robot::RobotModel;
use crate::scene::Obstacle;
use crate::sim::check::{ExactChecker, Verdict};
use crate::sim::physics::{PhysicsConfig, PhysicsWorld};
use crate::trajectory::{Limits, Trajectory};
use serde::{Deserialize, Serialize};

/// Default [`ExecutionSettings::check_dt`], s.
pub const DEFAULT_CHECK_DT: f64 = 0.05;

/// A physics execution's settle ends early once the arm is still: every joint moving slower
/// than `STILL_RAD_S` over a step (rad/s) ...
pub const STILL_RAD_S: f64 = 1e-3;

/// The largest `[execution] contact_tolerance` accepted, m (1 mm).
pub const MAX_CONTACT_TOLERANCE: f64 = 1e-3;

/// ... at every step for `STILL_S` (s; a single slow step can be the turning point of an
/// oscillation).
pub const STILL_S: f64 = 0.02;

/// Default [`ExecutionSettings::check_stride`].
pub const DEFAULT_CHECK_STRIDE: usize = 8;

/// How to execute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Track the trajectory in the rapier world (PD motors, dynamics, contacts).
    #[default]
    Physics,
    /// The trajectory itself, no dynamics.
    Kinematic,
}

impl Mode {
    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Physics => "physics",
            Mode::Kinematic => "kinematic",
        }
    }
}

/// `[execution]` of a scenario; all optional.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExecutionSettings {
    /// `"physics"` (default) or `"kinematic"`.
    pub mode: Mode,
    /// Joint acceleration limit used by the time parameterization, rad/s^2 (all joints).
    pub acceleration: f64,
    /// Fraction of the URDF velocity limits used (0 < f <= 1).
    pub velocity_scale: f64,
    /// Time simulated after the trajectory ends, s (lets the arm settle): at most, a physics
    /// execution ends as soon as the arm is still ([`STILL_RAD_S`] for [`STILL_S`]).
    pub settle_s: f64,
    /// Sampling period of the kinematic mode's executed states (what is logged and
    /// returned, every one of them with [`Self::kinematic_states`]), s (default: the physics
    /// time step). The check does not use them.
    pub kinematic_dt: Option<f64>,
    /// Kinematic mode: period of the exact check's samples along the trajectory, s (default
    /// [`DEFAULT_CHECK_DT`]). Between samples the certified continuous check bisects the
    /// trajectory itself, so contacts are found whatever the period; the minimum clearances
    /// are taken over the samples and bisection points.
    pub check_dt: f64,
    /// Physics mode: the exact check examines every `check_stride`-th state (default
    /// [`DEFAULT_CHECK_STRIDE`]; 1 = every step) and the last; the certified continuous check
    /// covers the states in between exactly.
    pub check_stride: usize,
    /// The exact check's touching tolerance, m (default 1e-5, 10 um): a distance at or
    /// below it at a piece of the motion too short to split further counts as a contact,
    /// and two contacts of one pair are one interval unless a checked time between them
    /// found the pair clear by more than it. At most [`MAX_CONTACT_TOLERANCE`].
    pub contact_tolerance: f64,
    /// The physics world (`[execution.physics]`).
    pub physics: PhysicsConfig,
    /// Kinematic mode: record every state at the [`Self::dt`] period (default); `false`
    /// records the first and the last only, for a caller that reads no other (a study that
    /// writes no MCAP log: the check follows the trajectory itself). Not a scenario key.
    #[serde(skip, default = "yes")]
    pub kinematic_states: bool,
}

fn yes() -> bool {
    true
}

impl Default for ExecutionSettings {
    fn default() -> Self {
        ExecutionSettings {
            mode: Mode::Physics,
            acceleration: 2.0,
            velocity_scale: 1.0,
            settle_s: 0.2,
            kinematic_dt: None,
            check_dt: DEFAULT_CHECK_DT,
            check_stride: DEFAULT_CHECK_STRIDE,
            contact_tolerance: 1e-5,
            physics: PhysicsConfig::default(),
            kinematic_states: true,
        }
    }
}

impl CheckParams for ExecutionSettings {
    fn check(&self) -> CheckResult {
        // (the bounds keep an execution's length and its check's samples finite and sane:
        // see also MAX_STEPS and MAX_CHECK_SAMPLES)
        in_range("acceleration", self.acceleration, 1e-3, 1e4, "rad/s^2")?;
        in_range("velocity_scale", self.velocity_scale, 1e-3, 1.0, "")?;
        in_range("settle_s", self.settle_s, 0.0, 60.0, "s")?;
        if let Some(dt) = self.kinematic_dt {
            in_range("kinematic_dt", dt, 1e-5, 1.0, "s")?;
        }
        in_range("check_dt", self.check_dt, 1e-4, 10.0, "s")?;
        positive("contact_tolerance", self.contact_tolerance)?;
        if self.contact_tolerance > MAX_CONTACT_TOLERANCE {
            return Err(ParamError::new(
                "contact_tolerance",
                format!(
                    "must be at most {MAX_CONTACT_TOLERANCE:e} m, got {}",
                    self.contact_tolerance
                ),
            ));
        }
        if self.check_stride == 0 {
            return Err(ParamError::new("check_stride", "must be >= 1, got 0"));
        }
        self.physics.check().map_err(|e| e.within("physics"))
    }
}

impl ExecutionSettings {
    /// Parse a scenario's `[execution]` table (errors name `execution.<key>`).
    pub fn from_table(file: &std::path::Path, table: Option<&toml::Table>) -> crate::Result<Self> {
        parse_table(file, "execution", table)
    }

    /// The touching tolerance a scenario's `[execution]` table sets (m): its
    /// `contact_tolerance`, or the default where it sets none (or one [`Self::from_table`]
    /// refuses). What the judge's checker uses, and so the planners' own true world
    /// ([`crate::planning_model::PlanningModel::exact`]), read without parsing the table.
    pub fn contact_tolerance_of(table: Option<&toml::Table>) -> f64 {
        table
            .and_then(|t| t.get("contact_tolerance"))
            .and_then(toml::Value::as_float)
            .filter(|t| *t > 0.0 && *t <= MAX_CONTACT_TOLERANCE)
            .unwrap_or(Self::default().contact_tolerance)
    }

    /// The time step of the chosen mode, s.
    pub fn dt(&self) -> f64 {
        match self.mode {
            Mode::Physics => self.physics.dt,
            Mode::Kinematic => self.kinematic_dt.unwrap_or(self.physics.dt),
        }
    }
}

/// One executed state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Time, s.
    pub t: f64,
    /// Joint positions, rad.
    pub q: Joints,
    /// Joint velocities, rad/s.
    pub qd: Joints,
}

/// An executed motion.
#[derive(Debug, Clone)]
pub struct Execution {
    /// How it was executed.
    pub mode: Mode,
    /// Every state, from t = 0 (the start) to the end of the settle time (physics: or the
    /// first state after the trajectory's end at which the arm is still); in kinematic mode
    /// without [`ExecutionSettings::kinematic_states`], the first and the last.
    pub states: Vec<State>,
    /// Largest |q - q_ref| over joints and time, rad (0 in kinematic mode).
    pub max_tracking_error_rad: f64,
    /// Duration of the trajectory, s.
    pub trajectory_duration_s: f64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// The time-parameterized path: the reference the motors track (physics), or the motion
    /// itself (kinematic).
    pub trajectory: Trajectory,
}

/// The most steps an execution simulates (physics) or records (kinematic): 1e6 physics steps
/// are over an hour of motion at the default 1/240 s.
pub const MAX_STEPS: f64 = 1e6;

/// The most samples of a kinematic execution's exact check ([`ExecutionSettings::check_dt`]).
pub const MAX_CHECK_SAMPLES: f64 = 1e6;

/// Why an execution failed.
#[derive(Debug, Clone, PartialEq)]
pub enum ExecError {
    /// The path could not be time-parameterized.
    Trajectory(String),
    /// The trajectory is too long for the settings' time steps (the message says which).
    TooLong(String),
    /// The physics world could not be built.
    World(String),
    /// The simulation produced a non-finite state (at time t).
    NonFinite(f64),
}

impl std::fmt::Display for ExecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ExecError::Trajectory(m) => write!(f, "time parameterization failed: {m}"),
            ExecError::TooLong(m) => write!(f, "execution too long: {m}"),
            ExecError::World(m) => write!(f, "physics world: {m}"),
            ExecError::NonFinite(t) => write!(f, "non-finite state at t = {t:.4} s"),
        }
    }
}

/// Execute `path` (from a planner) among `obstacles`.
pub fn execute(
    robot: &RobotModel,
    obstacles: &[Obstacle],
    path: &[Joints],
    settings: &ExecutionSettings,
) -> Result<Execution, ExecError> {
    let limits = Limits {
        acceleration: Joints::repeat(settings.acceleration),
        velocity_scale: settings.velocity_scale,
        ..Limits::new(robot.velocity_limits())
    };
    let traj =
        Trajectory::new(path, &limits).map_err(|e| ExecError::Trajectory(format!("{e:?}")))?;
    let dt = settings.dt();
    let t_traj = traj.duration();
    let t_end = t_traj + settings.settle_s;
    let all = settings.mode == Mode::Physics || settings.kinematic_states;
    let steps = t_end / dt;
    if all && steps > MAX_STEPS {
        return Err(ExecError::TooLong(format!(
            "{t_end:.1} s at the time step {dt} s is {steps:.3e} steps, at most {MAX_STEPS:e} \
             (the trajectory lasts {t_traj:.1} s: slow joint velocity limits, or a small \
             execution.velocity_scale or acceleration?)"
        )));
    }
    let samples = t_traj / settings.check_dt;
    if settings.mode == Mode::Kinematic && samples > MAX_CHECK_SAMPLES {
        return Err(ExecError::TooLong(format!(
            "the trajectory lasts {t_traj:.1} s, {samples:.3e} check samples at \
             execution.check_dt = {} s, at most {MAX_CHECK_SAMPLES:e}",
            settings.check_dt
        )));
    }
    let n = steps.ceil() as usize;
    let mut states = Vec::with_capacity(if all { n + 1 } else { 2 });
    let (q0, _, _) = traj.sample(0.0);
    states.push(State {
        t: 0.0,
        q: q0,
        qd: Joints::zeros(),
    });
    match settings.mode {
        Mode::Kinematic => {
            // (without the states in between: the last only)
            let from = if all { 1 } else { n.max(1) };
            for i in from..=n {
                let t = (i as f64 * dt).min(t_end);
                let (q, qd, _) = traj.sample(t);
                states.push(State { t, q, qd });
            }
            Ok(Execution {
                mode: Mode::Kinematic,
                states,
                max_tracking_error_rad: 0.0,
                trajectory_duration_s: t_traj,
                duration_s: t_end,
                trajectory: traj,
            })
        }
        Mode::Physics => {
            let mut world = PhysicsWorld::new(robot, obstacles, &q0, settings.physics)
                .map_err(ExecError::World)?;
            let mut worst: f64 = 0.0;
            // since when every joint has moved slower than STILL_RAD_S, after the trajectory
            let mut still_since = f64::INFINITY;
            for i in 1..=n {
                let t = i as f64 * dt;
                let (qr, qdr, _) = traj.sample(t);
                // rapier's motor drives the joint velocity to `qd_target + (q_target - q) /
                // dt` (stiffly), so a step commanded to `q_target` ends near `q_target + qd
                // dt`: the position commanded is the reference one step back, so that the
                // step ends on the reference at its own end (at dt 1/240 s, stiffness 1e6:
                // tracking error 0.0072 -> 0.0019 rad at worst over 40 conveyor-sphere runs)
                world.set_targets(&traj.sample(t - dt).0, &qdr);
                world.step();
                let (q, qd) = world.joints_state();
                if !crate::math::all_finite(q.as_slice()) || !crate::math::all_finite(qd.as_slice())
                {
                    return Err(ExecError::NonFinite(t));
                }
                worst = worst.max((q - qr).amax());
                // the motion over the step (rapier's reported velocity keeps the part of a
                // step's velocity its position correction cancels, e.g. gravity's at rest)
                let speed = states.last().map_or(0.0, |p: &State| (q - p.q).amax() / dt);
                states.push(State { t, q, qd });
                if t < t_traj || speed >= STILL_RAD_S {
                    still_since = f64::INFINITY;
                } else if still_since.is_infinite() {
                    still_since = t;
                } else if t - still_since >= STILL_S {
                    break;
                }
            }
            let duration_s = states.last().map_or(0.0, |s| s.t);
            Ok(Execution {
                mode: Mode::Physics,
                states,
                max_tracking_error_rad: worst,
                trajectory_duration_s: t_traj,
                duration_s,
                trajectory: traj,
            })
        }
    }
}

/// Check `exec` exactly with `checker`: a kinematic execution along its trajectory (samples
/// every `settings.check_dt`, certified in between by bisecting the trajectory itself), a
/// physics one along the straight joint-space motion through its states (every
/// `settings.check_stride`-th state checked, the ones in between covered exactly by the
/// continuous check).
pub fn check_execution(
    checker: &ExactChecker,
    exec: &Execution,
    settings: &ExecutionSettings,
) -> Verdict {
    match exec.mode {
        Mode::Kinematic => {
            checker.check_trajectory(&exec.trajectory, settings.check_dt, exec.duration_s)
        }
        Mode::Physics => {
            let samples: Vec<(f64, Joints)> = exec.states.iter().map(|s| (s.t, s.q)).collect();
            checker.check_strided(&samples, settings.check_stride)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> crate::Result<ExecutionSettings> {
        let t: toml::Table = toml::from_str(text).unwrap();
        let e = t.get("execution").and_then(|v| v.as_table());
        ExecutionSettings::from_table(std::path::Path::new("s.toml"), e)
    }

    /// Without the kinematic states in between, an execution keeps its first and last states,
    /// its trajectory and its durations, and the exact check's verdict on it is the same;
    /// the switch is no scenario key.
    #[test]
    fn a_kinematic_execution_without_its_states_keeps_the_rest() {
        let robot = crate::robot::RobotModel::rocr6().unwrap();
        let a = Joints::from([0.0, -0.6, -1.4, 0.5, -1.57, 0.9]);
        let b = Joints::from([-1.1, -0.7, -1.2, 0.4, -1.57, 0.3]);
        let path = [a, (a + b) * 0.5 + Joints::repeat(0.05), b];
        let full = ExecutionSettings {
            mode: Mode::Kinematic,
            ..Default::default()
        };
        let bare = ExecutionSettings {
            kinematic_states: false,
            ..full
        };
        let (x, y) = (
            execute(&robot, &[], &path, &full).unwrap(),
            execute(&robot, &[], &path, &bare).unwrap(),
        );
        assert!(x.states.len() > 100);
        assert_eq!(y.states, vec![x.states[0], *x.states.last().unwrap()]);
        assert_eq!(
            (&y.trajectory, y.duration_s, y.trajectory_duration_s),
            (&x.trajectory, x.duration_s, x.trajectory_duration_s)
        );
        let ck = crate::sim::check::ExactChecker::new(
            std::sync::Arc::new(crate::sim::check::RobotCollisionModel::new(
                std::sync::Arc::new(robot),
            )),
            &[],
            Default::default(),
        )
        .unwrap();
        assert_eq!(
            check_execution(&ck, &x, &full),
            check_execution(&ck, &y, &bare)
        );
        // physics records every state whatever the switch
        let p = execute(
            &crate::robot::RobotModel::rocr6().unwrap(),
            &[],
            &path,
            &ExecutionSettings {
                kinematic_states: false,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(p.states.len() > 100);
        let err = parse("[execution]\nkinematic_states = false\n").unwrap_err();
        assert!(err.to_string().contains("kinematic_states"), "{err}");
    }

    #[test]
    fn an_execution_too_long_for_its_steps_is_refused_before_it_runs() {
        let robot = crate::robot::RobotModel::rocr6().unwrap();
        let a = Joints::from([0.0, -0.6, -1.4, 0.5, -1.57, 0.9]);
        let b = Joints::from([-1.1, -0.7, -1.2, 0.4, -1.57, 0.3]);
        // the slowest settings accepted: about 350 s of motion
        let slow = ExecutionSettings {
            mode: Mode::Kinematic,
            acceleration: 1e-3,
            velocity_scale: 1e-3,
            ..Default::default()
        };
        let x = execute(&robot, &[], &[a, b], &slow).unwrap();
        assert!(
            x.trajectory_duration_s > 300.0,
            "{}",
            x.trajectory_duration_s
        );
        let mut slowest = robot.clone();
        for j in &mut slowest.joints {
            j.velocity = crate::robot::urdf::MIN_JOINT_VELOCITY;
        }
        for (robot, s) in [
            (
                &robot,
                ExecutionSettings {
                    check_dt: 1e-4,
                    ..slow
                },
            ),
            (
                &robot,
                ExecutionSettings {
                    kinematic_dt: Some(1e-4),
                    ..slow
                },
            ),
            (
                &slowest,
                ExecutionSettings {
                    mode: Mode::Physics,
                    ..slow
                },
            ),
        ] {
            match execute(robot, &[], &[a, b], &s) {
                Err(ExecError::TooLong(m)) => assert!(m.contains("at most 1e6"), "{m}"),
                other => panic!("{:?}", other.map(|x| x.duration_s)),
            }
        }
    }

    /// The `[execution]` block documented (commented out) in conveyor-sphere.toml parses and
    /// states the defaults.
    #[test]
    fn the_documented_execution_block_states_the_defaults() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/conveyor-sphere.toml"
        ))
        .unwrap();
        let block: String = text
            .lines()
            .skip_while(|l| !l.starts_with("# [execution]"))
            .take_while(|l| l.starts_with('#'))
            .filter_map(|l| l.strip_prefix("# "))
            .filter(|l| !l.starts_with(' '))
            .map(|l| format!("{l}\n"))
            .collect();
        assert!(
            block.contains("check_dt") && block.contains("check_stride"),
            "{block}"
        );
        let s = parse(&block).unwrap();
        let d = ExecutionSettings::default();
        assert_eq!(s.mode, d.mode);
        assert_eq!(
            (s.acceleration, s.velocity_scale, s.settle_s),
            (d.acceleration, d.velocity_scale, d.settle_s)
        );
        assert_eq!((s.check_dt, s.check_stride), (d.check_dt, d.check_stride));
        assert!((s.kinematic_dt.unwrap() - d.physics.dt).abs() < 1e-7);
        assert!((s.physics.dt - d.physics.dt).abs() < 1e-7);
        assert_eq!(
            (s.physics.stiffness, s.physics.damping, s.physics.gravity),
            (d.physics.stiffness, d.physics.damping, d.physics.gravity)
        );
        assert_eq!(s.physics.solver_iterations, d.physics.solver_iterations);
    }

    #[test]
    fn bad_check_settings_name_their_key() {
        for (text, key) in [
            ("[execution]\ncheck_dt = 0.0", "execution.check_dt"),
            ("[execution]\ncheck_dt = -1.0", "execution.check_dt"),
            ("[execution]\ncheck_stride = 0", "execution.check_stride"),
            ("[execution]\ncheck_stride = -2", "execution.check_stride"),
            ("[execution]\ncheck_stride = 1.5", "execution.check_stride"),
            // values whose work would run away (out of memory, or a bisection without end)
            ("[execution]\ncheck_dt = 1e-7", "execution.check_dt"),
            (
                "[execution]\nkinematic_dt = 1e-12",
                "execution.kinematic_dt",
            ),
            ("[execution]\nsettle_s = 1e12", "execution.settle_s"),
            ("[execution]\nacceleration = 1e20", "execution.acceleration"),
            (
                "[execution]\nacceleration = 1e-300",
                "execution.acceleration",
            ),
            (
                "[execution]\nvelocity_scale = 1e-300",
                "execution.velocity_scale",
            ),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains("s.toml"), "{text}: {e}");
        }
        let s = parse("[execution]\ncheck_dt = 0.2\ncheck_stride = 1").unwrap();
        assert_eq!((s.check_dt, s.check_stride), (0.2, 1));
    }
}
