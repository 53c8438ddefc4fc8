//! The simulated Franka Panda with its parallel gripper, shared by every
//! gripper task: building it into a world, driving its motors and reading
//! its state.
//!
//! Every rapier body of the arm has the frame of the matching Panda link
//! (the joint frames of [`teleop_kinematics::panda`]), so body poses compare
//! directly with `teleop_kinematics::fk`. The hand's colliders are attached
//! to link7 (the hand frame is link7 moved [`FLANGE_OFFSET_Z`] along z and
//! turned [`HAND_YAW`] about z); each finger is a body on a prismatic
//! multibody joint sliding along the hand's y axis (left +y, right -y).
//!
//! The two finger joints are coupled (`right = left`, a multibody DoF
//! coupling), like the single drive of the real hand; each carries a
//! force-capped velocity motor, so a closed gripper squeezes with
//! [`FINGER_MAX_FORCE`] per finger. Arm joints carry acceleration-based
//! position motors, [`ARM_ARMATURE`] and no gravity. Arm link colliders
//! exist for mass and inertia only; gripper parts never touch each other,
//! and multibody self-contacts and joint contacts are off.

use rapier3d::prelude::*;
use teleop_kinematics::panda::{
    DOF, FINGER_BASE_Z, FINGER_TRAVEL, FLANGE_OFFSET_Z, HAND_YAW, HOME, JOINT_ORIGINS, Q_MAX,
    Q_MIN, TCP_OFFSET_Z,
};

use crate::config::SimError;
use crate::multibody::{follow, link_ids};
use crate::world::{PAD_FRICTION, gripper_groups, v3, v3f};

/// Arm joint motor stiffness (acceleration based, 1/s^2).
pub const ARM_MOTOR_STIFFNESS: f64 = 1.0e4;
/// Arm joint motor damping (acceleration based, 1/s).
pub const ARM_MOTOR_DAMPING: f64 = 200.0;
/// Reflected rotor inertia added to every arm joint (kg m^2). It dominates
/// the light links' inertia, which keeps the joint-space mass matrix nearly
/// diagonal: the acceleration-based motors scale by `1 / (M^-1)_ii`, and
/// without a dominant armature the coupled modes (at HOME joints 1 and 3
/// are coaxial) got a fraction of the intended stiffness: with no armature
/// joint 1 barely followed a full-speed step, with 0.1 and 2 kg links it
/// overshot by 45% and rang for several ticks; now it overshoots by < 3%
/// and settles within two 20 Hz ticks.
pub const ARM_ARMATURE: f64 = 0.5;
/// Finger velocity motor damping (acceleration based): large, so the
/// velocity target is enforced up to the force cap.
pub const FINGER_MOTOR_DAMPING: f64 = 1.0e5;
/// Force cap of each finger motor (N): the grip force of a closed gripper.
pub const FINGER_MAX_FORCE: f64 = 20.0;
/// Proportional gain from finger position error to finger velocity target
/// (1/s). A 1 mm error already asks for 0.2 m/s, beyond the speed cap, so a
/// blocked finger pushes at [`FINGER_MAX_FORCE`]; `gain * physics_dt` < 1
/// keeps a free finger from overshooting.
pub const FINGER_GAIN: f64 = 200.0;

/// Masses (kg) given to link1..link7 (light stand-ins for the real links).
pub const LINK_MASSES: [f64; DOF] = [0.6, 0.6, 0.6, 0.6, 0.45, 0.3, 0.15];
/// Mass of the hand (kg), carried by link7's body.
pub const HAND_MASS: f64 = 0.7;
/// Mass of each finger (kg).
pub const FINGER_MASS: f64 = 0.015;
/// Half extents of each finger box (x across, y thickness, z length) (m).
/// The box spans the finger's inner face outwards and runs from the finger
/// base ([`FINGER_BASE_Z`]) to 12 mm past the TCP.
pub const FINGER_HALF_EXTENTS: [f64; 3] = [0.01, 0.006, 0.0285];
/// Half extents of the hand box (m), from the flange up to the finger bases.
pub const HAND_HALF_EXTENTS: [f64; 3] = [0.03, 0.1, 0.5 * FINGER_BASE_Z];

