//! Parameter tables of a scenario file (`[planner.<name>]`, `[execution]`,
//! `[execution.physics]`): parsed into a typed struct (defaults for missing keys, unknown keys
//! refused), then range-checked by the struct itself ([`CheckParams`]). Every error names the
//! file and the key path, e.g. `planner.improved-apf.d0` or `execution.physics.dt`.
//!
//! Shared by the planners and by execution, so neither borrows the other's checks.

use crate::error::{Error, Result};
use serde::de::DeserializeOwned;
use std::path::Path;

/// A value out of range: the key (relative to its table) and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{key}: {msg}")]
pub struct ParamError {
    /// The key, relative to the table being checked (`d0`, `physics.dt`).
    pub key: String,
    /// What is wrong with its value.
    pub msg: String,
}

impl ParamError {
    /// A value of `key` out of range.
    pub fn new(key: impl Into<String>, msg: impl Into<String>) -> Self {
        ParamError {
            key: key.into(),
            msg: msg.into(),
        }
    }

    /// The same error with its key inside the sub-table `table` (`physics` -> `physics.dt`).
    pub fn within(self, table: &str) -> Self {
        ParamError {
            key: format!("{table}.{}", self.key),
            msg: self.msg,
        }
    }
}

/// The result of a range check.
pub type CheckResult = std::result::Result<(), ParamError>;

/// A parameter set that can say which of its values is out of range.
pub trait CheckParams {
    /// `Err` for the first value out of range.
    fn check(&self) -> CheckResult;
}

/// Parse the table at key path `prefix` of `file` into `T` (defaults for missing keys,
/// unknown keys refused), then check it. `None` (no table in the file) gives the defaults.
/// Errors name `file` and the key path `<prefix>.<key>`.
pub fn parse_table<T: DeserializeOwned + Default + CheckParams>(
    file: &Path,
    prefix: &str,
    table: Option<&toml::Table>,
) -> Result<T> {
    let params: T = match table {
        None => T::default(),
        Some(t) => {
            serde_path_to_error::deserialize(toml::Value::Table(t.clone())).map_err(|e| {
                let path = e.path().to_string();
                let key = if path == "." {
                    prefix.to_string()
                } else {
                    format!("{prefix}.{path}")
                };
                Error::input(file, key, e.inner().message().trim().replace('\n', " "))
            })?
        }
    };
    params
        .check()
        .map_err(|e| Error::input(file, format!("{prefix}.{}", e.key), e.msg))?;
    Ok(params)
}

/// `Err` unless `v` is finite and > 0.
pub fn positive(key: &str, v: f64) -> CheckResult {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!("must be a finite number > 0, got {v}"),
        ))
    }
}

/// `Err` unless `v` is finite and >= 0.
pub fn non_negative(key: &str, v: f64) -> CheckResult {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!("must be a finite number >= 0, got {v}"),
        ))
    }
}

/// `Err` unless `v` is > 0 or +infinity (a clamp that may be off).
pub fn positive_or_inf(key: &str, v: f64) -> CheckResult {
    if v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(key, format!("must be > 0, got {v}")))
    }
}

/// `Err` unless the count `v` is at least 1.
pub fn at_least_one(key: &str, v: usize) -> CheckResult {
    if v >= 1 {
        Ok(())
    } else {
        Err(ParamError::new(key, "must be >= 1"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Default, serde::Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct P {
        a: f64,
    }

    impl CheckParams for P {
        fn check(&self) -> CheckResult {
            non_negative("a", self.a)
        }
    }

    fn parse(text: &str) -> Result<P> {
        let t: toml::Table = toml::from_str(text).unwrap();
        parse_table(Path::new("s.toml"), "planner.x", Some(&t))
    }

    #[test]
    fn errors_name_the_key_path() {
        assert_eq!(parse("a = 2.0").unwrap().a, 2.0);
        let e = parse("a = -1.0").unwrap_err().to_string();
        assert!(
            e.starts_with("s.toml: planner.x.a: must be a finite number >= 0"),
            "{e}"
        );
        let e = parse("b = 1.0").unwrap_err().to_string();
        assert!(
            e.starts_with("s.toml: planner.x.b: unknown field `b`"),
            "{e}"
        );
        let e = parse("a = \"x\"").unwrap_err().to_string();
        assert!(e.starts_with("s.toml: planner.x.a: "), "{e}");
        assert_eq!(
            ParamError::new("dt", "m").within("physics").key,
            "physics.dt"
        );
    }
}
