//! Execution in the physics world and kinematically, and the certified check of what was
//! executed: tracking on the paper's sphere task, randomized executions that must stay finite,
//! agreement of the two modes, and the continuous check along a curved trajectory between
//! coarse samples.

use apf_arm::math::{Joints, Vec3};
use apf_arm::planner::{PlanStatus, Problem};
use apf_arm::planning_model::PlanningModel;
use apf_arm::robot::ik::IkSolver;
use apf_arm::robot::kinematics::forward_kinematics;
use apf_arm::robot::{KinematicsData, RobotModel};
use apf_arm::run::Judge;
use apf_arm::scenario::Scenario;
use apf_arm::scene::{Obstacle, ObstacleShape};
use apf_arm::sim::check::{
    CheckOptions, ExactChecker, PiecewiseLinear, RobotCollisionModel, TrajectoryMotion, Verdict,
};
use apf_arm::sim::execute::{Execution, ExecutionSettings, Mode, check_execution, execute};
use apf_arm::study::trial::{Outcome, StudyContext};
use apf_arm::trajectory::{Limits, Trajectory};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::sync::Arc;

fn scenario(name: &str) -> Scenario {
    Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml")))
        .unwrap()
}

fn settings(s: &Scenario, mode: Mode) -> ExecutionSettings {
    let mut e = ExecutionSettings::from_table(&s.file, s.execution.as_ref()).unwrap();
    e.mode = mode;
    e
}

fn plan_apf(s: &Scenario, obstacles: &[Obstacle], start: Joints, goal: Joints) -> Vec<Joints> {
    let model = PlanningModel::with_obstacles(s, obstacles);
    let planner = apf_arm::planner::from_scenario("improved-apf", s).unwrap();
    let o = planner.plan(&Problem::new(&model, start, goal));
    assert_eq!(o.status, PlanStatus::Reached, "{:?}", o.message);
    o.path
}

fn checker(robot: &Arc<RobotModel>, obstacles: &[Obstacle]) -> ExactChecker {
    let rm = Arc::new(RobotCollisionModel::new(robot.clone()));
    ExactChecker::new(rm, obstacles, CheckOptions::default()).unwrap()
}

fn assert_finite_execution(x: &Execution) {
    assert!(!x.states.is_empty());
    for s in &x.states {
        assert!(s.t.is_finite(), "t = {}", s.t);
        assert!(
            s.q.iter().chain(s.qd.iter()).all(|v| v.is_finite()),
            "non-finite state at t = {}: {:?} {:?}",
            s.t,
            s.q,
            s.qd
        );
    }
    assert!(x.max_tracking_error_rad.is_finite());
    assert!(x.duration_s.is_finite() && x.trajectory_duration_s.is_finite());
}

/// Every number of a verdict is a number; distances are >= 0 (infinite only when nothing of
/// that kind exists).
fn assert_sane_verdict(v: &Verdict) {
    for d in [
        v.min_clearance_m,
        v.min_floor_clearance_m,
        v.min_self_clearance_m,
    ] {
        assert!(!d.is_nan() && d >= 0.0, "{v:?}");
    }
    assert!(v.min_floor_clearance_m.is_finite() && v.min_self_clearance_m.is_finite());
    for c in &v.contacts {
        assert!(
            c.t.is_finite() && c.depth_m.is_finite() && c.depth_m >= 0.0,
            "{c:?}"
        );
        assert!(
            c.point.iter().chain(c.normal.iter()).all(|x| x.is_finite()),
            "{c:?}"
        );
    }
    assert_eq!(v.collision, !v.contacts.is_empty());
    assert_eq!(v.first_contact.is_some(), v.collision);
}

