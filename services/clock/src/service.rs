//! The clock process loop: a [`Pacer`] driven by a timerfd (fixed-rate) or
//! by the driver's receipts (lockstep), on one WaitSet.

use core::time::Duration;

use anyhow::{Context, Result};
use shared_types::{
    ClockMode, Command, CommandReceipt, EpisodeEvent, EpisodeEventKind, HumanAction, Observation,
    OperatorInput, Stage, Tick, monotonic_ns, services,
};
use teleop_runtime::Resume;
use teleop_runtime::ipc::{IpcContext, PortCounts, new_waitset, wait_for_events};
use teleop_runtime::profile::{ClockModeSetting, Profile};
use teleop_runtime::timer::PeriodicTimer;

use crate::pacer::{Pacer, PacerDecision};

/// What must be connected before the first tick, so no stage misses the
/// start of the first episode.
fn pipeline_ready(ctx: &IpcContext, recorder: bool) -> Result<Option<String>> {
    let extra = usize::from(recorder);
    // (service, counts, publishers needed, subscribers needed). The clock
    // itself subscribes to episode events; the recorder subscribes to them
    // last of all its inputs, so that check also waits for the recorder.
    let checks: [(&str, PortCounts, usize, usize); 7] = [
        (
            services::TICK,
            ctx.port_counts::<Tick>(services::TICK)?,
            0,
            1,
        ),
        (
            services::HUMAN_ACTION,
            ctx.port_counts::<HumanAction>(services::HUMAN_ACTION)?,
            1,
            extra,
        ),
        (
            services::EPISODE_EVENT,
            ctx.port_counts::<EpisodeEvent>(services::EPISODE_EVENT)?,
            1,
            1 + extra,
        ),
        (
            services::OBSERVATION,
            ctx.port_counts::<Observation>(services::OBSERVATION)?,
            1,
            2 + extra,
        ),
        (
            services::OPERATOR_INPUT,
            ctx.port_counts::<OperatorInput>(services::OPERATOR_INPUT)?,
            1,
            1 + extra,
        ),
        (
            services::COMMAND,
            ctx.port_counts::<Command>(services::COMMAND)?,
            1,
            1 + extra,
        ),
        (
            services::COMMAND_RECEIPT,
            ctx.port_counts::<CommandReceipt>(services::COMMAND_RECEIPT)?,
            1,
            1,
        ),
    ];
    for (name, counts, publishers, subscribers) in checks {
        if counts.publishers < publishers || counts.subscribers < subscribers {
            return Ok(Some(format!(
                "{name}: {}/{publishers} publishers, {}/{subscribers} subscribers",
                counts.publishers, counts.subscribers
            )));
        }
    }
    Ok(None)
}

/// Waits until every stage is connected. Returns false on a termination
/// request.
fn wait_for_pipeline(ctx: &IpcContext, recorder: bool) -> Result<bool> {
    let mut last_report = 0;
    loop {
        match pipeline_ready(ctx, recorder)? {
            None => return Ok(true),
            Some(missing) => {
                let now = monotonic_ns();
                if now - last_report > 2_000_000_000 {
                    tracing::info!(%missing, "waiting for the pipeline");
                    last_report = now;
                }
            }
        }
        if ctx.node().wait(Duration::from_millis(5)).is_err() {
            return Ok(false);
        }
    }
}

/// Runs the clock until SIGINT/SIGTERM; a clock that replaces one that
/// stopped continues from `resume`.
pub fn run(profile: &Profile, ctx: &IpcContext, resume: &Resume) -> Result<()> {
    let mode = match profile.clock.mode {
        ClockModeSetting::FixedRate => ClockMode::FixedRate,
        ClockModeSetting::Lockstep => ClockMode::Lockstep,
    };
    let period = Duration::from_secs_f64(profile.tick_period_s());
    let lockstep_timeout = Duration::from_millis(profile.clock.lockstep_timeout_ms);
    let ticks = ctx.outbox::<Tick>(services::TICK)?;
    let receipts = ctx.inbox::<CommandReceipt>(services::COMMAND_RECEIPT, 64)?;
    let episodes = ctx.inbox::<EpisodeEvent>(services::EPISODE_EVENT, 64)?;

    if !wait_for_pipeline(ctx, profile.recorder.enabled)? {
        return Ok(());
    }
    tracing::info!(
        mode = mode.name(),
        rate_hz = profile.clock.rate_hz,
        "pipeline connected, ticking"
    );

    let waitset = new_waitset().context("creating the clock's WaitSet")?;
    let _receipt_guard = waitset
        .attach_notification(receipts.listener())
        .context("attaching receipts")?;
    let _episode_guard = waitset
        .attach_notification(episodes.listener())
        .context("attaching episode events")?;
    let timer = match mode {
        ClockMode::FixedRate => Some(PeriodicTimer::new(
            monotonic_ns() + period.as_nanos() as u64,
            period,
        )?),
        ClockMode::Lockstep => None,
    };
    let _timer_guard = timer
        .as_ref()
        .map(|t| waitset.attach_notification(t))
        .transpose()
        .context("attaching the tick timer")?;

    let mut pacer = Pacer::resumed(
        mode,
        profile.episodes,
        resume.next_tick,
        resume.completed_episodes,
    );
    let mut tick = Tick {
        period_ns: period.as_nanos() as u64,
        mode: mode as u32,
        ..Tick::default()
    };
    let mut last_emit_ns = 0;
    let mut reported_finish = false;
    let mut emit = |pacer: &Pacer, n: u64, last_emit_ns: &mut u64| -> Result<()> {
        tick.tick = n;
        tick.deadline_misses = pacer.misses();
        tick.stamps = Default::default();
        let now = monotonic_ns();
        tick.stamps.mark(Stage::Tick, now);
        *last_emit_ns = now;
        ticks.send(&tick)?;
        Ok(())
    };
    if let PacerDecision::Emit(n) = pacer.decide(u64::from(mode == ClockMode::FixedRate)) {
        emit(&pacer, n, &mut last_emit_ns)?;
    }

    loop {
        let timeout = match mode {
            ClockMode::FixedRate => None,
            ClockMode::Lockstep => Some(lockstep_timeout),
        };
        if !wait_for_events(&waitset, timeout)? {
            break;
        }
        let mut periods = timer.as_ref().map_or(0, PeriodicTimer::expirations);
        receipts.drain_events();
        receipts.for_each(|r| pacer.on_receipt(r.tick))?;
        episodes.drain_events();
        episodes.for_each(|e| {
            if EpisodeEventKind::try_from(e.kind).is_ok_and(EpisodeEventKind::counts_as_completed) {
                pacer.on_episode_end();
            }
        })?;
        if mode == ClockMode::Lockstep
            && !pacer.finished()
            && pacer.awaiting_receipt()
            && monotonic_ns() - last_emit_ns >= lockstep_timeout.as_nanos() as u64
        {
            tracing::warn!(
                tick = pacer.ticks().saturating_sub(1),
                "no receipt within the lockstep timeout"
            );
            periods = 1;
        }
        match pacer.decide(periods) {
            PacerDecision::Emit(n) => emit(&pacer, n, &mut last_emit_ns)?,
            PacerDecision::Wait => {}
            PacerDecision::Finished if !reported_finish => {
                reported_finish = true;
                tracing::info!(
                    ticks = pacer.ticks(),
                    misses = pacer.misses(),
                    "episode budget reached, ticks stopped"
                );
            }
            PacerDecision::Finished => {}
        }
    }
    tracing::info!(
        ticks = pacer.ticks(),
        misses = pacer.misses(),
        "clock stopped"
    );
    Ok(())
}
