//! The exact checker against analytic cases, thin obstacles, tunnelling and closed meshes.

use apf_arm::math::{Iso3, Joints, Vec3};
use apf_arm::mesh::TriMeshData;
use apf_arm::planner::field::{FieldScratch, clearance};
use apf_arm::planning_model::PlanningModel;
use apf_arm::robot::kinematics::forward_kinematics;
use apf_arm::robot::{KinematicsData, RobotModel};
use apf_arm::scenario::Scenario;
use apf_arm::scene::{Obstacle, ObstacleShape};
use apf_arm::sim::check::{CheckOptions, ExactChecker, RobotCollisionModel};
use std::path::Path;
use std::sync::Arc;

/// The sphere scenario's start: tool0 at (0.590, -0.131, 0.112), pointing down.
fn start() -> (Arc<RobotModel>, Joints) {
    let s = Scenario::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/sphere.toml"
    )))
    .unwrap();
    (s.robot.clone(), s.start.q)
}

fn checker(robot: &Arc<RobotModel>, obstacles: &[Obstacle]) -> ExactChecker {
    let rm = Arc::new(RobotCollisionModel::new(robot.clone()));
    ExactChecker::new(
        rm,
        obstacles,
        CheckOptions {
            floor: false,
            self_collision: false,
            ..Default::default()
        },
    )
    .unwrap()
}

fn ball(name: &str, c: Vec3, r: f64) -> Obstacle {
    Obstacle {
        name: name.into(),
        shape: ObstacleShape::Ball {
            center: c,
            radius: r,
        },
        envelope: vec![],
        cover: vec![],
        exact: false,
    }
}

fn cuboid(name: &str, c: Vec3, half: Vec3) -> Obstacle {
    Obstacle {
        name: name.into(),
        shape: ObstacleShape::Cuboid {
            pose: Iso3::from_parts(c.into(), Default::default()),
            half_extents: half,
        },
        envelope: vec![],
        cover: vec![],
        exact: false,
    }
}

#[test]
fn distances_match_analytic_ball_and_cuboid_cases() {
    let (robot, q) = start();
    // The flange disk (r 35 mm) spans z in [0.112, 0.132] around x = 0.590, y = -0.131.
    let b = ball("ball", Vec3::new(0.590, -0.131, 0.112 - 0.05), 0.02);
    let v = checker(&robot, &[b]).check(&[(0.0, q)]);
    assert!(!v.collision);
    assert!(
        (v.min_clearance_m - 0.03).abs() < 1e-9,
        "{}",
        v.min_clearance_m
    );
    let at = v.min_clearance_at.unwrap();
    assert!(
        at.link == "link6/flange" || at.link == "link5/wrist3_link",
        "{}",
        at.link
    );
    assert_eq!(at.obstacle, "ball");
    // A wide slab whose top face is 40 mm below the flange.
    let c = cuboid(
        "slab",
        Vec3::new(0.590, -0.131, 0.112 - 0.04 - 0.01),
        Vec3::new(0.1, 0.1, 0.01),
    );
    let v = checker(&robot, &[c]).check(&[(0.0, q)]);
    assert!(
        (v.min_clearance_m - 0.04).abs() < 1e-7,
        "{}",
        v.min_clearance_m
    );
    // Sideways: a ball level with the flange, 10 mm beyond its rim.
    let b = ball(
        "side",
        Vec3::new(0.590 + 0.035 + 0.01 + 0.005, -0.131, 0.122),
        0.005,
    );
    let v = checker(&robot, &[b]).check(&[(0.0, q)]);
    assert!(
        (v.min_clearance_m - 0.01).abs() < 1e-7,
        "{}",
        v.min_clearance_m
    );
    // Overlap: a collision with the right depth.
    let b = ball("hit", Vec3::new(0.590, -0.131, 0.112 - 0.015), 0.02);
    let v = checker(&robot, &[b]).check(&[(0.5, q)]);
    assert!(v.collision);
    let c = v.first_contact.unwrap();
    // The flange disk and the wrist-3 tube both end at the flange face.
    assert_eq!((c.t, c.obstacle.as_str()), (0.5, "hit"));
    assert!(
        c.link == "link6/flange" || c.link == "link5/wrist3_link",
        "{}",
        c.link
    );
    assert!((c.depth_m - 0.005).abs() < 1e-6, "{}", c.depth_m);
}

fn cylinder(name: &str, c: Vec3, radius: f64, length: f64) -> Obstacle {
    Obstacle {
        name: name.into(),
        shape: ObstacleShape::Cylinder {
            pose: Iso3::from_parts(c.into(), Default::default()),
            radius,
            length,
        },
        envelope: vec![],
        cover: vec![],
        exact: false,
    }
}

