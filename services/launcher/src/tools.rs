//! The launcher's clients of a running group: `teleop set-gamma`,
//! `teleop swap-driver` and `teleop control` join the group under its
//! prefix for a moment, send their request and wait until it shows in the
//! loop.

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use shared_types::graph::{Process, Role, Topic};
use shared_types::{DriverKind, EpisodeEvent, EpisodeEventKind, RunAction};
use teleop_runtime::ipc::{IpcContext, new_waitset, wait_for_events};

use crate::swap_lock::SwapLock;

/// The outbox of this command's role on `T`'s service of the group under
/// `prefix`, or an error saying no group runs there (nothing subscribes).
fn outbox_to_group<T: Topic + Copy>(
    ctx: &IpcContext,
    me: Role,
    prefix: &str,
) -> Result<teleop_runtime::Outbox<T>> {
    let outbox = ctx.publish::<T>(me)?;
    if outbox.subscribers() == 0 {
        anyhow::bail!(
            "no group is running under iceoryx2 prefix {prefix:?} (nothing listens on {})",
            T::SERVICE
        );
    }
    Ok(outbox)
}

/// How long `teleop set-gamma` waits for a command made with the new gamma.
const SET_GAMMA_CONFIRM: Duration = Duration::from_secs(2);

/// `teleop set-gamma`: publishes the new gamma to the group running under
/// `prefix` and waits until ik-blend works with it: a command made with it,
/// or an assist request at it (with adaptive gamma a shared command's gamma
/// is the agent's choice below the ceiling). The update lives in this
/// process's shared memory until ik-blend has read it, so the process must
/// not exit before. Returns the first tick with the new gamma.
pub fn set_gamma(prefix: &str, gamma: f32) -> Result<u64> {
    let ctx = IpcContext::new(Process::SetGamma.name(), prefix)?;
    let me = Process::SetGamma.role();
    let commands = ctx.subscribe::<shared_types::Command>(me)?;
    let requests = ctx.subscribe::<shared_types::AssistRequest>(me)?;
    let control = outbox_to_group::<shared_types::ControlUpdate>(&ctx, me, prefix)?;
    control.send(&shared_types::ControlUpdate {
        sequence: shared_types::monotonic_ns(),
        gamma,
        _reserved: 0,
    })?;
    let waitset = new_waitset()?;
    let _guard = waitset
        .attach_notification(commands.listener())
        .context("attaching commands")?;
    let _requests_guard = waitset
        .attach_notification(requests.listener())
        .context("attaching assist requests")?;
    let deadline = Instant::now() + SET_GAMMA_CONFIRM;
    while Instant::now() < deadline {
        if !wait_for_events(&waitset, Some(Duration::from_millis(50)))? {
            anyhow::bail!("interrupted before gamma {gamma} was confirmed");
        }
        commands.drain_events();
        requests.drain_events();
        let mut confirmed = None;
        let at = |g: f32| (g - gamma).abs() < 1e-6;
        commands.for_each(|c| {
            if confirmed.is_none() && at(c.gamma) {
                confirmed = Some(c.tick);
            }
        })?;
        requests.for_each(|r| {
            if at(r.gamma) {
                confirmed = Some(confirmed.map_or(r.tick, |t: u64| t.min(r.tick)));
            }
        })?;
        if let Some(tick) = confirmed {
            return Ok(tick);
        }
    }
    anyhow::bail!(
        "gamma {gamma} was sent but no command made with it arrived within {SET_GAMMA_CONFIRM:?} (is the loop ticking?)"
    )
}

/// How long `teleop swap-driver` looks for an observation of the running
/// driver before it asks (a paused group sends none: it asks anyway).
const RUNNING_DRIVER_WAIT: Duration = Duration::from_millis(300);

/// How long `teleop swap-driver` waits for the new driver's observations.
const SWAP_CONFIRM: Duration = Duration::from_secs(20);

