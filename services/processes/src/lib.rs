//! The group's processes: the generic runner that drives a stage over
//! iceoryx2 from the graph ([`runner`]: the driver, operator, ik-blend,
//! assist), the loops of the stages that are sources or keep more than a
//! stage ([`loops`]: the clock, the recorder, the console, the device
//! bridge), and the thin mains in `src/bin/` that read the profile,
//! set the stage up from it and run it. The stage crates hold the stages
//! and know no transport; this crate is where iceoryx2 meets them.

#![warn(missing_docs)]

pub mod loops;
pub mod runner;
