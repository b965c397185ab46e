//! The genetic-algorithm baseline of Chen et al. 2023 (their references 9, 10).
//!
//! A chromosome is one via point in joint space: its position `q_v` (6 genes, rad) and
//! velocity `v_v` (6 genes, rad/s). The path joins start -> via and via -> goal with two
//! quintic polynomial segments of fixed durations `t1`, `t2` (s): zero velocity and
//! acceleration at the start and at the goal, the via velocity continuous across the via
//! point, zero acceleration there. Each segment is sampled at `samples_per_segment` equal time
//! steps; every sample is clamped to the joint limits (a quintic may overshoot them), and via
//! positions are clamped too, so the path never leaves the limits.
//!
//! Fitness (lower is better), over the sampled path:
//! `joint travel [rad] + collision_weight * sum over samples of max(0, penalty_margin -
//! clearance) [m] + tool_weight * tool path length [m]`, the clearance being
//! [`field::clearance`](super::field::clearance) of the sphere model (one validity check per
//! sample; the start and goal samples are not checked, they were checked once up front).
//!
//! Evolution: a population of `population` individuals, the first on the straight line's
//! midpoint with the straight line's mean velocity, the others drawn half uniformly within
//! the joint limits and half around that midpoint (gaussian, `init_sigma`); each generation
//! keeps the `elite` best unchanged and fills the rest with children of tournament selection
//! (size `tournament`), BLX-alpha blend crossover (`blend_alpha`, probability
//! `crossover_rate`) and per-gene gaussian mutation (probability `mutation_rate`, standard
//! deviations `position_sigma` rad and `velocity_sigma` rad/s). Velocities are kept within
//! `+-max_velocity`. Every draw comes from one ChaCha8 stream seeded from [`Problem::seed`].
//!
//! The paper gives no fitness and no settings; the choices here and why:
//! - the population and generation counts (40, 100): a small budget (about 4e5 validity
//!   checks, 0.1-0.2 s) that reached collision-free paths on the paper's two scenarios for
//!   seeds 0-3 and on all 20 random problems of `tests/planners.rs`; an early stop after
//!   `stall_generations` (20) generations without a relative improvement of
//!   `stall_tolerance` (1e-6) saves time once the population has converged;
//! - `collision_weight` (1000 /m) makes 1 mm of summed penetration cost as much as 1 rad of
//!   travel, so that any collision-free path beats any colliding one of similar length;
//!   `penalty_margin` (10 mm) keeps the optimum from grazing the envelopes between samples;
//! - tournament 3, blend alpha 0.5, crossover 0.9, mutation 0.1 per gene (about one gene
//!   per child), elite 2: textbook real-coded GA values;
//! - `t1 = t2 = 1 s`, `max_velocity` 3 rad/s: only `v_v * t` shapes the path.
//!
//! Status: `Reached` when the best individual's sampled path is valid: every consecutive pair
//! of samples passes the motion check of [`ValidityChecker`] (clearance >= `margin`, every
//! `check_resolution` rad; as for RRT-Connect, a start or goal nearer than the margin but
//! clear lowers it to its clearance: [`ValidityChecker::fit_margin_to_endpoints`]) in the true geometry (`checker = "exact"`, the default) or in the
//! planning model (`checker = "model"`). Otherwise
//! `IterationLimit` when the run ended at `generations`, `LocalMinimum` when it ended early by
//! stagnation. Counting: `iterations` = generations run, `field_evaluations` = validity
//! checks (clearance calls). The returned path is the best individual's sampled path (start
//! and goal exact).

use super::common::{check_endpoints, check_limits};
use super::registry::Registered;
use super::validity::{Checker, ValidityChecker};
use super::{PlanOutcome, PlanStats, PlanStatus, Planner, Problem};
use crate::math::{DOF, Joints};
use crate::params::{CheckParams, CheckResult, ParamError, non_negative, positive};
use crate::planning_model::PlanningModel;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Genes of a chromosome: via position (rad), then via velocity (rad/s).
pub type Genes = nalgebra::SVector<f64, { 2 * DOF }>;

