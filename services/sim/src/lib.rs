//! Simulated Franka Panda with a parallel gripper and the gripper tasks of
//! the paper (pick-and-place, drawer, cube push), and a Shadow-like
//! dexterous hand on a floating base with its pick-and-place, door and
//! hammer, in rapier3d
//! (reduced-coordinate multibodies).
//!
//! The library holds no process or transport logic. A driver asks the
//! registry ([`build`]) for the [`SimTask`] of the profile's task, feeds it
//! delta actions in the task's action layout ([`SimTask::apply_action`]),
//! advances it one control tick at a time ([`SimTask::step`]) and reads
//! the observation in the catalog's layout ([`SimTask::observe`]), the
//! [`RobotState`] and a [`SimTask::snapshot`] of every body.
//!
//! What the gripper tasks share (the Panda and its gripper, setpoints,
//! motors, the success hold, the timeout) is [`GripperEpisode`], what the
//! hand tasks share is [`HandEpisode`]; each task is one module of
//! [`tasks`] that adds its objects, observation and success condition. Nothing attaches an object to the gripper: grasps, hooks and
//! pushes are friction and contact. Runs are single threaded and
//! bit-identical for the same seed and action sequence; a reset rebuilds
//! the world.
//!
//! ```
//! use shared_types::TaskId;
//! use teleop_sim::{SimConfig, build};
//!
//! let mut sim = build(TaskId::GripperCubePush, SimConfig::default()).unwrap();
//! sim.reset(7);
//! sim.apply_action(&[0.0; 7]);
//! sim.step();
//! let mut obs = vec![0.0; TaskId::GripperCubePush.spec().observation_dim];
//! sim.observe(&mut obs);
//! assert!(obs.iter().all(|v| v.is_finite()));
//! ```

#![warn(missing_docs)]

pub mod arm;
pub mod config;
mod episode;
mod episode_clock;
pub mod hand;
#[cfg(test)]
mod hand_door_tests;
mod hand_episode;
#[cfg(test)]
mod hand_grasp_tests;
#[cfg(test)]
mod hand_hammer_tests;
mod multibody;
mod registry;
pub mod scene;
mod sim_robot;
mod task;
pub mod tasks;
mod world;

pub use arm::{Arm, GripperBodies};
pub use config::{SimConfig, SimError};
pub use episode::GripperEpisode;
pub use hand_episode::{
    HAND_ACTION_DIM, HAND_PGS_ITERATIONS, HAND_SOLVER_ITERATIONS, HandEpisode, HandTask, HandView,
};
pub use registry::build;
pub use sim_robot::SimRobot;
pub use task::{
    ActionReport, ArmActionReport, BodyPose, EpisodeStatus, GripperTask, GripperUse, MAX_JOINTS,
    RobotState, SUCCESS_HOLD_TIME, SimTask,
};
pub use tasks::cube_push::CubePush;
pub use tasks::drawer::Drawer;
pub use tasks::hand_door::HandDoor;
pub use tasks::hand_hammer::HandHammer;
pub use tasks::hand_pick_place::HandPickPlace;
pub use tasks::pick_place::{PickPlace, cube_start_for_seed, layout};
pub use world::{CONTACT_NATURAL_FREQUENCY, PAD_FRICTION, square_offset};
