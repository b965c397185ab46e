//! The physics world (rapier3d-f64): the arm as a reduced-coordinate multibody with a fixed
//! base, PD joint motors, the true obstacles and a floor (sensors in no interaction group:
//! they exert no force and cost no narrow phase, so the arm moves as its motors drive it and
//! the exact checker finds every contact). Gravity along world -z.
//!
//! Built from the [`RobotModel`] (the URDF): one dynamic body per link with its URDF inertia,
//! revolute multibody joints whose free axis (rapier's X) is turned onto the URDF joint axis,
//! joint limits from the URDF. Links hung on fixed joints with neither geometry nor mass
//! (`tool0`) get no body. The links carry no colliders: nothing in this world touches them
//! (the obstacles and floor are sensors, multibody self-contacts are off because overlapping
//! link shapes at the joints make the solver diverge), and the exact checker judges the link
//! geometry itself; as colliders their bounding boxes were recomputed every step for nothing
//! (7 % of a step).
//!
//! Motors: force-based PD on every joint, `tau = k (q_ref - q) + c (qd_ref - qd)`.
//! Time step: [`PhysicsConfig::dt`], default 1/200 s, allowed 1e-4 to 1/60 s.

use crate::math::{DOF, Iso3, Joints, Vec3, from_pose, to_glam, to_pose};
use crate::params::{CheckResult, ParamError};
use crate::robot::model::LinkJoint;
use crate::robot::{KinematicsData, RobotModel};
use crate::scene::Obstacle;
use rapier3d_f64::prelude::*;

/// Settings of the physics world.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicsConfig {
    /// Time step, s (default 1/200: the longest whose tracking error stays under 0.005 rad
    /// on the shipped scenarios with a margin, 0.0039 at worst measured; allowed
    /// [`DT_RANGE`]).
    pub dt: f64,
    /// Motor stiffness, N m / rad.
    pub stiffness: f64,
    /// Motor damping, N m s / rad.
    pub damping: f64,
    /// Gravity on (-9.81 m/s^2 along world z).
    pub gravity: bool,
    /// Solver iterations per step.
    pub solver_iterations: usize,
}

/// Allowed time steps, s.
pub const DT_RANGE: (f64, f64) = (1e-4, 1.0 / 60.0);

impl Default for PhysicsConfig {
    fn default() -> Self {
        PhysicsConfig {
            dt: 1.0 / 200.0,
            stiffness: 1e6,
            damping: 2000.0,
            gravity: true,
            solver_iterations: 1,
        }
    }
}

impl PhysicsConfig {
    /// `Err` for the first value out of range.
    pub fn check(&self) -> CheckResult {
        if !(self.dt >= DT_RANGE.0 && self.dt <= DT_RANGE.1) {
            return Err(ParamError::new(
                "dt",
                format!(
                    "must lie in [{}, {:.5}] s, got {}",
                    DT_RANGE.0, DT_RANGE.1, self.dt
                ),
            ));
        }
        if !(self.stiffness.is_finite() && self.stiffness > 0.0) {
            return Err(ParamError::new(
                "stiffness",
                format!("must be > 0, got {}", self.stiffness),
            ));
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err(ParamError::new(
                "damping",
                format!("must be >= 0, got {}", self.damping),
            ));
        }
        if self.solver_iterations == 0 || self.solver_iterations > 100 {
            return Err(ParamError::new(
                "solver_iterations",
                format!("must lie in 1..=100, got {}", self.solver_iterations),
            ));
        }
        Ok(())
    }
}

/// The rapier world with the arm in it.
pub struct PhysicsWorld {
    world: rapier3d_f64::pipeline::PhysicsWorld,
    joints: [MultibodyJointHandle; DOF],
    bodies: Vec<Option<RigidBodyHandle>>,
    cfg: PhysicsConfig,
}

/// Rotation taking rapier's free revolute axis (X) onto the URDF axis `a` (unit).
fn x_to_axis(a: &Vec3) -> crate::math::Rot3 {
    crate::math::Rot3::rotation_between(&Vec3::x(), a).unwrap_or_else(|| {
        // a = -x: half a turn about z.
        crate::math::Rot3::from_axis_angle(&Vec3::z_axis(), std::f64::consts::PI)
    })
}

