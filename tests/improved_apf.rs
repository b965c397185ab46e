//! The improved APF (Algorithm 1) on the paper's scenarios and on constructed cases.

use apf_arm::math::{DOF, Joints};
use apf_arm::metrics::path_metrics;
use apf_arm::planner::improved_apf::{ImprovedApf, ImprovedApfParams};
use apf_arm::planner::{PlanOutcome, PlanStatus, Planner, Problem};
use apf_arm::planning_model::PlanningModel;
use apf_arm::scenario::Scenario;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Shipped scenarios with one sphere, a series, several obstacles, a mesh and a fixture.
const SCENARIOS: [&str; 6] = [
    "sphere.toml",
    "beam.toml",
    "conveyor-beam.toml",
    "conveyor-post.toml",
    "conveyor-mesh.toml",
    "fixture.toml",
];

fn scenario(name: &str) -> Scenario {
    Scenario::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(name),
    )
    .unwrap()
}

fn plan(
    s: &Scenario,
    params: ImprovedApfParams,
    diagnostics: bool,
) -> (PlanningModel, PlanOutcome) {
    let model = PlanningModel::from_scenario(s);
    let planner = ImprovedApf { params };
    let o = planner.plan(&Problem {
        diagnostics,
        ..Problem::new(&model, s.start.q, s.goal.q)
    });
    (model, o)
}

fn scenario_params(s: &Scenario) -> ImprovedApfParams {
    apf_arm::planner::params::parse_params(&s.file, "improved-apf", s.planners.get("improved-apf"))
        .unwrap()
}

#[test]
fn reaches_the_goal_on_the_paper_scenarios_with_positive_clearance() {
    for name in [
        "sphere.toml",
        "beam.toml",
        "fixture.toml",
        "sphere-joints.toml",
        "beam-joints.toml",
    ] {
        let s = scenario(name);
        let (model, o) = plan(&s, scenario_params(&s), false);
        assert_eq!(o.status, PlanStatus::Reached, "{name}: {:?}", o.message);
        assert_eq!(
            o.stats.field_evaluations, o.stats.iterations,
            "{name}: one field evaluation per cycle"
        );
        assert_eq!(*o.path.first().unwrap(), s.start.q);
        assert_eq!(*o.path.last().unwrap(), s.goal.q);
        let m = path_metrics(&model, &o.path);
        assert!(
            m.min_clearance_m > 0.0,
            "{name}: clearance {}",
            m.min_clearance_m
        );
        assert!(m.joint_increment_rad > 0.0 && m.ee_path_length_m > 0.0);
    }
}

/// Start and goal differ in joint 2 only, and the planning model repels the elbow (moved by
/// joints 1 and 2 only) from a ball centred on the elbow's path at the middle of the joint-space
/// line: attraction and repulsion act along joint 2 alone and cancel exactly. The forearm
/// points (off the elbow's plane by the wrist offset) are out of the ball's reach d0 but within
/// the virtual obstacle's d0_v = 3 d0; their repulsion from the virtual obstacle turns joint 1
/// and lets the arm around.
const LOCAL_MINIMUM: &str = r#"
name = "local-minimum"
units = "m"
[start]
joints = [0.0, -1.2, -1.2, 0.3, -1.5708, 0.0]
[goal]
joints = [0.0, 0.4, -1.2, 0.3, -1.5708, 0.0]
[[obstacles]]
name = "ball"
shape = "ball"
center = [0.1525, 0.0, 0.3451]
radius = 0.03
[arm]
model = "paper"
points = [
  { link = "link2", position = [-0.27, 0, 0], thickness = 0.05 },
  { link = "link3", position = [-0.1265, 0, 0.06165] },
  { link = "link4" },
]
"#;

#[test]
fn constructed_local_minimum_stalls_without_the_virtual_obstacle_and_escapes_with_it() {
    let s = Scenario::from_str(LOCAL_MINIMUM, Path::new("local-minimum.toml")).unwrap();
    let off = ImprovedApfParams {
        virtual_obstacle: false,
        ..Default::default()
    };
    let (_, o) = plan(&s, off, true);
    assert_eq!(o.status, PlanStatus::LocalMinimum, "{:?}", o.message);
    // The stall is a true cancellation: the last total force is tiny next to the attraction.
    let last = o.diagnostics.as_ref().unwrap().last().unwrap();
    assert!(last.f_total < 0.05 * last.f_att, "{last:?}");
    assert!(last.goal_distance > 0.1);
    let (model, o) = plan(&s, ImprovedApfParams::default(), true);
    assert_eq!(o.status, PlanStatus::Reached, "{:?}", o.message);
    assert!(o.stats.virtual_activations >= 1);
    assert!(o.diagnostics.unwrap().iter().any(|d| d.virtual_on));
    assert!(path_metrics(&model, &o.path).min_clearance_m > 0.0);
}

