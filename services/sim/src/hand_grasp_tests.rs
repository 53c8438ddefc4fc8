//! Evidence for the hand pick-and-place's object and grasp (issue 11 item
//! 5): a scripted wrap grasp of an upright can, friction only, aimed at
//! the can (as an operator watching it aims), over positions of the can
//! around its nominal place.
//!
//! Measured 2026-12-18 with this script (the hand's base mounted at the
//! grasp orientation, 8 solver iterations): aimed at the can, it held 25 of 25 positions on a
//! +-2 cm grid; aimed at the nominal place while the can moved (an aiming
//! error), 10-12 of 25: it tolerates about 1 cm of error toward the wrist
//! (the knuckles then strike the can) and 2 cm along the approach. The
//! earlier pinch grasp (knuckles 0.9, middle joints 0.9, the wrist 11 cm
//! behind the can) held 1-4 of 5, depending on the base's mount: the can
//! sat on the fingertips and the thumb and slid out while held.

use nalgebra::{Isometry3, Translation3, Vector3};
use rapier3d::prelude::*;
use teleop_kinematics::hand::FINGER_JOINTS;

use crate::config::SimConfig;
use crate::hand::SimHand;
use crate::hand_episode::hand_world;
use crate::tasks::hand_pick_place::{CAN_HEIGHT, can_collider, side_grasp_orientation};

/// Runs the scripted grasp on a can standing at `(0.45 + dx, dy)`, the
/// wrist placed relative to the can (4.2 cm behind it, 6 cm toward +y, so
/// the knuckles clear its far side): a 6 cm approach, the knuckles
/// (1.5 rad), then the middle joints (0.7 rad) and the thumb, a 15 cm lift
/// over 1 s and a 2 s hold. Returns the can's height at the end (m, its
/// centre; it started at 0.05).
fn grasp(dx: f64, dy: f64) -> f64 {
    let mut w = hand_world(&SimConfig::default());
    let can_at = Vector3::new(0.45 + dx, dy, 0.5 * CAN_HEIGHT);
    let can = w.insert_body(
        RigidBodyBuilder::dynamic()
            .translation(Vec3::new(can_at.x as f32, can_at.y as f32, can_at.z as f32))
            .can_sleep(false),
    );
    w.insert_collider(can_collider(), Some(can));
    let rot = side_grasp_orientation();
    let back = 0.042;
    let wrist = |back: f64, up: f64| {
        Isometry3::from_parts(
            Translation3::new(can_at.x - back, can_at.y + 0.06, 0.05 + up),
            rot,
        )
    };
    let mut q = [0.0; FINGER_JOINTS];
    let hand = SimHand::build(&mut w, rot, &wrist(back + 0.06, 0.0), &q).expect("hand");
    let steps = |w: &mut PhysicsWorld, n: usize| (0..n).for_each(|_| w.step());
    for k in 0..=20 {
        hand.drive(
            &mut w,
            &wrist(back + 0.06 * f64::from(20 - k) / 20.0, 0.0),
            &q,
        );
        steps(&mut w, 6);
    }
    // FFJ3, MFJ3, RFJ3, LFJ3 first (knuckles before the middle joints).
    for j in [1, 5, 9, 14] {
        q[j] = 1.5;
    }
    hand.drive(&mut w, &wrist(back, 0.0), &q);
    steps(&mut w, 60);
    // Then J2 (J1 follows), and the thumb over the can: THJ4, THJ1.
    for j in [2, 6, 10, 15] {
        q[j] = 0.7;
    }
    q[18] = 1.0;
    q[21] = 0.6;
    hand.drive(&mut w, &wrist(back, 0.0), &q);
    steps(&mut w, 90);
    for k in 0..=40 {
        hand.drive(&mut w, &wrist(back, 0.15 * f64::from(k) / 40.0), &q);
        steps(&mut w, 6);
    }
    steps(&mut w, 480);
    f64::from(w.bodies[can].translation().z)
}

#[test]
fn a_wrap_grasp_lifts_an_upright_can_by_friction_alone() {
    // The can at its place and 2 cm off in each direction; held means it
    // is still at least 12 of the 15 cm up after the 2 s hold.
    let offsets = [
        (0.0, 0.0),
        (0.02, 0.0),
        (-0.02, 0.0),
        (0.0, 0.02),
        (0.0, -0.02),
    ];
    let heights: Vec<f64> = offsets.iter().map(|&(dx, dy)| grasp(dx, dy)).collect();
    let held = heights.iter().filter(|&&z| z > 0.17).count();
    assert_eq!(held, 5, "held {held} of 5; can heights {heights:?}");
}
