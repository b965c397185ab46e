//! Planner parameter tables (`[planner.<name>]`): parsed and checked through
//! [`crate::params`].
//!
//! Planner parameters are always SI (metres, radians, seconds), whatever the scenario's
//! `units` says.

use crate::error::Result;
use crate::params::FromTable;
use std::path::Path;

/// Parse `[planner.<name>]` into `T` (defaults for missing keys, unknown keys refused), then
/// check it. Errors name `file` and the key path `planner.<name>.<key>`.
pub fn parse_params<T: FromTable>(
    file: &Path,
    name: &str,
    table: Option<&toml::Table>,
) -> Result<T> {
    T::from_table(file, &format!("planner.{name}"), table)
}