#[test]
fn joint_limits_are_never_exceeded_on_1000_random_problems() {
    let s = scenario("sphere.toml");
    let model = PlanningModel::from_scenario(&s);
    let planner = ImprovedApf::default();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut reached = 0;
    let mut counted = 0;
    for _ in 0..1000 {
        // Near the limits on purpose: a third of the joints start within 0.2 rad of one.
        let draw = |rng: &mut ChaCha8Rng| {
            Joints::from_fn(|i, _| {
                let (lo, hi) = (model.lower[i], model.upper[i]);
                match rng.random_range(0..3) {
                    0 => rng.random_range(lo..lo + 0.2),
                    1 => rng.random_range(hi - 0.2..hi),
                    _ => rng.random_range(lo..hi),
                }
            })
        };
        let start = draw(&mut rng);
        let goal = draw(&mut rng);
        let o = planner.plan(&Problem::new(&model, start, goal));
        for q in &o.path {
            assert!(q.iter().all(|v| v.is_finite()));
            for i in 0..DOF {
                assert!(
                    q[i] >= model.lower[i] && q[i] <= model.upper[i],
                    "joint {i} = {} leaves its limits",
                    q[i]
                );
            }
        }
        if !matches!(o.status, PlanStatus::InvalidStart | PlanStatus::InvalidGoal) {
            counted += 1;
            assert_eq!(o.stats.field_evaluations, o.stats.iterations);
            reached += usize::from(o.status == PlanStatus::Reached);
        }
    }
    assert!(counted > 500, "{counted} valid problems");
    assert!(reached > counted / 2, "reached {reached} of {counted}");
}

#[test]
fn a_point_exactly_at_a_sphere_centre_gives_no_nan() {
    // Put the ball's centre on the elbow at the start: the start is then invalid (inside),
    // and a field evaluation there must still be finite.
    let s = scenario("sphere.toml");
    let mut model = PlanningModel::from_scenario(&s);
    let elbow = model
        .points
        .iter()
        .position(|p| p.name == "link3 origin")
        .unwrap();
    let mut kin = apf_arm::robot::KinematicsData::new(&model.robot);
    apf_arm::robot::kinematics::forward_kinematics(&model.robot, &mut kin, &s.start.q);
    let p = kin.x_wl[model.points[elbow].link].translation.vector;
    model.spheres[0].center = p;
    model.obstacles[0].enclosing.center = p;
    let params = ImprovedApfParams::default();
    let mut scratch = apf_arm::planner::field::FieldScratch::new(&model);
    let e = apf_arm::planner::field::evaluate(
        &model,
        &params.field(),
        &s.start.q,
        &s.goal.q,
        &mut scratch,
        true,
        params.descent.f_rep_max,
    );
    assert!(
        e.u_rep.is_finite() && e.f_rep.iter().all(|v| v.is_finite()),
        "{e:?}"
    );
    let v = apf_arm::planner::field::virtual_force(&model, &mut scratch, 1e-3, 0.3, 1e-3, 0.1);
    assert!(v.iter().all(|x| x.is_finite()));
    let o = ImprovedApf { params }.plan(&Problem::new(&model, s.start.q, s.goal.q));
    assert_eq!(o.status, PlanStatus::InvalidStart);
}

#[test]
fn diagnostics_are_collected_only_when_asked() {
    let s = scenario("sphere.toml");
    let (_, quiet) = plan(&s, ImprovedApfParams::default(), false);
    let (_, loud) = plan(&s, ImprovedApfParams::default(), true);
    assert!(quiet.diagnostics.is_none());
    let d = loud.diagnostics.unwrap();
    assert_eq!(d.len(), loud.stats.iterations);
    assert_eq!(
        quiet.path, loud.path,
        "diagnostics must not change the plan"
    );
    assert!(
        d.iter()
            .all(|r| r.lambda > 0.0 && r.u_att >= 0.0 && r.u_rep >= 0.0)
    );
}

