//! One harness over every planner (in the manner of OMPL's tests/geometric/2d/2denvs.cpp):
//! the paper's two scenarios and a seeded set of random problems around the sphere, the same
//! checks on every outcome, a minimum success rate per planner, the field-evaluation counts
//! per cycle, and the determinism of the randomized planners.

use apf_arm::math::{DOF, Joints};
use apf_arm::metrics::path_metrics;
use apf_arm::planner::sampling_apf::CANDIDATES;
use apf_arm::planner::validity::ValidityChecker;
use apf_arm::planner::{self, AVAILABLE, PlanOutcome, PlanStatus, Planner, Problem};
use apf_arm::planning_model::PlanningModel;
use apf_arm::scenario::Scenario;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::Path;

fn scenario(name: &str) -> Scenario {
    Scenario::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(name),
    )
    .unwrap()
}

/// Every planner of the build, with the scenario's parameter tables.
fn planners(s: &Scenario) -> Vec<Box<dyn Planner>> {
    AVAILABLE
        .iter()
        .map(|n| planner::from_scenario(n, s).unwrap())
        .collect()
}

fn problem(model: &PlanningModel, start: Joints, goal: Joints, seed: u64) -> Problem<'_> {
    Problem {
        seed,
        ..Problem::new(model, start, goal)
    }
}

/// The checks every outcome must pass; `true` when it reached the goal.
fn check_outcome(name: &str, case: &str, p: &Problem, o: &PlanOutcome) -> bool {
    let m = p.model;
    assert!(!o.path.is_empty(), "{name} {case}: empty path");
    assert_eq!(
        o.path[0], p.start,
        "{name} {case}: path must start at the start"
    );
    for q in &o.path {
        assert!(
            q.iter().all(|v| v.is_finite()),
            "{name} {case}: non-finite waypoint"
        );
        for i in 0..DOF {
            assert!(
                q[i] >= m.lower[i] && q[i] <= m.upper[i],
                "{name} {case}: joint {i} = {} outside its limits",
                q[i]
            );
        }
    }
    assert!(o.stats.wall_time.as_nanos() > 0, "{name} {case}: no time");
    assert_ne!(
        o.status,
        PlanStatus::NumericalError,
        "{name} {case}: {:?}",
        o.message
    );
    assert!(
        !matches!(o.status, PlanStatus::InvalidStart | PlanStatus::InvalidGoal),
        "{name} {case}: the endpoints are valid"
    );
    if o.status != PlanStatus::Reached {
        return false;
    }
    let last = o.path.last().unwrap();
    assert!(
        (last - p.goal).norm() < 1e-9,
        "{name} {case}: a reached path must end at the goal"
    );
    let mm = path_metrics(m, &o.path);
    assert!(
        mm.min_clearance_m > 0.0,
        "{name} {case}: a reached path must be clear, got {} m",
        mm.min_clearance_m
    );
    assert!(o.stats.iterations > 0 && o.stats.field_evaluations > 0);
    true
}

/// The field-evaluation count of one outcome, as each planner defines it.
fn check_counts(name: &str, case: &str, p: &Problem, o: &PlanOutcome) {
    let (it, fe) = (o.stats.iterations, o.stats.field_evaluations);
    if matches!(o.status, PlanStatus::InvalidStart | PlanStatus::InvalidGoal) {
        return;
    }
    match name {
        "improved-apf" | "cartesian-apf" => assert_eq!(fe, it, "{name} {case}: 1 per cycle"),
        "numerical-apf" => assert_eq!(fe, 2 * DOF * it, "{name} {case}: 2n per cycle"),
        "sampling-apf" => {
            // 3^n per full cycle; fewer only when candidates fall outside the limits.
            assert!(
                fe <= CANDIDATES * it && fe > 0,
                "{name} {case}: {fe} / {it}"
            );
            let h = 0.05;
            let inside = o.path.iter().all(|q| {
                (0..DOF).all(|i| q[i] - h >= p.model.lower[i] && q[i] + h <= p.model.upper[i])
            });
            if inside {
                assert_eq!(fe, CANDIDATES * it, "{name} {case}: 3^n per cycle");
            }
        }
        "genetic" => {
            assert!(it >= 1 && fe > 0);
        }
        "rrt-connect" => assert!(fe >= it.min(1), "{name} {case}"),
        other => panic!("unknown planner {other}"),
    }
    if name == "cartesian-apf" {
        assert!(o.stats.worst_condition.is_some_and(|c| c >= 1.0));
    }
}

