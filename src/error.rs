//! The crate's one error type.
//!
//! Errors are for bad input and I/O; a planner that fails to reach its goal returns an
//! outcome ([`crate::planner::PlanStatus`]), not an error.
//!
//! Every input error names the file, the key path inside it (`obstacles[1].radius`) when there
//! is one, and what is wrong, on one line.

use std::fmt;
use std::path::{Path, PathBuf};

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input: a file (scenario, URDF, mesh), an optional key path inside it, a message.
    /// Exit code 2.
    #[error("{}", InputDisplay { file, key: key.as_deref(), msg })]
    Input {
        /// The file the input came from (or `<command line>`).
        file: PathBuf,
        /// The key path inside the file, e.g. `obstacles[1].radius`.
        key: Option<String>,
        /// What is wrong.
        msg: String,
    },
    /// A command-line flag or argument is wrong. Exit code 2.
    #[error("{0}")]
    Usage(String),
    /// An output could not be written (unwritable directory, full disk). Exit code 2: the
    /// destination was given by the user.
    #[error("cannot write {}: {source}", path.display())]
    Output {
        /// The file or directory that could not be written.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A failure while running (not the user's input). Exit code 1.
    #[error("{0}")]
    Runtime(String),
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

    /// A usage error (bad flag or argument).
    pub fn usage(msg: impl Into<String>) -> Self {
        Error::Usage(msg.into())
    }

    /// A runtime failure.
    pub fn runtime(msg: impl Into<String>) -> Self {
        Error::Runtime(msg.into())
    }

    /// The process exit code for this error: 2 for bad input or usage, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input { .. } | Error::Usage(_) | Error::Output { .. } => 2,
            Error::Runtime(_) => 1,
        }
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
        assert_eq!(e.exit_code(), 2);
        assert_eq!(Error::runtime("x").exit_code(), 1);
    }
}
