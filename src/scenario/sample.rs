//! Seeded randomization of Monte-Carlo trials (`[randomize]`).
//!
//! Trial `i` of a study with seed `S` draws only from its own stream: ChaCha8 seeded with `S`
//! on stream `i` ([`trial_rng`]). Results therefore do not depend on thread count, order or
//! sharding.
//!
//! A trial draws, in this order: the pick position along the conveyor (uniform, or a normal
//! about the middle truncated to the ends), across its width (uniform), its height (uniform),
//! the tool yaw (uniform; the tool points down), the place goal (uniform among
//! `goals`, else the scenario's goal), and each obstacle's position and yaw jitter (uniform).

use crate::envelope::Sphere;
use crate::math::{Iso3, Joints, Rot3, Vec3};
use crate::robot::ik::{IkSolver, down_rotation};
use crate::scenario::{AlongName, Randomization, Scenario};
use crate::scene::{Obstacle, ObstacleShape};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// The random stream of trial `index` in a study seeded with `seed`.
pub fn trial_rng(seed: u64, index: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(index);
    r
}

/// A sampled trial.
#[derive(Debug, Clone)]
pub struct Trial {
    /// Trial index.
    pub index: u64,
    /// The pick pose (tool), in the world.
    pub start_pose: Iso3,
    /// The pick's yaw about the vertical (rad; the tool points down).
    pub pick_yaw: f64,
    /// Which of the `[randomize] goals` was drawn (`None`: the scenario's goal).
    pub goal_index: Option<usize>,
    /// Start configuration (IK of the pick), if reachable.
    pub start: Option<Joints>,
    /// Goal configuration.
    pub goal: Joints,
    /// The obstacles of this trial (jittered).
    pub obstacles: Vec<Obstacle>,
    /// How each was jittered (the scenario's order; empty without randomization).
    pub jitters: Vec<Jitter>,
    /// Why the trial is invalid (unreachable pick, ...); `None` when valid so far.
    pub invalid: Option<String>,
}

/// Uniform in `[a, b]` (a when the range is empty).
fn uniform(rng: &mut ChaCha8Rng, r: [f64; 2]) -> f64 {
    if r[1] > r[0] {
        rng.random_range(r[0]..=r[1])
    } else {
        r[0]
    }
}

/// Sample trial `index`. `ik` solves the pick; the goal defaults to the scenario's.
pub fn sample_trial(
    s: &Scenario,
    r: &Randomization,
    ik: &IkSolver,
    seed: u64,
    index: u64,
) -> Trial {
    let mut rng = trial_rng(seed, index);
    let u = match r.along {
        AlongName::Uniform => rng.random_range(0.0..=1.0),
        AlongName::Normal => {
            let n = rand_distr::Normal::new(0.5, r.along_sigma)
                .unwrap_or_else(|_| rand_distr::Normal::new(0.5, 0.25).expect("constant normal"));
            // Truncate by resampling (bounded: then clamp).
            let mut x = rng.sample(n);
            for _ in 0..64 {
                if (0.0..=1.0).contains(&x) {
                    break;
                }
                x = rng.sample(n);
            }
            x.clamp(0.0, 1.0)
        }
    };
    let line = r.to - r.from;
    let horiz = Vec3::new(line.x, line.y, 0.0);
    let across = if horiz.norm() > 1e-12 {
        Vec3::z().cross(&horiz).normalize()
    } else {
        Vec3::x()
    };
    let v = if r.width > 0.0 {
        rng.random_range(-0.5 * r.width..=0.5 * r.width)
    } else {
        0.0
    };
    let h = uniform(&mut rng, r.height);
    let yaw = uniform(&mut rng, r.yaw);
    let p = r.from + line * u + across * v + Vec3::z() * h;
    let start_pose = Iso3::from_parts(nalgebra::Translation3::from(p), down_rotation(yaw));
    let mut goal_index = None;
    let (goal, goal_invalid) = if r.goals.is_empty() {
        (s.goal.q, None)
    } else {
        let k = rng.random_range(0..r.goals.len());
        goal_index = Some(k);
        let (x, reference) = &r.goals[k];
        match ik.solve(x, reference.as_ref()).picked {
            Some(q) => (q, None),
            None => (s.goal.q, Some("place goal unreachable".to_string())),
        }
    };
    let jitters: Vec<Jitter> = s.obstacles.iter().map(|_| jitter_of(r, &mut rng)).collect();
    let obstacles = s
        .obstacles
        .iter()
        .zip(&jitters)
        .map(|(o, j)| place(o, &j.motion(o)))
        .collect();
    let res = ik.solve(&start_pose, r.ik_reference.as_ref());
    let (start, invalid) = match (res.picked, res.failure) {
        (Some(q), _) => (Some(q), goal_invalid),
        (None, f) => (
            None,
            Some(format!(
                "pick unreachable: {}",
                f.map_or_else(|| "no solution".into(), |f| f.to_string())
            )),
        ),
    };
    Trial {
        index,
        start_pose,
        pick_yaw: yaw,
        goal_index,
        start,
        goal,
        obstacles,
        jitters,
        invalid,
    }
}