/// `n` random start/goal pairs within the limits, valid in the model (clearance > 5 mm); the
/// first `blocked` of them have their straight joint-space line blocked by the obstacle, so
/// that the set asks for avoidance and not only for travel.
fn random_problems(
    model: &PlanningModel,
    n: usize,
    blocked: usize,
    seed: u64,
) -> Vec<(Joints, Joints)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut checker = ValidityChecker::new(model, 0.005, 0.02);
    let mut line = ValidityChecker::new(model, 0.0, 0.02);
    let mut draw = |rng: &mut ChaCha8Rng| loop {
        let q = Joints::from_fn(|i, _| rng.random_range(model.lower[i]..=model.upper[i]));
        if checker.is_valid(&q) {
            return q;
        }
    };
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let (a, b) = (draw(&mut rng), draw(&mut rng));
        if out.len() >= blocked || !line.motion_valid(&a, &b) {
            out.push((a, b));
        }
    }
    out
}

/// Every planner on the paper's two scenarios and 20 random problems: the checks of
/// [`check_outcome`] and [`check_counts`] on every outcome, and the success bars of
/// [`MIN_REACHED`] (measured rates there).
#[test]
fn every_planner_on_the_paper_scenarios_and_random_problems() {
    let sphere = scenario("sphere.toml");
    let beam = scenario("beam.toml");
    let ms = PlanningModel::from_scenario(&sphere);
    let mb = PlanningModel::from_scenario(&beam);
    let mut cases: Vec<(String, &PlanningModel, Joints, Joints)> = vec![
        ("sphere.toml".into(), &ms, sphere.start.q, sphere.goal.q),
        ("beam.toml".into(), &mb, beam.start.q, beam.goal.q),
    ];
    for (k, (a, b)) in random_problems(&ms, 20, 10, 11).into_iter().enumerate() {
        cases.push((format!("random {k}"), &ms, a, b));
    }
    let list = planners(&sphere);
    let results: Vec<(usize, usize, PlanStatus, usize, usize)> = (0..list.len())
        .flat_map(|pi| (0..cases.len()).map(move |ci| (pi, ci)))
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|(pi, ci)| {
            let (case, model, start, goal) = &cases[ci];
            let pl = &list[pi];
            let pr = problem(model, *start, *goal, 0);
            let o = pl.plan(&pr);
            let reached = check_outcome(pl.name(), case, &pr, &o);
            check_counts(pl.name(), case, &pr, &o);
            assert_eq!(reached, o.status == PlanStatus::Reached);
            (
                pi,
                ci,
                o.status,
                o.stats.iterations,
                o.stats.field_evaluations,
            )
        })
        .collect();
    for (pi, pl) in list.iter().enumerate() {
        let mine: Vec<_> = results.iter().filter(|r| r.0 == pi).collect();
        let reached = mine.iter().filter(|r| r.2 == PlanStatus::Reached).count();
        let line: Vec<String> = mine
            .iter()
            .map(|r| format!("{}:{}", cases[r.1].0, r.2))
            .collect();
        eprintln!(
            "{:14} reached {reached:2}/{}  {}",
            pl.name(),
            mine.len(),
            line.join(" ")
        );
    }
    for (pi, pl) in list.iter().enumerate() {
        let reached = results
            .iter()
            .filter(|r| r.0 == pi && r.2 == PlanStatus::Reached)
            .count();
        let min = MIN_REACHED
            .iter()
            .find(|(n, _)| *n == pl.name())
            .map(|(_, m)| *m)
            .unwrap_or_else(|| panic!("no success bar for {}", pl.name()));
        assert!(
            reached >= min,
            "{}: reached {reached} of {} problems, below the bar {min}",
            pl.name(),
            cases.len()
        );
    }
}

/// Minimum number of the 22 problems each planner must reach with its default parameters.
///
/// Measured (sphere.toml, beam.toml, 20 random problems of which 10 blocked; seed 0):
/// - improved-apf 20/22 (local minima on random 4 and 12);
/// - cartesian-apf 1/22 (collision of the unrepelled forearm on both paper scenarios,
///   singular Jacobians on 11 random problems, joint limits, local minima);
/// - sampling-apf 20/22 (local minima on beam.toml and random 4: no virtual obstacle);
/// - numerical-apf 19/22 (local minima on beam.toml, random 4 and 12: no virtual obstacle);
/// - genetic 22/22; rrt-connect 22/22.
///
/// The bars sit two problems below (the Cartesian APF's at its one success).
const MIN_REACHED: [(&str, usize); 6] = [
    ("improved-apf", 18),
    ("cartesian-apf", 1),
    ("sampling-apf", 18),
    ("numerical-apf", 17),
    ("genetic", 20),
    ("rrt-connect", 20),
];

