//! APF by sampling: Chen et al. 2023, Algorithm 3 (their reference 22), a baseline.
//!
//! Each cycle every joint takes `theta - h`, `theta`, `theta + h`: the `3^n` (729 for the
//! ROCR6) candidate configurations of the lattice around `q`, the current one included.
//! Each candidate within the joint limits costs ONE evaluation of [`field::potential`] (the
//! same potential the improved APF follows: joint-space attraction plus the repulsion of the
//! arm points by the envelope spheres); candidates outside the limits are skipped and not
//! counted. The lowest candidate becomes the next configuration. The plan stops:
//!
//! - `Reached` when `|q - q_goal| <= goal_tolerance` (the goal is then appended to the path);
//!   the lattice `start + h Z^n` reaches the goal only to within `h sqrt(n) / 2` (each joint
//!   to within `h / 2`), so `goal_tolerance` must be at least that (0.0612 rad for the
//!   defaults) or the plan ends in a local minimum next to the goal;
//! - `LocalMinimum` (or `JointLimit`, with a joint at its limit) when no candidate lowers U;
//! - `IterationLimit` after `max_iterations` cycles.
//!
//! Counting: `field_evaluations` = `potential()` calls, `3^n` per cycle when no candidate is
//! outside the limits. Units: rad; the field's parameters are [`FieldParams`], the improved
//! APF's, so that the two planners descend the identical field.

use super::common::{check_endpoints, conclude, stall_status};
use super::field::{self, FieldParams, FieldScratch};
use super::registry::Registered;
use super::{PlanOutcome, PlanStats, PlanStatus, Planner, Problem};
use crate::error::Result;
use crate::math::{DOF, Joints};
use crate::params::{
    CheckParams, CheckResult, FromTable, ParamError, iteration_cap, parse_layered, positive,
};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// `3^DOF`: candidates per cycle.
pub const CANDIDATES: usize = 3usize.pow(DOF as u32);

/// Parameters of [`SamplingApf`]: `[planner.sampling-apf]`, its lattice and stopping rule and
/// the potential's ([`FieldParams`], the improved APF's keys and defaults, so that the two
/// planners descend the identical field). All optional; SI units.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default)]
pub struct SamplingApfParams {
    /// Lattice step `h` of every joint, rad.
    pub h: f64,
    /// Goal tolerance on |q - q_goal|, rad (at least `h sqrt(n) / 2` to be reachable).
    pub goal_tolerance: f64,
    /// Cycle cap.
    pub max_iterations: usize,
    /// The potential: `mu`, `k`, `d0`, `d_min`, `goal_fade`.
    #[serde(flatten)]
    pub field: FieldParams,
}

impl Default for SamplingApfParams {
    fn default() -> Self {
        SamplingApfParams {
            h: 0.05,
            goal_tolerance: 0.065,
            max_iterations: 2000,
            field: FieldParams::default(),
        }
    }
}

impl CheckParams for SamplingApfParams {
    fn check(&self) -> CheckResult {
        positive("h", self.h)?;
        positive("goal_tolerance", self.goal_tolerance)?;
        // (a lattice of step h in six joints reaches within h sqrt(6) / 2 of a point: a
        // smaller tolerance could never be met)
        let reach = self.h * 6f64.sqrt() / 2.0;
        if self.goal_tolerance < reach {
            return Err(ParamError::new(
                "goal_tolerance",
                format!(
                    "must be >= h sqrt(6) / 2 = {reach:.4} rad (the lattice's reach), got {}",
                    self.goal_tolerance
                ),
            ));
        }
        self.field.check()?;
        iteration_cap("max_iterations", self.max_iterations)
    }
}

