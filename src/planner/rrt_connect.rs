//! Bidirectional RRT-Connect in joint space (Kuffner & LaValle, ICRA 2000), a baseline.
//!
//! Two trees grow from the start and from the goal. Each iteration draws a sample (uniform
//! within the joint limits; with probability `goal_bias` the other tree's root instead),
//! extends the current tree one step toward it (at most `range` rad, Euclidean norm in
//! joint space), and, if that step was valid, greedily connects the other tree to the new
//! state (repeated steps toward it until it is reached or a step is invalid). Then the trees
//! swap roles. When a connection succeeds the two branches make the path.
//!
//! Validity ([`ValidityChecker`]) is checked in the true geometry (`checker = "exact"`, the
//! default, as MoveIt validates OMPL's plans) or in the planning model's spheres
//! (`checker = "model"`): a state is valid iff `clearance >= margin` (the margin lowered to
//! the start's or goal's clearance when one of them is closer but not touching); a step is
//! valid iff its
//! states every `resolution` rad of the largest joint move are (and, exact, the certified
//! continuous check finds no contact along it). The path is then shortened by `shortcut_attempts` random shortcuts (two
//! waypoints drawn at random, the path between them replaced by the straight motion when that
//! motion is valid) and, with `interpolate`, re-interpolated so that consecutive waypoints are
//! at most `range` apart.
//!
//! Nearest neighbours are found by a linear scan (the trees stay small here). Every draw comes
//! from one ChaCha8 stream seeded from [`Problem::seed`]. Counting: `iterations` = extend
//! iterations (samples drawn), `field_evaluations` = validity checks (clearance calls,
//! shortcutting included). Status: `Reached` when the trees connected (the path then ends at
//! the goal exactly); otherwise `IterationLimit`, with the path from the start to the start
//! tree's state nearest to the goal. Units: rad, m.

use super::common::{check_endpoints, check_limits};
use super::nearest::NearestIndex;
use super::registry::Registered;
use super::validity::{Checker, ValidityChecker};
use super::{PlanOutcome, PlanStats, PlanStatus, Planner, Problem};
use crate::math::{DOF, Joints};
use crate::params::{CheckParams, CheckResult, ParamError, iteration_cap, non_negative, positive};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Parameters of [`RrtConnect`]: `[planner.rrt-connect]`. All optional; SI units.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct RrtConnectParams {
    /// Longest extension step (Euclidean norm in joint space), rad.
    pub range: f64,
    /// Probability of sampling the other tree's root.
    pub goal_bias: f64,
    /// Cap on extend iterations (default 100,000, VAMP's `RRTCSettings`; OMPL has none): a
    /// guard, not the usual end of a hard plan, which the plan's time budget is.
    pub max_iterations: usize,
    /// What validity is checked against: `"exact"` (default: the true geometry, certified
    /// between states) or `"model"` (the planning model's spheres).
    pub checker: Checker,
    /// Required clearance of a valid state, m (default: 10 mm exact, 0 in the model and
    /// for a kinematic execution; see [`Checker::default_margin_for`]).
    pub margin: Option<f64>,
    /// Required distance between the arm's own links (self pairs) of a valid state in the
    /// true geometry, m (default 0: contact-free; see [`Checker::default_self_margin`]).
    pub self_margin: f64,
    /// Motion-check resolution, rad of the largest joint move: the states this far apart
    /// along a motion keep the margin (exact and contact-free only, they are a filter before
    /// the continuous check, at least 0.1 apart: see
    /// [`ValidityChecker::state_resolution`]).
    pub resolution: f64,
    /// Random shortcut attempts after a path is found (0: none).
    pub shortcut_attempts: usize,
    /// Re-interpolate the final path so that waypoints are at most `range` apart.
    pub interpolate: bool,
}

impl Default for RrtConnectParams {
    fn default() -> Self {
        RrtConnectParams {
            range: 0.3,
            goal_bias: 0.05,
            max_iterations: 100_000,
            checker: Checker::Exact,
            margin: None,
            self_margin: 0.0,
            resolution: 0.02,
            shortcut_attempts: 100,
            interpolate: true,
        }
    }
}

impl crate::params::Flat for RrtConnectParams {}