#[test]
fn the_sphere_task_is_tracked_closely_and_clear_in_physics() {
    let s = scenario("sphere");
    let path = plan_apf(&s, &s.obstacles, s.start.q, s.goal.q);
    let set = settings(&s, Mode::Physics);
    let x = execute(&s.robot, &s.obstacles, &path, &set).unwrap();
    assert_eq!(x.mode, Mode::Physics);
    assert_finite_execution(&x);
    // the defaults are tuned to stay under 0.005 rad on the shipped scenarios
    assert!(
        x.max_tracking_error_rad < 0.005,
        "tracking error {} rad",
        x.max_tracking_error_rad
    );
    assert!(x.max_tracking_error_rad > 0.0, "dynamics make some error");
    // one state per physics step, from rest at the start to the end of the settle time or,
    // here, earlier: once the arm has been still for STILL_S after the trajectory's end
    let dt = set.physics.dt;
    let n = ((x.trajectory_duration_s + set.settle_s) / dt).ceil() as usize;
    assert!(x.states.len() < n + 1, "the settle ends early here");
    for (i, st) in x.states.iter().enumerate() {
        assert!(
            (st.t - i as f64 * dt).abs() < 1e-9,
            "state {i} at t = {}",
            st.t
        );
    }
    let last = x.states.last().unwrap();
    assert!(last.t >= x.trajectory_duration_s + apf_arm::sim::execute::STILL_S);
    assert!((x.duration_s - last.t).abs() < 1e-12);
    let still = x
        .states
        .iter()
        .filter(|st| st.t >= last.t - apf_arm::sim::execute::STILL_S - 1e-9)
        .count();
    for w in x.states[x.states.len() - still..].windows(2) {
        let speed = (w[1].q - w[0].q).amax() / dt;
        assert!(
            speed < apf_arm::sim::execute::STILL_RAD_S,
            "moving at {speed} rad/s"
        );
    }
    assert_eq!(x.states[0].q, s.start.q);
    assert!((last.q - s.goal.q).amax() < 0.01, "settles at the goal");
    let v = check_execution(&checker(&s.robot, &s.obstacles), &x, &set);
    assert_sane_verdict(&v);
    assert!(!v.collision, "{:?}", v.first_contact);
    assert!(v.min_clearance_m > 0.0 && v.min_clearance_m < 0.2);
    // the strided check certifies the same motion as the check of every state
    let all: Vec<(f64, Joints)> = x.states.iter().map(|s| (s.t, s.q)).collect();
    let dense = checker(&s.robot, &s.obstacles).check(&all);
    assert_eq!(dense.collision, v.collision);
    assert!(
        v.states < dense.states / 4,
        "{} vs {}",
        v.states,
        dense.states
    );
    assert!((v.min_clearance_m - dense.min_clearance_m).abs() < 1e-3);
}

/// 1000 randomized executions (900 kinematic, 100 in physics) of conveyor trials: finite
/// states and verdicts, no panic.
/// An obstacle the arm's motion cuts into by a few millimetres is a contact in physics as
/// kinematically, and the arm is not deflected by it: the obstacles take no part in the
/// dynamics (solid, rapier's contacts pushed the arm away a fraction of a millimetre short of
/// the obstacle, and the exact check of the executed states saw no contact).
#[test]
fn an_obstacle_grazed_in_physics_is_a_contact_and_deflects_nothing() {
    let s = scenario("sphere");
    // the paper's task as a straight joint-space motion, and the flange's face half way
    let (start, goal) = (s.start.q, s.goal.q);
    let mid = (start + goal) * 0.5;
    let mut kin = KinematicsData::new(&s.robot);
    forward_kinematics(&s.robot, &mut kin, &mid);
    let tool = *kin.tool_pose(&s.robot);
    let down = tool.rotation * Vec3::z();
    // a 20 mm ball whose top reaches 3 mm past the flange's face, half way along
    let r = 0.02;
    let ball = Obstacle {
        name: "ball".into(),
        shape: ObstacleShape::Ball {
            center: tool.translation.vector + down * (r - 0.003),
            radius: r,
        },
        envelope: vec![],
        cover: vec![],
        exact: false,
    };
    let obstacles = [ball];
    let ck = checker(&s.robot, &obstacles);
    for mode in [Mode::Kinematic, Mode::Physics] {
        let e = settings(&s, mode);
        let x = execute(&s.robot, &obstacles, &[start, goal], &e).unwrap();
        let v = check_execution(&ck, &x, &e);
        assert!(
            v.collision,
            "{mode:?}: no contact, clearance {}",
            v.min_clearance_m
        );
        assert_eq!(
            v.first_contact.as_ref().unwrap().obstacle,
            "ball",
            "{mode:?}"
        );
        assert!(
            x.max_tracking_error_rad < 0.01,
            "{mode:?}: tracking error {} (deflected?)",
            x.max_tracking_error_rad
        );
    }
}