/// Parameters of [`Genetic`]: `[planner.genetic]`. All optional; SI units.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeneticParams {
    /// Individuals per generation.
    pub population: usize,
    /// Generation cap.
    pub generations: usize,
    /// Stop after this many generations without a relative improvement of the best fitness
    /// by `stall_tolerance` (0: never).
    pub stall_generations: usize,
    /// Relative improvement of the best fitness that resets the stagnation count.
    pub stall_tolerance: f64,
    /// Best individuals copied unchanged into the next generation.
    pub elite: usize,
    /// Tournament size of the selection.
    pub tournament: usize,
    /// Probability that two parents are blended (else the first is copied).
    pub crossover_rate: f64,
    /// `alpha` of BLX-alpha crossover (children drawn in the parents' interval grown by
    /// alpha times its width on each side).
    pub blend_alpha: f64,
    /// Per-gene mutation probability.
    pub mutation_rate: f64,
    /// Standard deviation of a position gene's mutation, rad.
    pub position_sigma: f64,
    /// Standard deviation of a velocity gene's mutation, rad/s.
    pub velocity_sigma: f64,
    /// Standard deviation of the initial via positions drawn around the midpoint, rad.
    pub init_sigma: f64,
    /// Bound on the via velocity genes, rad/s.
    pub max_velocity: f64,
    /// Duration of the start -> via segment, s.
    pub t1: f64,
    /// Duration of the via -> goal segment, s.
    pub t2: f64,
    /// Samples per segment (the path has `2 * samples_per_segment + 1` points).
    pub samples_per_segment: usize,
    /// Weight of the collision penalty, 1/m.
    pub collision_weight: f64,
    /// Clearance below which a sample is penalized, m.
    pub penalty_margin: f64,
    /// Weight of the tool path length, 1/m (0: off).
    pub tool_weight: f64,
    /// Resolution of the final motion check of the best path, rad of the largest joint move.
    pub check_resolution: f64,
    /// What the final check of the best path is made against: `"exact"` (default: the true
    /// geometry, certified between samples) or `"model"` (the planning model's spheres). The
    /// fitness always takes the model's clearances (some 4e5 per plan).
    pub checker: Checker,
    /// Clearance the final check requires, m (default: 10 mm exact, 0 in the model and for a kinematic
    /// execution; see [`Checker::default_margin_for`]).
    pub margin: Option<f64>,
}

impl Default for GeneticParams {
    fn default() -> Self {
        GeneticParams {
            population: 40,
            generations: 100,
            stall_generations: 20,
            stall_tolerance: 1e-6,
            elite: 2,
            tournament: 3,
            crossover_rate: 0.9,
            blend_alpha: 0.5,
            mutation_rate: 0.1,
            position_sigma: 0.2,
            velocity_sigma: 0.3,
            init_sigma: 0.5,
            max_velocity: 3.0,
            t1: 1.0,
            t2: 1.0,
            samples_per_segment: 50,
            collision_weight: 1000.0,
            penalty_margin: 0.01,
            tool_weight: 0.0,
            check_resolution: 0.02,
            checker: Checker::Exact,
            margin: None,
        }
    }
}

impl crate::params::Flat for GeneticParams {}

impl CheckParams for GeneticParams {
    fn check(&self) -> CheckResult {
        let at_least = |key: &str, v: usize, min: usize| {
            if v >= min {
                Ok(())
            } else {
                Err(ParamError::new(key, format!("must be >= {min}, got {v}")))
            }
        };
        at_least("population", self.population, 2)?;
        // (a generation's memory and time grow with these; larger is a typo, not a budget)
        for (key, v, max) in [
            ("population", self.population, 100_000),
            ("generations", self.generations, 1_000_000),
            ("tournament", self.tournament, self.population),
            ("samples_per_segment", self.samples_per_segment, 10_000),
        ] {
            if v > max {
                return Err(ParamError::new(
                    key,
                    format!("must be at most {max}, got {v}"),
                ));
            }
        }
        at_least("generations", self.generations, 1)?;
        at_least("tournament", self.tournament, 1)?;
        at_least("samples_per_segment", self.samples_per_segment, 1)?;
        if self.elite >= self.population {
            return Err(ParamError::new(
                "elite",
                format!(
                    "must be below population ({}), got {}",
                    self.population, self.elite
                ),
            ));
        }
        for (k, v) in [
            ("crossover_rate", self.crossover_rate),
            ("mutation_rate", self.mutation_rate),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(ParamError::new(k, format!("must be in [0, 1], got {v}")));
            }
        }
        non_negative("stall_tolerance", self.stall_tolerance)?;
        non_negative("blend_alpha", self.blend_alpha)?;
        non_negative("position_sigma", self.position_sigma)?;
        non_negative("velocity_sigma", self.velocity_sigma)?;
        non_negative("init_sigma", self.init_sigma)?;
        non_negative("max_velocity", self.max_velocity)?;
        positive("t1", self.t1)?;
        positive("t2", self.t2)?;
        non_negative("collision_weight", self.collision_weight)?;
        non_negative("penalty_margin", self.penalty_margin)?;
        non_negative("tool_weight", self.tool_weight)?;
        positive("check_resolution", self.check_resolution)?;
        if let Some(m) = self.margin {
            non_negative("margin", m)?;
        }
        Ok(())
    }
}