fn plan_with(p: &dyn Planner, s: &Scenario, seed: u64) -> (PlanningModel, PlanOutcome) {
    let model = PlanningModel::from_scenario(s);
    let o = p.plan(&problem(&model, s.start.q, s.goal.q, seed));
    (model, o)
}

#[test]
fn the_value_based_baselines_descend_the_improved_apfs_field() {
    use apf_arm::planner::improved_apf::ImprovedApfParams;
    use apf_arm::planner::numerical_apf::NumericalApfParams;
    use apf_arm::planner::sampling_apf::SamplingApfParams;
    let f = ImprovedApfParams::default().field();
    assert_eq!(SamplingApfParams::default().field(), f);
    assert_eq!(NumericalApfParams::default().field(), f);
}

/// On sphere.toml the improved APF needs no virtual obstacle, and no single arm point's
/// repulsion reaches the per-point clamp: the central-difference gradient then follows the
/// analytic one, and the two paths agree to the differencing error.
#[test]
fn numerical_gradient_follows_the_analytic_one_on_the_sphere() {
    let s = scenario("sphere.toml");
    let improved = planner::from_scenario("improved-apf", &s).unwrap();
    let numerical = planner::from_scenario("numerical-apf", &s).unwrap();
    let (_, a) = plan_with(improved.as_ref(), &s, 0);
    let (_, b) = plan_with(numerical.as_ref(), &s, 0);
    assert_eq!(a.status, PlanStatus::Reached);
    assert_eq!(a.stats.virtual_activations, 0);
    assert_eq!(b.status, PlanStatus::Reached);
    assert_eq!(a.stats.iterations, b.stats.iterations);
    assert_eq!(b.stats.field_evaluations, 2 * DOF * b.stats.iterations);
    assert_eq!(a.path.len(), b.path.len());
    let worst = a
        .path
        .iter()
        .zip(&b.path)
        .map(|(x, y)| (x - y).amax())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "paths differ by {worst} rad");
}

/// Exact counts: 1 per cycle (improved, Cartesian), 2n (numerical), 3^n per full cycle
/// (sampling), and for the GA the sum of its fitness samples and its final motion check.
#[test]
fn field_evaluations_per_cycle_are_exact() {
    let s = scenario("sphere.toml");
    for name in [
        "improved-apf",
        "cartesian-apf",
        "numerical-apf",
        "sampling-apf",
    ] {
        let pl = planner::from_scenario(name, &s).unwrap();
        let (_, o) = plan_with(pl.as_ref(), &s, 0);
        let (it, fe) = (o.stats.iterations, o.stats.field_evaluations);
        assert!(it > 0, "{name}");
        let per_cycle = match name {
            "numerical-apf" => 2 * DOF,
            "sampling-apf" => CANDIDATES,
            _ => 1,
        };
        assert_eq!(
            fe,
            per_cycle * it,
            "{name}: {fe} evaluations in {it} cycles"
        );
    }
    assert_eq!(CANDIDATES, 729);

    // Sampling next to a limit: only the candidates within the limits are evaluated. The
    // configurations evaluated are the first `iterations` waypoints.
    let model = PlanningModel::from_scenario(&s);
    let mut start = s.start.q;
    start[0] = model.upper[0];
    let pl = planner::from_scenario("sampling-apf", &s).unwrap();
    let o = pl.plan(&problem(&model, start, s.goal.q, 0));
    assert!(o.stats.iterations > 0);
    let h = apf_arm::planner::sampling_apf::SamplingApfParams::default().h;
    let expected: usize = o.path[..o.stats.iterations]
        .iter()
        .map(|q| {
            (0..DOF)
                .map(|i| {
                    [-h, 0.0, h]
                        .iter()
                        .filter(|&&d| q[i] + d >= model.lower[i] && q[i] + d <= model.upper[i])
                        .count()
                })
                .product::<usize>()
        })
        .sum();
    assert_eq!(o.stats.field_evaluations, expected);
    assert!(expected < CANDIDATES * o.stats.iterations);

    // The GA: (2s - 1) checks per individual evaluated, plus the final motion check of the
    // best path when it reached the goal.
    use apf_arm::planner::genetic::{Genetic, GeneticParams};
    use apf_arm::planner::validity::Checker;
    let gp = GeneticParams {
        checker: Checker::Model,
        ..Default::default()
    };
    let o = Genetic { params: gp }.plan(&problem(&model, s.start.q, s.goal.q, 3));
    assert_eq!(o.status, PlanStatus::Reached);
    let checker = ValidityChecker::new(&model, 0.0, gp.check_resolution);
    let final_checks: usize = o
        .path
        .windows(2)
        .map(|w| checker.motion_steps(&w[0], &w[1]))
        .sum();
    let individuals = gp.population + o.stats.iterations * (gp.population - gp.elite);
    assert_eq!(
        o.stats.field_evaluations,
        individuals * (2 * gp.samples_per_segment - 1) + final_checks
    );
    assert_eq!(o.path.len(), 2 * gp.samples_per_segment + 1);
}

