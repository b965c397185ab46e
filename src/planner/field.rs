//! The potential field of the paper (Eq. 4-17), shared by every APF planner so that their
//! field-evaluation counts and times compare like for like.
//!
//! - attraction in joint space (Eq. 4, 7, 8): `U_att = 1/2 mu |q - q_goal|^2`,
//!   `F_att = -mu (q - q_goal)`;
//! - repulsion (Eq. 5, 10, 13, 14) from each obstacle's nearest envelope sphere and the
//!   sphere adjacent to it, on every arm point: `d = |p - c| - r1 - r2`,
//!   `U_rep = 1/2 k (1/d - 1/d0)^2` for `d <= d0`,
//!   `F_rep = k (1/d - 1/d0) (1/d^2) J^T (p - c) / |p - c|` (the analytic gradient);
//! - the virtual obstacle (Eq. 16, 17) at the centre of the sphere enveloping an obstacle,
//!   with `d = |p - c|` (no radius subtracted), gain `k_v` and influence `d0_v`.
//!
//! Distances `d` are floored at [`FieldParams::d_min`] so that an arm point that has entered
//! an envelope is pushed out hard instead of seeing the sign of `1/d` flip; a point exactly at
//! a sphere centre is pushed along world +z. Nothing here can produce NaN from finite input.
//!
//! Units: metres for distances, radians for joints; `mu` in 1/rad^2-scaled potential units,
//! `k` in m^2 (so that `U_rep` and `U_att` are both dimensionless).

use crate::math::{Jacobian3, Joints, Vec3};
use crate::params::{CheckParams, CheckResult, Flat, ParamError, non_negative, positive};
use crate::planning_model::PlanningModel;
use crate::robot::KinematicsData;
use crate::robot::kinematics::{forward_kinematics, point_jacobian};
use crate::sphere_tree::within_reach;

/// Parameters of the potential itself (the clamps and step rules live with each planner):
/// keys of every field planner's `[planner.<name>]` table, defaults the paper's.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct FieldParams {
    /// Attractive gain `mu` (Eq. 4).
    pub mu: f64,
    /// Repulsive gain `k` (Eq. 5), m^2.
    pub k: f64,
    /// Influence distance `d0` (Eq. 5), m.
    pub d0: f64,
    /// Floor on the distance used in the repulsive terms, m.
    pub d_min: f64,
    /// Joint-space radius about the goal inside which the repulsion fades out, rad (0: off,
    /// the paper's field). For goals inside an obstacle's influence. Default: 0 in the paper
    /// model, [`SPHERES_GOAL_FADE`] in the spheres model, where the arm's spheres reach out
    /// to the link surfaces and picks and places near obstacles and the floor often lie
    /// within `d0` of them (the goal must stay the field's minimum).
    pub goal_fade: Option<f64>,
    /// Influence distance of the floor, m (planning models with a floor only). Smaller than
    /// `d0` by default (0.05 m), so that picks and places just above the floor (a conveyor's
    /// 0.1 m) sit outside its influence and the goal stays a minimum of the field.
    pub floor_d0: f64,
}

/// The default `goal_fade` of the spheres model, rad.
pub const SPHERES_GOAL_FADE: f64 = 0.2;

impl FieldParams {
    /// The goal fade in effect in a model of `kind` (rad).
    pub fn goal_fade_in(&self, kind: crate::planning_model::ModelKind) -> f64 {
        self.goal_fade.unwrap_or(match kind {
            crate::planning_model::ModelKind::Paper => 0.0,
            crate::planning_model::ModelKind::Spheres => SPHERES_GOAL_FADE,
        })
    }
}

impl Default for FieldParams {
    fn default() -> Self {
        FieldParams {
            mu: 1.0,
            k: 2e-5,
            d0: 0.1,
            d_min: 1e-3,
            goal_fade: None,
            floor_d0: 0.05,
        }
    }
}

impl CheckParams for FieldParams {
    /// `mu`, `d0`, `d_min` > 0, `k`, `goal_fade` >= 0, `d_min` < `d0`.
    fn check(&self) -> CheckResult {
        positive("mu", self.mu)?;
        non_negative("k", self.k)?;
        positive("d0", self.d0)?;
        positive("d_min", self.d_min)?;
        if let Some(g) = self.goal_fade {
            non_negative("goal_fade", g)?;
        }
        positive("floor_d0", self.floor_d0)?;
        if self.d_min >= self.d0 {
            return Err(ParamError::new(
                "d_min",
                format!("must be below d0 ({}), got {}", self.d0, self.d_min),
            ));
        }
        Ok(())
    }
}

impl Flat for FieldParams {}

/// The nearest (point, sphere) pair of an evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Nearest {
    /// Signed distance `|p - c| - r1 - r2` (m); negative inside the envelope.
    pub distance: f64,
    /// Index of the arm point.
    pub point: usize,
    /// Index of the sphere in [`PlanningModel::spheres`] (`None` for an obstacle repelled
    /// from its true shape).
    pub sphere: Option<usize>,
    /// Index of the obstacle.
    pub obstacle: usize,
}

