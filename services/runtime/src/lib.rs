//! What every process of the group shares.
//!
//! - [`ipc`]: the iceoryx2 node of a process, isolated per run, and typed
//!   [`ipc::Outbox`] / [`ipc::Inbox`] pairs (publish-subscribe plus the event
//!   that wakes the receiver), so no service polls.
//! - [`settings`], [`resume`], [`throttle`]: `teleop-stage-kit`'s, which the
//!   stages use without this crate's transport (re-exported for the loops).
//! - [`logging`]: tracing to the console and to the run's log directory,
//!   with its `[logging]` settings.
//! - [`realtime`]: `SCHED_FIFO` for the loop's stages, with its
//!   `[realtime]` settings.
//! - [`timer`]: a `timerfd` that a WaitSet can wait on, for precise periods.

#![warn(missing_docs)]

pub mod ipc;
pub mod logging;
pub mod programs;
pub mod realtime;
pub mod timer;
pub mod wakeup;

pub use ipc::{Inbox, IpcContext, IpcError, Outbox};
pub use teleop_stage_kit::{
    InvalidSetting, Resume, Throttle, cli, resume, settings, throttle, warn_throttled,
};
