//! The surrogate's hand when it operates the dexterous hand: a one-value
//! closure (0 open, 1 closed round a can) turned into a finger shape and
//! the fingertip positions a hand tracker would report. The operator's
//! hand is taken to be the robot hand's size (ik-blend's `hand_scale` 1).
//!
//! The closure is a wrap synergy in two stages, as the prototypes that
//! held a can found it had to be: from a relaxed open hand, the knuckles
//! (J3) close first, over the first half; then the middle joints (J2,
//! with J1 coupled) and the thumb over the can (THJ4, THJ1), over the
//! second half.

use nalgebra::{Isometry3, Point3, Vector3};
use teleop_kinematics::hand::{FINGER_JOINTS, couple, fingertips};

/// Knuckle flexion when closed (rad).
const KNUCKLES: f64 = 1.5;
/// Middle joint flexion when closed (rad).
const MIDDLE: f64 = 0.7;
/// THJ4 (the thumb over the palm) when closed (rad).
const THUMB_OVER: f64 = 1.0;
/// THJ1 (the thumb's distal joint) when closed (rad).
const THUMB_TIP: f64 = 0.6;
/// A relaxed open hand: knuckles and middle joints slightly bent. A
/// straight finger is at the edge of its reach, where the fingertip IK is
/// singular and tracker noise would swing it.
const RELAXED_KNUCKLES: f64 = 0.15;
/// The relaxed middle joints (rad).
const RELAXED_MIDDLE: f64 = 0.25;
/// How fast a person closes or opens the hand (closure per second).
pub const CLOSURE_RATE: f64 = 2.0;
/// How long closing or opening the hand takes (s).
pub const HAND_MOTION_TIME: f64 = 1.0 / CLOSURE_RATE;

/// The finger joints of `closure` (clamped to 0..1).
pub fn finger_shape(closure: f64) -> [f64; FINGER_JOINTS] {
    let c = closure.clamp(0.0, 1.0);
    let first = (2.0 * c).min(1.0);
    let second = (2.0 * c - 1.0).max(0.0);
    let mut q = [0.0; FINGER_JOINTS];
    // FFJ3, MFJ3, RFJ3, LFJ3, then the J2 after each.
    for j in [1, 5, 9, 14] {
        q[j] = RELAXED_KNUCKLES + (KNUCKLES - RELAXED_KNUCKLES) * first;
        q[j + 1] = RELAXED_MIDDLE + (MIDDLE - RELAXED_MIDDLE) * second;
    }
    q[18] = THUMB_OVER * second;
    q[21] = THUMB_TIP * second;
    couple(&mut q);
    q
}

/// The five fingertips of `closure` in the wrist's frame (m).
pub fn local_fingertips(closure: f64) -> [Vector3<f64>; 5] {
    fingertips(&Isometry3::identity(), &finger_shape(closure)).map(|p: Point3<f64>| p.coords)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_knuckles_close_before_the_middle_joints_and_the_thumb() {
        let open = finger_shape(0.0);
        assert!(open[1] == RELAXED_KNUCKLES && open[2] == RELAXED_MIDDLE && open[18] == 0.0);
        let half = finger_shape(0.5);
        assert!((half[1] - KNUCKLES).abs() < 1e-12 && half[2] == RELAXED_MIDDLE);
        assert!(half[18] == 0.0);
        let closed = finger_shape(1.0);
        assert!((closed[2] - MIDDLE).abs() < 1e-12 && (closed[3] - MIDDLE).abs() < 1e-12);
        assert!((closed[18] - THUMB_OVER).abs() < 1e-12);
        // The fingertips move toward the palm's front (-y) as it closes.
        let open = local_fingertips(0.0);
        let shut = local_fingertips(1.0);
        assert!(
            shut[0].y < open[0].y - 0.03,
            "{:?} -> {:?}",
            open[0],
            shut[0]
        );
    }
}
