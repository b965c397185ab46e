//! The spheres planning model sees the world that judges the plans: its arm spheres contain
//! every link shape and its envelopes every obstacle (within their tolerances), the floor
//! repels, a start in collision in the true geometry is refused naming the contact, and named
//! configurations plan in the model they name.

use apf_arm::covering::Solid;
use apf_arm::math::{Joints, Vec3};
use apf_arm::planner::field::{FieldScratch, clearance, evaluate};
use apf_arm::planning_model::{ModelKind, PlanningModel};
use apf_arm::robot::model::ShapeKind;
use apf_arm::scenario::Scenario;
use apf_arm::scene::{ObstacleShape, cover_excess, link_shape_excess, link_solid};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

mod common;

fn scenario(name: &str) -> Scenario {
    Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml")))
        .unwrap()
}

/// Points on the surface of a solid in its own frame (and a few inside).
fn surface_points(solid: &Solid, rng: &mut ChaCha8Rng, n: usize) -> Vec<Vec3> {
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let p = match *solid {
            Solid::Ball { radius } => {
                let d = Vec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                if d.norm() < 1e-6 {
                    continue;
                }
                d.normalize() * radius
            }
            Solid::Box { half_extents: h } => {
                let mut p = Vec3::new(
                    rng.random_range(-h.x..=h.x),
                    rng.random_range(-h.y..=h.y),
                    rng.random_range(-h.z..=h.z),
                );
                let axis = rng.random_range(0..3usize);
                p[axis] = if rng.random_bool(0.5) {
                    h[axis]
                } else {
                    -h[axis]
                };
                p
            }
            Solid::Cylinder {
                radius,
                half_length,
            }
            | Solid::Capsule {
                radius,
                half_length,
            } => {
                let a = rng.random_range(0.0..std::f64::consts::TAU);
                let z = rng.random_range(-half_length..=half_length);
                if rng.random_bool(0.7) {
                    Vec3::new(radius * a.cos(), radius * a.sin(), z)
                } else {
                    let r = radius * rng.random_range(0.0f64..=1.0).sqrt();
                    let end = if rng.random_bool(0.5) {
                        half_length
                    } else {
                        -half_length
                    };
                    Vec3::new(r * a.cos(), r * a.sin(), end)
                }
            }
        };
        out.push(p);
    }
    out
}

#[test]
fn the_arm_spheres_contain_every_link_shape_within_the_tolerance() {
    let s = scenario("conveyor-beam");
    let model = PlanningModel::of_kind(&s, &s.obstacles, ModelKind::Spheres);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for (si, shape) in s.collision.shapes.iter().enumerate() {
        if s.robot.links[shape.link].num_ancestor_joints == 0 {
            continue;
        }
        let (kind, x_ls) = &shape.kind;
        let own: Vec<_> = model
            .points
            .iter()
            .filter(|p| p.shape == Some(si))
            .collect();
        assert!(!own.is_empty(), "{}: no spheres", shape.name);
        for p in surface_points(&link_solid(kind).expect("a primitive"), &mut rng, 2000) {
            let p_l = x_ls.transform_point(&p.into()).coords;
            assert!(
                own.iter().any(|a| (p_l - a.p_l).norm() <= a.radius + 1e-9),
                "{}: {p_l:?} (link frame) outside its spheres",
                shape.name
            );
        }
        let local: Vec<_> = own
            .iter()
            .map(|a| apf_arm::envelope::Sphere {
                center: x_ls.inverse_transform_point(&a.p_l.into()).coords,
                radius: a.radius,
            })
            .collect();
        let excess = link_shape_excess(kind, &local);
        assert!(
            excess <= s.arm.tolerance + 1e-9,
            "{}: sticks out {excess} m",
            shape.name
        );
    }
}

