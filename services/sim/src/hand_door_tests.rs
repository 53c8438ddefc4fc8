//! The door's mechanism (issue 12): the latch holds the door until the
//! handle turns, the handle springs back, and a scripted hook grasp
//! opens it: fingers curled over the lever from below, the wrist turned
//! down with the lever, then swung out with the door.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use teleop_kinematics::hand::FINGER_JOINTS;

use crate::config::SimConfig;
use crate::hand_episode::HandTask;
use crate::tasks::hand_door::{
    DOOR_HALF_EXTENTS, HandDoor, SUCCESS_DOOR_ANGLE, UNLATCH_ANGLE, door_base_for_seed,
    hook_orientation,
};

fn door(seed: u64) -> HandDoor {
    let mut d = HandDoor::new(SimConfig::default()).expect("door");
    d.reset(seed);
    d
}

/// Physics steps with the task's latch, as the episode steps.
fn steps(d: &mut HandDoor, n: usize) {
    for _ in 0..n {
        d.task.before_substep(&mut d.world);
        d.world.step();
    }
}

fn seconds(d: &HandDoor, s: f64) -> usize {
    (s / f64::from(d.world.integration_parameters.dt)).round() as usize
}

#[test]
fn the_latch_holds_the_door_until_the_handle_turns_and_the_handle_springs_back() {
    let mut d = door(3);
    let base = d.door_base();
    let edge = Vec3::new(
        (base[0] - DOOR_HALF_EXTENTS[0]) as f32,
        (base[1] - 2.0 * DOOR_HALF_EXTENTS[1] + 0.02) as f32,
        0.2,
    );
    let one_second = seconds(&d, 1.0);
    assert!(
        d.handle_angle().abs() < 0.01,
        "the handle rests on its stop"
    );
    // Pull the free edge toward the hand with 5 N: the latch holds.
    let pull = Vec3::new(-5.0, 0.0, 0.0);
    d.world.bodies[d.task.door].add_force_at_point(pull, edge, true);
    steps(&mut d, one_second);
    assert!(d.is_latched());
    assert!(
        d.door_angle().abs() < 0.01,
        "door at {} rad",
        d.door_angle()
    );
    d.world.bodies[d.task.door].reset_forces(true);
    // Turn the handle down (0.3 N m against its spring): the latch lets go.
    d.world.bodies[d.task.handle].add_torque(Vec3::new(-0.3, 0.0, 0.0), true);
    steps(&mut d, one_second / 2);
    assert!(
        d.handle_angle() > UNLATCH_ANGLE,
        "handle at {}",
        d.handle_angle()
    );
    assert!(!d.is_latched());
    // The same pull now opens the door.
    d.world.bodies[d.task.door].add_force_at_point(pull, edge, true);
    steps(&mut d, one_second / 2);
    assert!(d.door_angle() > 0.2, "door at {} rad", d.door_angle());
    // Let go of both: the handle springs back, the door stays open.
    d.world.bodies[d.task.handle].reset_torques(true);
    d.world.bodies[d.task.door].reset_forces(true);
    let open = d.door_angle();
    steps(&mut d, one_second);
    assert!(d.handle_angle() < 0.02, "handle at {}", d.handle_angle());
    assert!(
        d.door_angle() >= open - 1e-3,
        "door at {} rad",
        d.door_angle()
    );
}

/// `pose` turned by `angle` about the line through `point` along `axis`.
fn turned(
    pose: &Isometry3<f64>,
    point: Vector3<f64>,
    axis: Vector3<f64>,
    angle: f64,
) -> Isometry3<f64> {
    let r = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
    let t = point + r * (pose.translation.vector - point);
    Isometry3::from_parts(Translation3::from(t), r * pose.rotation)
}

