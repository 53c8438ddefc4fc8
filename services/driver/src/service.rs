//! The driver process loop. Ticks drive the robot; commands are checked
//! on arrival (size, finiteness, tick) and receipted at once, so in
//! lockstep the clock can send the next tick as soon as the command is in.

use anyhow::{Context, Result};
use shared_types::{
    Command, CommandReceipt, EpisodeEvent, Observation, Stage, Tick, monotonic_ns, services,
};
use teleop_runtime::Resume;
use teleop_runtime::ipc::{IpcContext, new_waitset, wait_for_events};
use teleop_runtime::profile::Profile;

use crate::episodes::EpisodeRunner;
use crate::robot::Robot;

/// Counters of the driver's input checks.
#[derive(Debug, Default, Clone, Copy)]
struct Counters {
    rejected: u64,
    held: u64,
    stale: u64,
    not_ready: u64,
}

/// Runs the driver on `robot` until SIGINT/SIGTERM. A driver that
/// replaces one that stopped gets the group's progress in `resume`.
pub fn run<R: Robot>(profile: &Profile, ctx: &IpcContext, robot: R, resume: &Resume) -> Result<()> {
    let action_dim = robot.task().spec().action_dim;
    let driver_kind = robot.kind() as u32;
    let mut runner = EpisodeRunner::resumed(robot, profile.seed, profile.episodes, resume);
    let ticks = ctx.inbox::<Tick>(services::TICK, 8)?;
    let commands = ctx.inbox::<Command>(services::COMMAND, 8)?;
    let observations = ctx.outbox::<Observation>(services::OBSERVATION)?;
    let receipts = ctx.outbox::<CommandReceipt>(services::COMMAND_RECEIPT)?;
    let episode_events = ctx.outbox::<EpisodeEvent>(services::EPISODE_EVENT)?;

    if let Some(lost) = resume.lost_episode {
        // The episode the previous driver was running cannot go on (the
        // robot state went with it): say so, so every stage drops it.
        episode_events.send(&runner.aborted_event(lost, resume.next_tick))?;
        tracing::info!(episode = lost, "episode of the previous driver aborted");
    }

    let waitset = new_waitset().context("creating the driver's WaitSet")?;
    let _tick_guard = waitset
        .attach_notification(ticks.listener())
        .context("attaching ticks")?;
    let _command_guard = waitset
        .attach_notification(commands.listener())
        .context("attaching commands")?;

    let mut counters = Counters::default();
    let mut last_observed_tick: Option<u64> = None;
    let mut pending: Option<Command> = None;
    let mut receipt = CommandReceipt {
        driver: driver_kind,
        ..CommandReceipt::default()
    };

    loop {
        if !wait_for_events(&waitset, None)? {
            break;
        }
        commands.drain_events();
        ticks.drain_events();

        let mut arrived = Vec::new();
        commands.for_each(|c| arrived.push(*c))?;
        for mut command in arrived {
            let now = monotonic_ns();
            command.stamps.mark(Stage::CommandReceived, now);
            if Some(command.tick) != last_observed_tick {
                counters.stale += 1;
                counters.rejected += 1;
                tracing::warn!(
                    tick = command.tick,
                    "stale command (not for the last observation) dropped"
                );
                continue;
            }
            let values = command.action();
            if values.len() != action_dim || !values.iter().all(|v| v.is_finite()) {
                counters.rejected += 1;
                tracing::warn!(
                    tick = command.tick,
                    len = values.len(),
                    "malformed command rejected, holding"
                );
            } else {
                pending = Some(command);
            }
            receipt.tick = command.tick;
            receipt.episode = command.episode;
            receipt.tick_to_command_ns = command
                .stamps
                .between(Stage::Tick, Stage::CommandReceived)
                .unwrap_or(0);
            receipt.rejected_commands = counters.rejected;
            receipt.held_ticks = counters.held;
            receipt.source = command.source;
            receipt.stamps = command.stamps;
            receipts.send(&receipt)?;
        }

        let mut due = Vec::new();
        ticks.for_each(|t| due.push(*t))?;
        for tick in due {
            let command = pending.take();
            let outcome = runner.on_tick(tick.tick, command.as_ref().map(|c| c.action()));
            if outcome.held && last_observed_tick.is_some() && !runner.done() {
                counters.held += 1;
            }
            for event in &outcome.events {
                episode_events.send(event)?;
                tracing::info!(
                    tick = tick.tick,
                    episode = event.episode,
                    kind = event.kind,
                    steps = event.steps,
                    "episode event"
                );
            }
            let ready = runner.robot().ready();
            if !ready {
                counters.not_ready += 1;
                if counters.not_ready % 100 == 1 {
                    tracing::error!(
                        tick = tick.tick,
                        ticks = counters.not_ready,
                        "the robot is not ready (its controller has not acknowledged the episode's reset): no observation published"
                    );
                }
            }
            match outcome.observation.filter(|_| ready) {
                Some(mut obs) => {
                    obs.stamps = tick.stamps;
                    obs.stamps.mark_now(Stage::Observation);
                    observations.send(&obs)?;
                    last_observed_tick = Some(tick.tick);
                }
                None => last_observed_tick = None,
            }
        }
    }
    tracing::info!(
        rejected = counters.rejected,
        held = counters.held,
        stale = counters.stale,
        not_ready = counters.not_ready,
        "driver stopped"
    );
    Ok(())
}
