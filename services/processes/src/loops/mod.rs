//! The process loops of the stages that are not driven by the generic
//! runner ([`crate::runner`]): a timer (the clock), a journal (the
//! recorder), a web server (the console), UDP (the device bridge). Each
//! opens its ports from the graph
//! (`ctx.subscribe::<T>(role)`, `ctx.publish::<T>(role)`), waits on its
//! WaitSet for what wakes it, and hands each message to the stage's entry
//! point for it.

pub mod clock;
pub mod console;
pub mod device_bridge;
pub mod recorder;