/// Handles of the arm's bodies and joints in its world.
#[derive(Debug, Clone, Copy)]
pub struct Arm {
    /// link1..link7 bodies.
    pub(crate) links: [RigidBodyHandle; DOF],
    /// Left and right finger bodies.
    pub(crate) fingers: [RigidBodyHandle; 2],
    /// Arm joint handles (joint i moves link i+1).
    pub(crate) arm_joints: [MultibodyJointHandle; DOF],
    /// Finger joint handles (left, right).
    pub(crate) finger_joints: [MultibodyJointHandle; 2],
    /// Finger collider handles (left, right).
    pub(crate) finger_colliders: [ColliderHandle; 2],
}

/// Where the gripper's five bodies are (world frame, m): the bodies the
/// seed's observations measure from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperBodies {
    /// link7's origin.
    pub link7: [f32; 3],
    /// The hand frame's origin (the flange).
    pub hand: [f32; 3],
    /// Left finger body origin.
    pub left_finger: [f32; 3],
    /// Right finger body origin.
    pub right_finger: [f32; 3],
    /// Tool centre point.
    pub tcp: [f32; 3],
    /// Hand / TCP orientation, unit quaternion `[x, y, z, w]`.
    pub orientation: [f32; 4],
}

impl GripperBodies {
    /// The five body positions in the seed's order: link7, hand, left
    /// finger, right finger, TCP.
    pub fn five(&self) -> [[f32; 3]; 5] {
        [
            self.link7,
            self.hand,
            self.left_finger,
            self.right_finger,
            self.tcp,
        ]
    }
}

/// Pose of the hand frame in link7's frame.
pub(crate) fn hand_in_link7() -> Pose {
    Pose::from_parts(
        Vec3::new(0.0, 0.0, FLANGE_OFFSET_Z as f32),
        Rotation::from_rotation_z(HAND_YAW as f32),
    )
}

/// Pose of the TCP frame in link7's frame.
pub(crate) fn tcp_in_link7() -> Pose {
    hand_in_link7() * Pose::from_translation(Vec3::new(0.0, 0.0, TCP_OFFSET_Z as f32))
}

/// Rotation taking the joint axis X (rapier's revolute / prismatic free
/// axis) onto z.
fn x_to_z() -> Rotation {
    Rotation::from_rotation_y(-core::f32::consts::FRAC_PI_2)
}

fn arm_link_collider(i: usize) -> ColliderBuilder {
    // A capsule from the link origin to the next joint origin (or the flange),
    // or a short one along z where the two coincide.
    let next = if i + 1 < DOF {
        v3(JOINT_ORIGINS[i + 1].translation)
    } else {
        Vec3::new(0.0, 0.0, FLANGE_OFFSET_Z as f32)
    };
    let (a, b) = if next.length() < 1e-6 {
        (Vec3::new(0.0, 0.0, -0.05), Vec3::new(0.0, 0.0, 0.05))
    } else {
        (Vec3::ZERO, next)
    };
    ColliderBuilder::capsule_from_endpoints(a, b, 0.05)
        .mass(LINK_MASSES[i] as f32)
        .collision_groups(InteractionGroups::none())
}

