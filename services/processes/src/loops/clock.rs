//! The clock process loop: a [`Pacer`] driven by a timerfd (fixed-rate) or
//! by the driver's receipts (lockstep), on one WaitSet.

use core::time::Duration;

use anyhow::{Context, Result};
use shared_types::graph::{Requirement, Role, ServiceId, role_mask};
use shared_types::{
    ClockMode, CommandReceipt, EpisodeEvent, EpisodeEventKind, HostReady, RunAction, RunControl,
    Stage, Tick, monotonic_ns,
};
use teleop_runtime::Resume;
use teleop_runtime::ipc as rt_ipc;
use teleop_runtime::ipc::{IpcContext, new_waitset, sleep_unless_stopped, wait_for_events};
use teleop_runtime::timer::PeriodicTimer;

use teleop_clock::{ClockRun, Pacer, PacerDecision, PipelineNotReady};

/// What must be connected before the first tick, so no stage misses the
/// start of the first episode: the graph's readiness for the group (every
/// stage, the recorder when it runs, the assist when the profile runs one)
/// as this host sees it, and, for a group over two hosts, the other host's
/// [`HostReady`] naming every role it plays. The clock itself subscribes
/// to receipts and episode events, so those checks count it too.
fn pipeline_ready(
    run: &ClockRun,
    ctx: &IpcContext,
    needs: &[Requirement],
    hosts: &rt_ipc::Inbox<HostReady>,
    ready: &mut u64,
) -> Result<Option<String>> {
    let elsewhere = role_mask(&run.elsewhere);
    if let Some(missing) = ctx.unmet_readiness(needs)? {
        return Ok(Some(missing));
    }
    if elsewhere == 0 {
        return Ok(None);
    }
    hosts.for_each(|h| *ready |= h.roles)?;
    if *ready & elsewhere == elsewhere {
        return Ok(None);
    }
    let waiting: Vec<&str> = run
        .elsewhere
        .iter()
        .filter(|r| *ready & r.bit() == 0)
        .map(|r| r.name())
        .collect();
    Ok(Some(format!(
        "the other host's {} (over the link tunnel)",
        waiting.join(", ")
    )))
}

/// The roles of the group `run` that the service named at the start of
/// `missing` waits for, those played outside the group said so.
fn not_ready_hint(run: &ClockRun, missing: &str) -> String {
    let Some(spec) = ServiceId::ALL
        .iter()
        .map(|s| s.spec())
        .find(|s| missing.starts_with(&format!("{}:", s.name)))
    else {
        return String::new();
    };
    let roles = run.group.roles();
    let users: Vec<Role> = std::iter::once(spec.publisher)
        .chain(spec.subscribers.iter().map(|s| s.role))
        .filter(|r| roles.contains(r) && *r != Role::Clock)
        .collect();
    let outside: Vec<&str> = users
        .iter()
        .filter(|r| run.outside.contains(r))
        .map(|r| r.name())
        .collect();
    let names: Vec<&str> = users.iter().map(|r| r.name()).collect();
    let mut hint = format!(" (its ports: {})", names.join(", "));
    if !outside.is_empty() {
        hint.push_str(&format!(
            "; the {} is a program outside the group (operator.source = \"external\"): start it",
            outside.join(", ")
        ));
    }
    hint
}

/// Waits until every stage is connected. Returns false on a termination
/// request, and [`PipelineNotReady`] past the settings' ready timeout.
fn wait_for_pipeline(run: &ClockRun, ctx: &IpcContext) -> Result<bool> {
    let hosts = ctx.subscribe::<HostReady>(Role::Clock)?;
    let needs = run.group.readiness_on_host(|r| !run.elsewhere.contains(&r));
    let mut ready_elsewhere = 0;
    let mut last_report = 0;
    let started = monotonic_ns();
    let timeout_ns = (run.settings.ready_timeout_s * 1e9) as u64;
    loop {
        match pipeline_ready(run, ctx, &needs, &hosts, &mut ready_elsewhere)? {
            None => return Ok(true),
            Some(missing) => {
                let now = monotonic_ns();
                if now - started > timeout_ns {
                    return Err(PipelineNotReady {
                        waited_s: run.settings.ready_timeout_s,
                        hint: not_ready_hint(run, &missing),
                        missing,
                    }
                    .into());
                }
                if now - last_report > 2_000_000_000 {
                    tracing::info!(%missing, "waiting for the pipeline");
                    last_report = now;
                }
            }
        }
        if !sleep_unless_stopped(ctx.node(), Duration::from_millis(5)) {
            return Ok(false);
        }
    }
}

/// Runs the clock until SIGINT/SIGTERM; a clock that replaces one that
/// stopped continues from `resume`.
pub fn run(run: &ClockRun, ctx: &IpcContext, resume: &Resume) -> Result<()> {
    let clock = &run.settings;
    let mode = clock.mode.wire();
    let period = Duration::from_secs_f64(clock.period_s());
    let lockstep_timeout = Duration::from_millis(clock.lockstep_timeout_ms);
    let ticks = ctx.publish::<Tick>(Role::Clock)?;
    let receipts = ctx.subscribe::<CommandReceipt>(Role::Clock)?;
    let episodes = ctx.subscribe::<EpisodeEvent>(Role::Clock)?;
    let run_controls = ctx.subscribe::<RunControl>(Role::Clock)?;

    if !wait_for_pipeline(run, ctx)? {
        return Ok(());
    }
    tracing::info!(
        mode = mode.name(),
        rate_hz = clock.rate_hz,
        "pipeline connected, ticking"
    );

    let waitset = new_waitset().context("creating the clock's WaitSet")?;
    let _receipt_guard = waitset
        .attach_notification(receipts.listener())
        .context("attaching receipts")?;
    let _episode_guard = waitset
        .attach_notification(episodes.listener())
        .context("attaching episode events")?;
    let _run_control_guard = waitset
        .attach_notification(run_controls.listener())
        .context("attaching run controls")?;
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
        run.episodes,
        resume.next_tick,
        resume.completed_episodes,
    );
    if resume.paused {
        // The clock this one replaces was paused: the group stays so.
        pacer.pause();
        tracing::info!("paused, as the clock this one replaces was");
    }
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
        run_controls.drain_events();
        let was_paused = pacer.paused();
        run_controls.for_each(|c| match c.action() {
            Some(RunAction::Pause) => pacer.pause(),
            Some(RunAction::Resume) => pacer.resume(),
            // The driver's.
            Some(RunAction::ResetEpisode | RunAction::SkipEpisode) => {}
            None => tracing::warn!(action = c.action, "unknown run control dropped"),
        })?;
        if pacer.paused() != was_paused {
            tracing::info!(
                tick = pacer.ticks(),
                paused = pacer.paused(),
                "paused or resumed on request"
            );
        }
        episodes.drain_events();
        episodes.for_each(|e| {
            if EpisodeEventKind::try_from(e.kind).is_ok_and(EpisodeEventKind::counts_as_completed) {
                pacer.on_episode_end();
            }
        })?;
        if mode == ClockMode::Lockstep
            && !pacer.finished()
            && !pacer.paused()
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
