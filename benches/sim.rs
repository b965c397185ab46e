//! Execution and exact checking: one physics step, the exact check of one state, and whole
//! study trials (plan + execute + check) in physics and kinematic mode.
//!
//! `cargo bench --bench sim` (add `-- --measurement-time 3` for a quicker run).

use apf_arm::planner::{self, Problem};
use apf_arm::planning_model::PlanningModel;
use apf_arm::robot::ik::IkSolver;
use apf_arm::run::Judge;
use apf_arm::scenario::Scenario;
use apf_arm::sim::check::{CheckOptions, ExactChecker, RobotCollisionModel};
use apf_arm::sim::execute::{ExecutionSettings, Mode, execute};
use apf_arm::sim::physics::{PhysicsConfig, PhysicsWorld};
use apf_arm::study::trial::StudyContext;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;

fn scenario(name: &str) -> Scenario {
    Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml")))
        .unwrap()
}

/// (a) One step of the rapier world of sphere.toml, the arm tracking a moving target.
fn physics_step(c: &mut Criterion) {
    let s = scenario("sphere");
    let mut world =
        PhysicsWorld::new(&s.robot, &s.obstacles, &s.start.q, PhysicsConfig::default()).unwrap();
    let (q0, q1) = (s.start.q, s.goal.q);
    let mut k = 0u64;
    c.bench_function("physics_step_sphere", |b| {
        b.iter(|| {
            // sweep the target back and forth between start and goal, 4 s a cycle
            k += 1;
            let phase = (k % 960) as f64 / 960.0;
            let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * phase).cos();
            world.set_targets(&(q0 + (q1 - q0) * w), &apf_arm::math::Joints::zeros());
            world.step();
            black_box(world.joints_state())
        })
    });
}

/// (b) The exact check of one configuration: every link against the fixture mesh (and, for
/// comparison, the paper's ball), the floor and the other links (`all`), and against the
/// obstacle alone (`obstacle_only`), at the state of the planned (improved APF) motion
/// nearest to the obstacle: its clearances (`check_state`) and its contact verdict alone
/// (`state_in_contact`). Also the whole kinematic check of that motion (throughput in
/// checked samples: the per-state cost of the continuous check), and building the checker
/// (done once per trial: a mesh's parry `TriMesh` with its BVH and pseudo-normals).
fn check_one_state(c: &mut Criterion) {
    for name in ["fixture", "conveyor-mesh", "sphere"] {
        let s = scenario(name);
        let rm = Arc::new(RobotCollisionModel::new(s.robot.clone()));
        let model = PlanningModel::from_scenario(&s);
        let o = planner::from_scenario("improved-apf", &s)
            .unwrap()
            .plan(&Problem::new(&model, s.start.q, s.goal.q));
        let settings = ExecutionSettings {
            mode: Mode::Kinematic,
            ..ExecutionSettings::from_table(&s.file, s.execution.as_ref()).unwrap()
        };
        let x = execute(&s.robot, &s.obstacles, &o.path, &settings).unwrap();
        let obstacle_only = CheckOptions {
            floor: false,
            self_collision: false,
            ..Default::default()
        };
        let probe = ExactChecker::new(rm.clone(), &s.obstacles, obstacle_only).unwrap();
        let mut scratch = probe.scratch();
        let q = x
            .states
            .iter()
            .map(|st| (probe.check_state(&st.q, &mut scratch).min_clearance_m, st.q))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap()
            .1;
        for (label, opts) in [
            ("all", CheckOptions::default()),
            ("obstacle_only", obstacle_only),
        ] {
            let ck = ExactChecker::new(rm.clone(), &s.obstacles, opts).unwrap();
            let mut scratch = ck.scratch();
            c.bench_function(&format!("check_state_{name}_{label}"), |b| {
                b.iter(|| ck.check_state(black_box(&q), &mut scratch))
            });
            // the verdict alone (a study's start and goal test)
            c.bench_function(&format!("state_in_contact_{name}_{label}"), |b| {
                b.iter(|| ck.state_in_contact(black_box(&q), &mut scratch))
            });
        }
        c.bench_function(&format!("checker_new_{name}"), |b| {
            b.iter(|| {
                ExactChecker::new(rm.clone(), black_box(&s.obstacles), CheckOptions::default())
            })
        });
        let ck = ExactChecker::new(rm.clone(), &s.obstacles, CheckOptions::default()).unwrap();
        let samples = ck
            .check_trajectory(&x.trajectory, settings.check_dt, x.duration_s)
            .states;
        let mut g = c.benchmark_group(format!("check_trajectory_{name}"));
        g.throughput(Throughput::Elements(samples as u64));
        g.bench_function("kinematic_all", |b| {
            b.iter(|| {
                ck.check_trajectory(black_box(&x.trajectory), settings.check_dt, x.duration_s)
            })
        });
        g.finish();
    }
}

fn context(kinematic: bool) -> StudyContext {
    let s = scenario("conveyor-sphere");
    let planners = vec![planner::from_scenario("improved-apf", &s).unwrap()];
    let mut execution = ExecutionSettings::from_table(&s.file, s.execution.as_ref()).unwrap();
    if kinematic {
        execution.mode = Mode::Kinematic;
    }
    let ik = IkSolver::new(&s.robot).unwrap();
    let collision = Arc::new(RobotCollisionModel::new(s.robot.clone()));
    StudyContext {
        scenario: s,
        planners,
        ik,
        judge: Judge {
            settings: execution,
            collision,
        },
        seed: 1,
        plan_time_limit: None,
    }
}

/// (c), (d) Whole study trials of conveyor-sphere (sample, plan, execute, check), cycling
/// over 64 trials.
fn trials(c: &mut Criterion) {
    for (label, kinematic) in [("physics", false), ("kinematic", true)] {
        let ctx = context(kinematic);
        let mut i = 0u64;
        c.bench_function(&format!("trial_conveyor_sphere_{label}"), |b| {
            b.iter(|| {
                i = (i + 1) % 64;
                black_box(ctx.run_trial(i))
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = physics_step, check_one_state, trials
}
criterion_main!(benches);
