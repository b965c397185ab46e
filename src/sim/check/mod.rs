//! Exact collision checks of an executed motion (parry3d-f64), against the true geometry:
//! every link collision shape against every obstacle, the floor (z = 0) and every
//! non-adjacent link, at every checked sample and, certified, between consecutive samples.
//!
//! **Continuous check.** Between two samples `ta < tb` the arm follows a [`Motion`]: the
//! straight joint-space interpolation ([`PiecewiseLinear`], for [`ExactChecker::check`] and
//! physics states) or a time-parameterized trajectory ([`TrajectoryMotion`], kinematic
//! execution). The motion supplies `e_j`, a bound on how far joint `j` strays from its value
//! at `ta` within the interval ([`Motion::excursion`]: `|dq_j|` for a straight piece; for the
//! trajectory `|dq_j|` plus its chord slack `a_j h^2 / 8`, see
//! [`Trajectory::chord_slack`]). Every configuration of the interval then lies in the box
//! `|q_j - q_j(ta)| <= e_j`, and along the straight joint-space segment from `q(ta)` to any of
//! them a point of a link shape moves by at most `m = sum_j e_j rho_j`, where `rho_j` bounds
//! the point's distance from joint `j`'s axis over the box (its distance at `ta` plus what the
//! joints after `j` can move it, by the configuration-free reach `R_k`: the lengths of the
//! chain from joint `k` to the link plus the shape's extent). When a pair's distance at the
//! interval's start exceeds its motion bound, no contact can happen in between; otherwise the
//! interval is bisected, evaluating the motion itself at the midpoint, until every piece is
//! certified or a contact is found (pieces shorter than [`CheckOptions::tolerance`] of motion
//! count as touching when their distance is below it). So no contact between samples goes
//! unseen, however coarse the samples.
//!
//! The motion bound of a pair counts only the joints that can change its distance: for two
//! links of the arm, the joints before both (which carry them rigidly together) are left
//! out, and a joint is left out for a shape that is a solid of revolution about that joint's
//! axis (a cylinder coaxial with its own last joint, which turns it onto itself; or, for a
//! link pair, the shape the earlier joints alone move when it is coaxial with the next joint,
//! which then only turns the other link about it). Both leave every distance unchanged, so
//! the bound stays a bound.
//!
//! **Freedom check** ([`ExactChecker::motion_is_free`], a planner's motion validity): the
//! same certification, computing distances only as far as it needs them, and stopping at the
//! first contact. A self pair of two mesh links is certified by conservative advancement on
//! both meshes' BVHs instead (`ExactChecker::advance`,
//! [`crate::sim::exact_distance::meshes_stay_apart`]): a piece is free when every pair of
//! parts (nodes, then triangles) lies farther apart than its own motion bound, the sum above
//! taken with the part's distance from each axis rather than the shape's; the first joint
//! between the two links counts the nearer of the two parts (in the frame after that joint
//! it turns the other link the other way). A piece not certified is halved, without a
//! distance at the midpoint. It serves links that sit a few millimetres apart where one
//! turns on the other (the UR5's base and upper arm): on 20 MotionBenchMaker cage problems
//! RRT-Connect planned in 82.8 s instead of 174.9 s, growing the same trees.
//!
//! **Culling.** Every shape and obstacle has a bounding sphere and a bounding capsule; a pair
//! whose bound (or the last exact distance minus the motion since) exceeds the motion bound
//! needs no exact query there. The minimum clearances are exact over the samples: bounds
//! below the best distance of their kind are refined best-first at the end, after dropping
//! those above the smallest upper bound seen (the distance of capsules inside the shapes).
//!
//! **Meshes are hollow in parry**: a link entirely inside a closed mesh has a positive distance
//! to its surface. Mesh obstacles are built with oriented triangles and a link whose bounding
//! centre lies inside the solid is a collision (with depth at least its distance to the
//! surface).
//!
//! **Files.** `collision_model`: the robot's shapes, self pairs and bounding volumes;
//! `checker`: the checker of one world, its obstacles and pairs; `state`: one configuration's
//! geometry, distance bounds and exact distances; `continuous`: the certified check of a
//! motion; `refine`: the best-first refinement of the minimum clearances; `motion`: how the
//! arm moves between samples; `verdict`: what the check reports.
//!
//! Units: metres, seconds.
//!
//! [`Trajectory::chord_slack`]: crate::trajectory::Trajectory::chord_slack

mod checker;
mod collision_model;
mod continuous;
mod motion;
mod refine;
mod state;
mod verdict;

pub use checker::{CheckOptions, ExactChecker};
pub use collision_model::{
    CHECK_COVER_TOLERANCE, LinkShape, RobotCollisionModel, bounding_capsule, inner_capsule,
    lowest_z,
};
pub use motion::{Motion, PiecewiseLinear, TrajectoryMotion};
pub use state::{CheckScratch, StateClearance};
pub use verdict::{ClearanceAt, ContactReport, Penetration, Verdict};

