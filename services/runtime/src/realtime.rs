//! Real-time scheduling for the stages of the loop.
//!
//! In fixed-rate mode the clock, the driver, the operator and ik-blend run
//! under `SCHED_FIFO` (profile `[realtime]`), so a burst of other work on the
//! machine (the recorder writing an episode, a compiler) cannot delay a
//! tick. The loop is idle between ticks, so it never starves the machine.
//! In lockstep the loop is busy by design and stays at normal priority:
//! there it would starve the recorder and the launcher.

use serde::{Deserialize, Serialize};

use crate::settings::InvalidSetting;

/// `[realtime]`: whether the loop's stages run under `SCHED_FIFO`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct RealtimeSettings {
    /// Run the loop's stages under `SCHED_FIFO` in fixed-rate mode.
    pub enabled: bool,
    /// Their `SCHED_FIFO` priority (1..=99).
    pub priority: i32,
    /// In fixed-rate mode, how long (us) the driver, operator, ik-blend and
    /// the assist poll for their next message before they block (0: never
    /// poll). Polling keeps the core awake, so a message that comes within
    /// the window skips the wake-up of a halted vCPU; each wake costs up to
    /// this much CPU when nothing comes.
    pub spin_us: u32,
}

/// The longest spin a profile may ask for (us).
pub const MAX_SPIN_US: u32 = 2_000;

impl Default for RealtimeSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            priority: 20,
            spin_us: 0,
        }
    }
}

impl RealtimeSettings {
    /// Checks the priority's and the spin's ranges.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        if !(1..=99).contains(&self.priority) {
            return Err(InvalidSetting::new(
                "realtime.priority",
                format!("{} is outside 1..=99", self.priority),
            ));
        }
        if self.spin_us > MAX_SPIN_US {
            return Err(InvalidSetting::new(
                "realtime.spin-us",
                format!("{} is above {MAX_SPIN_US}", self.spin_us),
            ));
        }
        Ok(())
    }

    /// The spin before a block in a run at a fixed rate (`fixed_rate`);
    /// none in lockstep, where the loop is busy by design.
    pub fn spin(&self, fixed_rate: bool) -> std::time::Duration {
        if fixed_rate {
            std::time::Duration::from_micros(u64::from(self.spin_us))
        } else {
            std::time::Duration::ZERO
        }
    }
}

/// What [`promote`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Promotion {
    /// The process now runs under `SCHED_FIFO` at this priority.
    Fifo(i32),
    /// Not asked for (lockstep, or disabled in the profile).
    NotRequested,
    /// Asked for but refused by the OS (no permission, RT limit 0).
    Refused(String),
}

/// Puts the calling process under `SCHED_FIFO` when `settings` ask for it
/// and the clock runs at a fixed rate (`fixed_rate`).
pub fn promote(settings: &RealtimeSettings, fixed_rate: bool) -> Promotion {
    if !settings.enabled || !fixed_rate {
        return Promotion::NotRequested;
    }
    let priority = settings.priority;
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: sched_setscheduler on our own process (pid 0) with a valid
    // sched_param; the result is checked.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Promotion::Fifo(priority)
    } else {
        Promotion::Refused(std::io::Error::last_os_error().to_string())
    }
}

/// [`promote`], logging the outcome.
pub fn promote_and_log(settings: &RealtimeSettings, fixed_rate: bool, process: &str) {
    match promote(settings, fixed_rate) {
        Promotion::Fifo(p) => tracing::info!(priority = p, "{process} runs under SCHED_FIFO"),
        Promotion::NotRequested => {}
        Promotion::Refused(why) => {
            tracing::warn!(%why, "{process}: SCHED_FIFO refused, running at normal priority")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn the_spin_is_off_by_default_bounded_and_only_for_fixed_rate_runs() {
        let mut s = RealtimeSettings::default();
        assert_eq!(s.spin(true), Duration::ZERO);
        s.spin_us = 250;
        assert!(s.validate().is_ok());
        assert_eq!(s.spin(true), Duration::from_micros(250));
        assert_eq!(s.spin(false), Duration::ZERO, "lockstep never spins");
        s.spin_us = MAX_SPIN_US + 1;
        let err = s.validate().expect_err("too long a spin");
        assert!(err.to_string().contains("realtime.spin-us"), "{err}");
    }

    #[test]
    fn a_profile_table_sets_the_spin() {
        let s: RealtimeSettings = toml::from_str("spin-us = 100").expect("toml");
        assert_eq!((s.spin_us, s.enabled, s.priority), (100, true, 20));
        assert!(toml::from_str::<RealtimeSettings>("spin_us = 100").is_err());
    }
}
