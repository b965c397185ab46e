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
//! the scenario file are attachments.

pub mod run;
pub mod scene;
pub mod schemas;

use crate::error::{Error, Result};
use crate::math::{DOF, Joints, Vec3};
use crate::planner::{IterationDiag, PlanStatus};
use crate::planning_model::PlanningModel;
use crate::robot::RobotModel;
use crate::robot::kinematics::{KinematicsData, forward_kinematics};
use crate::scenario::Scenario;
use foxglove::messages::{
    Duration as FgDuration, FrameTransform, FrameTransforms, JointState, JointStates, Log,
    SceneEntityDeletion, SceneUpdate, log, scene_entity_deletion,
};
use foxglove::{
    Channel, Context, McapAttachment, McapCompression, McapWriteOptions, McapWriterHandle,
    PartialMetadata, RawChannel, Schema,
};
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{self, BufWriter, Cursor, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A display time per planner iteration that suits the Foxglove timeline (s): 10 ms, so a
/// plan of a few hundred iterations plays in a few seconds.
pub const DEFAULT_PLANNER_DT_S: f64 = 0.01;

/// The fixed frame of every recording.
pub const WORLD_FRAME: &str = "world";
/// Name of the MCAP metadata record.
pub const METADATA_NAME: &str = "apf-arm";
/// `name` of the `/events` log messages.
pub const LOG_NAME: &str = "apf-arm";

/// The topics a recording may hold.
pub mod topics {
    /// The URDF (JSON `{"data": ...}`, schema `std_msgs/String`).
    pub const ROBOT_DESCRIPTION: &str = "/robot_description";
    /// Link transforms.
    pub const TF: &str = "/tf";
    /// Executed joint states.
    pub const JOINT_STATES: &str = "/joint_states";
    /// Planned joint states.
    pub const JOINT_STATES_PLANNED: &str = "/joint_states/planned";
    /// Link collision shapes.
    pub const SCENE_ROBOT: &str = "/scene/robot";
    /// True obstacle geometry.
    pub const SCENE_OBSTACLES: &str = "/scene/obstacles";
    /// Envelope spheres and arm points.
    pub const SCENE_ENVELOPE: &str = "/scene/envelope";
    /// Planned tool path.
    pub const SCENE_PATH_PLANNED: &str = "/scene/path/planned";
    /// Executed tool path.
    pub const SCENE_PATH_EXECUTED: &str = "/scene/path/executed";
    /// Repulsive force arrows.
    pub const SCENE_FORCES: &str = "/scene/forces";
    /// Contacts.
    pub const SCENE_CONTACTS: &str = "/scene/contacts";
    /// Planner iteration diagnostics (JSON).
    pub const PLANNER_ITERATIONS: &str = "/planner/iterations";
    /// Events (foxglove.Log).
    pub const EVENTS: &str = "/events";
    /// Every topic.
    pub const ALL: [&str; 13] = [
        ROBOT_DESCRIPTION,
        TF,
        JOINT_STATES,
        JOINT_STATES_PLANNED,
        SCENE_ROBOT,
        SCENE_OBSTACLES,
        SCENE_ENVELOPE,
        SCENE_PATH_PLANNED,
        SCENE_PATH_EXECUTED,
        SCENE_FORCES,
        SCENE_CONTACTS,
        PLANNER_ITERATIONS,
        EVENTS,
    ];
}

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// zstd (the default: smallest files).
    #[default]
    Zstd,
    /// lz4 (faster, larger).
    Lz4,
    /// None.
    None,
}

/// Options of a [`Recorder`].
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderOptions {
    /// Chunk compression.
    pub compression: Compression,
    /// Target chunk size before compression (bytes).
    pub chunk_size: u64,
    /// zstd level (1 fastest .. 19 smallest; 0: the library's default, 3). Runs are written
    /// while the next trial waits, so the default favours speed: level 1 writes a physics
    /// trial in a fraction of the trial's time, in files only slightly larger than level 3.
    pub zstd_level: u32,
    /// fsync the file before renaming it into place. Off by default for logs: the rename
    /// alone already guarantees that an interrupted run leaves no half file under the final
    /// name; the sync only adds safety against a power cut, at several ms per file.
    pub sync: bool,
    /// Length of the arrow of the largest repulsive force of the plan (m); the others scale
    /// linearly.
    pub force_arrow_length_m: f64,
    /// How long a contact stays drawn after its time (s); a contact of a link-obstacle pair
    /// that follows the previous one by more than this is logged as a new collision event.
    pub contact_lifetime_s: f64,
    /// Width of the tool path lines (m).
    pub path_line_width_m: f64,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        RecorderOptions {
            compression: Compression::Zstd,
            chunk_size: 1 << 20,
            zstd_level: 1,
            sync: false,
            force_arrow_length_m: 0.15,
            contact_lifetime_s: 0.2,
            path_line_width_m: 0.004,
        }
    }
}

/// A contact between a link and an obstacle, as the simulator reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct Contact {
    /// Execution time (s, the simulator's clock).
    pub t: f64,
    /// Contact point in the world (m).
    pub point: Vec3,
    /// Contact normal in the world (unit; drawn from the point).
    pub normal: Vec3,
    /// Penetration depth (m, >= 0).
    pub depth: f64,
    /// The link's name.
    pub link: String,
    /// The obstacle's name.
    pub obstacle: String,
}