/// Builds the arm into `world` at [`HOME`] with the gripper `width` open.
pub(crate) fn build(world: &mut PhysicsWorld, width: f64) -> Result<Arm, SimError> {
    let gripper_groups = gripper_groups();
    // Fixed base link0, then link1..link7 on revolute multibody joints.
    let base = world.insert_body(RigidBodyBuilder::fixed());
    let mut parent = base;
    let mut links = [base; DOF];
    let mut arm_joints = Vec::with_capacity(DOF);
    for i in 0..DOF {
        let body = world.insert_body(
            RigidBodyBuilder::dynamic()
                .gravity_scale(0.0)
                .can_sleep(false),
        );
        world.insert_collider(arm_link_collider(i), Some(body));
        let o = JOINT_ORIGINS[i];
        let frame1 = Pose::from_parts(
            v3(o.translation),
            Rotation::from_rotation_x(o.rot_x as f32) * x_to_z(),
        );
        let frame2 = Pose::from_rotation(x_to_z());
        let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
            .local_frame1(frame1)
            .local_frame2(frame2)
            .contacts_enabled(false)
            .limits(JointAxis::AngX, [Q_MIN[i] as f32, Q_MAX[i] as f32])
            .motor_position(
                JointAxis::AngX,
                HOME[i] as f32,
                ARM_MOTOR_STIFFNESS as f32,
                ARM_MOTOR_DAMPING as f32,
            )
            .build();
        let h = world
            .insert_multibody_joint(parent, body, joint)
            .ok_or_else(|| SimError::Scene(format!("arm joint {} refused", i + 1)))?;
        arm_joints.push(h);
        links[i] = body;
        parent = body;
    }
    let link7 = links[DOF - 1];

    // Hand: a box on link7 spanning the flange to the finger bases.
    let hand = hand_in_link7();
    world.insert_collider(
        ColliderBuilder::cuboid(
            HAND_HALF_EXTENTS[0] as f32,
            HAND_HALF_EXTENTS[1] as f32,
            HAND_HALF_EXTENTS[2] as f32,
        )
        .position(hand * Pose::from_translation(Vec3::new(0.0, 0.0, HAND_HALF_EXTENTS[2] as f32)))
        .mass(HAND_MASS as f32)
        .collision_groups(gripper_groups),
        Some(link7),
    );

    // Fingers: prismatic along hand +y (left) and -y (right), body frames
    // keep the hand's orientation with origins at the finger bases.
    let mut fingers = [link7; 2];
    let mut finger_joints = Vec::with_capacity(2);
    let mut finger_colliders = Vec::with_capacity(2);
    for (k, sign) in [1.0f32, -1.0].into_iter().enumerate() {
        let body = world.insert_body(
            RigidBodyBuilder::dynamic()
                .gravity_scale(0.0)
                .can_sleep(false),
        );
        let fh = FINGER_HALF_EXTENTS;
        let collider = world.insert_collider(
            ColliderBuilder::cuboid(fh[0] as f32, fh[1] as f32, fh[2] as f32)
                .translation(Vec3::new(0.0, sign * fh[1] as f32, fh[2] as f32))
                .mass(FINGER_MASS as f32)
                .friction(PAD_FRICTION as f32)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .collision_groups(gripper_groups),
            Some(body),
        );
        let slide = Rotation::from_rotation_z(sign * core::f32::consts::FRAC_PI_2);
        let frame1 = hand * Pose::from_parts(Vec3::new(0.0, 0.0, FINGER_BASE_Z as f32), slide);
        let frame2 = Pose::from_rotation(slide);
        let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_PRISMATIC_AXES)
            .local_frame1(frame1)
            .local_frame2(frame2)
            .contacts_enabled(false)
            .limits(JointAxis::LinX, [0.0, FINGER_TRAVEL as f32])
            .set_motor(JointAxis::LinX, 0.0, 0.0, 0.0, FINGER_MOTOR_DAMPING as f32)
            .motor_max_force(JointAxis::LinX, FINGER_MAX_FORCE as f32)
            .build();
        let h = world
            .insert_multibody_joint(link7, body, joint)
            .ok_or_else(|| SimError::Scene("finger joint refused".to_string()))?;
        fingers[k] = body;
        finger_joints.push(h);
        finger_colliders.push(collider);
    }

    let arm_joints: [MultibodyJointHandle; DOF] = arm_joints
        .try_into()
        .map_err(|_| SimError::Scene("arm joint count".to_string()))?;
    let finger_joints: [MultibodyJointHandle; 2] = finger_joints
        .try_into()
        .map_err(|_| SimError::Scene("finger joint count".to_string()))?;
    let finger_colliders: [ColliderHandle; 2] = finger_colliders
        .try_into()
        .map_err(|_| SimError::Scene("finger collider count".to_string()))?;

    // Initial configuration: HOME and the gripper `width` open. Joint
    // coordinates start at zero; set them as displacements, then run the
    // multibody's forward kinematics and write the poses back to the bodies.
    {
        let (mb, _) = world
            .multibody_joints
            .get_mut(arm_joints[0])
            .ok_or_else(|| SimError::Scene("arm multibody missing".to_string()))?;
        mb.set_self_contacts_enabled(false);
        // The two fingers move as one (the real hand drives both through one
        // mechanism): right = left. Without it, two force-saturated fingers
        // let a squeezed object slide freely along the finger axis.
        follow(mb, fingers[0], fingers[1])?;
        let mut disp = vec![0.0f32; mb.ndofs()];
        for (i, &body) in links.iter().enumerate() {
            let (_, dof) = link_ids(mb, body)?;
            disp[dof] = HOME[i] as f32;
            mb.armature_mut()[dof] = ARM_ARMATURE as f32;
        }
        for &body in &fingers {
            disp[link_ids(mb, body)?.1] = (0.5 * width) as f32;
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&world.bodies, true);
        mb.update_rigid_bodies(&mut world.bodies, true);
    }

    Ok(Arm {
        links,
        fingers,
        arm_joints,
        finger_joints,
        finger_colliders,
    })
}