/// Scratch buffers for field evaluations (no allocation per call).
#[derive(Debug, Clone)]
pub struct FieldScratch {
    /// Kinematics of the last evaluated configuration.
    pub kin: KinematicsData,
    /// World positions of the arm points at the last evaluated configuration (of the groups
    /// an obstacle or the floor was near, after [`evaluate`]; of all after [`clearance`]).
    pub points_w: Vec<Vec3>,
    /// Cartesian repulsive force on each point (before `J^T`), last [`evaluate`] (not kept by
    /// [`evaluate_for_step`]).
    pub point_force: Vec<Vec3>,
    /// Which groups' points [`clearance_within`] has placed.
    group_placed: Vec<bool>,
    /// The closest-pair searches' buffers and hints (apart from `kin`, so that a search can
    /// read a link pose in place while it writes them).
    pairs: PairScratch,
    jac: Jacobian3,
}

/// The buffers of [`arm_to_covering`].
#[derive(Debug, Clone, Default)]
struct PairScratch {
    /// The point trees' nodes placed in the world during a query.
    placed: crate::sphere_tree::PlacedNodes,
    /// The last closest pair of each (group, obstacle), `g * obstacles + o`: where the next
    /// search starts (the answer is the same, found with tighter bounds).
    hints: Vec<Option<(usize, usize)>>,
}

impl FieldScratch {
    /// Buffers for a model.
    pub fn new(model: &PlanningModel) -> Self {
        FieldScratch {
            kin: KinematicsData::new(&model.robot),
            points_w: vec![Vec3::zeros(); model.points.len()],
            point_force: vec![Vec3::zeros(); model.points.len()],
            group_placed: Vec::new(),
            pairs: PairScratch {
                placed: Default::default(),
                hints: vec![None; model.groups.len() * model.obstacles.len()],
            },
            jac: Jacobian3::zeros(),
        }
    }
}

/// The result of one field evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldEval {
    /// Attractive potential.
    pub u_att: f64,
    /// Repulsive potential.
    pub u_rep: f64,
    /// Attractive force in joint space (unclamped).
    pub f_att: Joints,
    /// Repulsive force in joint space, each point's contribution clamped to `f_rep_max`
    /// (zero when forces were not asked for).
    pub f_rep: Joints,
    /// The nearest point-sphere pair (None without obstacles).
    pub nearest: Option<Nearest>,
    /// Number of (point, sphere) terms inside the influence distance.
    pub active_terms: usize,
}

impl FieldEval {
    /// Total potential `U = U_att + U_rep`.
    pub fn u(&self) -> f64 {
        self.u_att + self.u_rep
    }
}

/// Clamp the Euclidean norm of `v` to `max` (no-op for `max` = infinity).
#[inline]
pub fn clamp_norm(v: &mut Joints, max: f64) {
    let n = v.norm();
    if n > max && n > 0.0 {
        *v *= max / n;
    }
}

/// The repulsive term of Eq. 5 and 13 at distance `d` (floored at `d_min`) with influence
/// `1 / inv_d0`: `t = 1/d - 1/d0` (the potential is `1/2 k t^2`) and the gain
/// `k t / d^2` of the force along the unit vector away from the sphere ([`away_from`]). The
/// one form of the repulsion: the improved APF's, its virtual obstacle's and the Cartesian
/// APF's.
#[inline]
pub(crate) fn repulsive_term(k: f64, d: f64, d_min: f64, inv_d0: f64) -> (f64, f64) {
    let d = d.max(d_min);
    let t = 1.0 / d - inv_d0;
    (t, k * t / (d * d))
}

/// The unit vector from `c` to `p`, `dist_c = |p - c|` apart; world +z when they coincide.
#[inline]
pub(crate) fn away_from(p: &Vec3, c: &Vec3, dist_c: f64) -> Vec3 {
    if dist_c > 1e-12 {
        (p - c) / dist_c
    } else {
        Vec3::z()
    }
}

/// A (sphere index, signed distance, distance to the centre) triple.
pub(crate) type Term = (usize, f64, f64);

/// The nearest sphere of obstacle `o` to point `p` (signed distance `|p - c| - r - r2`),
/// by a linear scan (the first on ties).
#[inline]
pub(crate) fn nearest_sphere(model: &PlanningModel, o: usize, p: &Vec3, r2: f64) -> Term {
    let range = model.obstacles[o].spheres.clone();
    let mut best = (range.start, f64::INFINITY, 0.0);
    for j in range {
        let s = &model.spheres[j];
        let dist_c = (p - s.center).norm();
        let d = dist_c - s.radius - r2;
        if d < best.1 {
            best = (j, d, dist_c);
        }
    }
    best
}

/// The nearest to `p` of sphere `j`'s neighbours ([`PlanningModel::neighbours`]: in a series
/// the spheres before and after it, in a covering the spheres that overlap it): the second
/// repulsive term.
#[inline]
pub(crate) fn nearest_neighbour(
    model: &PlanningModel,
    j: usize,
    p: &Vec3,
    r2: f64,
) -> Option<Term> {
    let mut adj: Option<Term> = None;
    for &k in &model.neighbours[j] {
        let s = &model.spheres[k];
        let s2 = (p - s.center).norm_squared();
        // a sphere that cannot beat the nearest yet (its centre beyond `d + r + r2`, with
        // slack for rounding) is passed over before its square root; the others' distances
        // are computed as `norm` computes them, so the same answer bit for bit
        if let Some(a) = adj
            && !within_reach(s2, a.1 + s.radius + r2)
        {
            continue;
        }
        let dist_c = s2.sqrt();
        let d = dist_c - s.radius - r2;
        if adj.is_none_or(|a| d < a.1) {
            adj = Some((k, d, dist_c));
        }
    }
    adj
}