impl FromTable for SamplingApfParams {
    /// The table's parameters; a table that sets `h` (a number) and no `goal_tolerance` gets
    /// the default tolerance or the lattice's reach `h sqrt(6) / 2`, the larger.
    fn from_table(file: &Path, prefix: &str, table: Option<&toml::Table>) -> Result<Self> {
        let own;
        let mut table = table;
        if let Some(t) = table
            && !t.contains_key("goal_tolerance")
            && let Some(h) = t.get("h").and_then(toml::Value::as_float)
        {
            let tolerance = Self::default().goal_tolerance.max(h * 6f64.sqrt() / 2.0);
            let mut with = t.clone();
            with.insert("goal_tolerance".into(), toml::Value::Float(tolerance));
            own = with;
            table = Some(&own);
        }
        parse_layered(file, prefix, table, |p: &mut SamplingApfParams, f| {
            p.field = f
        })
    }
}

impl SamplingApfParams {
    /// The potential's own parameters.
    pub fn field(&self) -> FieldParams {
        self.field
    }
}

/// The sampling APF planner (Algorithm 3).
#[derive(Debug, Clone, Default)]
pub struct SamplingApf {
    /// Its parameters.
    pub params: SamplingApfParams,
}

impl Registered for SamplingApf {
    const NAME: &'static str = "sampling-apf";
    type Params = SamplingApfParams;

    fn with_params(params: SamplingApfParams) -> Self {
        SamplingApf { params }
    }
}

/// The lattice offset of candidate `c` in `0..3^n` (base-3 digits: 0 -> -h, 1 -> 0, 2 -> +h).
#[inline]
fn offset(mut c: usize, h: f64) -> Joints {
    let mut d = Joints::zeros();
    for i in 0..DOF {
        d[i] = ((c % 3) as f64 - 1.0) * h;
        c /= 3;
    }
    d
}

/// The candidate with zero offset (the current configuration).
const CENTRE: usize = (CANDIDATES - 1) / 2;

impl Planner for SamplingApf {
    fn name(&self) -> &str {
        Self::NAME
    }

    fn params_json(&self) -> serde_json::Value {
        serde_json::to_value(self.params).unwrap_or_default()
    }

    fn plan(&self, problem: &Problem) -> PlanOutcome {
        let t0 = Instant::now();
        let p = &self.params;
        let m = problem.model;
        let fp = p.field();
        let mut scratch = FieldScratch::new(m);
        let mut stats = PlanStats::default();
        let mut path = Vec::with_capacity((p.max_iterations + 2).min(4096));
        path.push(problem.start);
        let finish = |status, path, stats, message| {
            PlanOutcome::finished(t0, status, path, stats, None, message)
        };
        if let Some((status, msg)) = check_endpoints(problem, &mut scratch) {
            return finish(status, path, stats, Some(msg));
        }
        let goal = problem.goal;
        let mut q = problem.start;
        let mut status = PlanStatus::IterationLimit;
        let mut message = None;
        let mut cycles = 0;
        let mut budget = super::Deadline::new(problem, t0, 2);
        while cycles < p.max_iterations {
            if (q - goal).norm() <= p.goal_tolerance {
                status = PlanStatus::Reached;
                break;
            }
            if budget.expired() {
                status = PlanStatus::Timeout;
                message = Some(super::timeout_message(problem, cycles));
                break;
            }
            cycles += 1;
            let mut best = (CENTRE, f64::INFINITY);
            let mut u_here = f64::INFINITY;
            for c in 0..CANDIDATES {
                let cand = q + offset(c, p.h);
                if !m.within_limits(&cand) {
                    continue;
                }
                let u = field::potential(m, &fp, &cand, &goal, &mut scratch);
                stats.field_evaluations += 1;
                if c == CENTRE {
                    u_here = u;
                }
                if u < best.1 {
                    best = (c, u);
                }
            }
            if !best.1.is_finite() {
                status = PlanStatus::NumericalError;
                message = Some(format!("non-finite potential at cycle {cycles}"));
                break;
            }
            if best.0 == CENTRE || best.1 >= u_here {
                (status, message) = stall_status(problem, &q, PlanStatus::LocalMinimum);
                break;
            }
            q += offset(best.0, p.h);
            path.push(q);
        }
        stats.iterations = cycles;
        let (status, message) =
            conclude(problem, &q, p.goal_tolerance, (status, message), &mut path);
        finish(status, path, stats, message)
    }
}
