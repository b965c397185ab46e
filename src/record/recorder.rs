//! The [`Recorder`]: its state, its construction over a sink, the per-channel time stamps,
//! the event buffer, and the robot-state messages (`/tf`, joint states) that the plan and the
//! execution both write.

use super::channels::Channels;
use super::sink::{Dest, Sink, Target, io_err};
use super::{
    Compression, Contact, EventLevel, LOG_NAME, RecorderOptions, WORLD_FRAME, scene, topics,
};
use crate::error::{Error, Result};
use crate::math::{DOF, Joints, Vec3};
use crate::robot::RobotModel;
use crate::robot::kinematics::KinematicsData;
use foxglove::messages::{FrameTransform, FrameTransforms, JointState, JointStates, Log};
use foxglove::{Context, McapCompression, McapWriteOptions, McapWriterHandle};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

/// Writes one run to one MCAP file. See the [module documentation](super) for the channels
/// and the time convention.
///
/// [`Recorder::create`] writes to `<path>.tmp` and renames it to `path` in
/// [`Recorder::finish`]; dropped without `finish`, or when `finish` fails, the recorder removes
/// the temporary file and nothing appears under `path`.
pub struct Recorder {
    pub(super) opts: RecorderOptions,
    pub(super) dest: Dest,
    /// The foxglove context (one per recorder: recorders never see each other's channels).
    _ctx: Arc<Context>,
    pub(super) handle: Option<McapWriterHandle<Target>>,
    pub(super) ch: Channels,
    /// Last timestamp per topic (ns).
    last: HashMap<&'static str, u64>,
    pub(super) trial: Option<u64>,
    pub(super) setup_done: bool,
    /// Nanoseconds per planner iteration, once a plan was logged.
    pub(super) planner_dt_ns: Option<u64>,
    /// Something was logged on the execution clock (the plan must come before).
    pub(super) exec_started: bool,
    /// Start of the execution segment (ns).
    pub(super) exec_offset_ns: u64,
    /// Executed states logged so far (for the decimation).
    pub(super) exec_count: usize,
    /// Executed path batches logged so far, and the last tool position logged.
    pub(super) exec_batches: usize,
    pub(super) exec_last_tool: Option<Vec3>,
    pub(super) events: Vec<(u64, Log)>,
    pub(super) contacts: Vec<(u64, Contact)>,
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
pub(super) fn to_ns(t: f64, what: &str) -> Result<u64> {
    // Foxglove timestamps hold u32 seconds.
    if (0.0..4.0e9).contains(&t) {
        Ok((t * 1e9).round() as u64)
    } else {
        Err(Error::Recorder(format!(
            "recorder: {what} must be a finite time >= 0 s, got {t}"
        )))
    }
}

impl Recorder {
    pub(super) fn with_sink(sink: Sink, dest: Dest, opts: RecorderOptions) -> Result<Recorder> {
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

    pub(super) fn handle(&self) -> Result<&McapWriterHandle<Target>> {
        self.handle
            .as_ref()
            .ok_or_else(|| Error::Recorder("recorder: already finished".into()))
    }

    /// Check that `t_ns` does not go back in time on `topic`, and remember it.
    pub(super) fn stamp(&mut self, topic: &'static str, t_ns: u64) -> Result<u64> {
        let last = self.last.entry(topic).or_insert(0);
        if t_ns < *last {
            return Err(Error::Recorder(format!(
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

    pub(super) fn push_event(&mut self, t_ns: u64, level: EventLevel, text: &str) {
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

    /// `/tf` at `t_ns`: `world -> root`, then every link from its parent (as in the URDF).
    pub(super) fn log_tf(
        &mut self,
        robot: &RobotModel,
        data: &KinematicsData,
        t_ns: u64,
    ) -> Result<()> {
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

    pub(super) fn joint_states(
        robot: &RobotModel,
        q: &Joints,
        qd: &Joints,
        t_ns: u64,
    ) -> JointStates {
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