#[test]
fn random_primitives_are_covered_within_the_tolerance() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for case in 0..60 {
        let t = rng.random_range(0.003..0.03);
        let kind = match case % 4 {
            0 => ShapeKind::Cylinder {
                radius: rng.random_range(0.005..0.15),
                length: rng.random_range(0.0..0.5),
            },
            1 => ShapeKind::Box {
                half_extents: Vec3::new(
                    rng.random_range(0.0..0.3),
                    rng.random_range(0.0..0.3),
                    rng.random_range(0.0..0.05),
                ),
            },
            2 => ShapeKind::Capsule {
                radius: rng.random_range(0.005..0.1),
                length: rng.random_range(0.0..0.4),
            },
            _ => ShapeKind::Sphere {
                radius: rng.random_range(0.001..0.2),
            },
        };
        let spheres = apf_arm::scene::cover_link_shape(&kind, t);
        for p in surface_points(&link_solid(&kind).expect("a primitive"), &mut rng, 500) {
            assert!(
                spheres
                    .iter()
                    .any(|s| (p - s.center).norm() <= s.radius + 1e-9),
                "case {case} {kind:?} t {t}: {p:?} uncovered"
            );
        }
        let excess = link_shape_excess(&kind, &spheres);
        assert!(
            excess <= t + 1e-9,
            "case {case} {kind:?}: excess {excess} > {t}"
        );
    }
}

#[test]
fn every_shipped_obstacle_is_covered_within_its_tolerance() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for name in [
        "conveyor-beam",
        "conveyor-post",
        "conveyor-sphere",
        "conveyor-mesh",
    ] {
        let s = scenario(name);
        for o in &s.obstacles {
            assert!(!o.cover.is_empty(), "{name}/{}", o.name);
            let points: Vec<Vec3> = match &o.shape {
                ObstacleShape::Mesh { mesh, .. } => {
                    apf_arm::covering::mesh::surface_samples(&mesh.vertices, &mesh.triangles, 0.002)
                }
                ObstacleShape::Ball { center, radius } => {
                    surface_points(&Solid::Ball { radius: *radius }, &mut rng, 500)
                        .into_iter()
                        .map(|p| p + center)
                        .collect()
                }
                ObstacleShape::Cuboid { pose, half_extents } => surface_points(
                    &Solid::Box {
                        half_extents: *half_extents,
                    },
                    &mut rng,
                    2000,
                )
                .into_iter()
                .map(|p| pose.transform_point(&p.into()).coords)
                .collect(),
                ObstacleShape::Cylinder {
                    pose,
                    radius,
                    length,
                } => surface_points(
                    &Solid::Cylinder {
                        radius: *radius,
                        half_length: 0.5 * length,
                    },
                    &mut rng,
                    2000,
                )
                .into_iter()
                .map(|p| pose.transform_point(&p.into()).coords)
                .collect(),
            };
            for p in points {
                assert!(
                    o.cover
                        .iter()
                        .any(|c| (p - c.center).norm() <= c.radius + 1e-9),
                    "{name}/{}: {p:?} outside its covering",
                    o.name
                );
            }
            let excess = cover_excess(&o.shape, &o.cover);
            assert!(excess <= 0.01 + 1e-9, "{name}/{}: excess {excess}", o.name);
        }
    }
}

/// The arm low over an empty floor: the spheres model's field pushes it up, the paper
/// model's (no floor) does not push at all.
#[test]
fn the_floor_repels_in_the_spheres_model() {
    let text = "name = \"floor\"\nunits = \"mm\"\n[start]\nposition = [500, 0, 40]\norientation = \"down\"\n[goal]\nposition = [300, -300, 40]\norientation = \"down\"\n";
    let s = Scenario::from_str(text, Path::new("floor.toml")).unwrap();
    let q = s.start.q;
    let goal = s.goal.q;
    let params = apf_arm::planner::field::FieldParams::default();
    let spheres = PlanningModel::of_kind(&s, &[], ModelKind::Spheres);
    let mut scratch = FieldScratch::new(&spheres);
    let before = clearance(&spheres, &q, &mut scratch);
    assert!(
        before > 0.0 && before < params.floor_d0,
        "floor clearance {before}"
    );
    let e = evaluate(
        &spheres,
        &params,
        &q,
        &goal,
        &mut scratch,
        true,
        f64::INFINITY,
    );
    assert!(e.active_terms > 0 && e.f_rep.norm() > 0.0, "{e:?}");
    let stepped: Joints = q + e.f_rep * (1e-3 / e.f_rep.norm());
    let after = clearance(&spheres, &stepped, &mut scratch);
    assert!(
        after > before,
        "a step along the repulsion: {before} -> {after}"
    );
    let paper = PlanningModel::of_kind(&s, &[], ModelKind::Paper);
    let mut scratch = FieldScratch::new(&paper);
    let e = evaluate(
        &paper,
        &params,
        &q,
        &goal,
        &mut scratch,
        true,
        f64::INFINITY,
    );
    assert_eq!((e.active_terms, e.f_rep.norm()), (0, 0.0));
}

