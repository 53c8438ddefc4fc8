//! Real-time scheduling for the stages of the loop.
//!
//! In fixed-rate mode the clock, the driver, the operator and ik-blend run
//! under `SCHED_FIFO` (profile `[realtime]`), so a burst of other work on the
//! machine (the recorder writing an episode, a compiler) cannot delay a
//! tick. The loop is idle between ticks, so it never starves the machine.
//! In lockstep the loop is busy by design and stays at normal priority:
//! there it would starve the recorder and the launcher.

use crate::profile::{ClockModeSetting, Profile};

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

/// Puts the calling process under `SCHED_FIFO` when the profile asks for
/// it and the clock runs at a fixed rate.
pub fn promote(profile: &Profile) -> Promotion {
    if !profile.realtime.enabled || profile.clock.mode != ClockModeSetting::FixedRate {
        return Promotion::NotRequested;
    }
    let priority = profile.realtime.priority;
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
pub fn promote_and_log(profile: &Profile, process: &str) {
    match promote(profile) {
        Promotion::Fifo(p) => tracing::info!(priority = p, "{process} runs under SCHED_FIFO"),
        Promotion::NotRequested => {}
        Promotion::Refused(why) => {
            tracing::warn!(%why, "{process}: SCHED_FIFO refused, running at normal priority")
        }
    }
}