#[test]
fn the_step_evaluation_matches_the_full_one_within_d0_and_plans_the_same() {
    // The step's evaluation skips what lies beyond d0 on bounds alone: on random
    // configurations of every model the shipped scenarios plan in, it gives the same
    // potentials, forces and terms as the full one, the same nearest pair when that pair is
    // within d0 and none otherwise; random plans with and without diagnostics (which use the
    // full one) take the same path.
    use apf_arm::planner::field::{FieldScratch, evaluate, evaluate_for_step};
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let mut within = 0;
    let mut beyond = 0;
    let mut virtual_nonzero = 0;
    for name in SCENARIOS {
        let s = scenario(name);
        let model = PlanningModel::from_scenario(&s);
        let params = scenario_params(&s);
        let fp = params.field();
        let mut scratch = FieldScratch::new(&model);
        // the same model searched point by point (no arm trees): the trees' queries must
        // find the pairs a scan finds
        let mut scan = model.clone();
        let mut groups = scan.groups.to_vec();
        for g in &mut groups {
            g.tree = None;
        }
        scan.groups = groups.into();
        let mut scan_scratch = FieldScratch::new(&scan);
        let draw = |rng: &mut ChaCha8Rng| {
            Joints::from_fn(|i, _| rng.random_range(model.lower[i]..model.upper[i]))
        };
        for _ in 0..300 {
            let (q, goal) = (draw(&mut rng), draw(&mut rng));
            let full = evaluate(&model, &fp, &q, &goal, &mut scratch, true, 0.1);
            let step = evaluate_for_step(&model, &fp, &q, &goal, &mut scratch, 0.1);
            assert_eq!(
                (full.u_rep, full.f_rep, full.active_terms),
                (step.u_rep, step.f_rep, step.active_terms),
                "{name} at {q:?}"
            );
            let by_scan = evaluate_for_step(&scan, &fp, &q, &goal, &mut scan_scratch, 0.1);
            // (up to ties: two spheres at one height pick either as the lowest, a rounding
            // apart where they nearly coincide)
            assert_eq!(step.active_terms, by_scan.active_terms, "{name} at {q:?}");
            assert!(
                (step.u_rep - by_scan.u_rep).abs() <= 1e-12 * step.u_rep
                    && (step.f_rep - by_scan.f_rep).norm() <= 1e-12,
                "{name} at {q:?}: trees {step:?}, scan {by_scan:?}"
            );
            let virtual_force = |m: &PlanningModel, sc: &mut FieldScratch| {
                apf_arm::planner::field::virtual_force(m, sc, 3e-5, 0.3, 1e-3, 0.1)
            };
            let (a, b) = (
                virtual_force(&model, &mut scratch),
                virtual_force(&scan, &mut scan_scratch),
            );
            assert!(
                (a - b).norm() <= 1e-12,
                "{name} at {q:?}: the virtual obstacle {a:?} {b:?}"
            );
            virtual_nonzero += usize::from(a.norm() > 0.0);
            let expected = full.nearest.filter(|n| n.distance <= fp.d0);
            assert_eq!(
                expected.map(|n| n.distance),
                step.nearest.map(|n| n.distance),
                "{name} at {q:?}"
            );
            if expected.is_some() {
                within += 1;
            } else {
                beyond += 1;
            }
        }
        let planner = ImprovedApf { params };
        for _ in 0..20 {
            let problem = Problem::new(&model, draw(&mut rng), draw(&mut rng));
            let quiet = planner.plan(&problem);
            let loud = planner.plan(&Problem {
                diagnostics: true,
                ..problem
            });
            assert_eq!(quiet.path, loud.path, "{name}");
            assert_eq!(quiet.status, loud.status, "{name}");
        }
    }
    assert!(
        within > 100 && beyond > 100,
        "{within} within d0, {beyond} beyond"
    );
    assert!(virtual_nonzero > 100, "{virtual_nonzero} virtual forces");
}

/// The paper model's point-by-point evaluation (the step's and the potential's fast path)
/// gives what the general evaluation gives, bit for bit: potentials, forces, active terms and
/// the nearest pair within d0, in the paper model of the sphere, beam, conveyor and fixture
/// scenarios (one sphere, a series, several obstacles), at random configurations and goals,
/// with and without a goal fade and a clamp that bites.
#[test]
fn the_paper_models_pointwise_field_equals_the_general_one_bit_for_bit() {
    use apf_arm::planner::field::{
        FieldParams, FieldScratch, evaluate, evaluate_for_step, potential,
    };
    use apf_arm::planning_model::ModelKind;
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let mut active = 0;
    for name in SCENARIOS.into_iter().chain(["conveyor-sphere.toml"]) {
        let s = scenario(name);
        let model = PlanningModel::of_kind(&s, &s.obstacles, ModelKind::Paper);
        assert!(model.is_pointwise(), "{name}");
        let mut scratch = FieldScratch::new(&model);
        for (fade, f_max) in [(None, 0.1), (Some(0.5), 1e-4)] {
            let fp = FieldParams {
                goal_fade: fade,
                d0: 0.2,
                ..FieldParams::default()
            };
            for _ in 0..300 {
                let draw = |rng: &mut ChaCha8Rng| {
                    Joints::from_fn(|i, _| rng.random_range(model.lower[i]..model.upper[i]))
                };
                let (q, goal) = (draw(&mut rng), draw(&mut rng));
                let full = evaluate(&model, &fp, &q, &goal, &mut scratch, true, f_max);
                let step = evaluate_for_step(&model, &fp, &q, &goal, &mut scratch, f_max);
                assert_eq!(
                    (
                        full.u_att,
                        full.u_rep,
                        full.f_att,
                        full.f_rep,
                        full.active_terms
                    ),
                    (
                        step.u_att,
                        step.u_rep,
                        step.f_att,
                        step.f_rep,
                        step.active_terms
                    ),
                    "{name} at {q:?}"
                );
                let within = full.nearest.filter(|n| n.distance <= fp.d0);
                assert_eq!(within, step.nearest, "{name} at {q:?}");
                assert_eq!(
                    potential(&model, &fp, &q, &goal, &mut scratch).to_bits(),
                    full.u().to_bits(),
                    "{name} at {q:?}"
                );
                active += step.active_terms;
            }
        }
    }
    // the comparison saw repulsion at work, not only free space
    assert!(active > 500, "{active} active terms");
}
