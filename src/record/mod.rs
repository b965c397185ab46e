//! Recording a run (a plan, optionally its execution) to one MCAP file for Foxglove.
//!
//! A [`Recorder`] writes Foxglove's well-known protobuf schemas through the `foxglove` crate
//! (its typed messages and its MCAP writer, zstd chunks), and JSON channels with a JSON schema
//! where the crate has no type. It takes plain data (paths, diagnostics, state samples,
//! contacts), so the planner, the simulator and the CLI feed it without depending on it.
//!
//! # Frames
//! The fixed frame is [`WORLD_FRAME`] (`world`). `/tf` carries `world -> <root link>`
//! (identity: the robot stands at the world origin, and the crate's world frame is the URDF
//! root) and one transform per URDF joint, `parent link -> child link`, named exactly as in
//! the URDF. Obstacles, envelopes, paths, force arrows and contacts are in `world`; the link
//! collision shapes are frame-locked to their links.
//!
//! # Time
//! Every message is stamped in simulation time, nanoseconds from the start of the recording
//! (Foxglove shows it as 1970-01-01 plus that time), and timestamps never decrease within a
//! channel:
//!
//! - `t = 0`: the robot description, the scene (robot shapes, obstacles, envelopes), the
//!   planned tool path;
//! - planning: waypoint `k` of the planned path and planner iteration `k` at
//!   `k * planner_dt_s` (a display time per iteration, not the planner's wall time);
//! - execution: a state at execution time `t` (the simulator's clock, 0 when execution
//!   starts) at [`Recorder::execution_offset_s`]` + t`, where the offset is one
//!   `planner_dt_s` after the last planned waypoint (0 when no plan was logged).
//!
//! Events and contacts are buffered and written in time order by [`Recorder::finish`].
//!
//! # Channels
//! | topic | schema | content |
//! | --- | --- | --- |
//! | `/robot_description` | `std_msgs/String` (JSON) | `{"data": "<urdf>"}` at t = 0 |
//! | `/tf` | `foxglove.FrameTransforms` | every link, per planned waypoint and per `decimation` executed states |
//! | `/joint_states` | `foxglove.JointStates` | executed positions and velocities, every state |
//! | `/joint_states/planned` | `foxglove.JointStates` | planned path positions and velocities (finite differences over `planner_dt_s`) |
//! | `/scene/robot` | `foxglove.SceneUpdate` | link collision shapes, frame-locked to the links |
//! | `/scene/obstacles` | `foxglove.SceneUpdate` | true obstacle geometry, translucent |
//! | `/scene/envelope` | `foxglove.SceneUpdate` | envelope spheres and the repelled arm points (radius r2) |
//! | `/scene/path/planned` | `foxglove.SceneUpdate` | planned tool path (line strip) |
//! | `/scene/path/executed` | `foxglove.SceneUpdate` | executed tool path (line strip) |
//! | `/scene/forces` | `foxglove.SceneUpdate` | repulsive force arrows on the arm points, per iteration |
//! | `/scene/contacts` | `foxglove.SceneUpdate` | contact points (spheres) and normals (arrows) |
//! | `/planner/iterations` | `apf_arm.PlannerIteration` (JSON) | per-iteration diagnostics for the Plot panel |
//! | `/events` | `foxglove.Log` | virtual obstacle on/off, plan outcome, collisions, caller events |
//!
//! A channel appears in the file with its first message. One metadata record
//! ([`METADATA_NAME`]) holds the seed, trial, scenario, planner and crate version; the URDF and
//! the scenario file are attachments. An executed run also has [`TIME_METADATA_NAME`] with
//! `exec_start_s` and an `/events` entry there: the recording plays the plan first, so the
//! records' times (from the execution's start) are `exec_start_s` earlier than the
//! recording's.

mod channels;
mod execution;
mod options;
mod plan;
mod recorder;
pub mod run;
pub mod scene;
pub mod schemas;
mod setup;
mod sink;
pub mod topics;

pub use options::{Compression, Contact, EventLevel, EventTime, RecorderOptions};
pub use recorder::Recorder;

/// A display time per planner iteration that suits the Foxglove timeline (s): 10 ms, so a
/// plan of a few hundred iterations plays in a few seconds.
pub const DEFAULT_PLANNER_DT_S: f64 = 0.01;

/// The fixed frame of every recording.
pub const WORLD_FRAME: &str = "world";
/// Name of the MCAP metadata record.
pub const METADATA_NAME: &str = "apf-arm";
/// Name of the MCAP metadata record of the time axes (`exec_start_s`: where the execution,
/// whose times the records give from 0, starts on the recording's time axis), written when
/// the run was executed.
pub const TIME_METADATA_NAME: &str = "apf-arm.time";
/// `name` of the `/events` log messages.
pub const LOG_NAME: &str = "apf-arm";