/// A start whose forearm passes through the obstacle: `plan` refuses it, naming the contact,
/// whatever the planning model says; `inspect` shows it.
#[test]
fn a_start_in_collision_in_the_true_geometry_is_refused_with_the_contact_named() {
    let s = scenario("sphere");
    let robot = &s.robot;
    let mut kin = apf_arm::robot::KinematicsData::new(robot);
    apf_arm::robot::kinematics::forward_kinematics(robot, &mut kin, &s.start.q);
    let link3 = robot.link_index("link3").unwrap();
    let p = (kin.x_wl[link3] * nalgebra::Point3::new(-0.15, 0.0, 0.0)).coords * 1e3;
    let dir = std::env::temp_dir().join(format!("apf-arm-world-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("start-in-ball.toml");
    let text = format!(
        "name = \"start-in-ball\"\nunits = \"mm\"\n[start]\njoints = {:?}\n[goal]\njoints = {:?}\n[[obstacles]]\nname = \"ball\"\nshape = \"ball\"\ncenter = [{}, {}, {}]\nradius = 20\n",
        s.start.q.as_slice(),
        s.goal.q.as_slice(),
        p.x,
        p.y,
        p.z
    );
    std::fs::write(&file, text).unwrap();
    let o = common::apf_arm().arg("plan").arg(&file).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(
            "start-in-ball.toml: start: the start is in collision in the true geometry: link3/"
        ) && err.contains("touches ball"),
        "{err}"
    );
    let o = common::apf_arm()
        .arg("inspect")
        .arg(&file)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("start  IN COLLISION in the true geometry: link3/"),
        "{out}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `[planners.<name>]` configurations plan in the model they name, side by side in a study.
#[test]
fn named_configurations_plan_in_their_model() {
    let s = scenario("conveyor-beam");
    let paper = apf_arm::planner::from_scenario("apf-paper", &s).unwrap();
    assert_eq!(paper.name(), "apf-paper");
    assert_eq!(paper.model(), Some(ModelKind::Paper));
    assert_eq!(paper.params_json()["algorithm"], "improved-apf");
    let builtin = apf_arm::planner::from_scenario("improved-apf", &s).unwrap();
    assert_eq!(builtin.model(), None);
    let m = PlanningModel::for_planner(&s, &s.obstacles, paper.as_ref());
    assert_eq!(m.kind, ModelKind::Paper);
    assert!(m.floor.is_none() && m.self_pairs.is_empty());
    let m = PlanningModel::for_planner(&s, &s.obstacles, builtin.as_ref());
    assert_eq!(m.kind, ModelKind::Spheres);
    assert!(m.floor.is_some() && !m.self_pairs.is_empty());
    assert!(m.points.len() > 50, "{} arm spheres", m.points.len());
}

/// `envelope = "exact"`: the APF repels from the true shape (the field pushes the arm away
/// from it), and plans the beam clear.
#[test]
fn exact_repulsion_pushes_away_from_the_true_shape() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/conveyor-beam.toml"),
    )
    .unwrap()
    .replace(
        "size = [60, 60, 300]",
        "size = [60, 60, 300]\nenvelope = \"exact\"",
    );
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/exact.toml");
    let s = Scenario::from_str(&text, &file).unwrap();
    assert!(s.obstacles[0].exact);
    let model = PlanningModel::from_scenario(&s);
    assert!(model.spheres.is_empty() && model.obstacles[0].exact.is_some());
    // a configuration near the beam: the repulsion increases the exact clearance
    let planner = apf_arm::planner::from_scenario("improved-apf", &s).unwrap();
    let o = planner.plan(&apf_arm::planner::Problem {
        diagnostics: true,
        ..apf_arm::planner::Problem::new(&model, s.start.q, s.goal.q)
    });
    assert_eq!(
        o.status,
        apf_arm::planner::PlanStatus::Reached,
        "{:?}",
        o.message
    );
    let d = o.diagnostics.unwrap();
    let near = d
        .iter()
        .filter(|it| it.nearest_distance.is_some_and(|n| n < 0.08))
        .min_by(|a, b| {
            a.nearest_distance
                .unwrap()
                .total_cmp(&b.nearest_distance.unwrap())
        })
        .expect("the plan passes within 80 mm of the beam");
    let q = Joints::from_column_slice(&near.q);
    let params = apf_arm::planner::field::FieldParams {
        goal_fade: Some(0.0),
        ..Default::default()
    };
    let mut scratch = FieldScratch::new(&model);
    let before = clearance(&model, &q, &mut scratch);
    let goal = q; // no attraction (and no fade): the repulsion alone
    let e = evaluate(
        &model,
        &params,
        &q,
        &goal,
        &mut scratch,
        true,
        f64::INFINITY,
    );
    assert!(e.f_rep.norm() > 0.0 && e.nearest.unwrap().sphere.is_none());
    let stepped = q + e.f_rep * (1e-3 / e.f_rep.norm());
    let after = clearance(&model, &stepped, &mut scratch);
    assert!(after > before, "{before} -> {after}");
    // a misspelt form is refused
    let bad = text.replace("envelope = \"exact\"", "envelope = \"exakt\"");
    let e = Scenario::from_str(&bad, &file).unwrap_err().to_string();
    assert!(
        e.contains("obstacles[0].envelope") && e.contains("\"exact\""),
        "{e}"
    );
}

