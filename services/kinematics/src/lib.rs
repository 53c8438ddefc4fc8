//! Kinematics of the 7-DoF arm: the Panda model, forward kinematics, the
//! geometric Jacobian and damped-least-squares inverse kinematics; and of
//! the dexterous hand ([`hand`]): its model, fingertip kinematics and IK.
//!
//! Everything works on fixed-size stack values (`[f64; 7]`, nalgebra static
//! matrices) and never allocates, so it can run inside a realtime loop.

#![warn(missing_docs)]

pub mod fk;
pub mod hand;
pub mod ik;
pub mod jacobian;
pub mod panda;

pub use fk::{forward_kinematics, link_frames};
pub use ik::{IkConfig, IkSolution, IkSolver};
pub use jacobian::{Matrix6x7, jacobian};
