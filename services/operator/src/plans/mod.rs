//! One phase plan per task, and the registry that maps a task to its plan.

pub mod cube_push;
pub mod drawer;
pub mod hand_door;
pub mod hand_hammer;
pub mod hand_pick_place;
pub mod pick_place;

use shared_types::TaskId;

use crate::plan::TaskPlan;

/// The surrogate's plan for `task`; None for a task no plan exists for.
pub fn plan_for(task: TaskId) -> Option<Box<dyn TaskPlan>> {
    match task {
        TaskId::GripperPickPlace => Some(Box::new(pick_place::PickPlacePlan::default())),
        TaskId::GripperArticulated => Some(Box::new(drawer::DrawerPlan::default())),
        TaskId::GripperCubePush => Some(Box::new(cube_push::CubePushPlan::default())),
        TaskId::HandPickPlace => Some(Box::new(hand_pick_place::HandPickPlacePlan::default())),
        TaskId::HandArticulated => Some(Box::new(hand_door::HandDoorPlan::default())),
        TaskId::HandToolUse => Some(Box::new(hand_hammer::HandHammerPlan::default())),
    }
}