impl PhysicsWorld {
    /// Build the world with the arm at `q0` (at rest) among `obstacles`, over a floor at z = 0.
    pub fn new(
        robot: &RobotModel,
        obstacles: &[Obstacle],
        q0: &Joints,
        cfg: PhysicsConfig,
    ) -> Result<Self, String> {
        cfg.check().map_err(|e| e.within("physics").to_string())?;
        let mut world = rapier3d_f64::pipeline::PhysicsWorld::new();
        world.gravity = if cfg.gravity {
            Vector::new(0.0, 0.0, -9.81)
        } else {
            Vector::ZERO
        };
        world.integration_parameters.dt = cfg.dt;
        world.integration_parameters.num_solver_iterations = cfg.solver_iterations;
        // Bodies at q = 0 (the joint coordinates start at 0), then moved to q0.
        let mut kin = KinematicsData::new(robot);
        forward_kinematics_zero(robot, &mut kin);
        let mut body_of: Vec<Option<RigidBodyHandle>> = vec![None; robot.links.len()];
        // Pose of each link in the frame of the body it rides on (itself, or an ancestor
        // through fixed joints without a body of their own).
        let mut joints: Vec<MultibodyJointHandle> = Vec::with_capacity(DOF);
        for (i, link) in robot.links.iter().enumerate() {
            let has_body = matches!(link.joint, LinkJoint::Root | LinkJoint::Revolute(_))
                || !link.collision.is_empty()
                || link.inertial.is_some();
            if !has_body {
                continue;
            }
            let x_wl = kin.x_wl[i];
            let builder = if link.joint == LinkJoint::Root {
                RigidBodyBuilder::fixed()
            } else {
                RigidBodyBuilder::dynamic()
            };
            let mut builder = builder.pose(to_pose(&x_wl)).can_sleep(false);
            if let Some(inr) = &link.inertial {
                let [ixx, iyy, izz, ixy, ixz, iyz] = inr.inertia;
                let m3 = nalgebra::Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
                // Inertia in the link frame: rotate the inertia frame's tensor.
                let r = inr.x_li.rotation.matrix();
                let m_l = r * m3 * r.transpose();
                let eig = m_l.symmetric_eigen();
                let mut frame = eig.eigenvectors;
                if frame.determinant() < 0.0 {
                    frame.column_mut(2).neg_mut();
                }
                let q = crate::math::Quat::from_matrix(&frame);
                let principal = Vec3::new(
                    eig.eigenvalues[0].max(1e-9),
                    eig.eigenvalues[1].max(1e-9),
                    eig.eigenvalues[2].max(1e-9),
                );
                let rot: rapier3d_f64::math::Rotation = nalgebra::UnitQuaternion::from(q).into();
                let mp = MassProperties::with_principal_inertia_frame(
                    to_glam(&inr.com),
                    inr.mass.max(1e-6),
                    to_glam(&principal),
                    rot,
                );
                builder = builder.additional_mass_properties(mp);
            } else if link.joint != LinkJoint::Root {
                builder = builder.additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    0.01,
                    Vector::splat(1e-6),
                ));
            }
            let h = world.insert_body(builder);
            body_of[i] = Some(h);
            let Some(parent) = link.parent else { continue };
            // The body the parent rides on, and the parent's pose in it.
            let (pb, x_bp) = body_and_offset(robot, &body_of, parent);
            let pb = pb.ok_or("a link hangs from a link with no body")?;
            let x_b_j = x_bp * link.x_pj;
            let joint: GenericJoint = match link.joint {
                LinkJoint::Revolute(j) => {
                    let jt = &robot.joints[j];
                    let rx = Iso3::from_parts(Default::default(), x_to_axis(&jt.axis));
                    GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                        .local_frame1(to_pose(&(x_b_j * rx)))
                        .local_frame2(to_pose(&rx))
                        .limits(JointAxis::AngX, [jt.lower, jt.upper])
                        .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                        .contacts_enabled(false)
                        .build()
                }
                _ => GenericJointBuilder::new(JointAxesMask::LOCKED_FIXED_AXES)
                    .local_frame1(to_pose(&x_b_j))
                    .local_frame2(to_pose(&Iso3::identity()))
                    .contacts_enabled(false)
                    .build(),
            };
            let jh = world
                .insert_multibody_joint(pb, h, joint)
                .ok_or("rapier refused a joint (a cycle?)")?;
            if matches!(link.joint, LinkJoint::Revolute(_)) {
                joints.push(jh);
            }
        }
        let joints: [MultibodyJointHandle; DOF] = joints
            .try_into()
            .map_err(|_| "expected 6 revolute joints".to_string())?;
        // Obstacles and floor: fixed sensor colliders, which exert no force. Solid ones made
        // rapier's contacts (which act before the shapes meet) deflect an arm about to touch
        // them while keeping it a fraction of a millimetre clear, so that the exact check of
        // the executed states saw no contact; as sensors they let the arm move as its motors
        // drive it, and the exact checker finds the contact. In no interaction group: nothing
        // reads a sensor's intersections, and computing them each step (rapier's narrow
        // phase against the UR5 gripper's 40,000-triangle meshes) took 95 % of a physics
        // trial.
        for o in obstacles {
            let (shape, x) = o.shape.to_parry()?;
            world.insert_collider(
                ColliderBuilder::new(shape)
                    .position(to_pose(&x))
                    .sensor(true)
                    .collision_groups(InteractionGroups::none()),
                None,
            );
        }
        world.insert_collider(
            ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(Vector::Z))
                .sensor(true)
                .collision_groups(InteractionGroups::none()),
            None,
        );
        let mut pw = PhysicsWorld {
            world,
            joints,
            bodies: body_of,
            cfg,
        };
        pw.reset(q0);
        pw.set_targets(q0, &Joints::zeros());
        Ok(pw)
    }

    /// Put the arm at `q` at rest.
    pub fn reset(&mut self, q: &Joints) {
        // Link ids of the joints within the multibody (one multibody: the arm).
        let mut ids = [0usize; DOF];
        for (j, h) in self.joints.iter().enumerate() {
            if let Some((_, link)) = self.world.multibody_joints.get(*h) {
                ids[j] = link;
            }
        }
        let Some((mb, _)) = self.world.multibody_joints.get_mut(self.joints[0]) else {
            return;
        };
        mb.set_self_contacts_enabled(false);
        // Settles the root type (fixed) and with it the dof layout.
        mb.forward_kinematics(&self.world.bodies, true);
        let mut disp = vec![0.0; mb.ndofs()];
        for (j, id) in ids.iter().enumerate() {
            if let Some(l) = mb.link(*id) {
                let a = l.assembly_id();
                if a < disp.len() {
                    disp[a] = q[j] - l.joint().coords()[3];
                }
            }
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
    }

    /// Set the motor targets (rad, rad/s).
    pub fn set_targets(&mut self, q: &Joints, qd: &Joints) {
        let (k, c) = (self.cfg.stiffness, self.cfg.damping);
        for (j, h) in self.joints.iter().enumerate() {
            if let Some((mb, link)) = self.world.multibody_joints.get_mut(*h)
                && let Some(l) = mb.link_mut(link)
            {
                l.joint.data.set_motor(JointAxis::AngX, q[j], qd[j], k, c);
            }
        }
    }

    /// Advance one time step.
    pub fn step(&mut self) {
        self.world.step();
    }

    /// Joint positions and velocities (rad, rad/s).
    pub fn joints_state(&self) -> (Joints, Joints) {
        let mut q = Joints::zeros();
        let mut qd = Joints::zeros();
        for (j, h) in self.joints.iter().enumerate() {
            if let Some((mb, link)) = self.world.multibody_joints.get(*h)
                && let Some(l) = mb.link(link)
            {
                q[j] = l.joint().coords()[3];
                qd[j] = mb.joint_velocity(l)[0];
            }
        }
        (q, qd)
    }

    /// World pose of link `link` as rapier has it (None for links without a body).
    pub fn link_pose(&self, link: usize) -> Option<Iso3> {
        let h = (*self.bodies.get(link)?)?;
        Some(from_pose(self.world.bodies.get(h)?.position()))
    }

    /// The configuration in use.
    pub fn config(&self) -> &PhysicsConfig {
        &self.cfg
    }

    /// Handles of every body and the rapier world, for inspection.
    pub fn rapier(&self) -> &rapier3d_f64::pipeline::PhysicsWorld {
        &self.world
    }
}

/// Forward kinematics at q = 0.
fn forward_kinematics_zero(robot: &RobotModel, kin: &mut KinematicsData) {
    crate::robot::kinematics::forward_kinematics(robot, kin, &Joints::zeros());
}

/// The body a link rides on (itself or the nearest ancestor with a body, through fixed
/// joints) and the link's pose in that body's frame.
fn body_and_offset(
    robot: &RobotModel,
    body_of: &[Option<RigidBodyHandle>],
    link: usize,
) -> (Option<RigidBodyHandle>, Iso3) {
    let mut x = Iso3::identity();
    let mut cur = link;
    loop {
        if let Some(b) = body_of[cur] {
            return (Some(b), x);
        }
        let l = &robot.links[cur];
        x = l.x_pj * x;
        match l.parent {
            Some(p) => cur = p,
            None => return (None, x),
        }
    }
}
