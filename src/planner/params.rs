//! Planner parameter tables (`[planner.<name>]`): parsed and checked through
//! [`crate::params`], and the checks of the potential's own parameters that every field
//! planner shares.
//!
//! Planner parameters are always SI (metres, radians, seconds), whatever the scenario's
//! `units` says.

use crate::error::Result;
use crate::params::{CheckParams, CheckResult, ParamError, non_negative, parse_table, positive};
use serde::de::DeserializeOwned;
use std::path::Path;

/// Parse `[planner.<name>]` into `T` (defaults for missing keys, unknown keys refused), then
/// check it. Errors name `file` and the key path `planner.<name>.<key>`.
pub fn parse_params<T: DeserializeOwned + Default + CheckParams>(
    file: &Path,
    name: &str,
    table: Option<&toml::Table>,
) -> Result<T> {
    parse_table(file, &format!("planner.{name}"), table)
}

/// The checks of the potential's own parameters ([`crate::planner::field::FieldParams`]),
/// shared by every planner that evaluates it: `mu`, `d0`, `d_min` > 0, `k`, `goal_fade` >= 0,
/// `d_min` < `d0`.
pub fn check_field(f: &crate::planner::field::FieldParams) -> CheckResult {
    positive("mu", f.mu)?;
    non_negative("k", f.k)?;
    positive("d0", f.d0)?;
    positive("d_min", f.d_min)?;
    non_negative("goal_fade", f.goal_fade)?;
    if f.d_min >= f.d0 {
        return Err(ParamError::new(
            "d_min",
            format!("must be below d0 ({}), got {}", f.d0, f.d_min),
        ));
    }
    Ok(())
}