#[test]
fn randomized_planners_are_deterministic_per_seed() {
    for file in ["sphere.toml", "beam.toml"] {
        let s = scenario(file);
        for name in ["genetic", "rrt-connect"] {
            let pl = planner::from_scenario(name, &s).unwrap();
            let runs: Vec<PlanOutcome> = (0..4u64)
                .into_par_iter()
                .map(|seed| plan_with(pl.as_ref(), &s, seed).1)
                .collect();
            let again = plan_with(pl.as_ref(), &s, 1).1;
            assert_eq!(
                again.path, runs[1].path,
                "{name} {file}: same seed, same path"
            );
            assert_eq!(
                again.stats.field_evaluations,
                runs[1].stats.field_evaluations
            );
            for (seed, o) in runs.iter().enumerate() {
                assert_eq!(o.status, PlanStatus::Reached, "{name} {file} seed {seed}");
            }
            for a in 0..runs.len() {
                for b in a + 1..runs.len() {
                    assert_ne!(
                        runs[a].path, runs[b].path,
                        "{name} {file}: seeds {a} and {b} gave the same path"
                    );
                }
            }
        }
    }
}

/// At a wrist singularity (theta5 = 0: joints 4 and 6 aligned) the tool Jacobian loses rank.
#[test]
fn cartesian_apf_reports_a_singular_jacobian() {
    let s = scenario("sphere.toml");
    let model = PlanningModel::from_scenario(&s);
    let mut start = s.start.q;
    start[4] = 0.0;
    let pl = planner::from_scenario("cartesian-apf", &s).unwrap();
    let o = pl.plan(&problem(&model, start, s.goal.q, 0));
    assert_eq!(o.status, PlanStatus::Singular, "{:?}", o.message);
    assert!(o.stats.worst_condition.unwrap() > 1e3);
    assert_eq!(o.stats.field_evaluations, o.stats.iterations);
    // A well-conditioned run records its worst condition number too.
    let (_, o) = plan_with(pl.as_ref(), &s, 0);
    let c = o.stats.worst_condition.unwrap();
    assert!((1.0..1e3).contains(&c), "{c}");
}

#[test]
fn rrt_shortcuts_never_lengthen_the_path_and_interpolation_bounds_the_steps() {
    use apf_arm::planner::rrt_connect::{RrtConnect, RrtConnectParams};
    let s = scenario("beam.toml");
    let model = PlanningModel::from_scenario(&s);
    let raw = RrtConnect {
        params: RrtConnectParams {
            shortcut_attempts: 0,
            ..Default::default()
        },
    };
    let smooth = RrtConnect::default();
    let pr = problem(&model, s.start.q, s.goal.q, 5);
    let (a, b) = (raw.plan(&pr), smooth.plan(&pr));
    assert_eq!(a.status, PlanStatus::Reached);
    assert_eq!(b.status, PlanStatus::Reached);
    let (la, lb) = (
        path_metrics(&model, &a.path).joint_increment_rad,
        path_metrics(&model, &b.path).joint_increment_rad,
    );
    assert!(lb <= la + 1e-9, "shortcut {lb} > raw {la}");
    assert!(b.stats.field_evaluations > a.stats.field_evaluations);
    let range = RrtConnectParams::default().range;
    for w in b.path.windows(2) {
        assert!((w[1] - w[0]).norm() <= range + 1e-9);
    }
}

