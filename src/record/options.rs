//! The plain input types of a [`Recorder`](super::Recorder): its options, the contacts the
//! simulator reports and the events the caller logs.

use crate::math::Vec3;
use foxglove::messages::log;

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
///
/// [`Recorder`]: super::Recorder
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
    pub(super) fn to_foxglove(self) -> log::Level {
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
    ///
    /// [`Recorder::log_plan`]: super::Recorder::log_plan
    Iteration(usize),
    /// At execution time `t` (s, the simulator's clock).
    Execution(f64),
    /// At `t` seconds from the start of the recording.
    Recording(f64),
}