impl Arm {
    fn joint_state(world: &PhysicsWorld, h: MultibodyJointHandle, coord: usize) -> (f64, f64) {
        let (mb, id) = world.multibody_joints.get(h).expect("joint handle");
        let link = mb.link(id).expect("link");
        let q = link.joint().coords()[coord];
        let qd = mb.joint_velocity(link)[0];
        (f64::from(q), f64::from(qd))
    }

    /// Measured joint angles and velocities (rad, rad/s).
    pub fn joints(&self, world: &PhysicsWorld) -> [(f64, f64); DOF] {
        self.arm_joints.map(|h| Self::joint_state(world, h, 3))
    }

    /// Measured joint angles (rad).
    pub fn q(&self, world: &PhysicsWorld) -> [f64; DOF] {
        self.joints(world).map(|(q, _)| q)
    }

    /// Left and right finger joint positions (m).
    pub fn finger_positions(&self, world: &PhysicsWorld) -> [f64; 2] {
        self.finger_joints.map(|h| Self::joint_state(world, h, 0).0)
    }

    /// Measured gripper opening (m).
    pub fn width(&self, world: &PhysicsWorld) -> f64 {
        let d = self.finger_positions(world);
        d[0] + d[1]
    }

    /// link7's pose.
    pub fn link7_pose(&self, world: &PhysicsWorld) -> Pose {
        *world.bodies[self.links[DOF - 1]].position()
    }

    /// Where the gripper's bodies are.
    pub fn bodies(&self, world: &PhysicsWorld) -> GripperBodies {
        let l7 = self.link7_pose(world);
        let tcp = l7 * tcp_in_link7();
        let r = tcp.rotation;
        GripperBodies {
            link7: v3f(l7.translation),
            hand: v3f((l7 * hand_in_link7()).translation),
            left_finger: v3f(world.bodies[self.fingers[0]].translation()),
            right_finger: v3f(world.bodies[self.fingers[1]].translation()),
            tcp: v3f(tcp.translation),
            orientation: [r.x, r.y, r.z, r.w],
        }
    }

    /// Sets the arm's motor targets: position `target` with feed-forward
    /// velocity `velocity`, per joint.
    pub fn drive_joints(
        &self,
        world: &mut PhysicsWorld,
        target: &[f64; DOF],
        velocity: &[f64; DOF],
    ) {
        for i in 0..DOF {
            let (mb, id) = world
                .multibody_joints
                .get_mut(self.arm_joints[i])
                .expect("arm joint handle");
            mb.link_mut(id).expect("arm link").joint.data.set_motor(
                JointAxis::AngX,
                target[i] as f32,
                velocity[i] as f32,
                ARM_MOTOR_STIFFNESS as f32,
                ARM_MOTOR_DAMPING as f32,
            );
        }
    }

    /// Sets both finger motors to velocity `velocity` (m/s, opening > 0).
    pub fn drive_fingers(&self, world: &mut PhysicsWorld, velocity: f64) {
        for k in 0..2 {
            let (mb, id) = world
                .multibody_joints
                .get_mut(self.finger_joints[k])
                .expect("finger joint handle");
            mb.link_mut(id).expect("finger link").joint.data.set_motor(
                JointAxis::LinX,
                0.0,
                velocity as f32,
                0.0,
                FINGER_MOTOR_DAMPING as f32,
            );
        }
    }
}
