//! What every process of the group shares.
//!
//! - [`ipc`]: the iceoryx2 node of a process, isolated per run, and typed
//!   [`ipc::Outbox`] / [`ipc::Inbox`] pairs (publish-subscribe plus the event
//!   that wakes the receiver), so no service polls.
//! - [`settings`]: the error every stage's settings check returns (the
//!   stages own their settings; `teleop-profile` composes them).
//! - [`logging`]: tracing to the console and to the run's log directory,
//!   with its `[logging]` settings.
//! - [`realtime`]: `SCHED_FIFO` for the loop's stages, with its
//!   `[realtime]` settings.
//! - [`timer`]: a `timerfd` that a WaitSet can wait on, for precise periods.
//! - [`resume`]: where a restarted service picks up.
//! - [`throttle`]: rate-limited warnings for faults that repeat every tick.

#![warn(missing_docs)]

pub mod cli;
pub mod ipc;
pub mod logging;
pub mod realtime;
pub mod resume;
pub mod settings;
pub mod throttle;
pub mod timer;
pub mod wakeup;

pub use ipc::{Inbox, IpcContext, IpcError, Outbox};
pub use resume::Resume;
pub use settings::InvalidSetting;
pub use throttle::Throttle;

#[doc(hidden)]
pub use tracing as __tracing;