/// Scripted: hook the lever from below, turn it down by `turn` rad with
/// the wrist, then swing the wrist out with the door by `swing` rad.
/// Returns the door's angle at the end.
fn scripted_open(seed: u64, turn: f64, swing: f64) -> f64 {
    let mut d = door(seed);
    let base = d.door_base();
    let g = d.handle_grip_point().map(f64::from);
    let grip = Vector3::new(g[0], g[1], g[2]);
    let pivot = grip - Vector3::new(0.0, crate::tasks::hand_door::HANDLE_GRIP, 0.0);
    let hinge = Vector3::new(base[0], base[1], 0.0);
    let at = |dx: f64, dz: f64| {
        Isometry3::from_parts(
            Translation3::from(grip + Vector3::new(dx, 0.0, dz)),
            hook_orientation(),
        )
    };
    let hook = at(-0.03, -0.075);
    let mut q = [0.0; FINGER_JOINTS];
    // From 6 cm lower, up in front of the bar.
    for k in 0..=20 {
        let f = f64::from(k) / 20.0;
        d.hand
            .drive(&mut d.world, &at(-0.03, -0.135 + 0.06 * f), &q);
        steps(&mut d, 6);
    }
    for j in [1, 5, 9, 14] {
        q[j] = 1.5;
    }
    d.hand.drive(&mut d.world, &hook, &q);
    steps(&mut d, 60);
    for j in [2, 6, 10, 15] {
        q[j] = 0.7;
    }
    q[18] = 1.0;
    q[21] = 0.6;
    d.hand.drive(&mut d.world, &hook, &q);
    steps(&mut d, 60);
    let down = |phi: f64| turned(&hook, pivot, -Vector3::x(), phi);
    for k in 0..=40 {
        d.hand
            .drive(&mut d.world, &down(turn * f64::from(k) / 40.0), &q);
        steps(&mut d, 6);
    }
    for k in 0..=80 {
        let theta = swing * f64::from(k) / 80.0;
        d.hand.drive(
            &mut d.world,
            &turned(&down(turn), hinge, -Vector3::z(), theta),
            &q,
        );
        steps(&mut d, 6);
    }
    steps(&mut d, 60);
    d.door_angle()
}

#[test]
fn a_scripted_hook_grasp_opens_the_door() {
    // Three door places; the handle turned 0.7 rad, the wrist swung 0.8.
    let angles: Vec<f64> = [3, 4, 5]
        .iter()
        .map(|&s| scripted_open(s, 0.7, 0.8))
        .collect();
    assert!(
        angles.iter().all(|&a| a > SUCCESS_DOOR_ANGLE),
        "door angles {angles:?}"
    );
    // The same pull without turning the handle: the latch holds.
    let shut = scripted_open(3, 0.0, 0.8);
    assert!(shut.abs() < 0.01, "door at {shut} rad");
}

#[test]
fn the_door_base_is_drawn_in_its_square() {
    let side = f64::from(
        shared_types::TaskId::HandArticulated
            .spec()
            .randomisation_side,
    );
    let mut seen = Vec::new();
    for seed in 0..40 {
        let d = door(seed);
        let b = d.door_base();
        assert_eq!(b, door_base_for_seed(seed));
        let n = crate::tasks::hand_door::DOOR_NOMINAL;
        assert!((b[0] - n[0]).abs() <= side / 2.0 && (b[1] - n[1]).abs() <= side / 2.0);
        seen.push(b);
    }
    let spread = |k: usize| {
        let v: Vec<f64> = seen.iter().map(|b| b[k]).collect();
        v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
    };
    assert!(spread(0) > 0.3 && spread(1) > 0.3, "bases {seen:?}");
}

#[test]
fn the_door_observation_is_the_catalog_layout() {
    use crate::task::SimTask;
    let d = door(7);
    let spec = shared_types::TaskId::HandArticulated.spec();
    let mut obs = vec![0.0f32; spec.observation_dim];
    SimTask::observe(&d, &mut obs);
    let field = |name: &str| {
        let f = spec.observation_field(name).expect("field");
        obs[f.range()].to_vec()
    };
    assert_eq!(field("handle_position"), d.handle_grip_point().to_vec());
    assert_eq!(
        field("wrist_position"),
        SimTask::robot_state(&d).tcp_position.to_vec()
    );
    let base = d.door_base().map(|v| v as f32);
    assert_eq!(field("door_base_position"), base.to_vec());
    // At rest, shut, the handle and the door are not turned.
    for name in ["handle_orientation", "door_base_orientation"] {
        let q = field(name);
        assert!((q[3] - 1.0).abs() < 1e-3, "{name} {q:?}");
    }
    // The grip point: on the bar, in front of the door, at its height.
    let g = d.handle_grip_point();
    assert!(f64::from(g[0]) < base[0] as f64 - DOOR_HALF_EXTENTS[0]);
    assert!((f64::from(g[2]) - crate::tasks::hand_door::HANDLE_HEIGHT).abs() < 0.01);
}