/// The validity checkers' clearance below a cutoff is the full clearance, cut off.
#[test]
fn clearance_within_a_cutoff_is_the_clearance_cut_off() {
    use apf_arm::planner::field::{clearance_within, self_clearance};
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for name in ["conveyor-beam", "conveyor-mesh", "sphere"] {
        let s = scenario(name);
        for kind in [ModelKind::Paper, ModelKind::Spheres] {
            let m = PlanningModel::of_kind(&s, &s.obstacles, kind);
            let mut scratch = FieldScratch::new(&m);
            for _ in 0..300 {
                let q = Joints::from_fn(|i, _| rng.random_range(m.lower[i]..m.upper[i]));
                let full = clearance(&m, &q, &mut scratch).min(self_clearance(&m, &scratch));
                for cutoff in [0.0, 0.01, 0.05, 1.0] {
                    let got = clearance_within(&m, &q, &mut scratch, cutoff, true);
                    let want = full.min(cutoff);
                    assert!(
                        (got - want).abs() < 1e-12,
                        "{name} {kind:?} cutoff {cutoff}: {got} != {want}"
                    );
                }
            }
        }
    }
}

/// The exact validity clearance is the true clearance cut off, with the arm's own pairs
/// credited by the self credit (a contact still counts); so with the default self margin
/// (0) a state whose links are a few millimetres apart is valid under a 10 mm margin, and
/// with `self_margin = margin` it is not.
#[test]
fn exact_validity_takes_the_self_margin_apart_from_the_margin() {
    use apf_arm::planner::validity::{Checker, ValidityChecker};
    let s = scenario("conveyor-beam");
    let m = PlanningModel::of_kind(&s, &s.obstacles, ModelKind::Spheres);
    let world = m.exact.clone().unwrap();
    let mut scratch = world.scratch();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut close_links = 0;
    for _ in 0..400 {
        let q = Joints::from_fn(|i, _| rng.random_range(m.lower[i]..m.upper[i]));
        let c = world.check_state(&q, &mut scratch);
        let world_clear = c.min_clearance_m.min(c.min_floor_clearance_m);
        for (cutoff, credit) in [(0.01, 0.0), (0.01, 0.01), (0.05, 0.02), (1.0, 0.0)] {
            let got = world.clearance_within(&q, &mut scratch, cutoff, credit);
            if c.collision {
                assert!(got < 0.0, "contact counts whatever the credit");
                continue;
            }
            let want = world_clear.min(c.min_self_clearance_m + credit).min(cutoff);
            assert!((got - want).abs() < 1e-9, "{got} != {want}");
        }
        if !c.collision && world_clear > 0.02 && c.min_self_clearance_m < 0.009 {
            close_links += 1;
            let mut v = ValidityChecker::of_kind(Checker::Exact, &m, 0.01, 0.02).unwrap();
            assert!(v.is_valid(&q) || !m.within_limits(&q));
            v.self_margin = 0.01;
            assert!(!v.is_valid(&q));
        }
    }
    assert!(
        close_links > 0,
        "some random states have links closer than 9 mm"
    );
}