#[test]
fn distances_match_analytic_cylinder_cases() {
    let (robot, q) = start();
    // A vertical post level with the flange (r 35 mm, z in [0.112, 0.132] around x = 0.590,
    // y = -0.131), 10 mm beyond its rim: the sides face each other.
    let post = cylinder(
        "post",
        Vec3::new(0.590 + 0.035 + 0.01 + 0.005, -0.131, 0.122),
        0.005,
        0.05,
    );
    let v = checker(&robot, &[post]).check(&[(0.0, q)]);
    assert!(!v.collision);
    assert!(
        (v.min_clearance_m - 0.01).abs() < 1e-7,
        "{}",
        v.min_clearance_m
    );
    assert_eq!(v.min_clearance_at.unwrap().obstacle, "post");
    // Moved 15 mm in, it cuts 5 mm into the flange's rim.
    let post = cylinder(
        "post",
        Vec3::new(0.590 + 0.035 - 0.005 + 0.005, -0.131, 0.122),
        0.005,
        0.05,
    );
    let v = checker(&robot, &[post]).check(&[(0.5, q)]);
    assert!(v.collision);
    let c = v.first_contact.unwrap();
    assert_eq!((c.t, c.obstacle.as_str()), (0.5, "post"));
    assert!(c.depth_m > 0.004 && c.depth_m < 0.0051, "{}", c.depth_m);
}

/// A thin vertical rod through the forearm between its planning points: the paper model (the
/// points with their thickness against the rod's envelope spheres) says clear; the true forearm
/// cylinder passes through the rod, and the spheres model, which covers the forearm, sees it.
#[test]
fn a_thin_obstacle_between_planning_points_is_caught() {
    let (robot, q) = start();
    let mut kin = KinematicsData::new(&robot);
    forward_kinematics(&robot, &mut kin, &q);
    let link3 = robot.link_index("link3").unwrap();
    // 35 % along the forearm axis from the elbow.
    let p = (kin.x_wl[link3] * nalgebra::Point3::new(-0.253 * 0.35, 0.0, 0.0)).coords;
    let text = format!(
        "name = \"rod\"\nunits = \"m\"\n[start]\njoints = {q:?}\n[goal]\njoints = {g:?}\n[[obstacles]]\nname = \"rod\"\nshape = \"cuboid\"\ncenter = [{}, {}, {}]\nsize = [0.008, 0.008, 0.2]\n",
        p.x,
        p.y,
        p.z,
        q = q.as_slice(),
        g = (q + Joints::repeat(0.1)).as_slice(),
    );
    let s = Scenario::from_str(&text, Path::new("rod.toml")).unwrap();
    let spheres = PlanningModel::from_scenario(&s);
    let mut scratch = FieldScratch::new(&spheres);
    let c = clearance(&spheres, &q, &mut scratch);
    assert!(c < 0.0, "the spheres model must see the rod, got {c}");
    let text = format!("{text}[arm]\nmodel = \"paper\"\n");
    let s = Scenario::from_str(&text, Path::new("rod.toml")).unwrap();
    let model = PlanningModel::from_scenario(&s);
    let mut scratch = FieldScratch::new(&model);
    let c = clearance(&model, &q, &mut scratch);
    assert!(c > 0.0, "the paper model must say clear, got {c}");
    let v = checker(&robot, &s.obstacles).check(&[(0.0, q)]);
    assert!(v.collision, "the forearm passes through the rod");
    assert!(v.first_contact.unwrap().link.starts_with("link3/"));
    // A point added on the forearm where the rod is: now the sphere model sees it too.
    let text = format!(
        "{text}extra_points = [{{ link = \"link3\", position = [{}, 0, 0] }}]\n",
        -0.253 * 0.35
    );
    let s = Scenario::from_str(&text, Path::new("rod.toml")).unwrap();
    let more = PlanningModel::from_scenario(&s);
    assert_eq!(more.points.len(), model.points.len() + 1);
    let mut scratch = FieldScratch::new(&more);
    let c = clearance(&more, &q, &mut scratch);
    assert!(
        c < 0.0,
        "with the forearm point the sphere model must see the rod, got {c}"
    );
}

/// The tool swings through a 2 mm plate between two samples 0.4 rad of joint 1 apart; at
/// both samples it is well clear. Only the continuous check can see the contact.
#[test]
fn tunnelling_through_a_thin_plate_between_samples_is_caught() {
    let (robot, q) = start();
    let (plate, q_b) = plate_across_the_swing(&robot, &q, 0.001);
    let ck = checker(&robot, std::slice::from_ref(&plate));
    let ends_a = ck.check(&[(0.0, q)]);
    let ends_b = ck.check(&[(1.0, q_b)]);
    assert!(
        !ends_a.collision && !ends_b.collision,
        "both samples are clear"
    );
    assert!(ends_a.min_clearance_m > 0.02 && ends_b.min_clearance_m > 0.02);
    let v = ck.check(&[(0.0, q), (1.0, q_b)]);
    assert!(v.collision, "the swing crosses the plate");
    let c = v.first_contact.unwrap();
    assert!(c.t > 0.0 && c.t < 1.0, "{c:?}");
    assert!(v.subdivisions > 0);
}