impl CheckParams for RrtConnectParams {
    fn check(&self) -> CheckResult {
        positive("range", self.range)?;
        if !(0.0..=1.0).contains(&self.goal_bias) {
            return Err(ParamError::new(
                "goal_bias",
                format!("must be in [0, 1], got {}", self.goal_bias),
            ));
        }
        iteration_cap("max_iterations", self.max_iterations)?;
        if let Some(m) = self.margin {
            non_negative("margin", m)?;
        }
        non_negative("self_margin", self.self_margin)?;
        positive("resolution", self.resolution)?;
        Ok(())
    }
}

/// The RRT-Connect planner.
#[derive(Debug, Clone, Default)]
pub struct RrtConnect {
    /// Its parameters.
    pub params: RrtConnectParams,
}

impl Registered for RrtConnect {
    const NAME: &'static str = "rrt-connect";
    type Params = RrtConnectParams;

    fn with_params(params: RrtConnectParams) -> Self {
        RrtConnect { params }
    }
}

/// A tree node: its state and its parent's index (`usize::MAX` for the root).
#[derive(Debug, Clone, Copy)]
struct Node {
    q: Joints,
    parent: usize,
}

const ROOT: usize = usize::MAX;

/// How an extension ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Extend {
    /// The step was invalid.
    Trapped,
    /// A new state was added short of the target.
    Advanced,
    /// The target itself was added.
    Reached,
}

/// A tree: its nodes and their nearest-neighbour index (node i is state i of the index).
struct Tree {
    nodes: Vec<Node>,
    index: NearestIndex,
}

impl Tree {
    fn rooted_at(q: Joints) -> Tree {
        let mut t = Tree {
            nodes: Vec::new(),
            index: NearestIndex::new(),
        };
        t.push(Node { q, parent: ROOT });
        t
    }

    fn push(&mut self, n: Node) {
        self.index.push(&n.q);
        self.nodes.push(n);
    }
}

/// One step of `tree` toward `target`.
fn extend(tree: &mut Tree, target: &Joints, range: f64, checker: &mut ValidityChecker) -> Extend {
    let near = tree.index.nearest(target);
    let tree_nodes = &tree.nodes;
    let from = tree_nodes[near].q;
    let d = target - from;
    let dist = d.norm();
    let (to, reached) = if dist <= range {
        (*target, true)
    } else {
        (from + d * (range / dist), false)
    };
    if !checker.motion_valid(&from, &to) {
        return Extend::Trapped;
    }
    tree.push(Node {
        q: to,
        parent: near,
    });
    if reached {
        Extend::Reached
    } else {
        Extend::Advanced
    }
}

/// The states from the root of `tree` to node `i`.
fn branch(tree: &[Node], mut i: usize) -> Vec<Joints> {
    let mut out = Vec::new();
    while i != ROOT {
        out.push(tree[i].q);
        i = tree[i].parent;
    }
    out.reverse();
    out
}

impl RrtConnect {
    /// Random shortcuts: replace the path between two random waypoints by the straight motion
    /// when it is valid. The plan's time budget ends them too (the path found stands).
    fn shortcut(
        &self,
        path: &mut Vec<Joints>,
        rng: &mut ChaCha8Rng,
        checker: &mut ValidityChecker,
        budget: &mut super::Deadline,
    ) {
        for _ in 0..self.params.shortcut_attempts {
            if path.len() < 3 || budget.expired() {
                break;
            }
            let i = rng.random_range(0..path.len());
            let j = rng.random_range(0..path.len());
            let (i, j) = (i.min(j), i.max(j));
            if j < i + 2 {
                continue;
            }
            if checker.motion_valid(&path[i], &path[j]) {
                path.drain(i + 1..j);
            }
        }
    }

    /// Insert states so that consecutive waypoints are at most `range` apart.
    fn interpolate(&self, path: &[Joints]) -> Vec<Joints> {
        let mut out = Vec::with_capacity(path.len());
        out.push(path[0]);
        for w in path.windows(2) {
            let d = w[1] - w[0];
            let k = (d.norm() / self.params.range).ceil().max(1.0) as usize;
            for s in 1..=k {
                out.push(if s == k {
                    w[1]
                } else {
                    w[0] + d * (s as f64 / k as f64)
                });
            }
        }
        out
    }
}