/// The genetic-algorithm planner.
#[derive(Debug, Clone, Default)]
pub struct Genetic {
    /// Its parameters.
    pub params: GeneticParams,
}

impl Registered for Genetic {
    const NAME: &'static str = "genetic";
    type Params = GeneticParams;

    fn with_params(params: GeneticParams) -> Self {
        Genetic { params }
    }
}

/// Coefficients `c0..c5` (per joint) of the quintic from `(p0, v0, 0)` at `t = 0` to
/// `(p1, v1, 0)` at `t = T` (zero accelerations at both ends).
#[inline]
fn quintic(p0: &Joints, v0: &Joints, p1: &Joints, v1: &Joints, t: f64) -> [Joints; 6] {
    let d = p1 - p0;
    let (t2, t3) = (t * t, t * t * t);
    let c3 = (20.0 * d - (8.0 * v1 + 12.0 * v0) * t) / (2.0 * t3);
    let c4 = (-30.0 * d + (14.0 * v1 + 16.0 * v0) * t) / (2.0 * t3 * t);
    let c5 = (12.0 * d - 6.0 * (v1 + v0) * t) / (2.0 * t3 * t2);
    [*p0, *v0, Joints::zeros(), c3, c4, c5]
}

#[inline]
fn eval_poly(c: &[Joints; 6], t: f64) -> Joints {
    ((((c[5] * t + c[4]) * t + c[3]) * t + c[2]) * t + c[1]) * t + c[0]
}

/// Clamp `q` to the joint limits.
#[inline]
fn clamp_limits(model: &PlanningModel, q: &Joints) -> Joints {
    Joints::from_fn(|i, _| q[i].clamp(model.lower[i], model.upper[i]))
}

/// Split genes into via position and velocity.
#[inline]
fn split(g: &Genes) -> (Joints, Joints) {
    (
        Joints::from_fn(|i, _| g[i]),
        Joints::from_fn(|i, _| g[DOF + i]),
    )
}

/// Write the sampled path of `genes` into `out` (cleared first): `2 s + 1` points.
pub fn sample_path(
    model: &PlanningModel,
    p: &GeneticParams,
    start: &Joints,
    goal: &Joints,
    genes: &Genes,
    out: &mut Vec<Joints>,
) {
    let (qv, vv) = split(genes);
    let zero = Joints::zeros();
    let a = quintic(start, &zero, &qv, &vv, p.t1);
    let b = quintic(&qv, &vv, goal, &zero, p.t2);
    let s = p.samples_per_segment;
    out.clear();
    out.push(*start);
    for k in 1..=s {
        out.push(clamp_limits(
            model,
            &eval_poly(&a, p.t1 * k as f64 / s as f64),
        ));
    }
    for k in 1..s {
        out.push(clamp_limits(
            model,
            &eval_poly(&b, p.t2 * k as f64 / s as f64),
        ));
    }
    out.push(*goal);
}