/// Level of an event on `/events`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventLevel {
    /// Debug.
    Debug,
    /// Information (reached, virtual obstacle on/off).
    Info,
    /// Warning (local minimum, plan failures).
    Warning,
    /// Error (collisions, numerical failures).
    Error,
}

impl EventLevel {
    fn to_foxglove(self) -> log::Level {
        match self {
            EventLevel::Debug => log::Level::Debug,
            EventLevel::Info => log::Level::Info,
            EventLevel::Warning => log::Level::Warning,
            EventLevel::Error => log::Level::Error,
        }
    }
}

/// When an event happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventTime {
    /// At planner iteration `k` (`k * planner_dt_s`; needs [`Recorder::log_plan`] first).
    Iteration(usize),
    /// At execution time `t` (s, the simulator's clock).
    Execution(f64),
    /// At `t` seconds from the start of the recording.
    Recording(f64),
}

// ---------------------------------------------------------------------------------------------
// Output target: a file or memory, remembering the first I/O error (the foxglove sink reports
// write errors of individual messages only as log warnings).
// ---------------------------------------------------------------------------------------------

enum Sink {
    File(BufWriter<File>),
    Memory(Cursor<Vec<u8>>),
}

struct Target {
    sink: Sink,
    error: Option<io::Error>,
}

impl Target {
    fn latch<T>(&mut self, r: io::Result<T>) -> io::Result<T> {
        if let Err(e) = &r
            && self.error.is_none()
        {
            self.error = Some(io::Error::new(e.kind(), e.to_string()));
        }
        r
    }
}

impl Write for Target {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let r = match &mut self.sink {
            Sink::File(f) => f.write(buf),
            Sink::Memory(m) => m.write(buf),
        };
        self.latch(r)
    }

    fn flush(&mut self) -> io::Result<()> {
        let r = match &mut self.sink {
            Sink::File(f) => f.flush(),
            Sink::Memory(m) => m.flush(),
        };
        self.latch(r)
    }
}

impl Seek for Target {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        let r = match &mut self.sink {
            Sink::File(f) => f.seek(pos),
            Sink::Memory(m) => m.seek(pos),
        };
        self.latch(r)
    }
}

/// Where a finished recording goes.
enum Dest {
    /// Written to `tmp`, renamed to `path` by `finish`.
    File { tmp: PathBuf, path: PathBuf },
    /// Kept in memory.
    Memory,
}

struct Channels {
    robot_description: Arc<RawChannel>,
    tf: Channel<FrameTransforms>,
    joint_states: Channel<JointStates>,
    joint_states_planned: Channel<JointStates>,
    scene_robot: Channel<SceneUpdate>,
    scene_obstacles: Channel<SceneUpdate>,
    scene_envelope: Channel<SceneUpdate>,
    path_planned: Channel<SceneUpdate>,
    path_executed: Channel<SceneUpdate>,
    forces: Channel<SceneUpdate>,
    contacts: Channel<SceneUpdate>,
    iterations: Arc<RawChannel>,
    events: Channel<Log>,
}

impl Channels {
    fn new(ctx: &Arc<Context>) -> Result<Self> {
        let json = |topic: &str, name: &str, schema: &'static str| {
            ctx.channel_builder(topic)
                .message_encoding("json")
                .schema(Schema::new(name, "jsonschema", schema.as_bytes()))
                .build_raw()
                .map_err(|e| Error::runtime(format!("cannot create channel {topic}: {e}")))
        };
        Ok(Channels {
            robot_description: json(
                topics::ROBOT_DESCRIPTION,
                schemas::ROBOT_DESCRIPTION_NAME,
                schemas::ROBOT_DESCRIPTION,
            )?,
            tf: ctx.channel_builder(topics::TF).build(),
            joint_states: ctx.channel_builder(topics::JOINT_STATES).build(),
            joint_states_planned: ctx.channel_builder(topics::JOINT_STATES_PLANNED).build(),
            scene_robot: ctx.channel_builder(topics::SCENE_ROBOT).build(),
            scene_obstacles: ctx.channel_builder(topics::SCENE_OBSTACLES).build(),
            scene_envelope: ctx.channel_builder(topics::SCENE_ENVELOPE).build(),
            path_planned: ctx.channel_builder(topics::SCENE_PATH_PLANNED).build(),
            path_executed: ctx.channel_builder(topics::SCENE_PATH_EXECUTED).build(),
            forces: ctx.channel_builder(topics::SCENE_FORCES).build(),
            contacts: ctx.channel_builder(topics::SCENE_CONTACTS).build(),
            iterations: json(
                topics::PLANNER_ITERATIONS,
                schemas::PLANNER_ITERATION_NAME,
                schemas::PLANNER_ITERATION,
            )?,
            events: ctx.channel_builder(topics::EVENTS).build(),
        })
    }
}

