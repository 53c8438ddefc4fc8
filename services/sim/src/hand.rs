//! The simulated dexterous hand (issue 11 item 1, without a task yet): the
//! Shadow-like hand of [`teleop_kinematics::hand`] built into a rapier
//! world as one reduced-coordinate multibody.
//!
//! - **Floating base**: the palm hangs from a fixed anchor on three
//!   prismatic joints (world x, y, z) and three revolute ones (z, then y,
//!   then x, after a fixed *mount* rotation: the palm's orientation is
//!   `M Rz(yaw) Ry(pitch) Rx(roll)`), all with force-based position
//!   motors (1e5 N/m, 2e3 N s/m; 2e3 N m/rad, 40 N m s/rad) that also take
//!   a feed-forward velocity. A kinematic root would ignore its target and
//!   teleporting it would shove objects (REFERENCE, "rapier3d 0.36 notes").
//!   The Euler angles are singular at a pitch of +-90 deg from the mount:
//!   a task mounts the base at its working orientation (a side grasp's,
//!   say) so its motions stay far from that; each revolute target is also
//!   taken the short way round from where the joint is.
//! - **Fingers**: every body has the frame of the matching kinematics
//!   joint (after it turned), so body poses compare directly with
//!   [`teleop_kinematics::hand::finger_frames`]. Force-based position
//!   motors (10 N m/rad, 0.1 N m s/rad, capped at 0.3 N m; the thumb
//!   0.5 N m), as the prototype that grasped a can used. J1 follows J2
//!   through a multibody DoF coupling, as the real hand's tendon couples
//!   them.
//! - **Contacts**: phalanges and the palm are capsules and a box in the
//!   hand's collision group (touching static geometry and objects, never
//!   the hand itself: multibody self-contacts and joint contacts are off,
//!   so the palm and the proximal phalanges never collide); finger
//!   friction 1.2 with the Max rule. The fingertip frames are massless:
//!   points on the distal bodies.
//! - No gravity on the hand's bodies (the base motors would hold it; off,
//!   the finger motors track without a gravity offset).

use nalgebra::{Isometry3, UnitQuaternion};
use rapier3d::prelude::*;
use teleop_kinematics::hand::{CHAINS, FINGER_JOINTS, FINGERS, HandJoint};

use crate::config::SimError;
use crate::multibody::{follow, link_ids};
use crate::world::{gripper_groups, v3};

/// Base translation motor stiffness (N/m) and damping (N s/m).
pub const BASE_LINEAR_GAINS: (f64, f64) = (1.0e5, 2.0e3);
/// Base rotation motor stiffness (N m/rad) and damping (N m s/rad).
pub const BASE_ANGULAR_GAINS: (f64, f64) = (2.0e3, 40.0);
/// Finger motor stiffness (N m/rad) and damping (N m s/rad).
pub const FINGER_GAINS: (f64, f64) = (10.0, 0.1);
/// Finger motor torque cap (N m); the thumb's is [`THUMB_MAX_TORQUE`].
pub const FINGER_MAX_TORQUE: f64 = 0.3;
/// The thumb's motor torque cap (N m).
pub const THUMB_MAX_TORQUE: f64 = 0.5;
/// Friction of the phalanges (combined with Max).
pub const FINGER_FRICTION: f64 = 1.2;
/// Phalanx capsule radius (m).
pub const PHALANX_RADIUS: f64 = 0.009;
/// Mass of each phalanx body (kg).
pub const PHALANX_MASS: f64 = 0.03;
/// Palm mass (kg).
pub const PALM_MASS: f64 = 0.35;
/// Half extents of the palm box (m): x across the knuckles, y thickness,
/// z from the wrist to the knuckles.
pub const PALM_HALF_EXTENTS: [f64; 3] = [0.045, 0.012, 0.048];
/// Mass of each of the base's five intermediate bodies (kg).
const CARRIAGE_MASS: f64 = 0.05;