/// A standard normal draw (Box-Muller).
#[inline]
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Fitness of a sampled path (lower is better).
fn fitness(p: &GeneticParams, path: &[Joints], checker: &mut ValidityChecker) -> f64 {
    let mut travel = 0.0;
    let mut penalty = 0.0;
    let mut tool_len = 0.0;
    let mut prev_tool: Option<crate::math::Vec3> = None;
    let last = path.len() - 1;
    for (k, q) in path.iter().enumerate() {
        if k > 0 {
            travel += (q - path[k - 1]).abs().sum();
        }
        // Start and goal were checked up front; only the inner samples cost a check.
        if k > 0 && k < last {
            let c = checker.clearance(q);
            penalty += (p.penalty_margin - c).max(0.0);
            if p.tool_weight > 0.0 {
                let x = checker.last_tool_position();
                if let Some(px) = prev_tool {
                    tool_len += (x - px).norm();
                }
                prev_tool = Some(x);
            }
        }
    }
    travel + p.collision_weight * penalty + p.tool_weight * tool_len
}

impl Genetic {
    /// Clamp positions to the joint limits and velocities to `+-max_velocity`.
    fn repair(&self, model: &PlanningModel, g: &mut Genes) {
        let vmax = self.params.max_velocity;
        for i in 0..DOF {
            g[i] = g[i].clamp(model.lower[i], model.upper[i]);
            g[DOF + i] = g[DOF + i].clamp(-vmax, vmax);
        }
    }

    /// The index of the tournament's winner.
    fn select(&self, rng: &mut ChaCha8Rng, fit: &[f64]) -> usize {
        let mut best = rng.random_range(0..fit.len());
        for _ in 1..self.params.tournament {
            let c = rng.random_range(0..fit.len());
            if fit[c] < fit[best] {
                best = c;
            }
        }
        best
    }
}

impl Planner for Genetic {
    fn name(&self) -> &str {
        Self::NAME
    }

    fn validity(&self) -> super::validity::Checker {
        self.params.checker
    }

    fn params_json(&self) -> serde_json::Value {
        serde_json::to_value(self.params).unwrap_or_default()
    }