/// Writes one run to one MCAP file. See the [module documentation](self) for the channels
/// and the time convention.
///
/// [`Recorder::create`] writes to `<path>.tmp` and renames it to `path` in
/// [`Recorder::finish`]; dropped without `finish`, or when `finish` fails, the recorder removes
/// the temporary file and nothing appears under `path`.
pub struct Recorder {
    opts: RecorderOptions,
    dest: Dest,
    /// The foxglove context (one per recorder: recorders never see each other's channels).
    _ctx: Arc<Context>,
    handle: Option<McapWriterHandle<Target>>,
    ch: Channels,
    /// Last timestamp per topic (ns).
    last: HashMap<&'static str, u64>,
    trial: Option<u64>,
    setup_done: bool,
    /// Nanoseconds per planner iteration, once a plan was logged.
    planner_dt_ns: Option<u64>,
    /// Something was logged on the execution clock (the plan must come before).
    exec_started: bool,
    /// Start of the execution segment (ns).
    exec_offset_ns: u64,
    /// Executed states logged so far (for the decimation).
    exec_count: usize,
    /// Executed path batches logged so far, and the last tool position logged.
    exec_batches: usize,
    exec_last_tool: Option<Vec3>,
    events: Vec<(u64, Log)>,
    contacts: Vec<(u64, Contact)>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let dest = match &self.dest {
            Dest::File { path, .. } => path.display().to_string(),
            Dest::Memory => "<memory>".into(),
        };
        f.debug_struct("Recorder")
            .field("dest", &dest)
            .field("opts", &self.opts)
            .finish_non_exhaustive()
    }
}

/// `t` seconds as nanoseconds; an error for a negative or non-finite `t`.
fn to_ns(t: f64, what: &str) -> Result<u64> {
    // Foxglove timestamps hold u32 seconds.
    if (0.0..4.0e9).contains(&t) {
        Ok((t * 1e9).round() as u64)
    } else {
        Err(Error::runtime(format!(
            "recorder: {what} must be a finite time >= 0 s, got {t}"
        )))
    }
}

fn io_err(e: impl std::fmt::Display) -> io::Error {
    io::Error::other(e.to_string())
}