/// The nearest sphere of obstacle `o` to point `p` and the nearest of its neighbours.
#[inline]
pub(crate) fn nearest_pair(
    model: &PlanningModel,
    o: usize,
    p: &Vec3,
    r2: f64,
) -> (Term, Option<Term>) {
    let best = nearest_sphere(model, o, p, r2);
    (best, nearest_neighbour(model, best.0, p, r2))
}

/// Put the points of group `g` in the world, its link at `x`.
#[inline]
fn place(
    model: &PlanningModel,
    g: &crate::planning_model::PointGroup,
    x: &crate::math::Iso3,
    points_w: &mut [Vec3],
) {
    for i in g.points.clone() {
        points_w[i] = (x * nalgebra::Point3::from(model.points[i].p_l)).coords;
    }
}

/// The closest pair `(i, j, d)` of arm group `g`'s tree (placed by `x`) and obstacle `o`'s
/// covering tree, if closer than `above`: against a single sphere (a ball) by the group
/// tree's descent on the distance to it, else through the covered primitive's distance where
/// the model has it, else by the dual descent. The same pair either way. The search starts
/// from the pair the last one for `(g, o)` found, and leaves its own there.
#[inline]
fn arm_to_covering(
    model: &PlanningModel,
    g: usize,
    o: usize,
    x: &crate::math::Iso3,
    above: f64,
    scratch: &mut PairScratch,
) -> Option<(usize, usize, f64)> {
    let ob = &model.obstacles[o];
    let gt = model.groups[g].tree.as_ref()?;
    let ot = ob.tree.as_ref()?;
    if let Some((j, cj, rj)) = ot.single() {
        // one sphere (a ball): the group's point nearest to it, by its tree (the distances
        // `|c - c_j| - r_j - r_i` of the pair search)
        return gt
            .min_distance(x, &|p: &Vec3| (p - cj).norm() - rj, above)
            .map(|(i, d)| (i, j, d));
    }
    let hint = hint_slot(&mut scratch.hints, g * model.obstacles.len() + o);
    let pair = match &ob.covered {
        Some(cov) => gt.closest_pair_to_covering(x, ot, cov, above, *hint),
        None => gt.closest_pair(x, ot, above, &mut scratch.placed),
    };
    if let Some((i, j, _)) = pair {
        *hint = Some((i, j));
    }
    pair
}

/// The hint of pair slot `slot` (grown when a scratch meets a larger model).
#[inline]
fn hint_slot(hints: &mut Vec<Option<(usize, usize)>>, slot: usize) -> &mut Option<(usize, usize)> {
    if hints.len() <= slot {
        hints.resize(slot + 1, None);
    }
    &mut hints[slot]
}

/// A lower bound on the distance from an arm sphere at `p` (radius `r2`) to obstacle `o`'s
/// envelope: the distance to the sphere enclosing it.
#[inline]
fn obstacle_bound(model: &PlanningModel, o: usize, p: &Vec3, r2: f64) -> f64 {
    let e = &model.obstacles[o].enclosing;
    (p - e.center).norm() - e.radius - r2
}

/// Evaluate the field at `q`: potentials, the attractive force, and (when `forces`) the
/// repulsive force through the analytic gradient (Eq. 14), each point's Cartesian force
/// clamped to `f_rep_max` in joint space. Counts as one field evaluation. The nearest pair
/// ([`FieldEval::nearest`]) is found at any distance (see [`evaluate_for_step`]).
pub fn evaluate(
    model: &PlanningModel,
    params: &FieldParams,
    q: &Joints,
    goal: &Joints,
    scratch: &mut FieldScratch,
    forces: bool,
    f_rep_max: f64,
) -> FieldEval {
    evaluate_with(model, params, q, goal, scratch, forces, f_rep_max, true)
}

/// [`evaluate`] for a descent's step: the same potentials and forces, but the nearest pair
/// only when it lies within `d0` (`None` otherwise), which is all the step rule (Eq. 12,
/// the distance capped at `d0`) reads. Groups and obstacles farther apart than `d0` are then
/// skipped on their bounds alone, without finding how far apart they are.
pub fn evaluate_for_step(
    model: &PlanningModel,
    params: &FieldParams,
    q: &Joints,
    goal: &Joints,
    scratch: &mut FieldScratch,
    f_rep_max: f64,
) -> FieldEval {
    evaluate_with(model, params, q, goal, scratch, true, f_rep_max, false)
}