/// A link entirely inside a closed mesh is a collision, although parry's hollow mesh reports
/// a positive distance to its surface.
#[test]
fn a_link_inside_a_closed_mesh_is_a_collision() {
    let (robot, q) = start();
    let obj = "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n\
               f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";
    let path = std::env::temp_dir().join(format!("apf-arm-cube-{}.obj", std::process::id()));
    std::fs::write(&path, obj).unwrap();
    let cube = TriMeshData::load(&path).unwrap();
    std::fs::remove_file(&path).ok();
    assert!(cube.is_closed());
    // A 90 mm cube around the flange disk (r 35 mm, 20 mm thick) at (0.590, -0.131, 0.122).
    let pose = Iso3::from_parts(Vec3::new(0.590, -0.131, 0.122).into(), Default::default());
    let world = cube.transformed(&Vec3::repeat(0.045), &pose);
    let o = Obstacle {
        name: "box-mesh".into(),
        shape: ObstacleShape::mesh(Arc::new(world), "cube.obj".into(), pose).unwrap(),
        envelope: vec![],
        cover: vec![],
        exact: false,
    };
    let v = checker(&robot, &[o]).check(&[(0.0, q)]);
    assert!(v.collision);
    let flange = v
        .contacts
        .iter()
        .find(|c| c.link == "link6/flange")
        .expect("the flange, inside the mesh, is in collision");
    assert!(flange.depth_m >= 0.0);
}

/// A plate through the tool's position halfway along a swing of joint 1 by -0.4 rad from
/// the sphere scenario's start, its thin axis along the swing; `half_thickness` m.
fn plate_across_the_swing(
    robot: &Arc<RobotModel>,
    q: &Joints,
    half_thickness: f64,
) -> (Obstacle, Joints) {
    let mut q_b = *q;
    q_b[0] -= 0.4;
    let mut kin = KinematicsData::new(robot);
    let mut mid = *q;
    mid[0] -= 0.2;
    forward_kinematics(robot, &mut kin, &mid);
    let p = kin.tool_pose(robot).translation.vector;
    let radial = Vec3::new(p.x, p.y, 0.0).normalize();
    let tangential = Vec3::z().cross(&radial);
    let pose = Iso3::from_parts(
        p.into(),
        nalgebra::Rotation3::rotation_between(&Vec3::x(), &tangential).unwrap(),
    );
    let plate = Obstacle {
        name: "plate".into(),
        shape: ObstacleShape::Cuboid {
            pose,
            half_extents: Vec3::new(half_thickness, 0.03, 0.03),
        },
        envelope: vec![],
        cover: vec![],
        exact: false,
    };
    (plate, q_b)
}

/// States along the straight joint-space path from `a` to `b` over [t0, t1], `n` intervals.
fn along(a: &Joints, b: &Joints, t0: f64, t1: f64, n: usize) -> Vec<(f64, Joints)> {
    (0..=n)
        .map(|i| {
            let s = i as f64 / n as f64;
            (t0 + s * (t1 - t0), a + (b - a) * s)
        })
        .collect()
}

#[test]
fn a_motion_that_touches_twice_reports_two_contact_intervals_per_pair() {
    let (robot, q) = start();
    let (plate, q_b) = plate_across_the_swing(&robot, &q, 0.01);
    let ck = checker(&robot, std::slice::from_ref(&plate));
    // through the plate and back: coarse (3 states, contacts found by bisection only) and
    // dense (400 states, many of them inside the plate)
    let coarse = [(0.0, q), (1.0, q_b), (2.0, q)];
    let mut dense = along(&q, &q_b, 0.0, 1.0, 200);
    dense.extend(along(&q_b, &q, 1.0, 2.0, 200).into_iter().skip(1));
    for (what, states) in [("coarse", &coarse[..]), ("dense", &dense[..])] {
        let v = ck.check(states);
        assert!(v.collision, "{what}");
        let mut pairs: std::collections::BTreeMap<(String, String), Vec<_>> = Default::default();
        for c in &v.contacts {
            pairs
                .entry((c.link.clone(), c.obstacle.clone()))
                .or_default()
                .push(c);
        }
        assert!(!pairs.is_empty());
        for (pair, cs) in &pairs {
            assert_eq!(
                cs.len(),
                2,
                "{what}: {pair:?} touches once each way: {cs:?}"
            );
            let (a, b) = (cs[0], cs[1]);
            assert!(a.t < 1.0 && b.t > 1.0, "{what}: {pair:?}: {a:?} {b:?}");
            assert!(
                a.t <= a.t_end && a.t_end < b.t && b.t <= b.t_end,
                "{what}: {a:?} {b:?}"
            );
            for c in [a, b] {
                assert!(c.max_depth_m >= c.depth_m, "{what}: {c:?}");
                assert!(
                    c.max_depth_t >= c.t && c.max_depth_t <= c.t_end,
                    "{what}: {c:?}"
                );
            }
        }
        // the dense states see the tool inside the 20 mm plate: intervals with duration and
        // depth
        if what == "dense" {
            assert!(v.contact_time_s() > 0.0);
            let p = v.max_penetration().unwrap();
            assert!(p.depth_m > 0.001, "{p:?}");
        }
        assert_eq!(v.uncertified_pieces, 0, "{what}");
    }
}