    fn plan(&self, problem: &Problem) -> PlanOutcome {
        let t0 = Instant::now();
        let p = &self.params;
        let m = problem.model;
        let (start, goal) = (problem.start, problem.goal);
        let mut stats = PlanStats::default();
        let finish = |status, path, stats, message| {
            PlanOutcome::finished(t0, status, path, stats, None, message)
        };
        let mut scratch = super::field::FieldScratch::new(m);
        let endpoints = match p.checker {
            Checker::Model => check_endpoints(problem, &mut scratch),
            Checker::Exact => check_limits(problem),
        };
        if let Some((status, msg)) = endpoints {
            return finish(status, vec![start], stats, Some(msg));
        }
        let mut checker = ValidityChecker::new(m, 0.0, p.check_resolution);
        // the fitness only sees clearances below the penalty margin
        checker.cutoff = checker.cutoff.max(p.penalty_margin);
        let mut rng = ChaCha8Rng::seed_from_u64(problem.seed);
        let n = p.population;
        // Initial population.
        let mid = (start + goal) * 0.5;
        let mean_v = (goal - start) / (p.t1 + p.t2);
        let mut pop: Vec<Genes> = Vec::with_capacity(n);
        for k in 0..n {
            let mut g = Genes::zeros();
            for i in 0..DOF {
                g[i] = if k == 0 {
                    mid[i]
                } else if k % 2 == 1 {
                    rng.random_range(m.lower[i]..=m.upper[i])
                } else {
                    mid[i] + p.init_sigma * normal(&mut rng)
                };
                g[DOF + i] = mean_v[i]
                    + if k == 0 {
                        0.0
                    } else {
                        p.velocity_sigma * normal(&mut rng)
                    };
            }
            self.repair(m, &mut g);
            pop.push(g);
        }
        let mut buf = Vec::with_capacity(2 * p.samples_per_segment + 1);
        // (the budget is read before each fitness evaluation: one can take milliseconds)
        let mut budget = super::Deadline::new(problem, t0, 0);
        let mut timed_out = false;
        let mut fit = vec![f64::INFINITY; n];
        for k in 0..n {
            if budget.expired() {
                timed_out = true;
                break;
            }
            sample_path(m, p, &start, &goal, &pop[k], &mut buf);
            fit[k] = fitness(p, &buf, &mut checker);
        }
        let mut order: Vec<usize> = (0..n).collect();
        let mut next: Vec<Genes> = Vec::with_capacity(n);
        let mut next_fit = vec![0.0; n];
        let mut best_fit = f64::INFINITY;
        let mut last_improvement = 0usize;
        let mut stagnated = false;
        for gen_ in 0..p.generations {
            if timed_out || budget.expired() {
                timed_out = true;
                break;
            }
            stats.iterations += 1;
            order.sort_by(|&a, &b| fit[a].total_cmp(&fit[b]));
            next.clear();
            for (slot, &e) in order.iter().take(p.elite).enumerate() {
                next.push(pop[e]);
                next_fit[slot] = fit[e];
            }
            while next.len() < n {
                if budget.expired() {
                    timed_out = true;
                    break;
                }
                let a = pop[self.select(&mut rng, &fit)];
                let b = pop[self.select(&mut rng, &fit)];
                let mut child = a;
                if rng.random_bool(p.crossover_rate) {
                    for i in 0..2 * DOF {
                        let (lo, hi) = (a[i].min(b[i]), a[i].max(b[i]));
                        let w = hi - lo;
                        let u: f64 = rng.random();
                        child[i] = lo - p.blend_alpha * w + u * (1.0 + 2.0 * p.blend_alpha) * w;
                    }
                }
                for i in 0..2 * DOF {
                    if rng.random_bool(p.mutation_rate) {
                        let sigma = if i < DOF {
                            p.position_sigma
                        } else {
                            p.velocity_sigma
                        };
                        child[i] += sigma * normal(&mut rng);
                    }
                }
                self.repair(m, &mut child);
                let slot = next.len();
                sample_path(m, p, &start, &goal, &child, &mut buf);
                next_fit[slot] = fitness(p, &buf, &mut checker);
                next.push(child);
            }
            if timed_out {
                // (the generation in progress is dropped: the last whole one stands)
                break;
            }
            std::mem::swap(&mut pop, &mut next);
            std::mem::swap(&mut fit, &mut next_fit);
            let gen_best = fit.iter().copied().fold(f64::INFINITY, f64::min);
            if !best_fit.is_finite() || gen_best < best_fit - p.stall_tolerance * best_fit.abs() {
                best_fit = gen_best;
                last_improvement = gen_;
            }
            if p.stall_generations > 0 && gen_ - last_improvement >= p.stall_generations {
                stagnated = true;
                break;
            }
        }
        let best = (0..n)
            .min_by(|&a, &b| fit[a].total_cmp(&fit[b]))
            .unwrap_or(0);
        let mut path = Vec::with_capacity(2 * p.samples_per_segment + 1);
        sample_path(m, p, &start, &goal, &pop[best], &mut path);
        if timed_out {
            stats.field_evaluations = checker.checks;
            let msg = super::timeout_message(problem, stats.iterations);
            return finish(PlanStatus::Timeout, path, stats, Some(msg));
        }
        let margin = p
            .margin
            .unwrap_or(p.checker.default_margin_for(problem.kinematic));
        let valid = match ValidityChecker::of_kind(p.checker, m, margin, p.check_resolution) {
            Some(mut last) => {
                // as RRT-Connect: endpoints nearer than the margin but clear lower it (two
                // checks, only where there is a margin to lower)
                if last.margin > 0.0 {
                    last.fit_margin_to_endpoints(&start, &goal);
                }
                // the model's own start check is check_endpoints'; the true geometry's is here
                let ok = (p.checker == Checker::Model || last.is_valid(&start))
                    && path.windows(2).all(|w| last.motion_valid(&w[0], &w[1]));
                checker.checks += last.checks;
                ok
            }
            None => false,
        };
        stats.field_evaluations = checker.checks;
        let (status, message) = if valid {
            (PlanStatus::Reached, None)
        } else if stagnated {
            (
                PlanStatus::LocalMinimum,
                Some("the best path stagnated while still in collision".to_string()),
            )
        } else {
            (
                PlanStatus::IterationLimit,
                Some("no collision-free path within the generation cap".to_string()),
            )
        };
        finish(status, path, stats, message)
    }
}
