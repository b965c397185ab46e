//! The planners this build provides: one table, from which the names (`--planner`,
//! `[planner.<name>]`) and the construction from a scenario's parameter table both come.
//!
//! Each planner's name is its [`Registered::NAME`], written once in its own file.

use super::{
    Planner, cartesian_apf::CartesianApf, genetic::Genetic, improved_apf::ImprovedApf,
    numerical_apf::NumericalApf, rrt_connect::RrtConnect, sampling_apf::SamplingApf,
};
use crate::error::{Error, Result};
use crate::params::FromTable;
use std::path::Path;

/// A planner the registry builds from its `[planner.<NAME>]` table.
pub trait Registered: Planner + Sized + 'static {
    /// Its name.
    const NAME: &'static str;
    /// Its parameters (`[planner.<NAME>]`: every key optional, unknown keys refused).
    type Params: FromTable;
    /// The planner with these parameters.
    fn with_params(params: Self::Params) -> Self;
}

/// Builds a planner from the parameter table at a key path of a file.
type Build = fn(&Path, &str, Option<&toml::Table>) -> Result<Box<dyn Planner>>;

/// One planner of the registry.
#[derive(Clone, Copy)]
pub struct Entry {
    /// Its name.
    pub name: &'static str,
    build: Build,
}

fn build<P: Registered>(
    file: &Path,
    prefix: &str,
    table: Option<&toml::Table>,
) -> Result<Box<dyn Planner>> {
    Ok(Box::new(P::with_params(P::Params::from_table(
        file, prefix, table,
    )?)))
}

const fn entry<P: Registered>() -> Entry {
    Entry {
        name: P::NAME,
        build: build::<P>,
    }
}

/// Every planner, in report order (the paper's planner first, the baselines, RRT-Connect).
pub const PLANNERS: [Entry; 6] = [
    entry::<ImprovedApf>(),
    entry::<CartesianApf>(),
    entry::<SamplingApf>(),
    entry::<NumericalApf>(),
    entry::<Genetic>(),
    entry::<RrtConnect>(),
];

/// Their names, in the same order.
pub const NAMES: [&str; PLANNERS.len()] = {
    let mut names = [""; PLANNERS.len()];
    let mut i = 0;
    while i < PLANNERS.len() {
        names[i] = PLANNERS[i].name;
        i += 1;
    }
    names
};

/// The names, as a slice.
pub fn names() -> &'static [&'static str] {
    &NAMES
}

/// Build the built-in planner `name` with the parameters of `table`, the table at key path
/// `prefix` of `file` (errors name `<prefix>.<key>`), or [`Error::UnknownPlanner`].
pub fn build_named(
    name: &str,
    file: &Path,
    prefix: &str,
    table: Option<&toml::Table>,
) -> Result<Box<dyn Planner>> {
    let e = PLANNERS
        .iter()
        .find(|e| e.name == name)
        .ok_or_else(|| Error::UnknownPlanner {
            name: name.to_string(),
            available: NAMES.iter().map(|s| s.to_string()).collect(),
        })?;
    (e.build)(file, prefix, table)
}
