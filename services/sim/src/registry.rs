//! The one place that maps a task of the catalog to its simulation.

use shared_types::TaskId;

use crate::config::{SimConfig, SimError};
use crate::task::SimTask;
use crate::tasks::{
    cube_push::CubePush, drawer::Drawer, hand_door::HandDoor, hand_hammer::HandHammer,
    hand_pick_place::HandPickPlace, pick_place::PickPlace,
};

/// The simulation of `task` with `config`, reset with episode seed 0. It
/// builds exactly the catalog's `simulated` tasks (a test checks).
///
/// # Errors
/// [`SimError::NotSimulated`] for a catalog task this build does not
/// simulate; [`SimError::InvalidConfig`] for a bad `config`.
pub fn build(task: TaskId, config: SimConfig) -> Result<Box<dyn SimTask>, SimError> {
    Ok(match task {
        TaskId::GripperPickPlace => Box::new(PickPlace::new(config)?),
        TaskId::GripperArticulated => Box::new(Drawer::new(config)?),
        TaskId::GripperCubePush => Box::new(CubePush::new(config)?),
        TaskId::HandPickPlace => Box::new(HandPickPlace::new(config)?),
        TaskId::HandArticulated => Box::new(HandDoor::new(config)?),
        TaskId::HandToolUse => Box::new(HandHammer::new(config)?),
    })
}
