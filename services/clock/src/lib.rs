//! The clock: the only process that decides when a tick happens.
//!
//! - Fixed-rate: a tick every period on wall time. When the next tick is due
//!   and the previous tick's command has not reached the driver, that tick
//!   counts as a deadline miss; the clock never waits for a late stage.
//! - Lockstep: the next tick goes out as soon as the driver's receipt for
//!   the previous one arrives, so simulated runs go as fast as the machine
//!   allows and are deterministic for a seed. A receipt that does not come
//!   within the lockstep timeout counts as a miss and the loop moves on.
//!
//! [`Pacer`] holds that logic without any I/O; `teleop_processes::loops::clock`
//! wires it to iceoryx2.

#![warn(missing_docs)]

mod pacer;
mod run;
mod settings;

pub use pacer::{Pacer, PacerDecision};
pub use run::{ClockRun, PipelineNotReady};
pub use settings::{ClockModeSetting, ClockSettings};