#[test]
fn randomized_executions_stay_finite() {
    let s = scenario("conveyor-sphere");
    let ik = IkSolver::new(&s.robot).unwrap();
    let ctx = StudyContext {
        planners: vec![apf_arm::planner::from_scenario("improved-apf", &s).unwrap()],
        ik,
        judge: Judge {
            collision: Arc::new(RobotCollisionModel::new(s.robot.clone())),
            settings: settings(&s, Mode::Kinematic),
        },
        seed: 17,
        plan_time_limit: None,
        scenario: s,
    };
    let s = &ctx.scenario;
    let mut executed = [0usize; 2];
    let mut collided = 0;
    for i in 0..1000u64 {
        let mode = if i % 10 == 0 {
            Mode::Physics
        } else {
            Mode::Kinematic
        };
        let trial = ctx.sample(i);
        let Some(start) = trial.start else { continue };
        if trial.invalid.is_some() {
            continue;
        }
        let model = PlanningModel::with_obstacles(s, &trial.obstacles);
        let o = ctx.planners[0].plan(&Problem {
            seed: i,
            ..Problem::new(&model, start, trial.goal)
        });
        assert!(o.path.iter().all(|q| q.iter().all(|v| v.is_finite())));
        let set = ExecutionSettings {
            mode,
            ..ctx.judge.settings
        };
        let x = execute(&s.robot, &trial.obstacles, &o.path, &set).unwrap();
        assert_eq!(x.mode, mode);
        assert_finite_execution(&x);
        let ck = ExactChecker::new(
            ctx.judge.collision.clone(),
            &trial.obstacles,
            CheckOptions::default(),
        )
        .unwrap();
        let v = check_execution(&ck, &x, &set);
        assert_sane_verdict(&v);
        assert!(v.min_clearance_m.is_finite());
        executed[(mode == Mode::Physics) as usize] += 1;
        collided += v.collision as usize;
    }
    assert!(executed[0] > 800 && executed[1] > 80, "{executed:?}");
    assert!(collided < 50, "{collided} collisions");
    // and through the study's own trial runner: no panic caught, every number finite
    for i in 0..50 {
        for r in ctx.run_trial(i).records {
            assert_ne!(r.outcome, Outcome::InternalError, "{:?}", r.message);
            for x in [
                r.min_clearance_m,
                r.min_floor_clearance_m,
                r.min_self_clearance_m,
                r.exec_duration_s,
                r.max_tracking_error_rad,
            ]
            .into_iter()
            .flatten()
            {
                assert!(x.is_finite(), "trial {i}: {r:?}");
            }
        }
    }
}

/// Straight joint-space moves between random configurations within the limits (through the
/// floor, the arm itself, the obstacle, whatever): executions and verdicts stay finite.
#[test]
fn random_joint_space_moves_execute_and_check_without_nan() {
    let s = scenario("sphere");
    let ck = checker(&s.robot, &s.obstacles);
    let (lo, hi) = (s.robot.lower_limits(), s.robot.upper_limits());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut collided = 0;
    for i in 0..120 {
        let mut q = || Joints::from_fn(|j, _| rng.random_range(lo[j]..hi[j]));
        let path = vec![q(), q(), q()];
        let mode = if i % 12 == 0 {
            Mode::Physics
        } else {
            Mode::Kinematic
        };
        let set = settings(&s, mode);
        let x = execute(&s.robot, &s.obstacles, &path, &set).unwrap();
        assert_finite_execution(&x);
        let v = check_execution(&ck, &x, &set);
        assert_sane_verdict(&v);
        collided += v.collision as usize;
    }
    assert!(collided > 10, "random moves do hit things ({collided})");
}