#[test]
fn a_piece_the_check_cannot_split_further_is_counted_not_passed() {
    let (robot, q) = start();
    let (plate, q_b) = plate_across_the_swing(&robot, &q, 0.001);
    let ck = checker(&robot, std::slice::from_ref(&plate));
    // A jump: two states at one time, the plate between them. No bisection shrinks the
    // piece's motion bound; before, the check passed it as clear after 40 levels.
    let v = ck.check(&[(0.0, q), (1.0, q), (1.0, q_b), (2.0, q_b)]);
    assert!(!v.collision);
    assert!(v.uncertified_pieces >= 1, "{v:?}");
    assert_eq!(v.first_uncertified, Some([1.0, 1.0]));
    // the same states without the plate are certified
    let free = checker(&robot, &[]).check(&[(0.0, q), (1.0, q), (1.0, q_b), (2.0, q_b)]);
    assert_eq!(free.uncertified_pieces, 0);
    // and the same swing as a motion is certified and caught
    let swing = ck.check(&[(0.0, q), (1.0, q_b)]);
    assert!(swing.collision);
    assert_eq!(swing.uncertified_pieces, 0);
}

#[test]
fn the_certified_clearance_bounds_the_minimum_over_the_motion_within_the_tolerance() {
    let (robot, q) = start();
    // a ball beside the swing's middle: the tool passes it about 20 mm clear
    let mut q_b = q;
    q_b[0] -= 0.4;
    let mut kin = KinematicsData::new(&robot);
    let mut mid = q;
    mid[0] -= 0.2;
    forward_kinematics(&robot, &mut kin, &mid);
    let p = kin.tool_pose(&robot).translation.vector;
    let radial = Vec3::new(p.x, p.y, 0.0).normalize();
    let b = ball("ball", p + radial * 0.09, 0.04);
    let ck = checker(&robot, std::slice::from_ref(&b));
    let tol = 1e-5;
    let coarse = ck.check(&[(0.0, q), (1.0, q_b)]);
    let dense = ck.check(&along(&q, &q_b, 0.0, 1.0, 4000));
    assert!(!coarse.collision && !dense.collision);
    for (what, v) in [("coarse", &coarse), ("dense", &dense)] {
        let (lo, hi) = (v.min_clearance_certified_m, v.min_clearance_m);
        assert!(lo.is_finite() && lo > 0.0, "{what}: {lo}");
        assert!(lo <= hi && hi - lo <= tol + 1e-12, "{what}: [{lo}, {hi}]");
    }
    // the true minimum lies above both lower bounds and below both sampled minima
    assert!(coarse.min_clearance_certified_m <= dense.min_clearance_m);
    assert!(dense.min_clearance_certified_m <= coarse.min_clearance_m);
    // the two states alone are far from the minimum: the coarse check found it by splitting
    let ends = ck
        .check(&[(0.0, q)])
        .min_clearance_m
        .min(ck.check(&[(1.0, q_b)]).min_clearance_m);
    assert!(
        ends > coarse.min_clearance_m + 0.01,
        "{ends} vs {}",
        coarse.min_clearance_m
    );
    // without obstacles there is nothing to bound; after a contact the bound is 0
    assert!(
        checker(&robot, &[])
            .check(&[(0.0, q), (1.0, q_b)])
            .min_clearance_certified_m
            .is_infinite()
    );
    let (plate, _) = plate_across_the_swing(&robot, &q, 0.01);
    let hit = checker(&robot, std::slice::from_ref(&plate)).check(&[(0.0, q), (1.0, q_b)]);
    assert!(hit.collision);
    assert_eq!(hit.min_clearance_certified_m, 0.0);
}
