//! The Franka Emika Panda: joint frames, limits and the gripper geometry.
//!
//! Every joint turns about the local z axis of its frame. The frame of joint
//! `i` is reached from the frame of joint `i - 1` (or the base) by
//! [`JointOrigin::translation`] followed by a rotation of
//! [`JointOrigin::rot_x`] about x. These are the public modified-DH values of
//! the arm (see `shared/REFERENCE.md`), written as child-to-parent offsets.

use core::f64::consts::{FRAC_PI_2, FRAC_PI_4};

/// Number of arm joints.
pub const DOF: usize = 7;

/// Offset of one joint frame from its parent frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointOrigin {
    /// Translation in the parent frame (m).
    pub translation: [f64; 3],
    /// Rotation about the parent's x axis applied after the translation (rad).
    pub rot_x: f64,
}

/// Joint frames of link1..link7, each relative to the previous one.
pub const JOINT_ORIGINS: [JointOrigin; DOF] = [
    JointOrigin {
        translation: [0.0, 0.0, 0.333],
        rot_x: 0.0,
    },
    JointOrigin {
        translation: [0.0, 0.0, 0.0],
        rot_x: -FRAC_PI_2,
    },
    JointOrigin {
        translation: [0.0, -0.316, 0.0],
        rot_x: FRAC_PI_2,
    },
    JointOrigin {
        translation: [0.0825, 0.0, 0.0],
        rot_x: FRAC_PI_2,
    },
    JointOrigin {
        translation: [-0.0825, 0.384, 0.0],
        rot_x: -FRAC_PI_2,
    },
    JointOrigin {
        translation: [0.0, 0.0, 0.0],
        rot_x: FRAC_PI_2,
    },
    JointOrigin {
        translation: [0.088, 0.0, 0.0],
        rot_x: FRAC_PI_2,
    },
];

/// Flange distance from the link7 frame along its z axis (m).
pub const FLANGE_OFFSET_Z: f64 = 0.107;

/// The hand is mounted on the flange turned by this angle about z (rad).
pub const HAND_YAW: f64 = -FRAC_PI_4;

/// Finger joints sit this far out along the hand's z axis (m).
pub const FINGER_BASE_Z: f64 = 0.0584;

/// Travel of each finger along the hand's y axis, from closed (0) (m).
pub const FINGER_TRAVEL: f64 = 0.04;

/// Largest opening between the two fingers (m).
pub const GRIPPER_MAX_WIDTH: f64 = 2.0 * FINGER_TRAVEL;

/// Fastest change of the gripper opening (m/s), the hand's own limit.
pub const GRIPPER_MAX_SPEED: f64 = 0.1;

/// Tool centre point (between the fingertip pads) from the flange along the
/// hand's z axis (m): Franka's standard TCP.
pub const TCP_OFFSET_Z: f64 = 0.1034;

/// Lower joint limits (rad).
pub const Q_MIN: [f64; DOF] = [
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
];

/// Upper joint limits (rad).
pub const Q_MAX: [f64; DOF] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];

/// Joint velocity limits (rad/s).
pub const QD_MAX: [f64; DOF] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];

/// The arm's home pose (rad): TCP pointing down in front of the base.
///
/// These are the published rounded values (not exactly pi/2 and pi/4).
#[allow(clippy::approx_constant)]
pub const HOME: [f64; DOF] = [0.0, 0.0, 0.0, -1.5708, 0.0, 1.5708, -0.7854];

/// Clamps a joint vector into [`Q_MIN`, `Q_MAX`].
pub fn clamp_to_limits(q: &mut [f64; DOF]) {
    for (i, qi) in q.iter_mut().enumerate() {
        *qi = qi.clamp(Q_MIN[i], Q_MAX[i]);
    }
}