impl Recorder {
    /// Record to the file `path` (through `<path>.tmp` in the same directory; an existing
    /// `path` is replaced by `finish`).
    pub fn create(path: &Path, opts: RecorderOptions) -> Result<Recorder> {
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        // errors name the file the user asked for, not its temp file
        let file = File::create(&tmp).map_err(|source| Error::Output {
            path: path.to_path_buf(),
            source,
        })?;
        let dest = Dest::File {
            tmp: tmp.clone(),
            path: path.to_path_buf(),
        };
        Self::with_sink(Sink::File(BufWriter::new(file)), dest, opts).inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })
    }

    /// Record into memory; [`Recorder::finish_to_bytes`] returns the file.
    pub fn in_memory(opts: RecorderOptions) -> Recorder {
        Self::with_sink(Sink::Memory(Cursor::new(Vec::new())), Dest::Memory, opts)
            .expect("an in-memory MCAP writer starts without I/O errors")
    }

    fn with_sink(sink: Sink, dest: Dest, opts: RecorderOptions) -> Result<Recorder> {
        let compression = match opts.compression {
            Compression::Zstd => Some(McapCompression::Zstd),
            Compression::Lz4 => Some(McapCompression::Lz4),
            Compression::None => None,
        };
        let write_opts = McapWriteOptions::new()
            .compression(compression)
            .chunk_size(Some(opts.chunk_size.max(1024)))
            .compression_level(opts.zstd_level)
            // one thread per writer: studies already run one trial per core
            .compression_threads(0);
        let ctx = Context::new();
        let target = Target { sink, error: None };
        let out_path = match &dest {
            Dest::File { tmp, .. } => tmp.clone(),
            Dest::Memory => PathBuf::from("<memory>"),
        };
        let handle = ctx
            .mcap_writer_with_options(write_opts)
            .create(target)
            .map_err(|e| Error::Output {
                path: out_path,
                source: io_err(e),
            })?;
        let ch = Channels::new(&ctx)?;
        Ok(Recorder {
            opts,
            dest,
            _ctx: ctx,
            handle: Some(handle),
            ch,
            last: HashMap::new(),
            trial: None,
            setup_done: false,
            planner_dt_ns: None,
            exec_started: false,
            exec_offset_ns: 0,
            exec_count: 0,
            exec_batches: 0,
            exec_last_tool: None,
            events: Vec::new(),
            contacts: Vec::new(),
        })
    }

    /// The start of the execution segment on the recording's time axis (s).
    pub fn execution_offset_s(&self) -> f64 {
        self.exec_offset_ns as f64 * 1e-9
    }

    fn handle(&self) -> Result<&McapWriterHandle<Target>> {
        self.handle
            .as_ref()
            .ok_or_else(|| Error::runtime("recorder: already finished"))
    }

    /// Check that `t_ns` does not go back in time on `topic`, and remember it.
    fn stamp(&mut self, topic: &'static str, t_ns: u64) -> Result<u64> {
        let last = self.last.entry(topic).or_insert(0);
        if t_ns < *last {
            return Err(Error::runtime(format!(
                "recorder: {topic} would go back in time ({:.9} s after {:.9} s)",
                t_ns as f64 * 1e-9,
                *last as f64 * 1e-9
            )));
        }
        *last = t_ns;
        Ok(t_ns)
    }

    fn trial_prefix(&self) -> String {
        self.trial
            .map(|t| format!("[trial {t}] "))
            .unwrap_or_default()
    }

    fn push_event(&mut self, t_ns: u64, level: EventLevel, text: &str) {
        let msg = Log {
            timestamp: Some(scene::timestamp(t_ns)),
            level: level.to_foxglove() as i32,
            message: format!("{}{text}", self.trial_prefix()),
            name: match self.trial {
                Some(t) => format!("{LOG_NAME} trial {t}"),
                None => LOG_NAME.into(),
            },
            file: String::new(),
            line: 0,
        };
        self.events.push((t_ns, msg));
    }

    /// The run's setup at t = 0: metadata, attachments (URDF, scenario file), the robot
    /// description, the link collision shapes, the obstacles and the envelopes.
    ///
    /// `params` are the planner's parameters (written as a JSON string); `trial` is the trial
    /// index of a batch run (named in events and iteration records).
    pub fn log_setup(
        &mut self,
        scenario: &Scenario,
        model: &PlanningModel,
        planner: &str,
        params: &serde_json::Value,
        seed: u64,
        trial: Option<u64>,
    ) -> Result<()> {
        if self.setup_done {
            return Err(Error::runtime("recorder: log_setup called twice"));
        }
        self.setup_done = true;
        self.trial = trial;
        let robot: &RobotModel = &model.robot;
        let handle = self.handle()?;
        let fail = |e: foxglove::FoxgloveError| Error::runtime(format!("recorder: {e}"));

        let mut meta = BTreeMap::new();
        meta.insert("seed".into(), seed.to_string());
        meta.insert(
            "trial".into(),
            trial.map_or_else(|| "none".into(), |t| t.to_string()),
        );
        meta.insert("scenario".into(), scenario.name.clone());
        meta.insert("scenario_hash".into(), scenario.hash.clone());
        meta.insert("scenario_file".into(), scenario.file.display().to_string());
        meta.insert("planner".into(), planner.into());
        meta.insert("planner_params".into(), params.to_string());
        meta.insert("robot".into(), robot.name.clone());
        meta.insert("crate_version".into(), env!("CARGO_PKG_VERSION").into());
        meta.insert("fixed_frame".into(), WORLD_FRAME.into());
        handle.write_metadata(METADATA_NAME, meta).map_err(fail)?;

        let file_name = |p: &Path, default: &str| {
            p.file_name()
                .map_or_else(|| default.into(), |n| n.to_string_lossy().into_owned())
        };
        handle
            .attach(&McapAttachment {
                log_time: 0,
                create_time: 0,
                name: file_name(&robot.urdf_path, "robot.urdf"),
                media_type: "application/xml".into(),
                data: Cow::Borrowed(robot.urdf_xml.as_bytes()),
            })
            .map_err(fail)?;
        handle
            .attach(&McapAttachment {
                log_time: 0,
                create_time: 0,
                name: file_name(&scenario.file, "scenario.toml"),
                media_type: "application/toml".into(),
                data: Cow::Borrowed(scenario.text.as_bytes()),
            })
            .map_err(fail)?;

        let t = self.stamp(topics::ROBOT_DESCRIPTION, 0)?;
        let desc = serde_json::to_vec(&serde_json::json!({ "data": robot.urdf_xml }))
            .map_err(|e| Error::runtime(format!("recorder: JSON: {e}")))?;
        self.ch
            .robot_description
            .log_with_meta(&desc, PartialMetadata::with_log_time(t));

        // Link collision shapes, frame-locked to the links.
        let t = self.stamp(topics::SCENE_ROBOT, 0)?;
        let mut update = SceneUpdate::default();
        for link in &robot.links {
            if link.collision.is_empty() {
                continue;
            }
            let mut e = scene::entity(t, &link.name, format!("robot/{}", link.name), true);
            for shape in &link.collision {
                scene::add_collision_shape(&mut e, shape, scene::ROBOT_COLOR);
                e.metadata.push(scene::kv("shape", shape.name.clone()));
            }
            update.entities.push(e);
        }
        self.ch.scene_robot.log_with_time(&update, t);

        // True obstacles.
        let t = self.stamp(topics::SCENE_OBSTACLES, 0)?;
        let mut update = SceneUpdate::default();
        for o in &scenario.obstacles {
            let mut e = scene::entity(t, WORLD_FRAME, format!("obstacle/{}", o.name), false);
            scene::add_obstacle(&mut e, o, scene::OBSTACLE_COLOR);
            update.entities.push(e);
        }
        self.ch.scene_obstacles.log_with_time(&update, t);

        // What the planner sees: envelope spheres (world) and the arm points (on their links).
        let t = self.stamp(topics::SCENE_ENVELOPE, 0)?;
        let mut update = SceneUpdate::default();
        for o in &model.obstacles {
            let mut e = scene::entity(t, WORLD_FRAME, format!("envelope/{}", o.name), false);
            e.metadata.push(scene::kv("obstacle", o.name.clone()));
            scene::add_spheres(
                &mut e,
                &model.spheres[o.spheres.clone()],
                scene::ENVELOPE_COLOR,
            );
            update.entities.push(e);
        }
        let mut by_link: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (i, p) in model.points.iter().enumerate() {
            by_link.entry(p.link).or_default().push(i);
        }
        for (link, idx) in by_link {
            let name = &robot.links[link].name;
            let mut e = scene::entity(t, name, format!("arm_points/{name}"), true);
            for i in idx {
                let p = &model.points[i];
                e.spheres
                    .push(scene::sphere(&p.p_l, p.radius, scene::ARM_POINT_COLOR));
                e.metadata
                    .push(scene::kv(&format!("point{i}"), p.name.clone()));
            }
            update.entities.push(e);
        }
        self.ch.scene_envelope.log_with_time(&update, t);
        Ok(())
    }

    /// `/tf` at `t_ns`: `world -> root`, then every link from its parent (as in the URDF).
    fn log_tf(&mut self, robot: &RobotModel, data: &KinematicsData, t_ns: u64) -> Result<()> {
        let t = self.stamp(topics::TF, t_ns)?;
        let ts = Some(scene::timestamp(t));
        let mut transforms = Vec::with_capacity(robot.links.len());
        transforms.push(FrameTransform {
            timestamp: ts,
            parent_frame_id: WORLD_FRAME.into(),
            child_frame_id: robot.links[0].name.clone(),
            translation: Some(scene::vector3(&data.x_wl[0].translation.vector)),
            rotation: Some(scene::quaternion(&data.x_wl[0].rotation)),
        });
        for (i, link) in robot.links.iter().enumerate().skip(1) {
            let parent = link.parent.unwrap_or(0);
            let x_pl = data.x_wl[parent].inverse() * data.x_wl[i];
            transforms.push(FrameTransform {
                timestamp: ts,
                parent_frame_id: robot.links[parent].name.clone(),
                child_frame_id: link.name.clone(),
                translation: Some(scene::vector3(&x_pl.translation.vector)),
                rotation: Some(scene::quaternion(&x_pl.rotation)),
            });
        }
        self.ch.tf.log_with_time(&FrameTransforms { transforms }, t);
        Ok(())
    }

    fn joint_states(robot: &RobotModel, q: &Joints, qd: &Joints, t_ns: u64) -> JointStates {
        JointStates {
            timestamp: Some(scene::timestamp(t_ns)),
            joints: (0..DOF)
                .map(|j| JointState {
                    name: robot.joints[j].name.clone(),
                    position: Some(q[j]),
                    velocity: Some(qd[j]),
                    acceleration: None,
                    effort: None,
                })
                .collect(),
        }
    }

    /// The plan: the planned path (waypoint `k` at `k * planner_dt_s`) on `/tf`,
    /// `/joint_states/planned` and `/scene/path/planned`, and, with diagnostics, the
    /// iteration records, the force arrows and the virtual obstacle on/off events.
    pub fn log_plan(
        &mut self,
        model: &PlanningModel,
        path: &[Joints],
        diagnostics: Option<&[IterationDiag]>,
        planner_dt_s: f64,
    ) -> Result<()> {
        if self.planner_dt_ns.is_some() {
            return Err(Error::runtime("recorder: log_plan called twice"));
        }
        if self.exec_started {
            return Err(Error::runtime(
                "recorder: log_plan must come before anything on the execution clock",
            ));
        }
        if !(planner_dt_s.is_finite() && planner_dt_s > 0.0) {
            return Err(Error::runtime(format!(
                "recorder: planner_dt_s must be > 0, got {planner_dt_s}"
            )));
        }
        let robot = model.robot.clone();
        let dt_ns = to_ns(planner_dt_s, "planner_dt_s")?.max(1);
        let at = |k: usize| -> u64 { k as u64 * dt_ns };
        let mut data = KinematicsData::new(&robot);
        let mut tool = Vec::with_capacity(path.len());
        for (k, q) in path.iter().enumerate() {
            forward_kinematics(&robot, &mut data, q);
            tool.push(data.x_wl[robot.tool_link].translation.vector);
            self.log_tf(&robot, &data, at(k))?;
            let qd = match path.get(k + 1) {
                Some(next) => (next - q) / planner_dt_s,
                None => Joints::zeros(),
            };
            let t = self.stamp(topics::JOINT_STATES_PLANNED, at(k))?;
            self.ch
                .joint_states_planned
                .log_with_time(&Self::joint_states(&robot, q, &qd, t), t);
        }
        let t = self.stamp(topics::SCENE_PATH_PLANNED, 0)?;
        let mut e = scene::entity(t, WORLD_FRAME, "planned".into(), false);
        e.lines.push(scene::line_strip(
            &tool,
            self.opts.path_line_width_m,
            scene::PLANNED_PATH_COLOR,
        ));
        self.ch.path_planned.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities: vec![e],
            },
            t,
        );

        let last_k = path.len().saturating_sub(1);
        let mut end_k = last_k;
        if let Some(diags) = diagnostics {
            self.log_diagnostics(model, diags, dt_ns)?;
            end_k = end_k.max(diags.last().map_or(0, |d| d.iteration));
        }
        self.planner_dt_ns = Some(dt_ns);
        self.exec_offset_ns = at(end_k + 1);
        Ok(())
    }

    fn log_diagnostics(
        &mut self,
        model: &PlanningModel,
        diags: &[IterationDiag],
        dt_ns: u64,
    ) -> Result<()> {
        let robot = model.robot.clone();
        let mut data = KinematicsData::new(&robot);
        let max_force = diags
            .iter()
            .flat_map(|d| d.point_forces.iter())
            .map(|f| Vec3::from(*f).norm())
            .filter(|n| n.is_finite())
            .fold(0.0, f64::max);
        let scale = if max_force > 0.0 {
            self.opts.force_arrow_length_m / max_force
        } else {
            0.0
        };
        let mut virtual_on = false;
        let mut last_t = 0;
        for d in diags {
            let t_ns = d.iteration as u64 * dt_ns;
            last_t = t_ns;
            // The iteration record. JSON has no NaN or infinity: a non-finite value is left
            // out (the Plot panel shows a gap).
            let mut rec = serde_json::Map::new();
            rec.insert("iteration".into(), d.iteration.into());
            if let Some(t) = self.trial {
                rec.insert("trial".into(), t.into());
            }
            for (key, v) in [
                ("u_att", Some(d.u_att)),
                ("u_rep", Some(d.u_rep)),
                ("f_att", Some(d.f_att)),
                ("f_rep", Some(d.f_rep)),
                ("f_vir", Some(d.f_vir)),
                ("f_total", Some(d.f_total)),
                ("lambda", Some(d.lambda)),
                ("goal_distance", Some(d.goal_distance)),
                ("nearest_distance", d.nearest_distance),
            ] {
                if let Some(v) = v.filter(|v| v.is_finite()) {
                    rec.insert(key.into(), v.into());
                }
            }
            if let Some(v) = d.nearest_point {
                rec.insert("nearest_point".into(), v.into());
            }
            if let Some(v) = d.nearest_sphere {
                rec.insert("nearest_sphere".into(), v.into());
            }
            if let Some(o) = d.nearest_obstacle.and_then(|i| model.obstacles.get(i)) {
                rec.insert("nearest_obstacle".into(), o.name.clone().into());
            }
            rec.insert("virtual_on".into(), d.virtual_on.into());
            let bytes = serde_json::to_vec(&rec)
                .map_err(|e| Error::runtime(format!("recorder: JSON: {e}")))?;
            let t = self.stamp(topics::PLANNER_ITERATIONS, t_ns)?;
            self.ch
                .iterations
                .log_with_meta(&bytes, PartialMetadata::with_log_time(t));

            // Force arrows on the arm points at this iteration's configuration.
            if d.q.len() == DOF {
                let q = Joints::from_column_slice(&d.q);
                forward_kinematics(&robot, &mut data, &q);
                let t = self.stamp(topics::SCENE_FORCES, t_ns)?;
                let mut e = scene::entity(t, WORLD_FRAME, "forces".into(), false);
                for (p, f) in model.points.iter().zip(&d.point_forces) {
                    let f = Vec3::from(*f);
                    let n = f.norm();
                    if !(n.is_finite() && n > 0.0) {
                        continue;
                    }
                    let p_w = data.x_wl[p.link] * nalgebra::Point3::from(p.p_l);
                    e.arrows.push(scene::arrow(
                        &p_w.coords,
                        &f,
                        (n * scale).max(1e-4),
                        0.006,
                        scene::FORCE_COLOR,
                    ));
                }
                e.metadata
                    .push(scene::kv("iteration", d.iteration.to_string()));
                self.ch.forces.log_with_time(
                    &SceneUpdate {
                        deletions: Vec::new(),
                        entities: vec![e],
                    },
                    t,
                );
            }

            if d.virtual_on != virtual_on {
                virtual_on = d.virtual_on;
                let text = if virtual_on {
                    format!(
                        "local minimum at iteration {}: virtual obstacle on",
                        d.iteration
                    )
                } else {
                    format!("virtual obstacle off at iteration {}", d.iteration)
                };
                let level = if virtual_on {
                    EventLevel::Warning
                } else {
                    EventLevel::Info
                };
                self.push_event(t_ns, level, &text);
            }
        }
        if virtual_on {
            self.push_event(
                last_t,
                EventLevel::Info,
                "virtual obstacle off (plan ended)",
            );
        }
        Ok(())
    }

    /// How the plan ended, as an event at the end of the plan segment: reached (info), local
    /// minimum and other failures (warning), numerical errors (error).
    pub fn log_plan_outcome(&mut self, status: PlanStatus, message: Option<&str>) -> Result<()> {
        let t_ns = self.exec_offset_ns;
        let level = match status {
            PlanStatus::Reached => EventLevel::Info,
            PlanStatus::NumericalError => EventLevel::Error,
            _ => EventLevel::Warning,
        };
        let text = match (status, message) {
            (PlanStatus::Reached, _) => "plan reached the goal".to_string(),
            (PlanStatus::LocalMinimum, Some(m)) => format!("plan ended in a local minimum: {m}"),
            (PlanStatus::LocalMinimum, None) => "plan ended in a local minimum".to_string(),
            (s, Some(m)) => format!("plan ended: {s}: {m}"),
            (s, None) => format!("plan ended: {s}"),
        };
        self.push_event(t_ns, level, &text);
        Ok(())
    }

    /// Executed states `(t, q, qd)`, `t` on the execution clock (s), increasing: every state
    /// on `/joint_states`; every `decimation`-th state (counted over all calls) and the last
    /// one of each call on `/tf` and in the executed tool path. May be called repeatedly with
    /// consecutive batches.
    pub fn log_executed_states(
        &mut self,
        model: &PlanningModel,
        states: &[(f64, Joints, Joints)],
        decimation: usize,
    ) -> Result<()> {
        if decimation == 0 {
            return Err(Error::runtime("recorder: decimation must be >= 1"));
        }
        if states.is_empty() {
            return Ok(());
        }
        self.exec_started = true;
        let robot = model.robot.clone();
        let mut data = KinematicsData::new(&robot);
        let mut tool: Vec<Vec3> = self.exec_last_tool.into_iter().collect();
        let first_t = self.exec_offset_ns + to_ns(states[0].0, "state time")?;
        for (i, (t, q, qd)) in states.iter().enumerate() {
            let t_ns = self.exec_offset_ns + to_ns(*t, "state time")?;
            let t_js = self.stamp(topics::JOINT_STATES, t_ns)?;
            self.ch
                .joint_states
                .log_with_time(&Self::joint_states(&robot, q, qd, t_js), t_js);
            if self.exec_count.is_multiple_of(decimation) || i + 1 == states.len() {
                forward_kinematics(&robot, &mut data, q);
                self.log_tf(&robot, &data, t_ns)?;
                tool.push(data.x_wl[robot.tool_link].translation.vector);
            }
            self.exec_count += 1;
        }
        if self.exec_batches == 0 {
            // The arrows of the last planner iteration do not belong to the execution.
            let t = self.stamp(topics::SCENE_FORCES, first_t)?;
            self.ch.forces.log_with_time(
                &SceneUpdate {
                    deletions: vec![SceneEntityDeletion {
                        timestamp: Some(scene::timestamp(t)),
                        r#type: scene_entity_deletion::Type::All as i32,
                        id: String::new(),
                    }],
                    entities: Vec::new(),
                },
                t,
            );
        }
        self.exec_last_tool = tool.last().copied();
        let t = self.stamp(topics::SCENE_PATH_EXECUTED, first_t)?;
        let mut e = scene::entity(
            t,
            WORLD_FRAME,
            format!("executed/{}", self.exec_batches),
            false,
        );
        e.lines.push(scene::line_strip(
            &tool,
            self.opts.path_line_width_m,
            scene::EXECUTED_PATH_COLOR,
        ));
        self.ch.path_executed.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities: vec![e],
            },
            t,
        );
        self.exec_batches += 1;
        Ok(())
    }

    /// Contacts reported by the simulator (times on the execution clock). Drawn on
    /// `/scene/contacts` for [`RecorderOptions::contact_lifetime_s`] each; the first contact
    /// of a link-obstacle pair (or one after a gap longer than that) is a collision event.
    pub fn log_contacts(&mut self, contacts: &[Contact]) -> Result<()> {
        let stamped = contacts
            .iter()
            .map(|c| Ok((self.exec_offset_ns + to_ns(c.t, "contact time")?, c.clone())))
            .collect::<Result<Vec<_>>>()?;
        self.exec_started |= !stamped.is_empty();
        self.contacts.extend(stamped);
        Ok(())
    }

    /// An event on `/events` (the trial index is added to the text).
    pub fn log_event(&mut self, time: EventTime, level: EventLevel, text: &str) -> Result<()> {
        let t_ns = match time {
            EventTime::Iteration(k) => {
                let dt_ns = self.planner_dt_ns.ok_or_else(|| {
                    Error::runtime("recorder: EventTime::Iteration needs log_plan first")
                })?;
                (k as u64).saturating_mul(dt_ns)
            }
            EventTime::Execution(t) => {
                let t_ns = self.exec_offset_ns + to_ns(t, "event time")?;
                self.exec_started = true;
                t_ns
            }
            EventTime::Recording(t) => to_ns(t, "event time")?,
        };
        self.push_event(t_ns, level, text);
        Ok(())
    }

    /// Write the buffered contacts and events in time order.
    fn flush_buffered(&mut self) -> Result<()> {
        let mut contacts = std::mem::take(&mut self.contacts);
        contacts.sort_by_key(|(t, _)| *t);
        let lifetime_s = self.opts.contact_lifetime_s.max(0.0);
        let lifetime_ns = to_ns(lifetime_s, "contact lifetime")?;
        let lifetime = FgDuration::saturating_from_secs_f64(lifetime_s);
        let mut last_seen: HashMap<(String, String), u64> = HashMap::new();
        let mut i = 0;
        while i < contacts.len() {
            let t_ns = contacts[i].0;
            let mut j = i;
            let mut entities: BTreeMap<String, foxglove::messages::SceneEntity> = BTreeMap::new();
            while j < contacts.len() && contacts[j].0 == t_ns {
                let c = &contacts[j].1;
                let key = (c.link.clone(), c.obstacle.clone());
                let new = last_seen
                    .get(&key)
                    .is_none_or(|&prev| t_ns - prev > lifetime_ns);
                if new {
                    let p = c.point * 1e3;
                    let text = format!(
                        "collision: {} with {} at [{:.1}, {:.1}, {:.1}] mm, depth {:.2} mm",
                        c.link,
                        c.obstacle,
                        p.x,
                        p.y,
                        p.z,
                        c.depth * 1e3
                    );
                    self.push_event(t_ns, EventLevel::Error, &text);
                }
                last_seen.insert(key, t_ns);
                let id = format!("contact/{}/{}", c.link, c.obstacle);
                let e = entities.entry(id.clone()).or_insert_with(|| {
                    let mut e = scene::entity(t_ns, WORLD_FRAME, id, false);
                    e.lifetime = Some(lifetime);
                    e.metadata.push(scene::kv("link", c.link.clone()));
                    e.metadata.push(scene::kv("obstacle", c.obstacle.clone()));
                    e
                });
                e.spheres
                    .push(scene::sphere(&c.point, 0.006, scene::CONTACT_COLOR));
                if c.normal.norm() > 0.0 {
                    e.arrows.push(scene::arrow(
                        &c.point,
                        &c.normal,
                        0.05,
                        0.003,
                        scene::CONTACT_COLOR,
                    ));
                }
                e.metadata
                    .push(scene::kv("depth_m", format!("{:.6}", c.depth)));
                j += 1;
            }
            let t = self.stamp(topics::SCENE_CONTACTS, t_ns)?;
            self.ch.contacts.log_with_time(
                &SceneUpdate {
                    deletions: Vec::new(),
                    entities: entities.into_values().collect(),
                },
                t,
            );
            i = j;
        }
        let mut events = std::mem::take(&mut self.events);
        events.sort_by_key(|(t, _)| *t);
        for (t_ns, msg) in events {
            let t = self.stamp(topics::EVENTS, t_ns)?;
            self.ch.events.log_with_time(&msg, t);
        }
        Ok(())
    }

    /// Write the buffered records, close the file and (for [`Recorder::create`]) rename it
    /// into place.
    pub fn finish(mut self) -> Result<()> {
        let r = self.finish_inner();
        match (r, &self.dest) {
            (Ok(Sink::File(w)), Dest::File { tmp, path }) => {
                let (tmp, path) = (tmp.clone(), path.clone());
                let sync = self.opts.sync;
                let done = w
                    .into_inner()
                    .map_err(|e| e.into_error())
                    .and_then(|f| if sync { f.sync_all() } else { Ok(()) })
                    .map_err(|source| Error::Output {
                        path: tmp.clone(),
                        source,
                    })
                    .and_then(|()| {
                        std::fs::rename(&tmp, &path).map_err(|source| Error::Output {
                            path: path.clone(),
                            source,
                        })
                    });
                if done.is_err() {
                    let _ = std::fs::remove_file(&tmp);
                }
                done
            }
            (Ok(_), _) => Ok(()),
            (Err(e), _) => {
                if let Dest::File { tmp, .. } = &self.dest {
                    let _ = std::fs::remove_file(tmp);
                }
                Err(e)
            }
        }
    }

    /// Finish an in-memory recording and return the MCAP file.
    pub fn finish_to_bytes(mut self) -> Result<Vec<u8>> {
        if !matches!(self.dest, Dest::Memory) {
            return Err(Error::runtime(
                "recorder: finish_to_bytes needs a recorder from Recorder::in_memory",
            ));
        }
        match self.finish_inner()? {
            Sink::Memory(c) => Ok(c.into_inner()),
            Sink::File(_) => Err(Error::runtime("recorder: unexpected file sink")),
        }
    }

    fn finish_inner(&mut self) -> Result<Sink> {
        let path = match &self.dest {
            Dest::File { tmp, .. } => tmp.clone(),
            Dest::Memory => PathBuf::from("<memory>"),
        };
        let buffered = self.flush_buffered();
        let handle = self
            .handle
            .take()
            .ok_or_else(|| Error::runtime("recorder: already finished"))?;
        let closed = handle.close();
        buffered?;
        let target = closed.map_err(|e| Error::Output {
            path: path.clone(),
            source: io_err(e),
        })?;
        if let Some(source) = target.error {
            return Err(Error::Output { path, source });
        }
        Ok(target.sink)
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if let Some(handle) = self.handle.take() {
            // Not finished: close the writer, then remove what it wrote.
            drop(handle);
            if let Dest::File { tmp, .. } = &self.dest {
                let _ = std::fs::remove_file(tmp);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recorder_is_send() {
        fn send<T: Send>() {}
        send::<Recorder>();
    }

    #[test]
    fn times_must_be_finite_and_non_negative() {
        assert_eq!(to_ns(1.5, "t").unwrap(), 1_500_000_000);
        assert!(to_ns(-1e-9, "t").is_err());
        assert!(to_ns(f64::NAN, "t").is_err());
        assert!(to_ns(f64::INFINITY, "t").is_err());
    }

    #[test]
    fn per_channel_time_never_goes_back() {
        let mut r = Recorder::in_memory(RecorderOptions::default());
        r.stamp(topics::TF, 10).unwrap();
        r.stamp(topics::TF, 10).unwrap();
        r.stamp(topics::EVENTS, 5).unwrap();
        assert!(r.stamp(topics::TF, 9).is_err());
        r.finish_to_bytes().unwrap();
    }
}
