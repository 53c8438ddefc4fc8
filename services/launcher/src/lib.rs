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
//!
//! One job per module; each depends only on those listed after it:
//!
//! - [`launch`]: `teleop run`'s whole flow (load, [`bootstrap`], model
//!   check, [`session`]).
//! - [`bootstrap`]: the agent model from nothing (a [`session`] of
//!   human-only collection, then training).
//! - [`session`]: one run of the group: prefix, [`rundir`], [`supervise`],
//!   cleanup, summary, [`rusage`].
//! - [`supervise`]: the supervision loop over the [`group`], the
//!   [`monitor`] and the status line.
//! - [`link_tunnel`]: the iceoryx2 zenoh link tunnel of a group over two
//!   hosts (`[link]`).
//! - [`group`]: the supervised processes ([`children`], [`backoff`]),
//!   restarts and driver swaps.
//! - [`plan`]: which processes a profile's group has, in start order (from
//!   [`shared_types::graph`]).
//! - [`monitor`], [`summary`], [`rundir`], [`rusage`], [`children`],
//!   [`backoff`], [`args`]: what is measured, reported, written and parsed.
//! - [`tools`]: the clients `teleop set-gamma` and `teleop swap-driver`.
//! - [`training`]: a model of any kind, trained and written (the
//!   bootstrap's, and the research jobs' in `teleop-research`).
//!
//! The research jobs (`teleop learn`, `teleop report`) are `teleop-research`;
//! the `teleop` command line that puts them together is `teleop-cli`.

#![warn(missing_docs)]

pub mod args;
pub mod backoff;
pub mod bootstrap;
pub mod breakdown;
pub mod children;
pub mod console_secret;
pub mod group;
pub mod latency_plot;
pub mod launch;
pub mod link_certs;
pub mod link_tunnel;
pub mod monitor;
pub mod plan;
pub mod rundir;
pub mod rusage;
pub mod session;
pub mod summary;
pub mod supervise;
pub mod swap_lock;
pub mod tools;
pub mod training;

pub use args::Overrides;
pub use launch::launch;
pub use session::launch_profile;
pub use summary::RunSummary;
