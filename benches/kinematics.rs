//! FK of all frames, the point Jacobian, and IK (all solutions) of the ROCR6; and the latency
//! floor of a plan's iteration: forward kinematics and its six `sin_cos` when each call's
//! configuration depends on the last call's result, as a plan's iterations do (the time of
//! one call in such a chain, not its throughput).

use apf_arm::math::{Jacobian3, Joints, Vec3};
use apf_arm::robot::ik::IkSolver;
use apf_arm::robot::kinematics::{forward_kinematics, point_jacobian};
use apf_arm::robot::{KinematicsData, RobotModel};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let m = RobotModel::rocr6().unwrap();
    let mut data = KinematicsData::new(&m);
    let q = Joints::from([-0.6, -0.65, -1.41, 0.5, -1.57, 0.97]);
    c.bench_function("fk_all_frames", |b| {
        b.iter(|| forward_kinematics(&m, &mut data, black_box(&q)))
    });
    forward_kinematics(&m, &mut data, &q);
    let link = m.joints[5].child_link;
    let p = data.x_wl[link].translation.vector + Vec3::new(0.01, 0.02, 0.03);
    let mut jac = Jacobian3::zeros();
    c.bench_function("point_jacobian", |b| {
        b.iter(|| point_jacobian(&m, &data, link, black_box(&p), &mut jac))
    });
    // each configuration from the last call's tool position: 1e-300 times it adds nothing to
    // q (far below its last bit), but the next call has to wait for this one's result
    let tool = m.tool_link;
    let mut qd = q;
    c.bench_function("fk_all_frames_dependent", |b| {
        b.iter(|| {
            forward_kinematics(&m, &mut data, &qd);
            let x = data.x_wl[tool].translation.vector.x;
            for j in 0..6 {
                qd[j] += 1e-300 * x;
            }
        })
    });
    let mut qs = q;
    c.bench_function("sin_cos6_dependent", |b| {
        b.iter(|| {
            let sc: [(f64, f64); 6] = std::array::from_fn(|j| qs[j].sin_cos());
            for j in 0..6 {
                qs[j] += 1e-300 * (sc[j].0 + sc[j].1);
            }
        })
    });
    black_box((qd, qs));
    let ik = IkSolver::new(&m).unwrap();
    let target = *data.tool_pose(&m);
    c.bench_function("ik_all_solutions", |b| {
        b.iter(|| ik.branches(black_box(&target), None))
    });
    c.bench_function("ik_solve_filter_pick", |b| {
        b.iter(|| ik.solve(black_box(&target), Some(&q)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