/// The flange's world position at `q`.
fn flange(robot: &RobotModel, q: &Joints) -> Vec3 {
    let mut kin = KinematicsData::new(robot);
    forward_kinematics(robot, &mut kin, q);
    let l = robot.links.iter().position(|l| l.name == "link6").unwrap();
    let c = &robot.links[l].collision[0];
    (kin.x_wl[l] * c.x_ls).translation.vector
}

fn ball(name: &str, center: Vec3, radius: f64) -> Obstacle {
    Obstacle {
        name: name.into(),
        shape: ObstacleShape::Ball { center, radius },
        envelope: vec![],
        cover: vec![],
        exact: false,
    }
}

#[test]
fn physics_and_kinematic_verdicts_agree_on_simple_cases() {
    let s = scenario("sphere");
    let robot = &s.robot;
    let (a, b) = (s.start.q, s.goal.q);
    // A ball on the straight move's path (at the flange halfway), one far away, none.
    let on_path = ball("on_path", flange(robot, &(0.5 * (a + b))), 0.03);
    let far = ball("far", Vec3::new(-0.6, 0.6, 0.3), 0.05);
    let cases: [(&str, Vec<Obstacle>, Vec<Joints>, bool); 4] = [
        (
            "straight, ball on the path",
            vec![on_path],
            vec![a, b],
            true,
        ),
        (
            "straight, ball far away",
            vec![far.clone()],
            vec![a, b],
            false,
        ),
        ("straight, nothing", vec![], vec![a, b], false),
        (
            "apf around the paper's ball",
            s.obstacles.clone(),
            plan_apf(&s, &s.obstacles, a, b),
            false,
        ),
    ];
    for (what, obstacles, path, colliding) in cases {
        let ck = checker(robot, &obstacles);
        let mut verdicts = Vec::new();
        for mode in [Mode::Physics, Mode::Kinematic] {
            let set = settings(&s, mode);
            let x = execute(robot, &obstacles, &path, &set).unwrap();
            let v = check_execution(&ck, &x, &set);
            assert_sane_verdict(&v);
            verdicts.push(v);
        }
        for (v, mode) in verdicts.iter().zip(["physics", "kinematic"]) {
            assert_eq!(
                v.collision, colliding,
                "{what} ({mode}): {:?}",
                v.first_contact
            );
        }
        if colliding {
            let (p, k) = (&verdicts[0], &verdicts[1]);
            let (cp, ck) = (
                p.first_contact.as_ref().unwrap(),
                k.first_contact.as_ref().unwrap(),
            );
            assert_eq!(cp.obstacle, "on_path");
            assert_eq!(ck.obstacle, "on_path");
            assert!(
                (cp.t - ck.t).abs() < 0.1,
                "first contacts {} s and {} s",
                cp.t,
                ck.t
            );
        } else if !obstacles.is_empty() {
            let (p, k) = (verdicts[0].min_clearance_m, verdicts[1].min_clearance_m);
            assert!((p - k).abs() < 5e-3, "{what}: clearances {p} and {k}");
        }
    }
}