/// [`evaluate`] with `report` (the nearest pair at any distance, and each point's force in
/// [`FieldScratch::point_force`], for the diagnostics), or [`evaluate_for_step`] without.
#[allow(clippy::too_many_arguments)]
fn evaluate_with(
    model: &PlanningModel,
    params: &FieldParams,
    q: &Joints,
    goal: &Joints,
    scratch: &mut FieldScratch,
    forces: bool,
    f_rep_max: f64,
    report: bool,
) -> FieldEval {
    if !report && model.is_pointwise() {
        return evaluate_pointwise(model, params, q, goal, scratch, forces, f_rep_max);
    }
    let nearest_anywhere = report;
    let (diff, u_att, f_att) = attraction_and_kinematics(model, params, q, goal, scratch);
    let mut u_rep = 0.0;
    let mut f_rep = Joints::zeros();
    let mut nearest: Option<Nearest> = None;
    let mut active_terms = 0;
    let inv_d0 = 1.0 / params.d0;
    if report {
        scratch.point_force.fill(Vec3::zeros());
    }
    // pairs that matter: within d0 (the terms), or (anywhere) nearer than the nearest yet
    let within = params.d0.next_up();
    let above_for = |nearest: Option<Nearest>| match nearest {
        Some(n) if nearest_anywhere => n.distance.max(within),
        None if nearest_anywhere => f64::INFINITY,
        _ => within,
    };
    for (gi, g) in model.groups.iter().enumerate() {
        // the link pose read in place (a copy would wait on the kinematics' stores)
        let x = &scratch.kin.x_wl[g.link];
        let c = (x * nalgebra::Point3::from(g.bound_center)).coords;
        let mut group_f = Joints::zeros();
        let mut acted = false;
        // the group's points in the world, computed when some obstacle or the floor needs them
        let mut placed = false;
        for o in 0..model.obstacles.len() {
            let exact = model.obstacles[o].exact.as_ref();
            if model.obstacles[o].spheres.is_empty() && exact.is_none() {
                continue;
            }
            // an obstacle out of reach (beyond d0) that cannot be the nearest either
            let bound = obstacle_bound(model, o, &c, g.bound_radius);
            if bound > params.d0
                && (!nearest_anywhere || nearest.is_some_and(|n| bound >= n.distance))
            {
                continue;
            }
            if let Some(shape) = exact {
                // the true shape: the group's point nearest to it, pushed along the normal
                let above = above_for(nearest);
                let sd = |p: &Vec3| crate::scene::shape_signed_distance(shape, p);
                let found = match &g.tree {
                    Some(t) => t.min_distance(x, &sd, above),
                    None => g
                        .points
                        .clone()
                        .map(|i| {
                            let p = (x * nalgebra::Point3::from(model.points[i].p_l)).coords;
                            (i, sd(&p) - model.points[i].radius)
                        })
                        .filter(|v| v.1 < above)
                        .min_by(|a, b| a.1.total_cmp(&b.1)),
                };
                let Some((i, _)) = found else { continue };
                let p = (x * nalgebra::Point3::from(model.points[i].p_l)).coords;
                scratch.points_w[i] = p;
                let (sd_p, n) = crate::scene::shape_distance_and_normal(shape, &p);
                let d = sd_p - model.points[i].radius;
                if nearest.is_none_or(|nn| d < nn.distance) {
                    nearest = Some(Nearest {
                        distance: d,
                        point: i,
                        sphere: None,
                        obstacle: o,
                    });
                }
                if d <= params.d0 {
                    active_terms += 1;
                    let (t, mag) = repulsive_term(params.k, d, params.d_min, inv_d0);
                    u_rep += 0.5 * params.k * t * t;
                    if forces {
                        if report {
                            scratch.point_force[i] += mag * n;
                        }
                        point_jacobian(&model.robot, &scratch.kin, g.link, &p, &mut scratch.jac);
                        group_f += scratch.jac.transpose() * (mag * n);
                        acted = true;
                    }
                }
                continue;
            }
            // the group's point nearest to the obstacle and its nearest sphere: by the two
            // trees when both have one; else point by point, skipping a point that cannot beat
            // the best so far (its bound to the obstacle's enclosing sphere)
            let mut act: Option<(usize, Term)> = None;
            if let (Some(_), Some(_)) = (&g.tree, &model.obstacles[o].tree) {
                let above = above_for(nearest);
                if let Some((i, j, d)) = arm_to_covering(model, gi, o, x, above, &mut scratch.pairs)
                {
                    scratch.points_w[i] = (x * nalgebra::Point3::from(model.points[i].p_l)).coords;
                    let dist_c = (scratch.points_w[i] - model.spheres[j].center).norm();
                    act = Some((i, (j, d, dist_c)));
                }
            } else {
                if !placed {
                    place(model, g, x, &mut scratch.points_w);
                    placed = true;
                }
                for i in g.points.clone() {
                    let (p, r2) = (scratch.points_w[i], model.points[i].radius);
                    let above = act.map_or(
                        if nearest_anywhere {
                            f64::INFINITY
                        } else {
                            within
                        },
                        |a| a.1.1,
                    );
                    if obstacle_bound(model, o, &p, r2) >= above {
                        continue;
                    }
                    let found = match &model.obstacles[o].tree {
                        Some(tree) => tree
                            .nearest(&p, r2, above)
                            .map(|(j, d)| (j, d, (p - model.spheres[j].center).norm())),
                        None => Some(nearest_sphere(model, o, &p, r2)).filter(|b| b.1 < above),
                    };
                    if let Some(b) = found {
                        act = Some((i, b));
                    }
                }
            }
            let act = act.map(|(i, best)| {
                let adj =
                    nearest_neighbour(model, best.0, &scratch.points_w[i], model.points[i].radius);
                (i, best, adj)
            });
            let Some((i, best, adj)) = act else { continue };
            let p = scratch.points_w[i];
            let mut sums = (u_rep, active_terms, nearest);
            acted |= sphere_terms(
                model,
                params,
                inv_d0,
                (i, o, g.link, &p),
                (best, adj),
                forces.then_some(&mut group_f),
                (&scratch.kin, &mut scratch.jac, &mut false),
                report.then(|| &mut scratch.point_force[i]),
                &mut sums,
            );
            (u_rep, active_terms, nearest) = sums;
        }
        if let Some(z0) = model.floor
            && c.z - g.bound_radius - z0 <= params.floor_d0
        {
            // the group's lowest point (through its tree, when it has one)
            let lowest = match &g.tree {
                Some(t) => t
                    .min_height(x, z0, params.floor_d0.next_up())
                    .map(|(i, _)| i),
                None => {
                    if !placed {
                        place(model, g, x, &mut scratch.points_w);
                    }
                    g.points.clone().min_by(|&a, &b| {
                        let h = |i: usize| scratch.points_w[i].z - model.points[i].radius;
                        h(a).total_cmp(&h(b))
                    })
                }
            };
            if let Some(i) = lowest {
                let p = (x * nalgebra::Point3::from(model.points[i].p_l)).coords;
                scratch.points_w[i] = p;
                let d = p.z - z0 - model.points[i].radius;
                if d <= params.floor_d0 {
                    active_terms += 1;
                    let (t, mag) = repulsive_term(params.k, d, params.d_min, 1.0 / params.floor_d0);
                    u_rep += 0.5 * params.k * t * t;
                    if forces {
                        if report {
                            scratch.point_force[i] += mag * Vec3::z();
                        }
                        point_jacobian(&model.robot, &scratch.kin, g.link, &p, &mut scratch.jac);
                        group_f += scratch.jac.transpose() * (mag * Vec3::z());
                        acted = true;
                    }
                }
            }
        }
        if forces && acted {
            let n = group_f.norm();
            if n > f_rep_max && n > 0.0 {
                let s = f_rep_max / n;
                group_f *= s;
                if report {
                    for i in g.points.clone() {
                        scratch.point_force[i] *= s;
                    }
                }
            }
            f_rep += group_f;
        }
    }
    concluded(
        params,
        model,
        &diff,
        (u_att, f_att),
        f_rep,
        (u_rep, active_terms, nearest),
    )
}