/// How one obstacle was jittered in a trial: moved by `offset` (m, world) after turning by
/// `yaw` (rad) about the vertical through its reference point (ball centre, pose origin).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Jitter {
    /// The move, m.
    pub offset: Vec3,
    /// The turn, rad.
    pub yaw: f64,
}

impl Jitter {
    /// The rigid motion of `o` it stands for: `x -> pivot + rot (x - pivot) + offset`.
    pub fn motion(&self, o: &Obstacle) -> Iso3 {
        if self.offset == Vec3::zeros() && self.yaw == 0.0 {
            return Iso3::identity();
        }
        let pivot = reference_point(o);
        let rot = Rot3::from_axis_angle(&Vec3::z_axis(), self.yaw);
        Iso3::from_parts(
            nalgebra::Translation3::from(pivot - rot * pivot + self.offset),
            rot,
        )
    }
}

/// A random jitter of an obstacle: a turn about the vertical through its reference point by
/// up to `obstacle_yaw_jitter`, then a move by up to `obstacle_jitter` per axis; none when
/// neither is set.
fn jitter_of(r: &Randomization, rng: &mut ChaCha8Rng) -> Jitter {
    let j = r.obstacle_jitter;
    let d = Vec3::new(
        if j.x > 0.0 {
            rng.random_range(-j.x..=j.x)
        } else {
            0.0
        },
        if j.y > 0.0 {
            rng.random_range(-j.y..=j.y)
        } else {
            0.0
        },
        if j.z > 0.0 {
            rng.random_range(-j.z..=j.z)
        } else {
            0.0
        },
    );
    let a = if r.obstacle_yaw_jitter > 0.0 {
        rng.random_range(-r.obstacle_yaw_jitter..=r.obstacle_yaw_jitter)
    } else {
        0.0
    };
    Jitter { offset: d, yaw: a }
}

/// An obstacle's reference point: a ball's centre, else its pose's origin (m, world).
pub fn reference_point(o: &Obstacle) -> Vec3 {
    match &o.shape {
        ObstacleShape::Ball { center, .. } => *center,
        ObstacleShape::Cuboid { pose, .. }
        | ObstacleShape::Cylinder { pose, .. }
        | ObstacleShape::Mesh { pose, .. } => pose.translation.vector,
    }
}

/// The obstacle's pose as placed: a ball's centre with no rotation, else its pose.
pub fn placed_pose(o: &Obstacle) -> Iso3 {
    match &o.shape {
        ObstacleShape::Ball { center, .. } => {
            Iso3::from_parts(nalgebra::Translation3::from(*center), Default::default())
        }
        ObstacleShape::Cuboid { pose, .. }
        | ObstacleShape::Cylinder { pose, .. }
        | ObstacleShape::Mesh { pose, .. } => *pose,
    }
}

