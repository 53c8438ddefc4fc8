//! One module per task: its objects, observation and success (gripper
//! tasks on [`crate::GripperEpisode`], hand tasks on
//! [`crate::HandEpisode`]).

pub mod cube_push;
pub mod drawer;
pub mod hand_door;
pub mod hand_hammer;
pub mod hand_pick_place;
pub mod pick_place;
