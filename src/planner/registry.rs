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
///
/// Every planner's table may also hold `max_time_s`, the time budget of one plan (s, > 0):
/// a plan still running then ends as `timeout` ([`Budgeted`]).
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
    let Some(v) = table.and_then(|t| t.get(MAX_TIME_KEY)) else {
        return (e.build)(file, prefix, table);
    };
    let bad = |why: &str| Error::file(file, format!("{prefix}.{MAX_TIME_KEY}: {why}"));
    let secs = match v {
        toml::Value::Float(x) => *x,
        toml::Value::Integer(i) => *i as f64,
        other => {
            return Err(bad(&format!(
                "expected a number of seconds, got {}",
                other.type_str()
            )));
        }
    };
    if !(secs.is_finite() && secs > 0.0 && secs <= 1e6) {
        return Err(bad(&format!("must be > 0 and at most 1e6 s, got {secs}")));
    }
    let mut rest = table.cloned().unwrap_or_default();
    rest.remove(MAX_TIME_KEY);
    Ok(Box::new(Budgeted {
        inner: (e.build)(file, prefix, Some(&rest))?,
        max_time: std::time::Duration::from_secs_f64(secs),
    }))
}

/// The key of a plan's time budget in every planner's table.
pub const MAX_TIME_KEY: &str = "max_time_s";

/// A planner with a time budget per plan (`max_time_s`): the problem's own budget (e.g. a
/// study's `--plan-time-limit`) when that is shorter, else this one.
pub struct Budgeted {
    /// The planner.
    pub inner: Box<dyn Planner>,
    /// Its budget per plan.
    pub max_time: std::time::Duration,
}

impl Planner for Budgeted {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn model(&self) -> Option<crate::planning_model::ModelKind> {
        self.inner.model()
    }

    fn validity(&self) -> super::validity::Checker {
        self.inner.validity()
    }

    fn plan(&self, problem: &super::Problem) -> super::PlanOutcome {
        let mut p = *problem;
        p.time_limit = Some(p.time_limit.map_or(self.max_time, |t| t.min(self.max_time)));
        self.inner.plan(&p)
    }

    fn params_json(&self) -> serde_json::Value {
        let mut v = self.inner.params_json();
        if let Some(o) = v.as_object_mut() {
            o.insert(MAX_TIME_KEY.into(), self.max_time.as_secs_f64().into());
        }
        v
    }
}