#[test]
fn genetic_segments_meet_the_boundary_conditions() {
    use apf_arm::planner::genetic::{Genes, GeneticParams, sample_path};
    let s = scenario("sphere.toml");
    let model = PlanningModel::from_scenario(&s);
    let p = GeneticParams::default();
    let (a, b) = (s.start.q, s.goal.q);
    let via = (a + b) * 0.5;
    let vel = Joints::from_element(0.3);
    let genes = Genes::from_fn(|i, _| if i < DOF { via[i] } else { vel[i - DOF] });
    let mut path = Vec::new();
    sample_path(&model, &p, &a, &b, &genes, &mut path);
    let n = p.samples_per_segment;
    assert_eq!(path.len(), 2 * n + 1);
    assert_eq!(path[0], a);
    assert_eq!(path[2 * n], b);
    assert!(
        (path[n] - via).amax() < 1e-12,
        "the via point is on the path"
    );
    // Zero velocity at the ends: the first step is O(dt^3), the middle ones O(dt).
    let dt = p.t1 / n as f64;
    assert!((path[1] - a).amax() < 20.0 * (b - a).amax() * dt.powi(3));
    assert!((path[2 * n] - path[2 * n - 1]).amax() < 20.0 * (b - a).amax() * dt.powi(3));
    // Velocity continuous at the via point: the two one-sided differences agree.
    let left = (path[n] - path[n - 1]) / dt;
    let right = (path[n + 1] - path[n]) / (p.t2 / n as f64);
    assert!((left - vel).amax() < 0.05 && (right - vel).amax() < 0.05);
}

#[test]
fn planner_tables_are_parsed_with_defaults_and_unknown_keys_refused() {
    // sphere.toml without its own planner tables (each case below adds one)
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/sphere.toml"),
    )
    .unwrap()
    .replace("[planner.rrt-connect]\nchecker = \"model\"\n", "")
    .replace("[planner.genetic]\nchecker = \"model\"\n", "");
    let cases = [
        ("sampling-apf", "h = 0.1", "h", 0.1),
        ("numerical-apf", "fd_step = 1e-4", "fd_step", 1e-4),
        (
            "cartesian-apf",
            "condition_bound = 50.0",
            "condition_bound",
            50.0,
        ),
        ("genetic", "mutation_rate = 0.2", "mutation_rate", 0.2),
        ("rrt-connect", "range = 0.2", "range", 0.2),
    ];
    for (name, line, key, value) in cases {
        let text = format!("{base}\n[planner.{name}]\n{line}\n");
        let s = Scenario::from_str(&text, Path::new("t.toml")).unwrap();
        let pl = planner::from_scenario(name, &s).unwrap();
        assert_eq!(pl.name(), name);
        assert_eq!(pl.params_json()[key].as_f64(), Some(value), "{name}");
        if name == "sampling-apf" {
            // (its tolerance follows h up to the lattice's reach)
            let reach = 0.1 * 6f64.sqrt() / 2.0;
            assert_eq!(pl.params_json()["goal_tolerance"].as_f64(), Some(reach));
        }
        let bad = format!("{base}\n[planner.{name}]\nno_such_key = 1\n");
        let s = Scenario::from_str(&bad, Path::new("t.toml")).unwrap();
        let e = planner::from_scenario(name, &s).err().unwrap().to_string();
        assert!(e.contains(&format!("planner.{name}")), "{e}");
    }
    let bad = format!("{base}\n[planner.genetic]\nelite = 40\n");
    let s = Scenario::from_str(&bad, Path::new("t.toml")).unwrap();
    assert!(planner::from_scenario("genetic", &s).is_err());
}

/// A planner that claims to reach by jumping from the start to the goal in one step.
struct OneJump(apf_arm::planner::validity::Checker);

