//! Executing a planned path: time-parameterize it ([`crate::trajectory`]), then either track
//! it with the PD motors of the physics world (default) or take the trajectory itself
//! (kinematic mode, for fast studies). The executed states go to the exact checker.

use crate::math::Joints;
use crate::robot::RobotModel;
use crate::scene::Obstacle;
use crate::sim::physics::{PhysicsConfig, PhysicsWorld};
use crate::trajectory::{Limits, Trajectory};
use serde::{Deserialize, Serialize};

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
    /// Time simulated after the trajectory ends, s (lets the arm settle).
    pub settle_s: f64,
    /// Sampling period of the kinematic mode, s (default: the physics time step).
    pub kinematic_dt: Option<f64>,
    /// The physics world (`[execution.physics]`).
    pub physics: PhysicsConfig,
}

impl Default for ExecutionSettings {
    fn default() -> Self {
        ExecutionSettings {
            mode: Mode::Physics,
            acceleration: 2.0,
            velocity_scale: 1.0,
            settle_s: 0.2,
            kinematic_dt: None,
            physics: PhysicsConfig::default(),
        }
    }
}

impl crate::planner::params::CheckParams for ExecutionSettings {
    fn check(&self) -> Result<(), (String, String)> {
        crate::planner::params::positive("acceleration", self.acceleration)?;
        if !(self.velocity_scale > 0.0 && self.velocity_scale <= 1.0) {
            return Err((
                "velocity_scale".into(),
                format!("must lie in (0, 1], got {}", self.velocity_scale),
            ));
        }
        crate::planner::params::non_negative("settle_s", self.settle_s)?;
        if let Some(dt) = self.kinematic_dt {
            crate::planner::params::positive("kinematic_dt", dt)?;
        }
        self.physics
            .check()
            .map_err(|(k, m)| (format!("physics.{k}"), m))
    }
}

impl ExecutionSettings {
    /// Parse a scenario's `[execution]` table (errors name `execution.<key>`).
    pub fn from_table(file: &std::path::Path, table: Option<&toml::Table>) -> crate::Result<Self> {
        let s: ExecutionSettings = match table {
            None => ExecutionSettings::default(),
            Some(t) => {
                serde_path_to_error::deserialize(toml::Value::Table(t.clone())).map_err(|e| {
                    crate::Error::input(
                        file,
                        format!("execution.{}", e.path()),
                        e.inner().message().trim().replace('\n', " "),
                    )
                })?
            }
        };
        crate::planner::params::CheckParams::check(&s)
            .map_err(|(k, m)| crate::Error::input(file, format!("execution.{k}"), m))?;
        Ok(s)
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
    /// Every state, from t = 0 (the start) to the end of the settle time.
    pub states: Vec<State>,
    /// Largest |q - q_ref| over joints and time, rad (0 in kinematic mode).
    pub max_tracking_error_rad: f64,
    /// Duration of the trajectory, s.
    pub trajectory_duration_s: f64,
    /// Simulated time, s.
    pub duration_s: f64,
}

/// Why an execution failed.
#[derive(Debug, Clone, PartialEq)]
pub enum ExecError {
    /// The path could not be time-parameterized.
    Trajectory(String),
    /// The physics world could not be built.
    World(String),
    /// The simulation produced a non-finite state (at time t).
    NonFinite(f64),
}

impl std::fmt::Display for ExecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ExecError::Trajectory(m) => write!(f, "time parameterization failed: {m}"),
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
    let n = (t_end / dt).ceil() as usize;
    let mut states = Vec::with_capacity(n + 1);
    let (q0, _, _) = traj.sample(0.0);
    states.push(State {
        t: 0.0,
        q: q0,
        qd: Joints::zeros(),
    });
    match settings.mode {
        Mode::Kinematic => {
            for i in 1..=n {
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
            })
        }
        Mode::Physics => {
            let mut world = PhysicsWorld::new(robot, obstacles, &q0, settings.physics)
                .map_err(ExecError::World)?;
            let mut worst: f64 = 0.0;
            for i in 1..=n {
                let t = i as f64 * dt;
                let (qr, qdr, _) = traj.sample(t);
                world.set_targets(&qr, &qdr);
                world.step();
                let (q, qd) = world.joints_state();
                if !crate::math::all_finite(q.as_slice()) || !crate::math::all_finite(qd.as_slice())
                {
                    return Err(ExecError::NonFinite(t));
                }
                worst = worst.max((q - qr).amax());
                states.push(State { t, q, qd });
            }
            Ok(Execution {
                mode: Mode::Physics,
                states,
                max_tracking_error_rad: worst,
                trajectory_duration_s: t_traj,
                duration_s: n as f64 * dt,
            })
        }
    }
}
