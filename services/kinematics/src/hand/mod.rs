//! The dexterous hand: its model ([`model`]: a Shadow-like hand of 22
//! finger joints on a floating base), forward kinematics and fingertip
//! Jacobians ([`fk`]), and damped-least-squares IK over the wrist and the
//! five fingertips ([`ik`]).

pub mod fk;
pub mod ik;
pub mod model;

pub use fk::{
    FingerFrames, finger_frames, fingertip_jacobian, fingertips, hook_orientation,
    side_grasp_orientation,
};
pub use ik::{HandIkConfig, HandIkSolution, HandTargets, solve_hand};
pub use model::{
    CHAINS, FINGER_JOINTS, FINGER_MAX_SPEED, FINGERS, Finger, HandJoint, WRIST_MAX_SPEED,
    WRIST_MAX_TURN_SPEED, couple, joint_at, q_max, q_min,
};