/// The repulsion of arm point `i` (world position `p`, on `link`) by obstacle `o`'s
/// envelope sphere `best` nearest to it and that sphere's nearest neighbour `adj`: the
/// nearest pair of `sums` (`u_rep`, active terms, nearest) updated from `best`, and each term
/// within `d0` counted and added to the potential; with `group_f`, its force through the
/// Jacobian (computed once per point: the flag `have_jac` of `kinematics`) added to it, and
/// to `point_force` (the diagnostics' Cartesian force on the point) when given. The one form
/// of these terms, for the general and the point-by-point evaluations. Whether a force acted.
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
#[inline]
fn sphere_terms(
    model: &PlanningModel,
    params: &FieldParams,
    inv_d0: f64,
    (i, o, link, p): (usize, usize, usize, &Vec3),
    (best, adj): (Term, Option<Term>),
    mut group_f: Option<&mut Joints>,
    (kin, jac, have_jac): (&KinematicsData, &mut Jacobian3, &mut bool),
    mut point_force: Option<&mut Vec3>,
    sums: &mut (f64, usize, Option<Nearest>),
) -> bool {
    let (u_rep, active_terms, nearest) = sums;
    if nearest.is_none_or(|n| best.1 < n.distance) {
        *nearest = Some(Nearest {
            distance: best.1,
            point: i,
            sphere: Some(best.0),
            obstacle: o,
        });
    }
    let mut acted = false;
    for (j, d, dist_c) in std::iter::once(best).chain(adj) {
        if d > params.d0 {
            continue;
        }
        *active_terms += 1;
        let (t, mag) = repulsive_term(params.k, d, params.d_min, inv_d0);
        *u_rep += 0.5 * params.k * t * t;
        if let Some(f) = group_f.as_deref_mut() {
            let dir = away_from(p, &model.spheres[j].center, dist_c);
            if let Some(pf) = point_force.as_deref_mut() {
                *pf += mag * dir;
            }
            if !*have_jac {
                point_jacobian(&model.robot, kin, link, p, jac);
                *have_jac = true;
            }
            *f += jac.transpose() * (mag * dir);
            acted = true;
        }
    }
    acted
}

/// The start of an evaluation at `q`: `q - q_goal`, the attraction (Eq. 4, 7, 8: `U_att`,
/// `F_att`), and the kinematics of `q` in `scratch`.
#[inline]
fn attraction_and_kinematics(
    model: &PlanningModel,
    params: &FieldParams,
    q: &Joints,
    goal: &Joints,
    scratch: &mut FieldScratch,
) -> (Joints, f64, Joints) {
    let diff = q - goal;
    let u_att = 0.5 * params.mu * diff.norm_squared();
    let f_att = -params.mu * diff;
    forward_kinematics(&model.robot, &mut scratch.kin, q);
    (diff, u_att, f_att)
}

/// The end of an evaluation: the goal fade applied to the repulsion, and the result.
#[inline]
fn concluded(
    params: &FieldParams,
    model: &PlanningModel,
    diff: &Joints,
    (u_att, f_att): (f64, Joints),
    mut f_rep: Joints,
    (mut u_rep, active_terms, nearest): (f64, usize, Option<Nearest>),
) -> FieldEval {
    fade_near_goal(params, model.kind, diff, &mut f_rep, &mut u_rep);
    FieldEval {
        u_att,
        u_rep,
        f_att,
        f_rep,
        nearest,
        active_terms,
    }
}