/// The continuous check along a curved trajectory is sound between coarse samples: a move out
/// and back (A -> B -> A, stopping at B) sampled only at its two ends, which are the same
/// configuration, with a small ball where the arm is at B. A chord-only bound (`|dq| = 0`
/// between the samples) certifies the interval and misses the ball; the trajectory's chord
/// slack does not.
#[test]
fn a_thin_obstacle_hit_only_between_two_coarse_samples_is_found() {
    let s = scenario("sphere");
    let robot = &s.robot;
    let a = s.start.q;
    let b = a + Joints::from([0.35, -0.25, 0.3, 0.0, 0.0, 0.0]);
    let traj = Trajectory::new(&[a, b, a], &Limits::new(robot.velocity_limits())).unwrap();
    let t_end = traj.duration();
    let (mid, _, _) = traj.sample(0.5 * t_end);
    assert!((mid - b).amax() < 1e-9, "the trajectory stops at B halfway");
    let obstacles = vec![ball("thin", flange(robot, &b), 0.004)];
    let ck = checker(robot, &obstacles);
    // clear at the samples, in contact at B
    let mut scratch = ck.scratch();
    assert!(!ck.check_state(&a, &mut scratch).collision);
    assert!(ck.check_state(&a, &mut scratch).min_clearance_m > 0.1);
    assert!(ck.check_state(&b, &mut scratch).collision);
    let samples = [(0.0, a), (t_end, a)];
    // the unsound chord-only bound: straight motion between two equal samples
    let chord = ck.check_motion(&samples, &PiecewiseLinear::new(&samples));
    assert!(
        !chord.collision,
        "the chord never moves: it cannot see the ball"
    );
    // the trajectory itself, sampled only at its ends, and at several coarse periods
    let v = ck.check_motion(&samples, &TrajectoryMotion::new(&traj));
    assert!(v.collision, "missed the contact between the samples");
    let c = v.first_contact.as_ref().unwrap();
    assert_eq!(c.obstacle, "thin");
    assert!(c.t > 0.0 && c.t < t_end);
    // the reported time is when the flange first touches (within the checker's tolerance)
    let (qc, _, _) = traj.sample(c.t);
    let at = ck.check_state(&qc, &mut scratch).min_clearance_m;
    assert!(at < 1e-4, "t = {}: clearance {at}", c.t);
    let (qe, _, _) = traj.sample(c.t - 0.05);
    assert!(
        ck.check_state(&qe, &mut scratch).min_clearance_m > 1e-3,
        "not before"
    );
    for dt in [t_end / 3.0, 0.3, 0.05, 0.01] {
        let v = ck.check_trajectory(&traj, dt, t_end);
        assert!(v.collision, "dt = {dt}");
    }
    // and a ball a little below the flange at B (the tool points down) is clear whatever
    // the period, with nearly the dense check's clearance
    let off = flange(robot, &b) - Vec3::new(0.0, 0.0, 0.05);
    let ck = checker(robot, &[ball("off", off, 0.004)]);
    let dense: Vec<(f64, Joints)> = (0..=2000)
        .map(|i| {
            let t = t_end * i as f64 / 2000.0;
            (t, traj.sample(t).0)
        })
        .collect();
    let reference = ck.check(&dense);
    assert!(!reference.collision && reference.min_clearance_m < 0.05);
    for dt in [t_end, 0.3, 0.05, 0.01] {
        let v = ck.check_trajectory(&traj, dt, t_end);
        assert!(!v.collision, "dt = {dt}");
        // never below the true minimum (up to the dense grid's resolution); close to it when
        // the samples are dense enough
        assert!(
            v.min_clearance_m >= reference.min_clearance_m - 1e-4,
            "dt = {dt}"
        );
        if dt <= 0.05 {
            assert!(
                v.min_clearance_m - reference.min_clearance_m < 2e-3,
                "dt = {dt}"
            );
        }
    }
}

