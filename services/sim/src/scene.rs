//! The rapier scene: Panda multibody with a parallel gripper, table, cube and
//! container, plus the geometry and physics constants that define them.
//!
//! World frame = robot base frame, z up, table top at z = 0. Every rapier
//! body of the arm has the frame of the matching Panda link (the joint frames
//! of [`teleop_kinematics::panda`]), so body poses compare directly with
//! `teleop_kinematics::fk`. The hand's colliders are attached to link7 (the
//! hand frame is link7 moved [`FLANGE_OFFSET_Z`] along z and turned
//! [`HAND_YAW`] about z); each finger is a body on a prismatic multibody
//! joint sliding along the hand's y axis (left +y, right -y).
//!
//! The two finger joints are coupled (`right = left`, a multibody DoF
//! coupling), like the single drive of the real hand; each carries a
//! force-capped velocity motor, so a closed gripper squeezes with
//! [`FINGER_MAX_FORCE`] per finger. Arm joints carry acceleration-based
//! position motors, [`ARM_ARMATURE`] and no gravity.
//!
//! Only the hand, the fingers, the cube, the table and the container collide
//! (collision groups): arm link colliders exist for mass and inertia only,
//! gripper parts never touch each other, and multibody self-contacts and joint
//! contacts are off.
//!
//! Layout: the cube starts within x 0.45..0.55, y -0.20..-0.10 (seeded), the
//! container (14 x 14 cm inside, floor 1 cm, walls 4 cm above the floor) is
//! centred at (0.50, 0.20). Both lie 0.5 m in front of the base, reached
//! top-down with the hand's orientation at HOME (fingers along world x), far
//! from the joint limits.

use rapier3d::prelude::*;
use teleop_kinematics::panda::{
    DOF, FINGER_BASE_Z, FINGER_TRAVEL, FLANGE_OFFSET_Z, HAND_YAW, HOME, JOINT_ORIGINS, Q_MAX,
    Q_MIN, TCP_OFFSET_Z,
};

use crate::config::{PickPlaceConfig, SimError};

/// Edge length of the cube (m).
pub const CUBE_SIZE: f64 = 0.05;
/// Mass of the cube (kg).
pub const CUBE_MASS: f64 = 0.1;
/// Nominal cube start (centre), before randomisation (m).
pub const CUBE_NOMINAL_START: [f64; 3] = [0.50, -0.15, 0.5 * CUBE_SIZE];
/// The cube start is drawn uniformly within +- this of the nominal x and y (m).
pub const CUBE_START_HALF_RANGE: f64 = 0.05;

/// Container centre on the table (m); its floor bottom is at z = 0.
pub const CONTAINER_CENTRE: [f64; 3] = [0.50, 0.20, 0.0];
/// Inner side of the (square) container footprint (m).
pub const CONTAINER_INNER_SIZE: f64 = 0.14;
/// Thickness of the container walls (m).
pub const CONTAINER_WALL_THICKNESS: f64 = 0.01;
/// Thickness of the container floor (m): its top is at this height.
pub const CONTAINER_FLOOR_THICKNESS: f64 = 0.01;
/// Height of the walls above the floor top (m).
pub const CONTAINER_WALL_HEIGHT: f64 = 0.04;
/// World z of the wall tops (m).
pub const CONTAINER_WALL_TOP_Z: f64 = CONTAINER_FLOOR_THICKNESS + CONTAINER_WALL_HEIGHT;
/// Task target: the container centre at cube-resting height (m).
pub const TARGET_POSITION: [f64; 3] = [
    CONTAINER_CENTRE[0],
    CONTAINER_CENTRE[1],
    CONTAINER_FLOOR_THICKNESS + 0.5 * CUBE_SIZE,
];

/// Friction coefficient of the finger pads and the cube (combined with Max).
pub const PAD_FRICTION: f64 = 1.0;
/// Contact softness natural frequency (Hz); static contacts use twice this.
pub const CONTACT_NATURAL_FREQUENCY: f64 = 300.0;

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

