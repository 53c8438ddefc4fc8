//! Simulated Franka Panda with a parallel gripper and the gripper
//! pick-and-place task, in rapier3d (reduced-coordinate multibody arm).
//!
//! The library holds no process or transport logic: a driver owns a
//! [`PickPlace`], feeds it 8-dim delta actions ([`PickPlace::apply_action`]),
//! advances it one control tick at a time ([`PickPlace::step`]) and reads the
//! 27-dim observation ([`PickPlace::observation`], layout in [`layout`]) and
//! the [`RobotState`].
//!
//! The grasp is purely frictional: no attachment joint ever links the cube to
//! the gripper. Runs are single threaded and bit-identical for the same
//! seed and action sequence; [`PickPlace::reset`] rebuilds the world.

#![warn(missing_docs)]

pub mod config;
pub mod layout;
pub mod pick_place;
pub mod scene;

pub use config::{PickPlaceConfig, SimError};
pub use pick_place::{ActionReport, EpisodeStatus, PickPlace, RobotState, cube_start_for_seed};
