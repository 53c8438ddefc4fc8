//! What every process of the group shares.
//!
//! - [`ipc`]: the iceoryx2 node of a process, isolated per run, and typed
//!   [`ipc::Outbox`] / [`ipc::Inbox`] pairs (publish-subscribe plus the event
//!   that wakes the receiver), so no service polls.
//! - [`profile`]: the TOML profile that configures a run, with errors that
//!   name the bad field.
//! - [`logging`]: tracing to the console and to the run's log directory.
//! - [`timer`]: a `timerfd` that a WaitSet can wait on, for precise periods.
//! - [`cli`]: the arguments and environment every service `main` takes;
//!   [`resume`]: where a restarted service picks up.

#![warn(missing_docs)]

pub mod cli;
pub mod ipc;
pub mod logging;
pub mod profile;
pub mod realtime;
pub mod resume;
pub mod timer;
pub mod wakeup;

pub use cli::ServiceArgs;
pub use ipc::{Inbox, IpcContext, IpcError, Outbox};
pub use profile::{Profile, ProfileError};
pub use resume::Resume;