/// What `teleop swap-driver` saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwapSeen {
    /// The first tick observed by the new driver.
    pub first_tick: u64,
    /// From the last observation of the old driver (or, if none came after
    /// the request, from the request) to the first of the new one (ms).
    pub gap_ms: f64,
    /// Whether `gap_ms` starts at an observation of the old driver.
    pub gap_from_observation: bool,
}

/// `teleop swap-driver`: asks the launcher of the group under `prefix` to
/// replace its driver by one of kind `to` (refused when that kind is the
/// one running), and waits for the first observation from the new driver (the request lives in this process's
/// shared memory until the launcher read it). One call at a time per
/// group: a second one while this one waits is refused at once
/// ([`SwapLock`]).
pub fn swap_driver(prefix: &str, to: DriverKind) -> Result<SwapSeen> {
    let ctx = IpcContext::new(Process::SwapDriver.name(), prefix)?;
    let me = Role::SwapDriver;
    let observations = ctx.subscribe::<shared_types::Observation>(me)?;
    let requests = outbox_to_group::<shared_types::DriverSwap>(&ctx, me, prefix)?;
    let _one_at_a_time = SwapLock::acquire(prefix)?;
    // What runs now: the launcher ignores a swap to the running kind, and
    // its observations would pass for the new driver's below.
    let mut last_old_ns = None;
    let looking = Instant::now() + RUNNING_DRIVER_WAIT;
    while Instant::now() < looking {
        if let Some(o) = observations.latest()? {
            if o.driver == to as u32 {
                anyhow::bail!(
                    "the {} driver is already running under {prefix}: nothing to swap",
                    to.name()
                );
            }
            last_old_ns = o.stamps.get(shared_types::Stage::Observation);
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    requests.send(&shared_types::DriverSwap {
        sequence: shared_types::monotonic_ns(),
        driver: to as u32,
        _reserved: 0,
    })?;
    let waitset = new_waitset()?;
    let _guard = waitset
        .attach_notification(observations.listener())
        .context("attaching observations")?;
    let deadline = Instant::now() + SWAP_CONFIRM;
    let requested_ns = shared_types::monotonic_ns();
    while Instant::now() < deadline {
        if !wait_for_events(&waitset, Some(Duration::from_millis(50)))? {
            anyhow::bail!("interrupted before the swap to {} was confirmed", to.name());
        }
        observations.drain_events();
        let mut seen = None;
        observations.for_each(|o| {
            if seen.is_some() {
                return;
            }
            let at = o.stamps.get(shared_types::Stage::Observation);
            if o.driver == to as u32 {
                let new = at.unwrap_or_else(shared_types::monotonic_ns);
                seen = Some(SwapSeen {
                    first_tick: o.tick,
                    gap_ms: new.saturating_sub(last_old_ns.unwrap_or(requested_ns)) as f64 / 1e6,
                    gap_from_observation: last_old_ns.is_some(),
                });
            } else {
                last_old_ns = at.or(last_old_ns);
            }
        })?;
        if let Some(seen) = seen {
            return Ok(seen);
        }
    }
    anyhow::bail!(
        "the swap to {} was requested but no observation from it arrived within {SWAP_CONFIRM:?} (see the run's launcher and driver logs)",
        to.name()
    )
}

/// What `teleop control` saw its request do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlSeen {
    /// Paused: no tick came for a while after the last one (or none came).
    Paused {
        /// The last tick seen before the pause, if any came.
        last_tick: Option<u64>,
    },
    /// Ticking again from this tick.
    Resumed {
        /// The first tick after the request.
        first_tick: u64,
    },
    /// The episode in progress ended on request.
    Ended {
        /// The episode that ended.
        episode: u64,
        /// The tick it ended at.
        tick: u64,
    },
    /// The driver took a reset or skip, but no tick came to do it: the
    /// group is paused and does it at its first tick after a resume.
    Waiting,
}

/// How long `teleop control` waits for its request to show.
const CONTROL_CONFIRM: Duration = Duration::from_secs(3);

/// `teleop control`: sends `action` to the group under `prefix` and waits
/// until the loop shows it: no more ticks (pause), a tick (resume), or
/// the episode's end on request (reset, skip); a pause or resume also
/// waits for the launcher's status to show it (the launcher reads requests
/// every 20 ms, and a request lives in the memory of this process). A reset or skip while paused
/// waits for the resume: [`ControlSeen::Waiting`] once no tick came for a
/// second (the driver has the request by then: it wakes on it).
pub fn run_control(prefix: &str, action: RunAction) -> Result<ControlSeen> {
    let ctx = IpcContext::new(Process::RunControl.name(), prefix)?;
    let me = Process::RunControl.role();
    let ticks = ctx.subscribe::<shared_types::Tick>(me)?;
    let episodes = ctx.subscribe::<EpisodeEvent>(me)?;
    let status = ctx.subscribe::<shared_types::GroupStatus>(me)?;
    let requests = outbox_to_group::<shared_types::RunControl>(&ctx, me, prefix)?;
    requests.send(&shared_types::RunControl {
        sequence: shared_types::monotonic_ns(),
        action: action as u32,
        _reserved: 0,
    })?;
    let waitset = new_waitset()?;
    let _ticks = waitset
        .attach_notification(ticks.listener())
        .context("attaching ticks")?;
    let _episodes = waitset
        .attach_notification(episodes.listener())
        .context("attaching episode events")?;
    let sent = Instant::now();
    let mut last_tick: Option<(u64, Instant, u64)> = None;
    // The launcher shows a pause or resume once it has read the request:
    // this process (which holds the request) may then exit.
    let mut launcher_paused = None;
    while sent.elapsed() < CONTROL_CONFIRM {
        if !wait_for_events(&waitset, Some(Duration::from_millis(20)))? {
            anyhow::bail!("interrupted before the {} was confirmed", action.name());
        }
        ticks.drain_events();
        episodes.drain_events();
        let mut ended = None;
        episodes.for_each(|e| {
            if e.kind == EpisodeEventKind::Aborted as u32 && e.flags & EpisodeEvent::ON_REQUEST != 0
            {
                ended = Some((e.episode, e.tick));
            }
        })?;
        ticks.for_each(|t| last_tick = Some((t.tick, Instant::now(), t.period_ns)))?;
        if let Some(s) = status.latest()? {
            launcher_paused = Some(s.paused != 0);
        }
        let quiet_for = |period_ns: u64| {
            // Three periods, and at least a tenth of a second.
            Duration::from_nanos(period_ns.saturating_mul(3)).max(Duration::from_millis(100))
        };
        match action {
            RunAction::Pause if launcher_paused != Some(true) => {}
            RunAction::Resume if launcher_paused != Some(false) => {}
            RunAction::Pause => match last_tick {
                Some((tick, at, period)) if at.elapsed() >= quiet_for(period) => {
                    return Ok(ControlSeen::Paused {
                        last_tick: Some(tick),
                    });
                }
                None if sent.elapsed() >= Duration::from_secs(1) => {
                    return Ok(ControlSeen::Paused { last_tick: None });
                }
                _ => {}
            },
            RunAction::Resume => {
                if let Some((tick, _, _)) = last_tick {
                    return Ok(ControlSeen::Resumed { first_tick: tick });
                }
            }
            RunAction::ResetEpisode | RunAction::SkipEpisode => {
                if let Some((episode, tick)) = ended {
                    return Ok(ControlSeen::Ended { episode, tick });
                }
                if last_tick.is_none() && sent.elapsed() >= Duration::from_secs(1) {
                    return Ok(ControlSeen::Waiting);
                }
            }
        }
    }
    anyhow::bail!(
        "{} was sent but the loop did not show it within {CONTROL_CONFIRM:?} (is the group ticking, with an episode in progress?)",
        action.name()
    )
}
