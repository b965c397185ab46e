//! Kinematics and inverse kinematics of the ROCR6 against independent references.

use apf_arm::math::{DOF, Jacobian3, Joints, Vec3, wrap_angle};
use apf_arm::robot::dh::{ROCR6_MDH, mdh_forward};
use apf_arm::robot::ik::{IkFailure, IkSolver, down_rotation};
use apf_arm::robot::kinematics::{
    forward_kinematics, forward_kinematics_upto, point_jacobian, tool_jacobian,
};
use apf_arm::robot::{KinematicsData, RobotModel};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_q(rng: &mut ChaCha8Rng, m: &RobotModel) -> Joints {
    Joints::from_fn(|i, _| rng.random_range(m.joints[i].lower..m.joints[i].upper))
}

#[test]
fn urdf_fk_equals_dh_fk_on_10000_configurations() {
    let m = RobotModel::rocr6().unwrap();
    let mut data = KinematicsData::new(&m);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        let q = random_q(&mut rng, &m);
        forward_kinematics(&m, &mut data, &q);
        let dh = mdh_forward(&ROCR6_MDH, &q);
        for (i, x_dh) in dh.iter().enumerate() {
            let x = &data.x_wl[m.joints[i].child_link];
            let dp = (x.translation.vector - x_dh.translation.vector).norm();
            let dr = (x.rotation.matrix() - x_dh.rotation.matrix()).norm();
            worst = worst.max(dp);
            assert!(
                dp < 1e-9 && dr < 1e-9,
                "frame {} at {q:?}: {dp} m, {dr}",
                i + 1
            );
        }
        // tool0 is the flange: frame 6.
        let t = data.tool_pose(&m);
        assert!((t.translation.vector - dh[5].translation.vector).norm() < 1e-9);
    }
    assert!(worst < 1e-9);
}

#[test]
fn point_and_tool_jacobians_equal_central_differences() {
    let m = RobotModel::rocr6().unwrap();
    let mut data = KinematicsData::new(&m);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let h = 1e-6;
    for _ in 0..200 {
        let q = random_q(&mut rng, &m);
        let link = rng.random_range(1..m.links.len());
        let p_l = Vec3::new(
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
        );
        forward_kinematics(&m, &mut data, &q);
        let p_w = data.x_wl[link] * nalgebra::Point3::from(p_l);
        let mut jac = Jacobian3::zeros();
        point_jacobian(&m, &data, link, &p_w.coords, &mut jac);
        let jt = tool_jacobian(&m, &data);
        for j in 0..DOF {
            let mut qp = q;
            let mut qm = q;
            qp[j] += h;
            qm[j] -= h;
            forward_kinematics(&m, &mut data, &qp);
            let pp = data.x_wl[link] * nalgebra::Point3::from(p_l);
            let tp = *data.tool_pose(&m);
            forward_kinematics(&m, &mut data, &qm);
            let pm = data.x_wl[link] * nalgebra::Point3::from(p_l);
            let tm = *data.tool_pose(&m);
            let fd = (pp - pm) / (2.0 * h);
            assert!(
                (fd - jac.column(j)).norm() < 1e-6,
                "point jacobian col {j}: {fd} vs {}",
                jac.column(j)
            );
            let fdt = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            assert!((fdt - jt.fixed_view::<3, 1>(0, j)).norm() < 1e-6);
            // angular: (R+ R-^T - I) / (2h) ~ skew(w)
            // R+ R-^T = exp([w] 2h): its skew part is sin(2h|w|) w/|w|, accurate near identity.
            let rel = (tp.rotation * tm.rotation.inverse()).into_inner();
            let dr = Vec3::new(
                rel[(2, 1)] - rel[(1, 2)],
                rel[(0, 2)] - rel[(2, 0)],
                rel[(1, 0)] - rel[(0, 1)],
            ) / (4.0 * h);
            assert!(
                (dr - jt.fixed_view::<3, 1>(3, j)).norm() < 1e-6,
                "angular col {j}: {dr} vs {}",
                jt.fixed_view::<3, 1>(3, j)
            );
        }
    }
}

