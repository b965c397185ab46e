//! The crate's one error type.
//!
//! Errors are for bad input, bad arguments and I/O; a planner that fails to reach its goal
//! returns an outcome ([`crate::planner::PlanStatus`]), not an error.
//!
//! Every input error names the file, the key path inside it (`obstacles[1].radius`) when there
//! is one, and what is wrong, on one line.

use std::fmt;
use std::path::{Path, PathBuf};

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong: one variant per kind of failure. What each means for a process's exit
/// code is the command line's business (`apf-arm` maps bad input, bad arguments and unwritable
/// outputs to 2, the rest to 1).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input: a file (scenario, URDF, mesh, study directory), an optional key path inside
    /// it, a message.
    #[error("{}", InputDisplay { file, key: key.as_deref(), msg })]
    Input {
        /// The file the input came from.
        file: PathBuf,
        /// The key path inside the file, e.g. `obstacles[1].radius`.
        key: Option<String>,
        /// What is wrong.
        msg: String,
    },
    /// A planner name that no planner has.
    #[error("unknown planner {name:?} (available: {})", available.join(", "))]
    UnknownPlanner {
        /// The name asked for.
        name: String,
        /// The names there are.
        available: Vec<String>,
    },
    /// A planner named twice where each runs once.
    #[error("{0:?} is listed twice (each planner runs once per trial)")]
    DuplicatePlanner(String),
    /// An argument of a call (or of the command line) outside what it accepts.
    #[error("{0}")]
    InvalidArgument(String),
    /// An output could not be written (unwritable directory, full disk).
    #[error("cannot write {}: {source}", path.display())]
    Output {
        /// The file or directory that could not be written.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A value could not be encoded as JSON.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// Records could not be encoded as CSV.
    #[error("CSV: {0}")]
    Csv(String),
    /// The study log (OMPL's format) could not be written.
    #[error("OMPL log: {0}")]
    OmplLog(String),
    /// A figure could not be drawn.
    #[error("plot: {0}")]
    Plot(String),
    /// The MCAP recorder failed, or was called out of order.
    #[error("{0}")]
    Recorder(String),
    /// Something that should not happen (a bug, or a resource such as a thread pool that
    /// could not be had).
    #[error("{0}")]
    Internal(String),
}

struct InputDisplay<'a> {
    file: &'a Path,
    key: Option<&'a str>,
    msg: &'a str,
}

impl fmt::Display for InputDisplay<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.key {
            Some(k) => write!(f, "{}: {}: {}", self.file.display(), k, self.msg),
            None => write!(f, "{}: {}", self.file.display(), self.msg),
        }
    }
}

/// `v` as a message shows it: plainly (`0.25`, `-75`), or in exponent form when it is very
/// large or very small (`1e300`, not its 301 digits).
pub fn number(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl Error {
    /// An input error at a key path of a file.
    pub fn input(file: impl Into<PathBuf>, key: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Input {
            file: file.into(),
            key: Some(key.into()),
            msg: msg.into(),
        }
    }

    /// An input error about a whole file.
    pub fn file(file: impl Into<PathBuf>, msg: impl Into<String>) -> Self {
        Error::Input {
            file: file.into(),
            key: None,
            msg: msg.into(),
        }
    }

    /// An argument outside what the call accepts.
    pub fn invalid_argument(msg: impl Into<String>) -> Self {
        Error::InvalidArgument(msg.into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_error_names_file_and_key() {
        let e = Error::input(
            "scenarios/a.toml",
            "obstacles[1].radius",
            "must be > 0, got -1",
        );
        assert_eq!(
            e.to_string(),
            "scenarios/a.toml: obstacles[1].radius: must be > 0, got -1"
        );
    }

    #[test]
    fn numbers_in_messages_are_short() {
        assert_eq!(number(-75.0), "-75");
        assert_eq!(number(0.25), "0.25");
        assert_eq!(number(1e300), "1e300");
        assert_eq!(number(-1e-30), "-1e-30");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(f64::NAN), "NaN");
    }
}