/// Handles of the hand's bodies and joints in its world.
#[derive(Debug, Clone)]
pub struct SimHand {
    /// The base's fixed rotation before its three revolute joints.
    mount: UnitQuaternion<f64>,
    palm: RigidBodyHandle,
    base_joints: [MultibodyJointHandle; 6],
    /// The body each finger joint moves, in the 22-joint order.
    finger_bodies: [RigidBodyHandle; FINGER_JOINTS],
    finger_joints: [MultibodyJointHandle; FINGER_JOINTS],
}

/// Rotation taking rapier's joint axis X onto `axis`.
fn x_onto(axis: [f64; 3]) -> Rotation {
    Rotation::from_rotation_arc(Vec3::X, v3(axis).normalize())
}

/// A rapier pose as an `f64` isometry.
pub(crate) fn iso_of(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let r = p.rotation;
    Isometry3::from_parts(
        nalgebra::Translation3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            f64::from(r.w),
            f64::from(r.x),
            f64::from(r.y),
            f64::from(r.z),
        )),
    )
}

/// The base's six joint coordinates for the wrist pose `wrist` on a base
/// mounted at `mount`: translation, then yaw, pitch, roll.
fn base_coords(mount: &UnitQuaternion<f64>, wrist: &Isometry3<f64>) -> [f64; 6] {
    let t = wrist.translation.vector;
    let (roll, pitch, yaw) = (mount.inverse() * wrist.rotation).euler_angles();
    [t.x, t.y, t.z, yaw, pitch, roll]
}

/// `b - a` for angles, the short way round.
fn angle_step(a: f64, b: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (b - a + PI).rem_euclid(TAU) - PI
}

/// Axis and joint type of the base's joints.
const BASE_AXES: [([f64; 3], bool); 6] = [
    ([1.0, 0.0, 0.0], true),
    ([0.0, 1.0, 0.0], true),
    ([0.0, 0.0, 1.0], true),
    ([0.0, 0.0, 1.0], false),
    ([0.0, 1.0, 0.0], false),
    ([1.0, 0.0, 0.0], false),
];

fn motor_axis(linear: bool) -> JointAxis {
    if linear {
        JointAxis::LinX
    } else {
        JointAxis::AngX
    }
}

fn dynamic_body() -> RigidBodyBuilder {
    RigidBodyBuilder::dynamic()
        .gravity_scale(0.0)
        .can_sleep(false)
}

/// A capsule along the body's z from 0 to `length`.
fn phalanx(length: f64) -> ColliderBuilder {
    ColliderBuilder::capsule_from_endpoints(
        Vec3::ZERO,
        Vec3::new(0.0, 0.0, length as f32),
        PHALANX_RADIUS as f32,
    )
    .mass(PHALANX_MASS as f32)
    .friction(FINGER_FRICTION as f32)
    .friction_combine_rule(CoefficientCombineRule::Max)
    .collision_groups(gripper_groups())
}