/// The goal fade ([`FieldParams::goal_fade`]) applied to the repulsion, `diff = q - q_goal`.
#[inline]
fn fade_near_goal(
    params: &FieldParams,
    kind: crate::planning_model::ModelKind,
    diff: &Joints,
    f_rep: &mut Joints,
    u_rep: &mut f64,
) {
    let goal_fade = params.goal_fade_in(kind);
    if goal_fade > 0.0 {
        let rho = diff.norm();
        if rho < goal_fade {
            let g2 = goal_fade * goal_fade;
            let s = rho * rho / g2;
            // F = -grad(s U_rep) = s F_rep - U_rep grad s, grad s = 2 (q - q_goal) / g^2.
            *f_rep = *f_rep * s - diff * (2.0 * *u_rep / g2);
            *u_rep *= s;
        }
    }
}

/// [`evaluate_with`] without the report, for a model of single points and linearly scanned
/// series ([`PlanningModel::is_pointwise`]: the paper model): the same terms in the same
/// order, so the same result bit for bit, without the general path's group bounds, trees and
/// floor. Each point's position is computed once and tested against each obstacle's
/// enclosing sphere; the Jacobian once per point that a term acts on.
#[allow(clippy::too_many_arguments)]
fn evaluate_pointwise(
    model: &PlanningModel,
    params: &FieldParams,
    q: &Joints,
    goal: &Joints,
    scratch: &mut FieldScratch,
    forces: bool,
    f_rep_max: f64,
) -> FieldEval {
    let (diff, u_att, f_att) = attraction_and_kinematics(model, params, q, goal, scratch);
    let mut u_rep = 0.0;
    let mut f_rep = Joints::zeros();
    let mut nearest: Option<Nearest> = None;
    let mut active_terms = 0;
    let d0 = params.d0;
    let inv_d0 = 1.0 / d0;
    for g in model.groups.iter() {
        let i = g.points.start;
        let pt = &model.points[i];
        let p = (scratch.kin.x_wl[g.link] * nalgebra::Point3::from(pt.p_l)).coords;
        scratch.points_w[i] = p;
        let r2 = pt.radius;
        let mut group_f = Joints::zeros();
        let mut have_jac = false;
        for (o, ob) in model.obstacles.iter().enumerate() {
            // out of reach: beyond d0 of the sphere enclosing the obstacle's envelope
            if ob.spheres.is_empty() || obstacle_bound(model, o, &p, r2) > d0 {
                continue;
            }
            let best = nearest_sphere(model, o, &p, r2);
            if best.1.is_nan() || best.1 > d0 {
                continue;
            }
            let adj = nearest_neighbour(model, best.0, &p, r2);
            let mut sums = (u_rep, active_terms, nearest);
            sphere_terms(
                model,
                params,
                inv_d0,
                (i, o, g.link, &p),
                (best, adj),
                forces.then_some(&mut group_f),
                (&scratch.kin, &mut scratch.jac, &mut have_jac),
                None,
                &mut sums,
            );
            (u_rep, active_terms, nearest) = sums;
        }
        if have_jac {
            let n = group_f.norm();
            if n > f_rep_max && n > 0.0 {
                group_f *= f_rep_max / n;
            }
            f_rep += group_f;
        }
    }
    concluded(
        params,
        model,
        &diff,
        (u_att, f_att),
        f_rep,
        (u_rep, active_terms, nearest),
    )
}

/// The virtual obstacle's force (Eq. 16-17) at the configuration of the last [`evaluate`]
/// call (no new kinematics): per point group ([`PlanningModel::groups`]: every point in the
/// paper model), its point nearest to an obstacle's enveloping-sphere centre, when within
/// `d0_v` of it, is pushed away from it with gain `k_v`; each group's share clamped to
/// `f_max`.
pub fn virtual_force(
    model: &PlanningModel,
    scratch: &mut FieldScratch,
    k_v: f64,
    d0_v: f64,
    d_min: f64,
    f_max: f64,
) -> Joints {
    let mut total = Joints::zeros();
    let inv_d0 = 1.0 / d0_v;
    for g in model.groups.iter() {
        let x = &scratch.kin.x_wl[g.link];
        let bc = (x * nalgebra::Point3::from(g.bound_center)).coords;
        // a group whose every point is farther than d0_v from every virtual obstacle: skipped
        // on its bound (the points' centres lie within `bound_radius` of `bc`)
        if model
            .obstacles
            .iter()
            .all(|o| (bc - o.enclosing.center).norm() - g.bound_radius > d0_v)
        {
            continue;
        }
        let mut group_f = Joints::zeros();
        for o in &model.obstacles {
            let c = o.enclosing.center;
            // the group's point nearest to the virtual obstacle, if within d0_v (through the
            // group's tree when it has one)
            let found = match &g.tree {
                Some(t) => t.nearest_centre(x, &c, d0_v.next_up()),
                None => g
                    .points
                    .clone()
                    .map(|i| {
                        (
                            i,
                            ((x * nalgebra::Point3::from(model.points[i].p_l)).coords - c).norm(),
                        )
                    })
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .filter(|v| v.1 <= d0_v),
            };
            let Some((i, _)) = found else {
                continue;
            };
            let p = (x * nalgebra::Point3::from(model.points[i].p_l)).coords;
            scratch.points_w[i] = p;
            // the distance in the world (the tree measures in the link's frame)
            let dist = (p - c).norm();
            if dist > d0_v {
                continue;
            }
            let (_, mag) = repulsive_term(k_v, dist, d_min, inv_d0);
            let dir = away_from(&p, &c, dist);
            point_jacobian(&model.robot, &scratch.kin, g.link, &p, &mut scratch.jac);
            group_f += scratch.jac.transpose() * (mag * dir);
        }
        clamp_norm(&mut group_f, f_max);
        total += group_f;
    }
    total
}

