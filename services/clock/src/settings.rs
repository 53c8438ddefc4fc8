//! `[clock]`: how the clock paces the loop.

use serde::{Deserialize, Serialize};
use shared_types::ClockMode;
use teleop_stage_kit::InvalidSetting;

/// How the clock paces the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ClockModeSetting {
    /// Wall-time ticks at `rate-hz`.
    #[default]
    FixedRate,
    /// As fast as the stages allow, deterministic for a seed.
    Lockstep,
}

impl ClockModeSetting {
    /// The mode as the tick carries it.
    pub const fn wire(self) -> ClockMode {
        match self {
            ClockModeSetting::FixedRate => ClockMode::FixedRate,
            ClockModeSetting::Lockstep => ClockMode::Lockstep,
        }
    }
}

/// `[clock]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct ClockSettings {
    /// `fixed-rate` or `lockstep`.
    pub mode: ClockModeSetting,
    /// Ticks per second; in lockstep, the simulated control rate.
    pub rate_hz: f64,
    /// Lockstep: a tick whose command has not reached the driver after this
    /// long counts as a miss and the next tick goes out anyway.
    pub lockstep_timeout_ms: u64,
    /// The clock gives up, and the run fails saying what is missing, when
    /// the pipeline is not connected this long after it started (an
    /// external operator that never came, a stage that cannot start).
    pub ready_timeout_s: f64,
}

impl Default for ClockSettings {
    fn default() -> Self {
        Self {
            mode: ClockModeSetting::FixedRate,
            rate_hz: 10.0,
            lockstep_timeout_ms: 1000,
            ready_timeout_s: 120.0,
        }
    }
}

impl ClockSettings {
    /// The clock mode's kebab-case name.
    pub fn mode_name(&self) -> &'static str {
        self.mode.wire().name()
    }

    /// Whether ticks follow wall time (the loop may run under `SCHED_FIFO`).
    pub fn is_fixed_rate(&self) -> bool {
        self.mode == ClockModeSetting::FixedRate
    }

    /// Seconds of simulated time per tick.
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// Checks the rate (1 Hz to 1 kHz) and the lockstep timeout.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let rate = self.rate_hz;
        if !(rate.is_finite() && (1.0..=1000.0).contains(&rate)) {
            return Err(InvalidSetting::new(
                "clock.rate-hz",
                format!("{rate} is outside 1..=1000"),
            ));
        }
        if self.lockstep_timeout_ms == 0 {
            return Err(InvalidSetting::new(
                "clock.lockstep-timeout-ms",
                "must be at least 1",
            ));
        }
        let ready = self.ready_timeout_s;
        if !(ready.is_finite() && ready > 0.0) {
            return Err(InvalidSetting::new(
                "clock.ready-timeout-s",
                format!("{ready} is not a positive number of seconds"),
            ));
        }
        Ok(())
    }
}