#[test]
fn ik_round_trip_on_10000_configurations() {
    let m = RobotModel::rocr6().unwrap();
    let ik = IkSolver::new(&m).unwrap();
    let mut data = KinematicsData::new(&m);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut total = 0usize;
    for _ in 0..10_000 {
        let q = random_q(&mut rng, &m);
        forward_kinematics(&m, &mut data, &q);
        let target = *data.tool_pose(&m);
        let res = ik.solve(&target, Some(&q));
        assert!(
            !res.solutions.is_empty(),
            "no solution for {q:?}: {:?}",
            res.failure
        );
        total += res.solutions.len();
        let mut reproduces = false;
        for s in &res.solutions {
            assert!(m.within_limits(s, 0.0));
            forward_kinematics(&m, &mut data, s);
            let x = data.tool_pose(&m);
            let dp = (x.translation.vector - target.translation.vector).norm();
            // ||R1 - R2||_F = 2 sqrt(2) sin(angle / 2): accurate for small angles, unlike acos.
            let dr =
                (x.rotation.matrix() - target.rotation.matrix()).norm() / std::f64::consts::SQRT_2;
            assert!(
                dp < 1e-6 && dr < 1e-6,
                "a returned solution misses the pose: {dp} m, {dr} rad"
            );
            reproduces |= dp < 1e-9 && dr < 1e-9;
        }
        assert!(
            reproduces,
            "no solution reproduces the pose to 1e-9 for {q:?}"
        );
        let found = res
            .solutions
            .iter()
            .any(|s| (0..DOF).all(|i| wrap_angle(s[i] - q[i]).abs() < 1e-7));
        assert!(found, "original {q:?} not among {:?}", res.solutions);
        let picked = res.picked.unwrap();
        assert!(
            (0..DOF).all(|i| wrap_angle(picked[i] - q[i]).abs() < 1e-7),
            "nearest pick is not the original"
        );
    }
    // UR-like arms have up to 8 branches; the limits remove some.
    let mean = total as f64 / 10_000.0;
    assert!(mean > 4.0 && mean <= 8.0, "mean solutions per pose {mean}");
}

#[test]
fn ik_reports_unreachable_poses_with_a_reason() {
    let m = RobotModel::rocr6().unwrap();
    let ik = IkSolver::new(&m).unwrap();
    let far = nalgebra::IsometryMatrix3::from_parts(
        nalgebra::Translation3::new(2.0, 0.0, 0.3),
        down_rotation(0.0),
    );
    let r = ik.solve(&far, None);
    assert!(r.solutions.is_empty() && r.picked.is_none());
    assert!(
        matches!(r.failure, Some(IkFailure::OutOfReach { .. })),
        "{:?}",
        r.failure
    );
    assert!(r.failure.unwrap().to_string().contains("out of reach"));
    let on_axis = nalgebra::IsometryMatrix3::from_parts(
        nalgebra::Translation3::new(0.0, 0.0, 0.3),
        down_rotation(0.0),
    );
    let r = ik.solve(&on_axis, None);
    assert!(
        matches!(r.failure, Some(IkFailure::WristNearBaseAxis { .. })),
        "{:?}",
        r.failure
    );
}

/// The paper's four configurations (Tables 2 and 5), entries 1-5 negated (NOTES.md), against
/// the paper's Cartesian positions: printed for the record (they are ~90 mm apart, as NOTES.md
/// measured) and checked to be pointing the tool roughly down.
#[test]
fn paper_configurations_point_the_tool_down() {
    let m = RobotModel::rocr6().unwrap();
    let mut data = KinematicsData::new(&m);
    let cases = [
        (
            "sphere start",
            [0.0130, 1.0585, 0.6853, 0.1730, 1.5780, 1.5578],
            [590.0, -131.0, 112.0],
        ),
        (
            "sphere goal",
            [1.1953, 1.0796, 0.6122, 0.1210, 1.5780, 0.3755],
            [104.0, -600.0, 120.0],
        ),
        (
            "beam start",
            [0.0130, 1.0716, 0.7080, 0.2088, 1.5780, 1.5578],
            [590.0, -131.0, 110.0],
        ),
        (
            "beam goal",
            [1.1953, 1.0659, 0.4804, 0.0245, 1.5780, 0.3755],
            [104.0, -600.0, 160.0],
        ),
    ];
    for (name, q, p_mm) in cases {
        let mut q = Joints::from(q);
        for i in 0..5 {
            q[i] = -q[i];
        }
        forward_kinematics(&m, &mut data, &q);
        let x = data.tool_pose(&m);
        let p = x.translation.vector * 1e3;
        let z = x.rotation * Vec3::z();
        let gap = (p - Vec3::from(p_mm)).norm();
        let tilt = z.dot(&-Vec3::z()).clamp(-1.0, 1.0).acos().to_degrees();
        println!(
            "{name}: fk {:.1} {:.1} {:.1} mm vs paper {:?} mm: gap {gap:.1} mm, tool tilt {tilt:.1} deg",
            p.x, p.y, p.z, p_mm
        );
        assert!(gap > 50.0 && gap < 120.0, "{name}: gap {gap}");
        assert!(tilt < 30.0, "{name}: tilt {tilt}");
    }
}