/// The total potential at `q` (attraction + repulsion), for the value-based baselines.
pub fn potential(
    model: &PlanningModel,
    params: &FieldParams,
    q: &Joints,
    goal: &Joints,
    scratch: &mut FieldScratch,
) -> f64 {
    // the potential counts terms within d0 only: no nearest pair beyond it is needed
    evaluate_with(model, params, q, goal, scratch, false, f64::INFINITY, false).u()
}

/// Minimum signed distance between the arm points and the envelope spheres, and the floor
/// when the model has one, at `q` (m; negative inside), without the influence cut-off.
/// Infinity without obstacles or floor. The arm's own pairs are not included (see
/// [`self_clearance`]).
pub fn clearance(model: &PlanningModel, q: &Joints, scratch: &mut FieldScratch) -> f64 {
    forward_kinematics(&model.robot, &mut scratch.kin, q);
    for (i, pt) in model.points.iter().enumerate() {
        scratch.points_w[i] = (scratch.kin.x_wl[pt.link] * nalgebra::Point3::from(pt.p_l)).coords;
    }
    let mut best = f64::INFINITY;
    for (gi, g) in model.groups.iter().enumerate() {
        let x = scratch.kin.x_wl[g.link];
        for (o, ob) in model.obstacles.iter().enumerate() {
            match (&ob.exact, &g.tree, &ob.tree) {
                (Some(shape), Some(t), _) => {
                    let sd = |p: &Vec3| crate::scene::shape_signed_distance(shape, p);
                    if let Some((_, d)) = t.min_distance(&x, &sd, best) {
                        best = d;
                    }
                }
                (Some(shape), None, _) => {
                    for i in g.points.clone() {
                        let d = crate::scene::shape_signed_distance(shape, &scratch.points_w[i]);
                        best = best.min(d - model.points[i].radius);
                    }
                }
                (None, Some(_), Some(_)) => {
                    if let Some((_, _, d)) =
                        arm_to_covering(model, gi, o, &x, best, &mut scratch.pairs)
                    {
                        best = d;
                    }
                }
                _ => {
                    for i in g.points.clone() {
                        let (p, r2) = (scratch.points_w[i], model.points[i].radius);
                        for s in &model.spheres[ob.spheres.clone()] {
                            best = best.min((p - s.center).norm() - s.radius - r2);
                        }
                    }
                }
            }
        }
        if let Some(z0) = model.floor {
            match &g.tree {
                Some(t) => {
                    if let Some((_, d)) = t.min_height(&x, z0, best) {
                        best = d;
                    }
                }
                None => {
                    for i in g.points.clone() {
                        best = best.min(scratch.points_w[i].z - z0 - model.points[i].radius);
                    }
                }
            }
        }
    }
    best
}

