//! Planner parameter tables (`[planner.<name>]`): parsing with key paths, and checks.
//!
//! Planner parameters are always SI (metres, radians, seconds), whatever the scenario's
//! `units` says.

use crate::error::{Error, Result};
use serde::de::DeserializeOwned;
use std::path::Path;

/// A parameter set that can say which of its values is out of range.
pub trait CheckParams {
    /// `Err((key, message))` for the first value out of range.
    fn check(&self) -> std::result::Result<(), (String, String)>;
}

/// Parse `[planner.<name>]` into `T` (defaults for missing keys, unknown keys refused), then
/// check it. Errors name `file` and the key path `planner.<name>.<key>`.
pub fn parse_params<T: DeserializeOwned + Default + CheckParams>(
    file: &Path,
    name: &str,
    table: Option<&toml::Table>,
) -> Result<T> {
    let params: T = match table {
        None => T::default(),
        Some(t) => {
            serde_path_to_error::deserialize(toml::Value::Table(t.clone())).map_err(|e| {
                let path = e.path().to_string();
                let key = if path == "." {
                    format!("planner.{name}")
                } else {
                    format!("planner.{name}.{path}")
                };
                Error::input(file, key, e.inner().message().trim().replace('\n', " "))
            })?
        }
    };
    params
        .check()
        .map_err(|(k, m)| Error::input(file, format!("planner.{name}.{k}"), m))?;
    Ok(params)
}

/// `Err` unless `v` is finite and > 0.
pub fn positive(key: &str, v: f64) -> std::result::Result<(), (String, String)> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err((key.into(), format!("must be a finite number > 0, got {v}")))
    }
}

/// `Err` unless `v` is finite and >= 0.
pub fn non_negative(key: &str, v: f64) -> std::result::Result<(), (String, String)> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err((key.into(), format!("must be a finite number >= 0, got {v}")))
    }
}

/// `Err` unless `v` is > 0 or +infinity (a clamp that may be off).
pub fn positive_or_inf(key: &str, v: f64) -> std::result::Result<(), (String, String)> {
    if v > 0.0 {
        Ok(())
    } else {
        Err((key.into(), format!("must be > 0, got {v}")))
    }
}

/// The checks of the potential's own parameters ([`crate::planner::field::FieldParams`]),
/// shared by every planner that evaluates it: `mu`, `d0`, `d_min` > 0, `k`, `goal_fade` >= 0,
/// `d_min` < `d0`.
pub fn check_field(
    f: &crate::planner::field::FieldParams,
) -> std::result::Result<(), (String, String)> {
    positive("mu", f.mu)?;
    non_negative("k", f.k)?;
    positive("d0", f.d0)?;
    positive("d_min", f.d_min)?;
    non_negative("goal_fade", f.goal_fade)?;
    if f.d_min >= f.d0 {
        return Err((
            "d_min".into(),
            format!("must be below d0 ({}), got {}", f.d0, f.d_min),
        ));
    }
    Ok(())
}
