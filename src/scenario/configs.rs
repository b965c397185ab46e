//! `[planners.<name>]` resolved: named planner configurations, so that one study can run the
//! same algorithm in several configurations side by side (e.g. the improved APF in the paper
//! model and in the spheres model, RRT-Connect checking the true geometry).
//!
//! ```toml
//! [planners.apf-paper]
//! algorithm = "improved-apf"    # a built-in planner
//! model = "paper"               # its planning model (default: the scenario's [arm] model)
//! max_iterations = 3000         # any of that planner's [planner.<name>] keys
//! ```

use super::PlannerConfig;
use super::checks::Check;
use crate::error::Result;
use crate::planning_model::ModelKind;
use std::collections::BTreeMap;

pub(super) fn resolve_configs(
    ck: &Check,
    raw: &BTreeMap<String, toml::Table>,
) -> Result<BTreeMap<String, PlannerConfig>> {
    let known = crate::planner::AVAILABLE;
    let mut out = BTreeMap::new();
    for (name, table) in raw {
        let key = format!("planners.{name}");
        // (the name goes into file names: a study's MCAP logs, trial-<i>-<name>.mcap)
        let plain = |c: char| c.is_ascii_alphanumeric() || "-_.+".contains(c);
        if name.is_empty() || name.starts_with('.') || !name.chars().all(plain) {
            return Err(ck.err(
                &key,
                "a configuration's name must be non-empty, of letters, digits and - _ . + only, \
                 not starting with a dot",
            ));
        }
        if known.contains(&name.as_str()) {
            return Err(ck.err(
                &key,
                format!(
                    "{name:?} is a built-in planner: set its parameters in [planner.{name}], or \
                     give the configuration another name"
                ),
            ));
        }
        let mut table = table.clone();
        let algorithm = match table.remove("algorithm") {
            Some(toml::Value::String(a)) if known.contains(&a.as_str()) => a,
            Some(toml::Value::String(a)) => {
                return Err(ck.err(
                    &format!("{key}.algorithm"),
                    format!("unknown planner {a:?} (known: {})", known.join(", ")),
                ));
            }
            Some(_) => {
                return Err(ck.err(
                    &format!("{key}.algorithm"),
                    "must be a planner's name, a string",
                ));
            }
            None => {
                return Err(ck.err(
                    &format!("{key}.algorithm"),
                    format!("missing: which planner ({})", known.join(", ")),
                ));
            }
        };
        let model = match table.remove("model") {
            None => None,
            Some(v) => Some(v.try_into::<ModelKind>().map_err(|_| {
                ck.err(&format!("{key}.model"), "must be \"paper\" or \"spheres\"")
            })?),
        };
        out.insert(
            name.clone(),
            PlannerConfig {
                algorithm,
                model,
                table,
            },
        );
    }
    Ok(out)
}