/// `o` (with its envelopes and covering) moved by the rigid `motion` (world frame).
pub fn place(o: &Obstacle, motion: &Iso3) -> Obstacle {
    if *motion == Iso3::identity() {
        return o.clone();
    }
    let moved = |p: &Vec3| motion.transform_point(&(*p).into()).coords;
    let turned = |pose: &Iso3| motion * pose;
    let shape = match &o.shape {
        ObstacleShape::Ball { center, radius } => ObstacleShape::Ball {
            center: moved(center),
            radius: *radius,
        },
        ObstacleShape::Cuboid { pose, half_extents } => ObstacleShape::Cuboid {
            pose: turned(pose),
            half_extents: *half_extents,
        },
        ObstacleShape::Cylinder {
            pose,
            radius,
            length,
        } => ObstacleShape::Cylinder {
            pose: turned(pose),
            radius: *radius,
            length: *length,
        },
        ObstacleShape::Mesh {
            mesh,
            file,
            pose,
            collider,
            placement,
        } => {
            let mut m = (**mesh).clone();
            for v in &mut m.vertices {
                *v = moved(v);
            }
            ObstacleShape::Mesh {
                mesh: Arc::new(m),
                file: file.clone(),
                pose: turned(pose),
                collider: collider.clone(),
                placement: motion * placement,
            }
        }
    };
    let move_all = |list: &[Sphere]| -> Vec<Sphere> {
        list.iter()
            .map(|s| Sphere {
                center: moved(&s.center),
                radius: s.radius,
            })
            .collect()
    };
    Obstacle {
        name: o.name.clone(),
        shape,
        envelope: move_all(&o.envelope),
        cover: move_all(&o.cover),
        exact: o.exact,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{to_glam, to_pose};

    /// conveyor-mesh.toml and its randomization, with the obstacles also turned (up to 0.5 rad).
    fn conveyor_mesh_turning() -> (Scenario, Randomization) {
        let s = Scenario::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/conveyor-mesh.toml"
        )))
        .unwrap();
        let mut r = s.randomize.clone().unwrap();
        r.obstacle_yaw_jitter = 0.5;
        (s, r)
    }

    /// A moved cylinder moves with its envelopes: its surface stays inside the moved spheres,
    /// and its parry collider's axis ends are the pose's.
    #[test]
    fn a_moved_cylinder_moves_with_its_envelope() {
        let (_, r) = conveyor_mesh_turning();
        let pose = crate::math::iso_from_xyz_rpy([0.3, -0.3, 0.2], [0.4, 0.9, -0.2]);
        let (radius, length) = (0.05, 0.3);
        let o = Obstacle::new(
            "pipe",
            ObstacleShape::Cylinder {
                pose,
                radius,
                length,
            },
            crate::envelope::cylinder_series(&pose, radius, length, &Default::default()),
            0.01,
            0.0,
        );
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..5 {
            let moved = {
                let j = jitter_of(&r, &mut rng);
                place(&o, &j.motion(&o))
            };
            let ObstacleShape::Cylinder { pose: x, .. } = moved.shape else {
                panic!("a cylinder")
            };
            assert_ne!(x, pose);
            for i in 0..=10 {
                for k in 0..16 {
                    let a = std::f64::consts::TAU * k as f64 / 16.0;
                    let z = -0.5 * length + length * i as f64 / 10.0;
                    let p =
                        (x * nalgebra::Point3::new(radius * a.cos(), radius * a.sin(), z)).coords;
                    for (which, list) in [("envelope", &moved.envelope), ("cover", &moved.cover)] {
                        assert!(
                            list.iter().any(|sp| sp.contains(&p, 1e-12)),
                            "{p:?} outside the moved {which}"
                        );
                    }
                }
            }
            let (shape, xs) = moved.shape.to_parry().unwrap();
            for end in [-0.5, 0.5] {
                let p = (x * nalgebra::Point3::new(0.0, 0.0, end * length)).coords;
                let d = shape.distance_to_point(&to_pose(&xs), to_glam(&p), true);
                assert!(d <= 1e-12, "axis end {end}: {d} from the collider");
                let out = (x * nalgebra::Point3::new(0.0, 0.0, end * (length + 0.02))).coords;
                let d = shape.distance_to_point(&to_pose(&xs), to_glam(&out), true);
                assert!((d - 0.01).abs() <= 1e-9, "beyond end {end}: {d}");
            }
        }
    }

    /// A moved mesh keeps the collider built at load and moves its placement: distances and
    /// inside tests against it equal those against a collider built from the moved vertices.
    #[test]
    fn a_moved_mesh_collider_is_the_mesh_moved() {
        let (s, r) = conveyor_mesh_turning();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let o = &s.obstacles[0];
        let mut inside = 0;
        for _ in 0..5 {
            let moved = {
                let j = jitter_of(&r, &mut rng);
                place(o, &j.motion(o))
            };
            let ObstacleShape::Mesh {
                mesh,
                file,
                pose,
                placement,
                ..
            } = &moved.shape
            else {
                panic!("a mesh")
            };
            assert_ne!(*placement, Iso3::identity());
            let rebuilt = ObstacleShape::mesh(mesh.clone(), file.clone(), *pose).unwrap();
            let ((a, xa), (b, xb)) = (moved.shape.to_parry().unwrap(), rebuilt.to_parry().unwrap());
            let (lo, hi) = moved.shape.aabb();
            for _ in 0..200 {
                let p = Vec3::from_fn(|i, _| rng.random_range(lo[i] - 0.05..hi[i] + 0.05));
                let (pa, pb) = (
                    a.distance_to_point(&to_pose(&xa), to_glam(&p), true),
                    b.distance_to_point(&to_pose(&xb), to_glam(&p), true),
                );
                assert!((pa - pb).abs() <= 1e-12, "{pa} vs {pb}");
                let ia = a.contains_point(&to_pose(&xa), to_glam(&p));
                assert_eq!(ia, b.contains_point(&to_pose(&xb), to_glam(&p)));
                inside += ia as usize;
            }
        }
        assert!(inside > 20, "{inside} points inside");
    }
}