#[test]
fn an_srdf_names_the_self_pairs_not_checked() {
    use std::collections::BTreeSet;
    let base = scenario("sphere");
    let rm = &base.collision;
    let link_of = |s: usize| rm.shapes[s].link;
    let ordered = |(a, b): (usize, usize)| (a.min(b), a.max(b));
    let names: Vec<String> = base.robot.links.iter().map(|l| l.name.clone()).collect();
    let sampled: BTreeSet<(usize, usize)> = rm.self_pairs.iter().copied().collect();
    let sampled_links: BTreeSet<(usize, usize)> = sampled
        .iter()
        .map(|&(a, b)| ordered((link_of(a), link_of(b))))
        .collect();
    // an SRDF that disables every link pair the sampling left out, and one more
    let extra = *sampled_links.iter().next().unwrap();
    let mut xml = String::from("<robot name=\"rocr6\">\n");
    for a in 0..names.len() {
        for b in a + 1..names.len() {
            if !sampled_links.contains(&(a, b)) || (a, b) == extra {
                xml += &format!(
                    "  <disable_collisions link1=\"{}\" link2=\"{}\" reason=\"Never\"/>\n",
                    names[a], names[b]
                );
            }
        }
    }
    xml += "</robot>\n";
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("srdf");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("rocr6.srdf"), &xml).unwrap();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/sphere.toml"),
    )
    .unwrap();
    let with = |srdf: &str| {
        let t = text.replacen(
            "name = \"sphere\"",
            &format!("name = \"sphere\"\nsrdf = \"{srdf}\""),
            1,
        );
        let f = dir.join("s.toml");
        std::fs::write(&f, t).unwrap();
        Scenario::load(&f)
    };
    let s = with("rocr6.srdf").unwrap();
    assert!(base.srdf.is_none());
    assert_eq!(s.srdf.as_deref(), Some(dir.join("rocr6.srdf").as_path()));
    let pairs: BTreeSet<(usize, usize)> = s.collision.self_pairs.iter().copied().collect();
    // every pair on a link pair the SRDF leaves on is checked, none on one it disables
    for &(a, b) in &pairs {
        let l = ordered((link_of(a), link_of(b)));
        assert!(sampled_links.contains(&l) && l != extra, "{l:?}");
    }
    for &(a, b) in &sampled {
        let l = ordered((link_of(a), link_of(b)));
        assert_eq!(pairs.contains(&(a, b)), l != extra, "{l:?}");
    }
    // the checker checks them, and plans still run
    let planner = apf_arm::planner::from_scenario("improved-apf", &s).unwrap();
    let model = PlanningModel::for_planner(&s, &s.obstacles, planner.as_ref());
    let o = planner.plan(&apf_arm::planner::Problem::new(&model, s.start.q, s.goal.q));
    assert_eq!(o.status, apf_arm::planner::PlanStatus::Reached);
    // bad SRDFs are input errors naming the file and the entry
    let e = with("missing.srdf").unwrap_err().to_string();
    assert!(e.contains("srdf") && e.contains("not found"), "{e}");
    std::fs::write(
        dir.join("bad.srdf"),
        "<robot><disable_collisions link1=\"link1\" link2=\"gripper\"/></robot>",
    )
    .unwrap();
    let e = with("bad.srdf").unwrap_err().to_string();
    assert!(
        e.contains("bad.srdf") && e.contains("disable_collisions[0]") && e.contains("gripper"),
        "{e}"
    );
}

