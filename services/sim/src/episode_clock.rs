//! The episode clock every episode kind shares: control ticks, simulated
//! time, the success hold and the timeout.

use crate::task::{EpisodeStatus, SUCCESS_HOLD_TIME};

/// Ticks and physics steps since the reset, how long the success
/// condition has held, and the latched status.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EpisodeClock {
    ticks: u64,
    substeps: u64,
    success_time: f64,
    status: EpisodeStatus,
}

impl EpisodeClock {
    /// At a reset: nothing elapsed, running.
    pub(crate) fn new() -> Self {
        Self {
            ticks: 0,
            substeps: 0,
            success_time: 0.0,
            status: EpisodeStatus::Running,
        }
    }

    /// After one physics step of `dt` seconds after which the task's
    /// success condition was `success`: Success once it held
    /// [`SUCCESS_HOLD_TIME`] without a break (latched).
    pub(crate) fn after_substep(&mut self, success: bool, dt: f64) {
        self.substeps += 1;
        self.success_time = if success { self.success_time + dt } else { 0.0 };
        if self.status == EpisodeStatus::Running && self.success_time >= SUCCESS_HOLD_TIME - 1e-9 {
            self.status = EpisodeStatus::Success;
        }
    }

    /// After a control tick of physics steps of `dt`: Timeout once
    /// `timeout` simulated seconds passed without success (latched).
    pub(crate) fn after_tick(&mut self, dt: f64, timeout: f64) -> EpisodeStatus {
        self.ticks += 1;
        if self.status == EpisodeStatus::Running && self.elapsed_time(dt) >= timeout - 1e-9 {
            self.status = EpisodeStatus::Timeout;
        }
        self.status
    }

    /// Control ticks since the reset.
    pub(crate) fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Simulated seconds since the reset, for physics steps of `dt`.
    pub(crate) fn elapsed_time(&self, dt: f64) -> f64 {
        self.substeps as f64 * dt
    }

    /// The status after the last tick.
    pub(crate) fn status(&self) -> EpisodeStatus {
        self.status
    }
}