/// World membership of static geometry (table and container).
const GROUP_STATIC: Group = Group::GROUP_1;
/// Membership of the cube.
const GROUP_CUBE: Group = Group::GROUP_2;
/// Membership of the hand and fingers.
const GROUP_GRIPPER: Group = Group::GROUP_3;

/// Handles of everything [`crate::PickPlace`] reads or drives.
pub(crate) struct Scene {
    pub world: PhysicsWorld,
    /// link1..link7 bodies.
    pub links: [RigidBodyHandle; DOF],
    /// Left and right finger bodies.
    pub fingers: [RigidBodyHandle; 2],
    /// Arm joint handles (joint i moves link i+1).
    pub arm_joints: [MultibodyJointHandle; DOF],
    /// Finger joint handles (left, right).
    pub finger_joints: [MultibodyJointHandle; 2],
    /// Finger collider handles (left, right).
    pub finger_colliders: [ColliderHandle; 2],
    pub cube: RigidBodyHandle,
    pub cube_collider: ColliderHandle,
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

fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32)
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

/// Builds the world with the arm at [`HOME`], the gripper open and the cube
/// at rest at `cube_start`.
pub(crate) fn build(config: &PickPlaceConfig, cube_start: [f64; 3]) -> Result<Scene, SimError> {
    let mut world = PhysicsWorld::new();
    world.gravity = Vec3::new(0.0, 0.0, -9.81);
    let ip = &mut world.integration_parameters;
    ip.dt = config.effective_physics_dt() as f32;
    ip.num_solver_iterations = config.solver_iterations;
    ip.contact_softness.natural_frequency = CONTACT_NATURAL_FREQUENCY as f32;
    ip.static_contact_softness.natural_frequency = 2.0 * CONTACT_NATURAL_FREQUENCY as f32;
    ip.friction_model = FrictionModel::Coulomb;
    // Recycled contacts can be up to 5 cm stale: far too coarse at gripper scale.
    ip.contact_recycling = false;

    let static_groups = InteractionGroups::new(
        GROUP_STATIC,
        GROUP_CUBE | GROUP_GRIPPER,
        InteractionTestMode::And,
    );
    let cube_groups = InteractionGroups::new(
        GROUP_CUBE,
        GROUP_STATIC | GROUP_GRIPPER,
        InteractionTestMode::And,
    );
    let gripper_groups = InteractionGroups::new(
        GROUP_GRIPPER,
        GROUP_STATIC | GROUP_CUBE,
        InteractionTestMode::And,
    );

    // Table: 1.2 x 1.2 m slab, top at z = 0.
    world.insert(
        RigidBodyBuilder::fixed().translation(Vec3::new(0.4, 0.0, -0.025)),
        ColliderBuilder::cuboid(0.6, 0.6, 0.025).collision_groups(static_groups),
    );

    // Container: floor and four walls on one fixed body.
    let container = world.insert_body(RigidBodyBuilder::fixed().translation(v3(CONTAINER_CENTRE)));
    let inner = 0.5 * CONTAINER_INNER_SIZE as f32;
    let wt = CONTAINER_WALL_THICKNESS as f32;
    let ft = CONTAINER_FLOOR_THICKNESS as f32;
    let wall_top = CONTAINER_WALL_TOP_Z as f32;
    let outer = inner + wt;
    world.insert_collider(
        ColliderBuilder::cuboid(outer, outer, 0.5 * ft)
            .translation(Vec3::new(0.0, 0.0, 0.5 * ft))
            .collision_groups(static_groups),
        Some(container),
    );
    let wall_hz = 0.5 * (wall_top - ft);
    let wall_cz = ft + wall_hz;
    for (hx, hy, cx, cy) in [
        (0.5 * wt, outer, inner + 0.5 * wt, 0.0),
        (0.5 * wt, outer, -(inner + 0.5 * wt), 0.0),
        (inner, 0.5 * wt, 0.0, inner + 0.5 * wt),
        (inner, 0.5 * wt, 0.0, -(inner + 0.5 * wt)),
    ] {
        world.insert_collider(
            ColliderBuilder::cuboid(hx, hy, wall_hz)
                .translation(Vec3::new(cx, cy, wall_cz))
                .collision_groups(static_groups),
            Some(container),
        );
    }

    // Cube.
    let half = 0.5 * CUBE_SIZE as f32;
    let (cube, cube_collider) = world.insert(
        RigidBodyBuilder::dynamic()
            .translation(v3(cube_start))
            .can_sleep(false),
        ColliderBuilder::cuboid(half, half, half)
            .mass(CUBE_MASS as f32)
            .friction(PAD_FRICTION as f32)
            .friction_combine_rule(CoefficientCombineRule::Max)
            .collision_groups(cube_groups),
    );

    // Arm: fixed base link0, then link1..link7 on revolute multibody joints.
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

    // Initial configuration: HOME and the gripper open. Joint coordinates
    // start at zero; set them as displacements, then run the multibody's
    // forward kinematics and write the poses back to the bodies.
    {
        let (mb, _) = world
            .multibody_joints
            .get_mut(arm_joints[0])
            .ok_or_else(|| SimError::Scene("arm multibody missing".to_string()))?;
        mb.set_self_contacts_enabled(false);
        // The two fingers move as one (the real hand drives both through one
        // mechanism): right = left. Without it, two force-saturated fingers
        // let the squeezed cube slide freely along the finger axis.
        let link_id = |mb: &Multibody, body| {
            mb.links()
                .find(|l| l.rigid_body_handle() == body)
                .map(|l| l.link_id())
                .ok_or_else(|| SimError::Scene("finger link not in multibody".to_string()))
        };
        let left_id = link_id(mb, fingers[0])?;
        let right_id = link_id(mb, fingers[1])?;
        mb.add_dof_coupling(MultibodyDofCoupling {
            link1: left_id,
            dof1: 0,
            axis1: 0,
            link2: right_id,
            dof2: 0,
            axis2: 0,
            coeff: 1.0,
            offset: 0.0,
        });
        let mut disp = vec![0.0f32; mb.ndofs()];
        for (i, &body) in links.iter().enumerate() {
            let dof = assembly_id(mb, body)?;
            disp[dof] = HOME[i] as f32;
            mb.armature_mut()[dof] = ARM_ARMATURE as f32;
        }
        for &body in &fingers {
            disp[assembly_id(mb, body)?] = FINGER_TRAVEL as f32;
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&world.bodies, true);
        mb.update_rigid_bodies(&mut world.bodies, true);
    }

    Ok(Scene {
        world,
        links,
        fingers,
        arm_joints,
        finger_joints,
        finger_colliders,
        cube,
        cube_collider,
    })
}

