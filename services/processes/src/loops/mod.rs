//! One process loop per stage: it opens the stage's ports from the graph
//! (`ctx.subscribe::<T>(role)`, `ctx.publish::<T>(role)`), waits on its
//! WaitSet for what wakes it, and hands each message to the stage's entry
//! point for it.

pub mod clock;
pub mod console;
pub mod device_bridge;
pub mod driver;
pub mod recorder;