impl Planner for OneJump {
    fn name(&self) -> &str {
        "one-jump"
    }
    fn validity(&self) -> apf_arm::planner::validity::Checker {
        self.0
    }
    fn plan(&self, p: &Problem) -> PlanOutcome {
        PlanOutcome::finished(
            std::time::Instant::now(),
            PlanStatus::Reached,
            vec![p.start, p.goal],
            Default::default(),
            None,
            None,
        )
    }
    fn params_json(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
}

#[test]
fn a_reached_plan_that_enters_an_envelope_between_waypoints_is_a_plan_collision() {
    use apf_arm::planner::validity::Checker;
    use apf_arm::run::{RunExecution, execute_plan};
    let s = scenario("sphere.toml");
    let model = PlanningModel::from_scenario(&s);
    let p = problem(&model, s.start.q, s.goal.q, 0);
    // both ends are clear; the straight joint-space line between them passes the sphere
    let ends = path_metrics(&model, &[s.start.q])
        .min_clearance_m
        .min(path_metrics(&model, &[s.goal.q]).min_clearance_m);
    assert!(ends > 0.0, "{ends}");
    let run = execute_plan(
        &OneJump(Checker::Model),
        &p,
        OneJump(Checker::Model).plan(&p),
        None,
    );
    assert_eq!(run.plan.status, PlanStatus::Collision);
    let entry = run.metrics.first_envelope_entry.expect("an entry");
    assert_eq!(entry.segment, 0);
    assert!(entry.fraction > 0.0 && entry.fraction < 1.0 && entry.clearance_m < 0.0);
    assert!(run.metrics.min_clearance_m <= entry.clearance_m);
    let msg = run.plan.message.unwrap();
    assert!(msg.contains("between waypoints 0 and 1"), "{msg}");
    assert!(matches!(run.execution, RunExecution::NotExecuted));
    // a planner that certified its motions in the true geometry is not judged by the model
    let exact = execute_plan(
        &OneJump(Checker::Exact),
        &p,
        OneJump(Checker::Exact).plan(&p),
        None,
    );
    assert_eq!(exact.plan.status, PlanStatus::Reached);
    // and the shipped APF plans step clear of the envelopes between their waypoints
    for name in ["improved-apf", "sampling-apf", "numerical-apf"] {
        let planner = planner::from_scenario(name, &s).unwrap();
        let run = apf_arm::run::plan_execute_check(planner.as_ref(), &p, None);
        assert_eq!(run.plan.status, PlanStatus::Reached, "{name}");
        assert!(run.metrics.first_envelope_entry.is_none(), "{name}");
    }
}

#[test]
fn every_planner_keeps_its_time_budget() {
    let s = scenario("beam.toml");
    let model = PlanningModel::from_scenario(&s);
    for p in planners(&s) {
        let mut pr = problem(&model, s.start.q, s.goal.q, 3);
        pr.time_limit = Some(std::time::Duration::ZERO);
        let o = p.plan(&pr);
        assert_eq!(
            o.status,
            PlanStatus::Timeout,
            "{}: {:?}",
            p.name(),
            o.message
        );
        let msg = o.message.unwrap_or_default();
        assert!(
            msg.contains("time budget of 0 s ran out"),
            "{}: {msg}",
            p.name()
        );
        assert!(!o.path.is_empty() && o.path[0] == s.start.q, "{}", p.name());
        // without a budget the same plan does not time out
        pr.time_limit = None;
        assert_ne!(p.plan(&pr).status, PlanStatus::Timeout, "{}", p.name());
    }
}

#[test]
fn max_time_s_in_a_planner_table_sets_its_budget() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/beam.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    let with = |extra: &str| Scenario::from_str(&format!("{text}\n{extra}\n"), &file);
    let s = with("[planner.improved-apf]\nmax_time_s = 1e-9").unwrap();
    let p = planner::from_scenario("improved-apf", &s).unwrap();
    assert_eq!(p.name(), "improved-apf");
    assert_eq!(p.params_json()["max_time_s"], 1e-9);
    let model = PlanningModel::from_scenario(&s);
    let o = p.plan(&problem(&model, s.start.q, s.goal.q, 0));
    assert_eq!(o.status, PlanStatus::Timeout);
    // a longer problem budget does not lengthen it; the planner's other keys still parse
    let s = with("[planner.sampling-apf]\nmax_time_s = 30\nh = 0.02").unwrap();
    let p = planner::from_scenario("sampling-apf", &s).unwrap();
    assert_eq!(p.params_json()["h"], 0.02);
    assert_eq!(p.params_json()["max_time_s"], 30.0);
    // bad values name the key
    for (v, why) in [
        ("-1", "must be > 0"),
        ("\"soon\"", "expected a number of seconds"),
    ] {
        let s = with(&format!("[planner.cartesian-apf]\nmax_time_s = {v}")).unwrap();
        let e = planner::from_scenario("cartesian-apf", &s)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("planner.cartesian-apf.max_time_s") && e.contains(why),
            "{e}"
        );
    }
}