/// `sphere.toml` on a variant of the ROCR6 (its URDF with `from` replaced by `to`, written as
/// `arm.urdf` into a scratch directory `name`): the directory and the scenario's text, which
/// names that URDF.
fn sphere_on_arm(name: &str, from: &str, to: &str) -> (std::path::PathBuf, String) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = std::fs::read_to_string(root.join("assets/rocr6.urdf"))
        .unwrap()
        .replacen(from, to, 1);
    std::fs::write(dir.join("arm.urdf"), urdf).unwrap();
    let text = std::fs::read_to_string(root.join("scenarios/sphere.toml"))
        .unwrap()
        .replacen(
            "name = \"sphere\"",
            "name = \"sphere\"\nrobot = \"arm.urdf\"",
            1,
        );
    (dir, text)
}

/// The improved APF's plan of `s`, executed (`mode`, or the scenario's) and checked; and the
/// checker that judged it.
fn plan_and_execute(
    s: &Scenario,
    mode: Option<apf_arm::sim::execute::Mode>,
) -> (apf_arm::run::Executed, apf_arm::sim::check::ExactChecker) {
    let (_, x, checker) = common::plan_and_execute(s, "improved-apf", mode);
    (x, checker)
}

#[test]
fn the_scenario_names_the_tool_frame() {
    // the ROCR6 with a gripper after tool0: a fixed link with a box, its tip 0.12 m out
    let (dir, text) = sphere_on_arm(
        "tool-frame",
        "</robot>",
        r#"  <link name="gripper"><collision><origin xyz="0 0 0.05"/><geometry><box size="0.06 0.08 0.1"/></geometry></collision></link>
  <joint name="gripper_joint" type="fixed"><parent link="tool0"/><child link="gripper"/><origin xyz="0 0 0.01"/></joint>
  <link name="tip"/>
  <joint name="tip_joint" type="fixed"><parent link="gripper"/><child link="tip"/><origin xyz="0 0 0.11"/></joint>
</robot>"#,
    );
    let file = dir.join("s.toml");
    let with = |tool: Option<&str>| {
        let t = match tool {
            Some(t) => text.replacen("robot = ", &format!("tool = \"{t}\"\nrobot = "), 1),
            None => text.clone(),
        };
        Scenario::from_str(&t, &file)
    };
    let default = with(None).unwrap();
    assert_eq!(default.robot.links[default.robot.tool_link].name, "tool0");
    // the gripper is part of the arm: a shape of the checker and covered by arm spheres
    assert!(
        default
            .collision
            .shapes
            .iter()
            .any(|s| s.name.starts_with("gripper/"))
    );
    // the tip as the tool: the start's position is now the tip's, so IK gives another start
    let s = with(Some("tip")).unwrap();
    assert_eq!(s.robot.links[s.robot.tool_link].name, "tip");
    let x = apf_arm::robot::kinematics::tool_pose(&s.robot, &s.start.q);
    let x0 = apf_arm::robot::kinematics::tool_pose(&default.robot, &default.start.q);
    assert!(
        (x.translation.vector - x0.translation.vector).norm() < 1e-9,
        "the same position"
    );
    assert!(
        (s.start.q - default.start.q).amax() > 1e-3,
        "a different configuration"
    );
    // bad names
    let e = with(Some("finger")).unwrap_err().to_string();
    assert!(
        e.contains("tool") && e.contains("no link \"finger\"") && e.contains("tip"),
        "{e}"
    );
    let e = with(Some("link3")).unwrap_err().to_string();
    assert!(e.contains("last revolute joint"), "{e}");
}