/// The clearance of `q` as [`clearance`] gives it (and, with `with_self`, the self pairs' as
/// [`self_clearance`] does), exact where it is below `cutoff` and `cutoff` otherwise: what a
/// validity check or a penalty below a margin needs, at a fraction of the cost, since groups
/// and pairs whose bounds reach `cutoff` are skipped.
pub fn clearance_within(
    model: &PlanningModel,
    q: &Joints,
    scratch: &mut FieldScratch,
    cutoff: f64,
    with_self: bool,
) -> f64 {
    forward_kinematics(&model.robot, &mut scratch.kin, q);
    let mut best = cutoff;
    let mut placed = std::mem::take(&mut scratch.group_placed);
    placed.clear();
    placed.resize(model.groups.len(), false);
    for (k, g) in model.groups.iter().enumerate() {
        let x = scratch.kin.x_wl[g.link];
        let c = (x * nalgebra::Point3::from(g.bound_center)).coords;
        for (o, ob) in model.obstacles.iter().enumerate() {
            if (ob.spheres.is_empty() && ob.exact.is_none())
                || obstacle_bound(model, o, &c, g.bound_radius) >= best
            {
                continue;
            }
            match (&ob.exact, &g.tree, &ob.tree) {
                (Some(shape), Some(t), _) => {
                    let sd = |p: &Vec3| crate::scene::shape_signed_distance(shape, p);
                    if let Some((_, d)) = t.min_distance(&x, &sd, best) {
                        best = d;
                    }
                }
                (None, Some(_), Some(_)) => {
                    if let Some((_, _, d)) =
                        arm_to_covering(model, k, o, &x, best, &mut scratch.pairs)
                    {
                        best = d;
                    }
                }
                _ => {
                    if !placed[k] {
                        place(model, g, &x, &mut scratch.points_w);
                        placed[k] = true;
                    }
                    for i in g.points.clone() {
                        let (p, r2) = (scratch.points_w[i], model.points[i].radius);
                        let d = match &ob.exact {
                            Some(shape) => crate::scene::shape_signed_distance(shape, &p) - r2,
                            None => model.spheres[ob.spheres.clone()]
                                .iter()
                                .map(|s| (p - s.center).norm() - s.radius - r2)
                                .fold(f64::INFINITY, f64::min),
                        };
                        best = best.min(d);
                    }
                }
            }
        }
        if let Some(z0) = model.floor
            && c.z - g.bound_radius - z0 < best
        {
            match &g.tree {
                Some(t) => {
                    if let Some((_, d)) = t.min_height(&x, z0, best) {
                        best = d;
                    }
                }
                None => {
                    if !placed[k] {
                        place(model, g, &x, &mut scratch.points_w);
                        placed[k] = true;
                    }
                    for i in g.points.clone() {
                        best = best.min(scratch.points_w[i].z - z0 - model.points[i].radius);
                    }
                }
            }
        }
    }
    if with_self {
        for (ga, gb, range) in model.self_groups.iter() {
            let (a, b) = (&model.groups[*ga], &model.groups[*gb]);
            let ca = (scratch.kin.x_wl[a.link] * nalgebra::Point3::from(a.bound_center)).coords;
            let cb = (scratch.kin.x_wl[b.link] * nalgebra::Point3::from(b.bound_center)).coords;
            if (ca - cb).norm() - a.bound_radius - b.bound_radius >= best {
                continue;
            }
            for (k, g) in [(*ga, a), (*gb, b)] {
                if !placed[k] {
                    place(model, g, &scratch.kin.x_wl[g.link], &mut scratch.points_w);
                    placed[k] = true;
                }
            }
            for &(i, j) in &model.self_pairs[range.clone()] {
                let d = (scratch.points_w[i] - scratch.points_w[j]).norm()
                    - model.points[i].radius
                    - model.points[j].radius;
                best = best.min(d);
            }
        }
    }
    scratch.group_placed = placed;
    best
}

/// Minimum distance between the arm spheres of the model's self pairs at the configuration
/// of the last [`clearance`] call (m; negative when they overlap; infinity without pairs).
pub fn self_clearance(model: &PlanningModel, scratch: &FieldScratch) -> f64 {
    let mut best = f64::INFINITY;
    for &(a, b) in model.self_pairs.iter() {
        let d = (scratch.points_w[a] - scratch.points_w[b]).norm()
            - model.points[a].radius
            - model.points[b].radius;
        best = best.min(d);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The nearest neighbour passes over the spheres that cannot beat the nearest yet before
    /// their square roots; it finds what a scan of every neighbour by `norm` finds, bit for
    /// bit (the beam's covering: up to 26 neighbours a sphere), at random points and at points
    /// where two neighbours are nearly tied (on the line between their centres where their
    /// distances meet, moved by a few ulps), where a test without slack would go wrong.
    #[test]
    fn the_nearest_neighbour_is_the_scans_bit_for_bit() {
        let s = crate::scenario::Scenario::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/beam.toml"),
        )
        .unwrap();
        let model =
            PlanningModel::of_kind(&s, &s.obstacles, crate::planning_model::ModelKind::Spheres);
        assert!(model.neighbours.iter().any(|n| n.len() > 20));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18);
        let c = model.obstacles[0].enclosing.center;
        let (mut ties, mut checked) = (0, 0);
        for n in 0..20_000 {
            let r2 = rng.random_range(0.0..0.06);
            let j = rng.random_range(0..model.spheres.len());
            let near = &model.neighbours[j];
            let p = if n % 2 == 0 || near.len() < 2 {
                c + Vec3::from_fn(|_, _| rng.random_range(-0.25..0.25))
            } else {
                // where |p - c1| - r1 = |p - c2| - r2 on the segment, nudged
                let (a, b) = (near[rng.random_range(0..near.len())], near[0]);
                let (s1, s2) = (&model.spheres[a], &model.spheres[b]);
                let l = (s2.center - s1.center).norm();
                if a == b || l == 0.0 {
                    continue;
                }
                let t = (l + s1.radius - s2.radius) / (2.0 * l);
                let mut p = s1.center + t * (s2.center - s1.center);
                for _ in 0..rng.random_range(0..4) {
                    let k = rng.random_range(0..3);
                    p[k] = if rng.random_bool(0.5) {
                        p[k].next_up()
                    } else {
                        p[k].next_down()
                    };
                }
                p
            };
            let mut scan: Option<Term> = None;
            let mut tied = false;
            for &k in near {
                let dist_c = (p - model.spheres[k].center).norm();
                let d = dist_c - model.spheres[k].radius - r2;
                tied |= scan.is_some_and(|a| (d - a.1).abs() < 1e-15);
                if scan.is_none_or(|a| d < a.1) {
                    scan = Some((k, d, dist_c));
                }
            }
            ties += usize::from(tied);
            checked += 1;
            let bits = |t: Option<Term>| t.map(|(k, d, c)| (k, d.to_bits(), c.to_bits()));
            assert_eq!(
                bits(nearest_neighbour(&model, j, &p, r2)),
                bits(scan),
                "{p:?}"
            );
        }
        // the constructed points did bring neighbours within rounding of each other
        assert!(
            ties > 1000 && checked > 15_000,
            "{ties} near-ties in {checked}"
        );
    }
}