/// The numerical solver's solutions reproduce the pose, lie within the limits, include the
/// closed form's nearest one when started from it, and are among the closed form's branches.
#[test]
fn numerical_ik_round_trips_and_agrees_with_the_closed_form() {
    let m = RobotModel::rocr6().unwrap();
    let closed = IkSolver::new(&m).unwrap();
    assert!(!closed.is_numerical());
    let num = IkSolver::numerical(&m);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut kin = KinematicsData::new(&m);
    let mut found_q = 0;
    for _ in 0..60 {
        let q = random_q(&mut rng, &m);
        forward_kinematics(&m, &mut kin, &q);
        let x = *kin.tool_pose(&m);
        // started near the configuration, it finds that one as a rule (near a straight
        // elbow the run may land on the other branch)
        let mut near = q;
        near[0] += 0.05;
        let r = num.solve(&x, Some(&near));
        let picked = r.picked.expect("a solution");
        found_q += usize::from((0..DOF).all(|i| wrap_angle(picked[i] - q[i]).abs() < 1e-6));
        let branches = closed.solve(&x, Some(&near)).solutions;
        for s in &r.solutions {
            forward_kinematics(&m, &mut kin, s);
            let y = *kin.tool_pose(&m);
            assert!((y.translation.vector - x.translation.vector).norm() < 1e-8);
            assert!((y.rotation * x.rotation.inverse()).angle() < 1e-8);
            assert!(num.within_limits(s));
            assert!(
                branches
                    .iter()
                    .any(|b| (0..DOF).all(|i| wrap_angle(b[i] - s[i]).abs() < 1e-5)),
                "a numerical solution that is no closed-form branch: {s:?}"
            );
        }
    }
    assert!(
        found_q >= 54,
        "{found_q} of 60 found the configuration itself"
    );
    // an unreachable pose is a failure with its reason
    let far = apf_arm::math::Iso3::from_parts(
        nalgebra::Translation3::new(3.0, 0.0, 0.5),
        down_rotation(0.0),
    );
    match num.solve(&far, None).failure {
        Some(IkFailure::NoConvergence {
            starts,
            position_error,
        }) => {
            assert_eq!(starts, 1 + apf_arm::robot::ik::NUMERICAL_RESTARTS);
            assert!(position_error > 1.0);
        }
        f => panic!("{f:?}"),
    }
}

/// An arm without the closed form (the ROCR6 with its last wrist joint tilted) gets the
/// numerical solver, whose solutions reproduce the poses.
#[test]
fn an_arm_without_the_closed_form_gets_the_numerical_ik() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/rocr6.urdf");
    let text = std::fs::read_to_string(&path).unwrap();
    let tilted = text.replacen(
        "<origin xyz=\"0 0.2071 0\" rpy=\"-1.5707963267948966 0 0\"/>",
        "<origin xyz=\"0 0.2071 0\" rpy=\"-1.2 0 0\"/>",
        1,
    );
    assert_ne!(tilted, text, "the joint5 origin was found");
    let m = apf_arm::robot::urdf::from_str(&tilted, &path).unwrap();
    let ik = IkSolver::new(&m).unwrap();
    assert!(ik.is_numerical());
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut kin = KinematicsData::new(&m);
    let mut found = 0;
    for _ in 0..30 {
        let q = random_q(&mut rng, &m);
        forward_kinematics(&m, &mut kin, &q);
        let x = *kin.tool_pose(&m);
        let r = ik.solve(&x, Some(&q));
        let s = r.picked.expect("the pose of a configuration is reachable");
        forward_kinematics(&m, &mut kin, &s);
        assert!((kin.tool_pose(&m).translation.vector - x.translation.vector).norm() < 1e-8);
        found += r.solutions.len();
    }
    assert!(found >= 30);
}

/// Forward kinematics up to a link gives that link's frame and every earlier one exactly as
/// the whole chain does (the exact check's pair queries rely on it), and leaves the later
/// frames alone.
#[test]
fn forward_kinematics_up_to_a_link_equals_the_whole_chain_there() {
    let m = RobotModel::rocr6().unwrap();
    let (mut full, mut part) = (KinematicsData::new(&m), KinematicsData::new(&m));
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..2_000 {
        let q = random_q(&mut rng, &m);
        forward_kinematics(&m, &mut full, &q);
        for last in 0..m.links.len() {
            let mut stale = KinematicsData::new(&m);
            let marker = stale.x_wl[m.links.len() - 1];
            forward_kinematics_upto(&m, &mut part, &q, last);
            forward_kinematics_upto(&m, &mut stale, &q, last);
            for i in 0..=last {
                assert_eq!(part.x_wl[i], full.x_wl[i], "link {i} up to {last} at {q:?}");
            }
            for j in 0..m.links[last].num_ancestor_joints {
                assert_eq!(part.joint_axis[j], full.joint_axis[j]);
                assert_eq!(part.joint_origin[j], full.joint_origin[j]);
            }
            if last + 1 < m.links.len() {
                assert_eq!(
                    stale.x_wl[m.links.len() - 1],
                    marker,
                    "a later frame was written"
                );
            }
        }
    }
}
