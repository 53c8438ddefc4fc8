//! What the clock of a run is given, and how its start can fail (the loop
//! is `teleop_processes::loops::clock`).

use shared_types::graph::{GroupOptions, Role};

use crate::settings::ClockSettings;

/// What the clock of a run needs to know.
#[derive(Debug, Clone)]
pub struct ClockRun {
    /// `[clock]`.
    pub settings: ClockSettings,
    /// Stop after this many episodes; 0 runs until stopped.
    pub episodes: u64,
    /// Which optional stages the group runs (the readiness check waits for them).
    pub group: GroupOptions,
    /// The group's roles on another host (`[link]`): their readiness comes
    /// from that host's [`HostReady`], not from port counts here.
    pub elsewhere: Vec<Role>,
    /// The group's roles another program plays (an external operator): a
    /// pipeline that never connects names them.
    pub outside: Vec<Role>,
}

/// The pipeline was not connected within `clock.ready-timeout-s`.
#[derive(Debug, thiserror::Error)]
#[error(
    "the pipeline was not connected within {waited_s} s (clock.ready-timeout-s): still missing {missing}{hint}"
)]
pub struct PipelineNotReady {
    /// How long the clock waited (s).
    pub waited_s: f64,
    /// What was still missing when it gave up (a service's port counts).
    pub missing: String,
    /// Which roles that service waits for, and which of them a program
    /// outside the group plays.
    pub hint: String,
}