/// The certified obstacle clearance of a kinematic check (tightened from both ends of each
/// piece of the trajectory) is a lower bound of the true minimum, within the tolerance of
/// the reported minimum, whatever the period: a curved trajectory (blended corners) past
/// balls near the flange and the forearm, the true minimum taken from the exact clearance
/// of 20,001 states.
#[test]
fn the_certified_clearance_of_a_trajectory_lies_below_its_true_minimum() {
    let s = scenario("sphere");
    let robot = &s.robot;
    let a = s.start.q;
    let b = a + Joints::from([0.35, -0.25, 0.3, 0.0, 0.0, 0.0]);
    let c = a + Joints::from([0.7, 0.05, 0.1, 0.3, 0.2, 0.0]);
    let limits = Limits {
        max_deviation: 0.1,
        ..Limits::new(robot.velocity_limits())
    };
    let traj = Trajectory::new(&[a, b, c], &limits).unwrap();
    assert!(traj.num_pieces() > 2, "a blended corner");
    let t_end = traj.duration();
    let mut kin = KinematicsData::new(robot);
    let mut compared = 0;
    for (k, frac) in [0.3, 0.5, 0.7].into_iter().enumerate() {
        let q = traj.sample(frac * t_end).0;
        forward_kinematics(robot, &mut kin, &q);
        let elbow = kin.joint_origin[3];
        let centre = if k == 1 {
            elbow + Vec3::new(0.0, 0.0, 0.09)
        } else {
            flange(robot, &q) + Vec3::new(0.0, 0.0, -0.08)
        };
        let obstacles = [ball("ball", centre, 0.02)];
        let ck = checker(robot, &obstacles);
        let mut scratch = ck.scratch();
        let truth = (0..=20000)
            .map(|i| {
                let q = traj.sample(t_end * i as f64 / 20000.0).0;
                ck.check_state(&q, &mut scratch).min_clearance_m
            })
            .fold(f64::INFINITY, f64::min);
        assert!(truth > 1e-3 && truth < 0.05, "ball {k}: clearance {truth}");
        // the default tolerance, and a coarse one, where the pieces stay long and a bound
        // too high by a fraction of a piece's motion would show
        for tol in [1e-5, 3e-3] {
            let rm = Arc::new(RobotCollisionModel::new(robot.clone()));
            let opts = CheckOptions {
                tolerance: tol,
                ..CheckOptions::default()
            };
            let ck = ExactChecker::new(rm, &obstacles, opts).unwrap();
            for dt in [t_end, 0.3, 0.05, 0.01] {
                let v = ck.check_trajectory(&traj, dt, t_end);
                let (lo, hi) = (v.min_clearance_certified_m, v.min_clearance_m);
                assert!(!v.collision);
                assert!(lo <= truth + 1e-12, "ball {k}, dt {dt}: {lo} above {truth}");
                // (the grid's minimum lies a little above the true one: some 1e-7 m)
                assert!(hi >= truth - 1e-6 && hi - lo <= tol + 1e-12, "[{lo}, {hi}]");
                compared += 1;
            }
        }
    }
    assert_eq!(compared, 24);
}

/// Coarse kinematic checking finds the same contacts as checking every physics-rate sample,
/// on the conveyor trials, and reports nearly the same clearances.
#[test]
fn coarse_kinematic_checks_match_dense_ones_on_conveyor_trials() {
    let s = scenario("conveyor-sphere");
    let ik = IkSolver::new(&s.robot).unwrap();
    let rm = Arc::new(RobotCollisionModel::new(s.robot.clone()));
    let r = s.randomize.as_ref().unwrap();
    let mut compared = 0;
    for i in 0..40 {
        let trial = apf_arm::scenario::sample::sample_trial(&s, r, &ik, 3, i);
        let (Some(start), None) = (trial.start, &trial.invalid) else {
            continue;
        };
        // a straight move (often through the ball) and the planned one
        let planned = plan_apf(&s, &trial.obstacles, start, trial.goal);
        for path in [vec![start, trial.goal], planned] {
            let set = settings(&s, Mode::Kinematic);
            let x = execute(&s.robot, &trial.obstacles, &path, &set).unwrap();
            let ck =
                ExactChecker::new(rm.clone(), &trial.obstacles, CheckOptions::default()).unwrap();
            let coarse = check_execution(&ck, &x, &set);
            let dense_states: Vec<(f64, Joints)> = x.states.iter().map(|s| (s.t, s.q)).collect();
            let dense = ck.check(&dense_states);
            assert_eq!(coarse.collision, dense.collision, "trial {i}");
            assert!(coarse.states * 4 < dense.states);
            if !dense.collision {
                assert!(
                    (coarse.min_clearance_m - dense.min_clearance_m).abs() < 2e-3,
                    "trial {i}: {} vs {}",
                    coarse.min_clearance_m,
                    dense.min_clearance_m
                );
            }
            compared += 1;
        }
    }
    assert!(compared > 40);
}
