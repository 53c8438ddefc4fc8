//! The launcher: one command starts the whole process group.
//!
//! `teleop run --profile PATH` validates the profile, makes a run directory
//! (the effective profile, per-process logs, `summary.json`), gives the run
//! its own iceoryx2 prefix, starts every process, shows a live status line
//! (tick rate, misses, tick-to-command percentiles, episodes, success rate,
//! gamma) and stops every process cleanly on Ctrl-C, SIGTERM or when the
//! profile's episode budget is reached, leaving no shared memory behind.
//! While it runs, it restarts any service that dies (with backoff, where
//! the group is: [`group`]) and swaps the driver on request
//! (`teleop swap-driver`).

#![warn(missing_docs)]

pub mod args;
pub mod backoff;
pub mod bootstrap;
pub mod children;
pub mod group;
pub mod monitor;
pub mod run;
pub mod summary;

pub use args::{LaunchArgs, Overrides};
pub use run::{launch, launch_profile};
pub use summary::RunSummary;
