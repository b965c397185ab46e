//! A robot whose links are meshes (`assets/rocr6-mesh.urdf`: the ROCR6 with every collision
//! cylinder written as a closed STL prism around it) loads, plans, executes and checks like
//! the cylinder one: the same self pairs, the same verdicts on the shipped scenarios, and,
//! along the same executed motion, clearances that differ by no more than the prisms stick
//! out (the freedom check of the mesh robot and the checker's bounds are tested beside the
//! checker, in `sim::check`).

use apf_arm::math::Joints;
use apf_arm::robot::model::ShapeKind;
use apf_arm::scenario::Scenario;
use apf_arm::sim::check::{CheckOptions, ExactChecker};
use apf_arm::sim::execute::Mode;
use std::path::Path;

mod common;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The shipped scenario `name`, with the cylinder robot and with the mesh one.
fn both(name: &str) -> (Scenario, Scenario) {
    let path = root().join(format!("scenarios/{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap();
    let urdf = root().join("assets/rocr6-mesh.urdf");
    let meshed = format!("robot = {:?}\n{text}", urdf.display().to_string());
    (
        Scenario::load(&path).unwrap(),
        Scenario::from_str(&meshed, &path).unwrap(),
    )
}

/// `planner`'s plan of `s`, executed kinematically and checked.
fn run(s: &Scenario, planner: &str) -> (apf_arm::planner::PlanStatus, apf_arm::run::Executed) {
    let (status, x, _) = common::plan_and_execute(s, planner, Some(Mode::Kinematic));
    (status, x)
}

/// How far a 48-sided prism around a cylinder of radius r sticks out: r (1/cos(pi/48) - 1).
const PRISM_EXCESS_PER_RADIUS: f64 = 0.002_146;

#[test]
fn the_mesh_rocr6_plans_executes_and_checks_like_the_cylinder_one() {
    for name in [
        "sphere",
        "beam",
        "conveyor-post",
        "conveyor-beam",
        "fixture",
    ] {
        let (sc, sm) = both(name);
        assert!(
            sm.collision
                .shapes
                .iter()
                .all(|s| matches!(s.kind.0, ShapeKind::Mesh(ref m) if m.closed)),
            "every link of rocr6-mesh is a closed mesh"
        );
        let names = |s: &Scenario| {
            ExactChecker::new(s.collision.clone(), &[], CheckOptions::default())
                .unwrap()
                .self_pairs()
        };
        assert_eq!(names(&sc), names(&sm), "{name}: the same self pairs");
        for planner in ["improved-apf", "rrt-connect"] {
            let (status_c, xc) = run(&sc, planner);
            let (status_m, xm) = run(&sm, planner);
            assert_eq!(status_c, status_m, "{name} {planner}");
            assert_eq!(
                xc.verdict.collision, xm.verdict.collision,
                "{name} {planner}: the same verdict"
            );
            // the cylinder robot's executed motion, judged with the mesh robot: the prisms
            // hold the cylinders, so clearances drop by at most what they stick out
            let states: Vec<(f64, Joints)> =
                xc.execution.states.iter().map(|s| (s.t, s.q)).collect();
            let judge =
                ExactChecker::new(sm.collision.clone(), &sm.obstacles, Default::default()).unwrap();
            let vm = judge.check(&states);
            let vc = ExactChecker::new(sc.collision.clone(), &sc.obstacles, Default::default())
                .unwrap()
                .check(&states);
            assert_eq!(vc.collision, vm.collision, "{name} {planner}");
            let slack = 2.0 * PRISM_EXCESS_PER_RADIUS * 0.07 + 1e-6;
            for (c, m, what) in [
                (vc.min_clearance_m, vm.min_clearance_m, "obstacles"),
                (vc.min_self_clearance_m, vm.min_self_clearance_m, "self"),
                (vc.min_floor_clearance_m, vm.min_floor_clearance_m, "floor"),
            ] {
                assert!(
                    m <= c + 1e-9 && m >= c - slack,
                    "{name} {planner} {what}: mesh {m} vs cylinders {c}"
                );
            }
        }
    }
}