#[test]
fn a_pedestal_before_the_first_joint_is_part_of_the_base() {
    let (dir, text) = sphere_on_arm(
        "pedestal",
        "<robot name=\"rocr6\">",
        r#"<robot name="rocr6">
  <link name="world"/>
  <link name="pedestal"><collision><origin xyz="0 0 -0.1"/><geometry><cylinder radius="0.1" length="0.2"/></geometry></collision></link>
  <joint name="world_joint" type="fixed"><parent link="world"/><child link="pedestal"/><origin xyz="0 0 0.2"/></joint>
  <joint name="pedestal_joint" type="fixed"><parent link="pedestal"/><child link="base_link"/></joint>"#,
    );
    let text = text.replace("model = \"paper\"", "model = \"spheres\"");
    let s = Scenario::from_str(&text, &dir.join("s.toml")).unwrap();
    // the base is 0.2 m up: IK places the tool where the file says all the same
    let x = apf_arm::robot::kinematics::tool_pose(&s.robot, &s.start.q);
    assert!((x.translation.vector - Vec3::new(0.590, -0.131, 0.112)).norm() < 1e-9);
    // plans, executes in physics and checks, the pedestal a fixed shape of the base
    let (x, checker) = plan_and_execute(&s, None);
    assert!(!x.verdict.collision, "{:?}", x.verdict.first_contact);
    assert!(x.execution.max_tracking_error_rad < 0.005);
    assert!(
        checker
            .self_pairs()
            .iter()
            .any(|p| p[0].starts_with("pedestal/"))
    );
}

/// An ASCII STL of the box of half extents `h` centred at the origin (12 triangles, outward).
fn box_stl(h: [f64; 3]) -> String {
    let c = |i: usize| {
        [
            if i & 1 == 0 { -h[0] } else { h[0] },
            if i & 2 == 0 { -h[1] } else { h[1] },
            if i & 4 == 0 { -h[2] } else { h[2] },
        ]
    };
    // faces as corner quads, counter-clockwise seen from outside
    let faces = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut s = String::from("solid box\n");
    for f in faces {
        for t in [[f[0], f[1], f[2]], [f[0], f[2], f[3]]] {
            s.push_str("facet normal 0 0 0\nouter loop\n");
            for k in t {
                let v = c(k);
                s.push_str(&format!("vertex {} {} {}\n", v[0], v[1], v[2]));
            }
            s.push_str("endloop\nendfacet\n");
        }
    }
    s + "endsolid box\n"
}