/// The length of the phalanx joint `k` of a chain carries: to the next
/// joint, or to the fingertip.
fn phalanx_length(joints: &[HandJoint], k: usize, tip: f64) -> f64 {
    match joints.get(k + 1) {
        Some(next) => {
            let t = next.translation;
            (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt()
        }
        None => tip,
    }
}

impl SimHand {
    /// Builds the hand into `world` with its base mounted at `mount` (the
    /// orientation its rotation joints start from: the task's working
    /// orientation), its wrist at `wrist` (base frame) and its finger
    /// joints at `q` (clamped and coupled as the model requires: pass a
    /// coupled configuration).
    pub fn build(
        world: &mut PhysicsWorld,
        mount: UnitQuaternion<f64>,
        wrist: &Isometry3<f64>,
        q: &[f64; FINGER_JOINTS],
    ) -> Result<Self, SimError> {
        let anchor = world.insert_body(RigidBodyBuilder::fixed());
        let coords = base_coords(&mount, wrist);
        let m = mount.into_inner();
        let mount_rotation = Rotation::from_xyzw(m.i as f32, m.j as f32, m.k as f32, m.w as f32);
        let mut parent = anchor;
        let mut base_joints = Vec::with_capacity(6);
        let mut base_bodies = Vec::with_capacity(6);
        for (i, &(axis, linear)) in BASE_AXES.iter().enumerate() {
            let body = world.insert_body(dynamic_body());
            let last = i == BASE_AXES.len() - 1;
            let collider = if last {
                let h = PALM_HALF_EXTENTS.map(|v| v as f32);
                ColliderBuilder::cuboid(h[0], h[1], h[2])
                    .translation(Vec3::new(0.0, 0.0, h[2]))
                    .mass(PALM_MASS as f32)
                    .friction(FINGER_FRICTION as f32)
                    .friction_combine_rule(CoefficientCombineRule::Max)
                    .collision_groups(gripper_groups())
            } else {
                ColliderBuilder::ball(0.01)
                    .mass(CARRIAGE_MASS as f32)
                    .collision_groups(InteractionGroups::none())
            };
            world.insert_collider(collider, Some(body));
            let r = x_onto(axis);
            let (k, c) = if linear {
                BASE_LINEAR_GAINS
            } else {
                BASE_ANGULAR_GAINS
            };
            let mask = if linear {
                JointAxesMask::LOCKED_PRISMATIC_AXES
            } else {
                JointAxesMask::LOCKED_REVOLUTE_AXES
            };
            // The first revolute joint turns the mount rotation in.
            let frame1 = if i == 3 { mount_rotation * r } else { r };
            let joint = GenericJointBuilder::new(mask)
                .local_frame1(Pose::from_rotation(frame1))
                .local_frame2(Pose::from_rotation(r))
                .contacts_enabled(false)
                .motor_model(motor_axis(linear), MotorModel::ForceBased)
                .motor_position(motor_axis(linear), coords[i] as f32, k as f32, c as f32)
                .build();
            let h = world
                .insert_multibody_joint(parent, body, joint)
                .ok_or_else(|| SimError::Scene(format!("hand base joint {i} refused")))?;
            base_joints.push(h);
            base_bodies.push(body);
            parent = body;
        }
        let palm = parent;

        let mut finger_bodies = [palm; FINGER_JOINTS];
        let mut finger_joints = Vec::with_capacity(FINGER_JOINTS);
        for chain in &CHAINS {
            let joints = &chain.joints[..chain.len];
            let cap = if chain.coupled {
                FINGER_MAX_TORQUE
            } else {
                THUMB_MAX_TORQUE
            };
            let mut parent = palm;
            for (k, j) in joints.iter().enumerate() {
                let body = world.insert_body(dynamic_body());
                world.insert_collider(phalanx(phalanx_length(joints, k, chain.tip)), Some(body));
                let r = x_onto(j.axis);
                let placement = Pose::from_parts(
                    v3(j.translation),
                    Rotation::from_axis_angle(v3(j.pre_axis).normalize(), j.pre_rotation as f32),
                );
                let i = chain.first + k;
                let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                    .local_frame1(placement * Pose::from_rotation(r))
                    .local_frame2(Pose::from_rotation(r))
                    .contacts_enabled(false)
                    .limits(JointAxis::AngX, [j.min as f32, j.max as f32])
                    .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                    .motor_position(
                        JointAxis::AngX,
                        q[i] as f32,
                        FINGER_GAINS.0 as f32,
                        FINGER_GAINS.1 as f32,
                    )
                    .motor_max_force(JointAxis::AngX, cap as f32)
                    .build();
                let h = world
                    .insert_multibody_joint(parent, body, joint)
                    .ok_or_else(|| SimError::Scene(format!("hand joint {} refused", j.name)))?;
                finger_bodies[i] = body;
                finger_joints.push(h);
                parent = body;
            }
        }
        let finger_joints: [MultibodyJointHandle; FINGER_JOINTS] = finger_joints
            .try_into()
            .map_err(|_| SimError::Scene("hand joint count".to_string()))?;
        let base_joints: [MultibodyJointHandle; 6] = base_joints
            .try_into()
            .map_err(|_| SimError::Scene("hand base joint count".to_string()))?;

        // The initial configuration, as for the arm: coordinates start at
        // zero; set them as displacements, then run the multibody's forward
        // kinematics and write the poses back to the bodies.
        let (mb, _) = world
            .multibody_joints
            .get_mut(base_joints[0])
            .ok_or_else(|| SimError::Scene("hand multibody missing".to_string()))?;
        mb.set_self_contacts_enabled(false);
        for chain in CHAINS.iter().filter(|c| c.coupled) {
            let j2 = chain.first + chain.len - 2;
            follow(mb, finger_bodies[j2], finger_bodies[j2 + 1])?;
        }
        let mut disp = vec![0.0f32; mb.ndofs()];
        for (i, &body) in base_bodies.iter().enumerate() {
            disp[link_ids(mb, body)?.1] = coords[i] as f32;
        }
        for (i, &body) in finger_bodies.iter().enumerate() {
            disp[link_ids(mb, body)?.1] = q[i] as f32;
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&world.bodies, true);
        mb.update_rigid_bodies(&mut world.bodies, true);

        Ok(Self {
            mount,
            palm,
            base_joints,
            finger_bodies,
            finger_joints,
        })
    }

    /// The wrist (palm) pose.
    pub fn wrist(&self, world: &PhysicsWorld) -> Isometry3<f64> {
        iso_of(world.bodies[self.palm].position())
    }

    /// The measured finger joints (rad).
    pub fn q(&self, world: &PhysicsWorld) -> [f64; FINGER_JOINTS] {
        self.finger_joints.map(|h| joint_coord(world, h, 3))
    }

    /// The five fingertips (the distal bodies' tip points), in
    /// [`FINGERS`] order.
    pub fn fingertips(&self, world: &PhysicsWorld) -> [[f64; 3]; 5] {
        FINGERS.map(|f| {
            let chain = f.chain();
            let distal = self.finger_bodies[chain.first + chain.len - 1];
            let p = world.bodies[distal].position() * Vec3::new(0.0, 0.0, chain.tip as f32);
            [f64::from(p.x), f64::from(p.y), f64::from(p.z)]
        })
    }

    /// Sets the motor targets: the wrist pose and the 22 finger joints
    /// (coupled J1 targets follow J2's), held still.
    pub fn drive(
        &self,
        world: &mut PhysicsWorld,
        wrist: &Isometry3<f64>,
        q: &[f64; FINGER_JOINTS],
    ) {
        self.drive_toward(world, (wrist, q), (wrist, q), 1.0);
    }

    /// Sets the motor targets to `now` (wrist pose, finger joints) with the
    /// feed-forward velocity that reaches `next` in `dt` seconds: how a
    /// target moving along a segment is tracked without lag.
    pub fn drive_toward(
        &self,
        world: &mut PhysicsWorld,
        now: (&Isometry3<f64>, &[f64; FINGER_JOINTS]),
        next: (&Isometry3<f64>, &[f64; FINGER_JOINTS]),
        dt: f64,
    ) {
        let coords = base_coords(&self.mount, now.0);
        let next_coords = base_coords(&self.mount, next.0);
        for (i, &(_, linear)) in BASE_AXES.iter().enumerate() {
            let (k, c) = if linear {
                BASE_LINEAR_GAINS
            } else {
                BASE_ANGULAR_GAINS
            };
            let (target, velocity) = if linear {
                (coords[i], (next_coords[i] - coords[i]) / dt)
            } else {
                // The short way round from where the joint is: Euler angles
                // wrap at +-pi, the joint does not.
                let at = joint_coord(world, self.base_joints[i], 3);
                (
                    at + angle_step(at, coords[i]),
                    angle_step(coords[i], next_coords[i]) / dt,
                )
            };
            set_motor(
                world,
                self.base_joints[i],
                motor_axis(linear),
                (target, velocity),
                k,
                c,
            );
        }
        let mut target = *now.1;
        let mut target_next = *next.1;
        teleop_kinematics::hand::couple(&mut target);
        teleop_kinematics::hand::couple(&mut target_next);
        for (i, &h) in self.finger_joints.iter().enumerate() {
            let (k, c) = FINGER_GAINS;
            let velocity = (target_next[i] - target[i]) / dt;
            set_motor(world, h, JointAxis::AngX, (target[i], velocity), k, c);
        }
    }

    /// The measured finger joint velocities (rad/s).
    pub fn qd(&self, world: &PhysicsWorld) -> [f64; FINGER_JOINTS] {
        self.finger_joints.map(|h| {
            let (mb, id) = world.multibody_joints.get(h).expect("hand joint handle");
            let link = mb.link(id).expect("hand link");
            f64::from(mb.joint_velocity(link)[0])
        })
    }

    /// Whether `collider` is one of the hand's (palm or phalanx).
    pub fn owns_collider(&self, world: &PhysicsWorld, collider: ColliderHandle) -> bool {
        world
            .colliders
            .get(collider)
            .and_then(|c| c.parent())
            .is_some_and(|b| b == self.palm || self.finger_bodies.contains(&b))
    }

    /// The palm's body and each finger joint's body, in joint order
    /// (snapshots, contact checks).
    pub fn bodies(&self) -> (RigidBodyHandle, &[RigidBodyHandle; FINGER_JOINTS]) {
        (self.palm, &self.finger_bodies)
    }

    /// Caps the force the base's vertical translation pushes with (N): a
    /// wrist's force limit up and down, as the arm a real hand is mounted
    /// on has one. Uncapped, its 1e5 N/m spring pushes with whatever it
    /// takes to hold its height.
    pub fn limit_vertical_push(&self, world: &mut PhysicsWorld, force: f64) {
        let (mb, id) = world
            .multibody_joints
            .get_mut(self.base_joints[2])
            .expect("hand joint handle");
        mb.link_mut(id)
            .expect("hand link")
            .joint
            .data
            .set_motor_max_force(JointAxis::LinX, force as f32);
    }

    /// The pose of the body that finger joint `i` moves (its frame after
    /// the joint turned).
    pub fn finger_body_pose(&self, world: &PhysicsWorld, i: usize) -> Option<Isometry3<f64>> {
        self.finger_bodies
            .get(i)
            .map(|&b| iso_of(world.bodies[b].position()))
    }
}

/// Coordinate `k` of joint `h` (3: a revolute's angle, 0: a prismatic's
/// position).
fn joint_coord(world: &PhysicsWorld, h: MultibodyJointHandle, k: usize) -> f64 {
    let (mb, id) = world.multibody_joints.get(h).expect("hand joint handle");
    f64::from(mb.link(id).expect("hand link").joint().coords()[k])
}

/// Sets joint `h`'s motor to `(position, velocity)` targets.
fn set_motor(
    world: &mut PhysicsWorld,
    h: MultibodyJointHandle,
    axis: JointAxis,
    (target, velocity): (f64, f64),
    stiffness: f64,
    damping: f64,
) {
    let (mb, id) = world
        .multibody_joints
        .get_mut(h)
        .expect("hand joint handle");
    mb.link_mut(id).expect("hand link").joint.data.set_motor(
        axis,
        target as f32,
        velocity as f32,
        stiffness as f32,
        damping as f32,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Translation3;
    use teleop_kinematics::hand::{couple, finger_frames, fingertips};

    fn world() -> PhysicsWorld {
        let mut w = PhysicsWorld::new();
        w.gravity = Vec3::new(0.0, 0.0, -9.81);
        w.integration_parameters.dt = 1.0 / 240.0;
        w.integration_parameters.num_solver_iterations = 8;
        w
    }

    fn wrist() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(0.45, -0.05, 0.25),
            UnitQuaternion::from_euler_angles(0.4, -0.3, 0.8),
        )
    }

    /// A mount away from the identity, so its frames are exercised.
    fn mount() -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(0.3, 1.2, -0.5)
    }

    fn bent() -> [f64; FINGER_JOINTS] {
        let mut q: [f64; FINGER_JOINTS] = core::array::from_fn(|i| 0.1 + 0.02 * i as f64);
        couple(&mut q);
        q
    }

    fn close(a: [f64; 3], b: nalgebra::Point3<f64>, tol: f64) -> bool {
        ((a[0] - b.x).powi(2) + (a[1] - b.y).powi(2) + (a[2] - b.z).powi(2)).sqrt() < tol
    }

    #[test]
    fn the_built_hand_has_the_kinematics_models_frames() {
        let mut w = world();
        let q = bent();
        let hand = SimHand::build(&mut w, UnitQuaternion::identity(), &wrist(), &q).expect("hand");
        assert!((hand.wrist(&w).translation.vector - wrist().translation.vector).norm() < 1e-5);
        assert!(hand.wrist(&w).rotation.angle_to(&wrist().rotation) < 1e-5);
        let expected = fingertips(&wrist(), &q);
        for (got, want) in hand.fingertips(&w).iter().zip(&expected) {
            assert!(close(*got, *want, 1e-5), "{got:?} vs {want}");
        }
        // Every finger body has the frame of its kinematics joint.
        for f in FINGERS {
            let frames = finger_frames(&wrist(), f, &q);
            let chain = f.chain();
            for k in 0..chain.len {
                let body = hand.finger_body_pose(&w, chain.first + k).expect("body");
                let kin = frames.frames[k];
                assert!((body.translation.vector - kin.translation.vector).norm() < 1e-5);
                assert!(body.rotation.angle_to(&kin.rotation) < 1e-4);
            }
        }
        let measured = hand.q(&w);
        for i in 0..FINGER_JOINTS {
            assert!((measured[i] - q[i]).abs() < 1e-5, "joint {i}");
        }
    }

    #[test]
    fn the_motors_take_the_hand_to_a_new_wrist_pose_and_finger_shape() {
        let mut w = world();
        let hand = SimHand::build(&mut w, mount(), &wrist(), &[0.0; FINGER_JOINTS]).expect("hand");
        let q = bent();
        let mut target = wrist();
        target.translation.vector.z += 0.05;
        target.rotation =
            UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), 0.2) * target.rotation;
        hand.drive(&mut w, &target, &q);
        for _ in 0..120 {
            w.step();
        }
        let reached = hand.wrist(&w);
        let dp = (reached.translation.vector - target.translation.vector).norm();
        assert!(dp < 5e-3, "wrist {dp} m off");
        assert!(reached.rotation.angle_to(&target.rotation) < 0.02);
        let measured = hand.q(&w);
        for i in 0..FINGER_JOINTS {
            assert!(
                (measured[i] - q[i]).abs() < 0.03,
                "joint {i}: {} vs {}",
                measured[i],
                q[i]
            );
        }
        // The coupled distal joints follow their middle joints.
        for c in CHAINS.iter().filter(|c| c.coupled) {
            let j2 = c.first + c.len - 2;
            assert!((measured[j2] - measured[j2 + 1]).abs() < 1e-4);
        }
    }

    #[test]
    fn the_same_commands_give_the_same_motion() {
        let run = || {
            let mut w = world();
            let hand =
                SimHand::build(&mut w, mount(), &wrist(), &[0.0; FINGER_JOINTS]).expect("hand");
            hand.drive(&mut w, &wrist(), &bent());
            for _ in 0..60 {
                w.step();
            }
            (hand.q(&w), hand.fingertips(&w))
        };
        assert_eq!(run(), run());
    }
}
