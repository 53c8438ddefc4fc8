//! What the stages (and the binaries' edges) share without a transport: a
//! stage crate links this, never iceoryx2 (its loop, in
//! `teleop-processes`, links `teleop-runtime`).
//!
//! - [`stage`]: the [`Stage`] contract every runner drives (one message
//!   at a time, sent through its [`Outgoing`], routed by the graph).
//! - [`in_process`]: the generic runner that drives stages in one thread.
//! - [`settings`]: the error every stage's settings check returns (the
//!   stages own their settings; `teleop-profile` composes them).
//! - [`resume`]: where a restarted stage picks up.
//! - [`throttle`]: rate-limited warnings for faults that repeat every tick.
//! - [`cli`]: how a binary's failure reaches the person who ran it.

#![warn(missing_docs)]

pub mod cli;
pub mod in_process;
pub mod resume;
pub mod settings;
pub mod stage;
pub mod throttle;

pub use resume::Resume;
pub use settings::InvalidSetting;
pub use stage::{Outgoing, Stage};
pub use throttle::Throttle;

#[doc(hidden)]
pub use tracing as __tracing;