#[cfg(test)]
mod tests {
    use super::checker::Other;
    use super::*;
    use crate::math::{DOF, Iso3, Joints};
    use crate::robot::kinematics::forward_kinematics;
    use crate::robot::{KinematicsData, RobotModel};
    use parry3d_f64::shape::SharedShape;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::sync::Arc;

    pub(super) fn model() -> Arc<RobotCollisionModel> {
        Arc::new(RobotCollisionModel::new(Arc::new(
            RobotModel::rocr6().unwrap(),
        )))
    }

    pub(super) fn random_q(rng: &mut ChaCha8Rng, robot: &RobotModel) -> Joints {
        let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
        Joints::from_fn(|i, _| rng.random_range(lo[i]..hi[i]))
    }

    /// Distance between two robot shapes at `q`.
    fn shape_pair_distance(rm: &RobotCollisionModel, a: usize, b: usize, q: &Joints) -> f64 {
        let mut kin = KinematicsData::new(&rm.robot);
        forward_kinematics(&rm.robot, &mut kin, q);
        let (sa, sb) = (&rm.shapes[a], &rm.shapes[b]);
        crate::scene::shape_distance(
            &sa.shape,
            &(kin.x_wl[sa.link] * sa.x_ls),
            &sb.shape,
            &(kin.x_wl[sb.link] * sb.x_ls),
        )
    }

    /// Every joint the motion bounds leave out must really leave the distances unchanged:
    /// a shape flagged as a solid of revolution about its own joint keeps its distance to
    /// fixed probes when that joint turns, and so does a link pair whose bound starts after
    /// joint `from`. A wrong flag (an off-axis or tilted shape) fails this.
    #[test]
    fn joints_left_out_of_the_motion_bounds_change_no_distance() {
        let rm = model();
        let robot = rm.robot.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let flagged: Vec<usize> = (0..rm.shapes.len())
            .filter(|&s| rm.shapes[s].symmetric_about_own_joint.is_some())
            .collect();
        assert!(!flagged.is_empty(), "the ROCR6 has coaxial cylinders");
        let probe = SharedShape::ball(0.01);
        let mut kin = KinematicsData::new(&robot);
        for _ in 0..200 {
            let q = random_q(&mut rng, &robot);
            let p = Iso3::translation(
                rng.random_range(-0.8..0.8),
                rng.random_range(-0.8..0.8),
                rng.random_range(0.0..1.2),
            );
            for &s in &flagged {
                let j = rm.shapes[s].symmetric_about_own_joint.unwrap();
                let sh = &rm.shapes[s];
                let mut dist = |q: &Joints| {
                    forward_kinematics(&robot, &mut kin, q);
                    crate::scene::shape_distance(
                        &sh.shape,
                        &(kin.x_wl[sh.link] * sh.x_ls),
                        &probe,
                        &p,
                    )
                };
                let d0 = dist(&q);
                let mut q1 = q;
                q1[j] += rng.random_range(-2.0..2.0);
                assert!(
                    (dist(&q1) - d0).abs() < 1e-7,
                    "{} about joint {}",
                    sh.name,
                    j + 1
                );
            }
        }
        let ck = ExactChecker::new(rm.clone(), &[], CheckOptions::default()).unwrap();
        let mut shifted = 0;
        for pair in &ck.pairs {
            let Other::Shape(b) = pair.other else {
                continue;
            };
            let from = rm.shapes[pair.a].joints.min(rm.shapes[b].joints);
            assert!(pair.from_a >= from && pair.from_b >= from);
            let skipped: Vec<usize> = (0..DOF)
                .filter(|&j| j < pair.from_a.max(pair.from_b) && (j >= from))
                .collect();
            if !skipped.is_empty() {
                shifted += 1;
            }
            for _ in 0..50 {
                let q = random_q(&mut rng, &robot);
                let d0 = shape_pair_distance(&rm, pair.a, b, &q);
                // joints before `from` and the skipped joint: any rotation, same distance
                let mut q1 = q;
                for j in (0..from).chain(skipped.iter().copied()) {
                    q1[j] += rng.random_range(-2.0..2.0);
                }
                let d1 = shape_pair_distance(&rm, pair.a, b, &q1);
                // (parry GJK distances agree to ~1e-9 m; a wrong skip changes them by mm)
                assert!(
                    (d1 - d0).abs() < 1e-7,
                    "{} / {}: {d0} vs {d1}",
                    rm.shapes[pair.a].name,
                    rm.shapes[b].name
                );
            }
        }
        assert!(shifted > 0, "some link pair skips a coaxial joint");
    }