#[test]
fn a_mesh_gripper_under_a_package_uri_checks_like_its_box() {
    let gripper = |geometry: &str| {
        format!(
            r#"  <link name="gripper"><collision><origin xyz="0 0 0.05"/><geometry>{geometry}</geometry></collision></link>
  <joint name="gripper_joint" type="fixed"><parent link="tool0"/><child link="gripper"/><origin xyz="0 0 0.01"/></joint>
</robot>"#
        )
    };
    let (dir, boxed) = sphere_on_arm(
        "mesh-gripper-box",
        "</robot>",
        &gripper(r#"<box size="0.06 0.08 0.1"/>"#),
    );
    // the same box as an STL in a package found through the scenario's `packages`
    let (mdir, meshed) = sphere_on_arm(
        "mesh-gripper-stl",
        "</robot>",
        &gripper(r#"<mesh filename="package://my_gripper/meshes/box.stl"/>"#),
    );
    let pkg = mdir.join("pkgs/my_gripper/meshes");
    std::fs::create_dir_all(&pkg).unwrap();
    std::fs::write(pkg.join("box.stl"), box_stl([0.03, 0.04, 0.05])).unwrap();
    let meshed = meshed.replacen("robot = ", "packages = [\"pkgs\"]\nrobot = ", 1);
    let run = |text: &str, dir: &Path| {
        let s = Scenario::from_str(text, &dir.join("s.toml")).unwrap();
        let (x, _) = plan_and_execute(&s, Some(apf_arm::sim::execute::Mode::Kinematic));
        (s, x.verdict)
    };
    let (sb, vb) = run(&boxed, &dir);
    let (sm, vm) = run(&meshed, &mdir);
    let shape = sm
        .collision
        .shapes
        .iter()
        .find(|s| s.name.starts_with("gripper/"))
        .unwrap();
    assert!(
        matches!(shape.kind.0, ShapeKind::Mesh(ref m) if m.closed && m.data.triangles.len() == 12)
    );
    // the paper model plans with points: the same plan, so the same verdict and clearances
    assert_eq!(vb.collision, vm.collision);
    assert!(
        (vb.min_clearance_m - vm.min_clearance_m).abs() < 1e-9,
        "{} vs {}",
        vb.min_clearance_m,
        vm.min_clearance_m
    );
    assert!((vb.min_self_clearance_m - vm.min_self_clearance_m).abs() < 1e-9);
    assert!((vb.min_floor_clearance_m - vm.min_floor_clearance_m).abs() < 1e-9);
    assert_eq!(sb.collision.self_pairs.len(), sm.collision.self_pairs.len());
    // an unresolvable URI names the field and the places tried
    let e = Scenario::from_str(
        &meshed.replace("packages = [\"pkgs\"]\n", ""),
        &mdir.join("s.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("geometry.mesh.filename") && e.contains("cannot resolve"),
        "{e}"
    );
}

/// The arm spheres are built once per robot and `[arm]` and shared by every model of the
/// scenario; another tolerance or margin gets its own, and a shared set is what a fresh build
/// gives.
#[test]
fn the_arm_spheres_are_shared_per_robot_and_arm_settings() {
    use apf_arm::planning_model::ArmSpheres;
    let s = scenario("conveyor-sphere");
    let a = ArmSpheres::of(&s);
    assert!(std::sync::Arc::ptr_eq(&a, &ArmSpheres::of(&s)));
    let m = PlanningModel::of_kind(&s, &s.obstacles, ModelKind::Spheres);
    assert!(std::sync::Arc::ptr_eq(&m.points, &a.points));
    let mut coarse = s.clone();
    coarse.arm.tolerance = 0.03;
    let b = ArmSpheres::of(&coarse);
    assert!(!std::sync::Arc::ptr_eq(&a, &b));
    assert!(
        b.points.len() < a.points.len(),
        "{} vs {}",
        b.points.len(),
        a.points.len()
    );
    let mut grown = s.clone();
    grown.arm.margin = 0.005;
    let g = ArmSpheres::of(&grown);
    assert!(!std::sync::Arc::ptr_eq(&a, &g));
    for (p, q) in a.points.iter().zip(g.points.iter()) {
        assert!((q.radius - p.radius - 0.005).abs() < 1e-12);
    }
    // another robot collision model (a reloaded scenario) builds its own, equal set
    let fresh = ArmSpheres::of(&scenario("conveyor-sphere"));
    assert!(!std::sync::Arc::ptr_eq(&a, &fresh));
    assert_eq!(fresh.points.len(), a.points.len());
    for (p, q) in a.points.iter().zip(fresh.points.iter()) {
        assert_eq!((p.link, p.p_l, p.radius), (q.link, q.p_l, q.radius));
    }
    assert_eq!(fresh.self_pairs, a.self_pairs);
    assert_eq!(fresh.self_groups, a.self_groups);
}

/// The planners' true world (`checker = "exact"`) touches where the judge does: it takes the
/// scenario's `[execution] contact_tolerance`, as the judge's checker does (a planner told
/// "free" by a 10 um rule would otherwise pass a judge's 1 mm one at 0.5 mm).
#[test]
fn the_planners_true_world_has_the_judges_contact_tolerance() {
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/conveyor-beam.toml"),
    )
    .unwrap();
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/conveyor-beam.toml");
    assert!(!base.contains("[execution]"));
    for (extra, want) in [
        ("", 1e-5),
        ("\n[execution]\ncontact_tolerance = 4e-4\n", 4e-4),
    ] {
        let s = Scenario::from_str(&format!("{base}{extra}"), &file).unwrap();
        s.check_tables().unwrap();
        let judge = apf_arm::run::Judge::new(&s, None).unwrap();
        let judged = judge.checker(&s.obstacles).unwrap().tolerance();
        for kind in [ModelKind::Paper, ModelKind::Spheres] {
            let m = PlanningModel::of_kind(&s, &s.obstacles, kind);
            let planned = m.exact.as_ref().unwrap().tolerance();
            assert_eq!((planned, judged), (want, want), "{kind:?} {extra:?}");
        }
    }
}
