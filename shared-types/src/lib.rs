//! The wire contract of the teleoperation process group.
//!
//! Every message that crosses a process boundary is defined here, together
//! with the names of the iceoryx2 services that carry it (the scene for
//! viewers in [`scene`]), the process graph
//! ([`graph`]: who publishes and subscribes to what) and the catalog of
//! tasks (what each index of an observation or action means). Nothing else
//! is a contract: services may change freely as long as these types do not.
//!
//! All messages are `#[repr(C)]`, fixed size, heap free and made only of
//! `u32`, `u64` and `f32` fields (with explicit padding), so another language
//! can mirror them byte for byte (see the layout table in each type's
//! docs). Every type carries an explicit, versioned
//! iceoryx2 `type_name`: a change of layout must bump the version.
//!
//! ```
//! use shared_types::{Command, CommandSource, Stage, services};
//!
//! let mut command = Command::default();
//! command.tick = 42;
//! command.set_action(&[0.01; 8]);
//! command.source = CommandSource::Human as u32;
//! command.stamps.mark(Stage::Command, 1_000);
//! assert_eq!(command.action().len(), 8);
//! assert_eq!(services::COMMAND, "teleop/command");
//! ```

#![warn(missing_docs)]

#[macro_use]
pub mod messages;
pub mod device;
pub mod graph;
pub mod graph_table;
pub mod scene;
pub mod seeds;
pub mod services;
pub mod stamps;
pub mod tasks;

pub use device::{DeviceKind, DeviceMode, DeviceSample};
pub use messages::*;
pub use scene::{PoseWire, ScenePart, ScenePoses, SceneShape, SceneShapes, ShapeKind};
pub use stamps::{Stage, StageStamps, monotonic_ns};
pub use tasks::{Embodiment, EmbodimentSpec, TaskId, TaskSpec};
