//! One module per gripper task: its objects, observation and success.

pub mod cube_push;
pub mod drawer;
pub mod pick_place;