    /// `n` trials spread along the start-goal line of `s` (`mid`: the point of trial `k`),
    /// each deciding with the checker of `s` whether what it drew is in contact (asserting
    /// inside); how many were free and how many in contact.
    fn along_the_line(
        s: &crate::scenario::Scenario,
        seed: u64,
        n: usize,
        mut trial: impl FnMut(&ExactChecker, usize, Joints, &mut ChaCha8Rng) -> bool,
    ) -> (usize, usize) {
        let ck =
            ExactChecker::new(s.collision.clone(), &s.obstacles, CheckOptions::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (mut free, mut hit) = (0, 0);
        for k in 0..n {
            let w = k as f64 / (n - 1) as f64;
            let mid = s.start.q * (1.0 - w) + s.goal.q * w;
            if trial(&ck, k, mid, &mut rng) {
                hit += 1;
            } else {
                free += 1;
            }
        }
        (free, hit)
    }

    /// `n` random motions of jitter `j` (rad) about the start-goal line of `s`: the freedom
    /// check a planner uses agrees with the full check on contact each time; how many were
    /// free and how many in contact.
    fn freedom_agrees(
        s: &crate::scenario::Scenario,
        seed: u64,
        n: usize,
        j: f64,
    ) -> (usize, usize) {
        along_the_line(s, seed, n, |ck, k, mid, rng| {
            let mut jitter = || mid + Joints::from_fn(|_, _| rng.random_range(-j..j));
            let (a, b) = (jitter(), jitter());
            let full = ck.check(&[(0.0, a), (1.0, b)]).collision;
            assert_eq!(ck.motion_is_free(&a, &b), !full, "motion {k}");
            full
        })
    }

    /// The freedom check a planner uses agrees with the verdict's on contact, for random
    /// motions of the ROCR6 around the fixture mesh (obstacle, floor and self pairs), many
    /// of them in contact.
    #[test]
    fn motion_is_free_agrees_with_the_full_check() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let s = crate::scenario::Scenario::load(&dir.join("scenarios/fixture.toml")).unwrap();
        let (free, hit) = freedom_agrees(&s, 11, 80, 0.6);
        assert!(free > 10 && hit > 10, "free {free}, in contact {hit}");
    }

    /// `n` random states about the start-goal line of `s` (jitter `j`, rad): the contact test
    /// a study rejects its starts and goals by, a state's clearances (`check_state`) and the
    /// validity checker's clearance within a cutoff (`clearance_within`) agree with a
    /// one-sample check each time; how many were free and how many in contact.
    fn state_contact_agrees(
        s: &crate::scenario::Scenario,
        seed: u64,
        n: usize,
        j: f64,
    ) -> (usize, usize) {
        let mut scratch = None;
        let mut last: Option<(Joints, bool)> = None;
        along_the_line(s, seed, n, |ck, k, mid, rng| {
            let scratch = scratch.get_or_insert_with(|| ck.scratch());
            let q = mid + Joints::from_fn(|_, _| rng.random_range(-j..j));
            let v = ck.check(&[(0.0, q)]);
            let full = v.collision;
            assert_eq!(ck.state_in_contact(&q, scratch), full, "state {k}");
            let a = ck.check_state(&q, scratch);
            assert_eq!(a.collision, full, "state {k}");
            let same = |x: f64, y: f64| x == y || (x - y).abs() <= 1e-12;
            assert!(
                same(a.min_clearance_m, v.min_clearance_m),
                "{k}: {a:?} {v:?}"
            );
            assert!(
                same(a.min_floor_clearance_m, v.min_floor_clearance_m),
                "{k}"
            );
            assert!(same(a.min_self_clearance_m, v.min_self_clearance_m), "{k}");
            let least = a
                .min_clearance_m
                .min(a.min_floor_clearance_m)
                .min(a.min_self_clearance_m);
            for cutoff in [0.01, 0.05, 0.3] {
                let c = ck.clearance_within(&q, scratch, cutoff, 0.0);
                if full {
                    assert!(c < 0.0, "{k}: {c} in contact");
                } else {
                    assert!(same(c, least.min(cutoff)), "{k}: {c} vs {least} ({cutoff})");
                }
            }
            // and at the edge of contact between this state and the last, where a pair lies
            // within the tolerance or just touches: bisected to 1e-9 of the move
            if let Some((p, was)) = last
                && was != full
            {
                let (mut lo, mut hi) = if was { (q, p) } else { (p, q) };
                for _ in 0..30 {
                    let mid = (lo + hi) * 0.5;
                    let c = ck.check(&[(0.0, mid)]).collision;
                    assert_eq!(ck.state_in_contact(&mid, scratch), c, "edge {k}");
                    if c { hi = mid } else { lo = mid }
                }
            }
            last = Some((q, full));
            full
        })
    }

