//! The profile of a run, composed of the stages' own settings, and how a
//! run of it sets each stage up.
//!
//! - [`profile`]: the TOML profile ([`Profile`]): one section per stage,
//!   each section's type, defaults and range checks owned by its stage
//!   (`teleop_clock::ClockSettings`, ...); what spans sections (the state
//!   timeout against the tick, the hardware's task) is checked here.
//! - [`stages`]: each stage built from a profile, for the process mains
//!   (`teleop-processes`) and the in-process runner alike.
//! - [`args`]: the arguments and start-up every service `main` shares.
//! - [`link`]: `[link]`, the group over two hosts.

#![warn(missing_docs)]

pub mod args;
pub mod link;
pub mod profile;
pub mod stages;

pub use args::ServiceArgs;
pub use link::{IOX2_TUNNEL_PROGRAM, LinkSettings, LinkSide, TUNNEL_PROGRAM};
pub use profile::{Profile, ProfileError};
pub use stages::StageSetupError;
pub use teleop_assist::{AgentSettings, SharedControl};
pub use teleop_clock::{ClockModeSetting, ClockSettings};
pub use teleop_console::ConsoleSettings;
pub use teleop_driver::{DriverSetting, DriverSettings};
pub use teleop_hardware::{EmulatorSettings, HardwareSettings};
pub use teleop_ik_blend::IkBlendSettings;
pub use teleop_operator::{OperatorInputSource, OperatorSettings, OperatorSkill, OperatorSpec};
pub use teleop_recorder::RecorderSettings;
pub use teleop_runtime::logging::LoggingSettings;
pub use teleop_runtime::realtime::RealtimeSettings;