impl Planner for RrtConnect {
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
        let margin = p
            .margin
            .unwrap_or(p.checker.default_margin_for(problem.kinematic));
        let Some(mut checker) = ValidityChecker::of_kind(p.checker, m, margin, p.resolution) else {
            return finish(
                PlanStatus::InvalidStart,
                vec![start],
                stats,
                Some("checker = \"exact\" needs the true world, which this model lacks".into()),
            );
        };
        checker.self_margin = p.self_margin.min(margin);
        let where_ = match p.checker {
            Checker::Exact => "in the true geometry",
            Checker::Model => "in the planning model",
        };
        // a start or goal closer than the margin but not touching lowers it for the plan
        let (cs, cg) = checker.fit_margin_to_endpoints(&start, &goal);
        let invalid = |c: Option<f64>, status, what| {
            let mut stats = stats;
            stats.field_evaluations = checker.checks;
            let why = match c {
                Some(c) if c > 0.0 => format!("{what} closer than the margin {margin} m {where_}"),
                Some(_) => format!("{what} in contact {where_}"),
                None => format!("{what} outside the joint limits"),
            };
            finish(status, vec![start], stats, Some(why))
        };
        if !cs.is_some_and(|c| c >= checker.margin) {
            return invalid(cs, PlanStatus::InvalidStart, "start");
        }
        if !cg.is_some_and(|c| c >= checker.margin) {
            return invalid(cg, PlanStatus::InvalidGoal, "goal");
        }
        let mut rng = ChaCha8Rng::seed_from_u64(problem.seed);
        let mut trees = [Tree::rooted_at(start), Tree::rooted_at(goal)];
        let mut connection: Option<(usize, usize)> = None;
        let mut cur = 0usize;
        let mut budget = super::Deadline::new(problem, t0, 0);
        let mut timed_out = false;
        while connection.is_none() && stats.iterations < p.max_iterations {
            if budget.expired() {
                timed_out = true;
                break;
            }
            stats.iterations += 1;
            let other = 1 - cur;
            let sample = if rng.random_bool(p.goal_bias) {
                trees[other].nodes[0].q
            } else {
                Joints::from_fn(|i, _| rng.random_range(m.lower[i]..=m.upper[i]))
            };
            if extend(&mut trees[cur], &sample, p.range, &mut checker) != Extend::Trapped {
                let target = trees[cur].nodes.last().map_or(sample, |n| n.q);
                let mut r = Extend::Advanced;
                while r == Extend::Advanced {
                    r = extend(&mut trees[other], &target, p.range, &mut checker);
                }
                if r == Extend::Reached {
                    let (a, b) = (trees[cur].nodes.len() - 1, trees[other].nodes.len() - 1);
                    connection = Some(if cur == 0 { (a, b) } else { (b, a) });
                }
            }
            cur = other;
        }
        let Some((i0, i1)) = connection else {
            let near = trees[0].index.nearest(&goal);
            stats.field_evaluations = checker.checks;
            let (status, msg) = if timed_out {
                (
                    PlanStatus::Timeout,
                    super::timeout_message(problem, stats.iterations),
                )
            } else {
                (
                    PlanStatus::IterationLimit,
                    format!("no connection within {} iterations", p.max_iterations),
                )
            };
            return finish(status, branch(&trees[0].nodes, near), stats, Some(msg));
        };
        // Start tree's branch to the connection, then the goal tree's branch back to its root
        // (the connection state is in both trees: keep one copy).
        let mut path = branch(&trees[0].nodes, i0);
        let mut back = branch(&trees[1].nodes, i1);
        back.reverse();
        if back.first() == path.last() {
            back.remove(0);
        }
        path.extend(back);
        if *path.last().unwrap_or(&start) != goal {
            path.push(goal);
        }
        self.shortcut(&mut path, &mut rng, &mut checker, &mut budget);
        if p.interpolate {
            path = self.interpolate(&path);
        }
        debug_assert!(
            path.iter()
                .all(|q| (0..DOF).all(|i| q[i] >= m.lower[i] && q[i] <= m.upper[i]))
        );
        stats.field_evaluations = checker.checks;
        finish(PlanStatus::Reached, path, stats, None)
    }
}