    /// ... for the cylinder ROCR6 around the fixture mesh (obstacle, floor and self pairs)
    /// and the mesh ROCR6 around the beam.
    #[test]
    fn state_queries_agree_with_a_one_sample_check() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let s = crate::scenario::Scenario::load(&dir.join("scenarios/fixture.toml")).unwrap();
        let (free, hit) = state_contact_agrees(&s, 7, 300, 0.8);
        assert!(
            free > 30 && hit > 30,
            "fixture: free {free}, in contact {hit}"
        );
        let (free, hit) = state_contact_agrees(&mesh_rocr6_at_the_beam(), 8, 200, 0.6);
        assert!(
            free > 20 && hit > 20,
            "mesh robot: free {free}, in contact {hit}"
        );
    }

    /// The same for a ROCR6 of capsules and balls (each cylinder of `assets/rocr6.urdf` made
    /// a capsule of its radius and length, the short ones balls of its radius) around the
    /// fixture mesh: the rounded links' walk of the mesh without the hulls first.
    #[test]
    fn state_queries_of_rounded_links_agree_with_a_one_sample_check() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut rounded = std::fs::read_to_string(dir.join("assets/rocr6.urdf")).unwrap();
        // the two short cylinders (the turret's and the flange's) as balls
        for (r, l) in [("0.06", "0.035"), ("0.035", "0.02")] {
            let tag = format!("<cylinder radius=\"{r}\" length=\"{l}\"/>");
            assert!(rounded.contains(&tag), "{tag} in rocr6.urdf");
            rounded = rounded.replace(&tag, &format!("<sphere radius=\"{r}\"/>"));
        }
        let rounded = rounded.replace("<cylinder ", "<capsule ");
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("rocr6-rounded.urdf");
        std::fs::write(&path, rounded).unwrap();
        let scenario = dir.join("scenarios/fixture.toml");
        let text = std::fs::read_to_string(&scenario).unwrap();
        let text = format!("robot = {:?}\n{text}", path.display().to_string());
        let s = crate::scenario::Scenario::from_str(&text, &scenario).unwrap();
        let (free, hit) = state_contact_agrees(&s, 9, 300, 0.8);
        assert!(
            free > 30 && hit > 30,
            "rounded links: free {free}, in contact {hit}"
        );
    }

    /// `scenarios/beam.toml` with the mesh ROCR6 (`assets/rocr6-mesh.urdf`).
    fn mesh_rocr6_at_the_beam() -> crate::scenario::Scenario {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let path = dir.join("scenarios/beam.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let urdf = dir.join("assets/rocr6-mesh.urdf");
        let text = format!("robot = {:?}\n{text}", urdf.display().to_string());
        crate::scenario::Scenario::from_str(&text, &path).unwrap()
    }

    /// The same for the mesh ROCR6 (`assets/rocr6-mesh.urdf`: hull, cover and triangle
    /// bounds) around the beam.
    #[test]
    fn motion_is_free_of_a_mesh_robot_agrees_with_the_full_check() {
        let s = mesh_rocr6_at_the_beam();
        let (free, hit) = freedom_agrees(&s, 5, 60, 0.4);
        assert!(free > 10 && hit > 10, "free {free}, in contact {hit}");
    }

    /// The freedom check of a mesh robot's own links (conservative advancement on the two
    /// meshes, `ExactChecker::advance`) agrees with the full check, on random motions over
    /// the whole joint range of the mesh ROCR6 without obstacles, many of them folding the
    /// arm onto itself between two free ends.
    #[test]
    fn self_pairs_of_mesh_links_are_free_as_the_full_check_finds() {
        let s = mesh_rocr6_at_the_beam();
        let opts = CheckOptions {
            floor: false,
            ..CheckOptions::default()
        };
        let ck = ExactChecker::new(s.collision.clone(), &[], opts).unwrap();
        let joints = &s.collision.robot.joints;
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let (mut free, mut hit) = (0, 0);
        for k in 0..600 {
            let a = Joints::from_fn(|i, _| {
                rng.random_range(joints[i].lower.max(-3.0)..joints[i].upper.min(3.0))
            });
            // the elbow swept far (the forearm across the upper arm), the rest a little
            let b = a + Joints::from_fn(|i, _| {
                let r = if i == 2 { 3.0 } else { 0.5 };
                rng.random_range(-r..r)
            });
            // ends free: a contact is found between them
            if ck.check(&[(0.0, a)]).collision || ck.check(&[(0.0, b)]).collision {
                continue;
            }
            let full = ck.check(&[(0.0, a), (1.0, b)]);
            assert_eq!(ck.motion_is_free(&a, &b), !full.collision, "motion {k}");
            if full.collision {
                hit += 1;
            } else {
                free += 1;
            }
        }
        assert!(free > 50 && hit > 20, "free {free}, in contact {hit}");
    }
}