fn assembly_id(mb: &Multibody, body: RigidBodyHandle) -> Result<usize, SimError> {
    mb.links()
        .find(|l| l.rigid_body_handle() == body)
        .map(|l| l.assembly_id())
        .ok_or_else(|| SimError::Scene("link not in multibody".to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: calling `detect_collisions` on the freshly built world
    /// (before the first step) left every body out of the active set, so
    /// nothing ever moved. The world must simulate from its first step.
    #[test]
    fn bodies_are_simulated_from_the_first_step() {
        let cfg = PickPlaceConfig::default();
        let mut s = build(&cfg, [0.5, -0.15, 0.2]).unwrap();
        for _ in 0..24 {
            s.world.step();
        }
        let z = s.world.bodies[s.cube].translation().z;
        assert!(z < 0.19, "a cube dropped from 0.2 m is still at z = {z}");
        assert!(s.world.active_bodies().count() >= 10);
    }

    #[test]
    fn initial_pose_matches_home() {
        let s = build(&PickPlaceConfig::default(), CUBE_NOMINAL_START).unwrap();
        for (i, &h) in s.arm_joints.iter().enumerate() {
            let (mb, id) = s.world.multibody_joints.get(h).unwrap();
            let q = mb.link(id).unwrap().joint().coords()[3];
            assert!((f64::from(q) - HOME[i]).abs() < 1e-6, "joint {i}");
        }
        for &h in &s.finger_joints {
            let (mb, id) = s.world.multibody_joints.get(h).unwrap();
            let d = mb.link(id).unwrap().joint().coords()[0];
            assert!((f64::from(d) - FINGER_TRAVEL).abs() < 1e-7);
        }
    }
}
