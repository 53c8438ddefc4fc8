//! The driver process loop. Ticks drive the robot; commands are checked
//! on arrival (size, finiteness, tick) and receipted at once, so in
//! lockstep the clock can send the next tick as soon as the command is in.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use shared_types::graph::Role;
use shared_types::{
    Command, CommandReceipt, EpisodeEvent, EpisodeEventKind, Observation, RunControl, ScenePoses,
    SceneShapes, Stage, Tick, monotonic_ns,
};
use teleop_runtime::ipc::{IpcContext, new_waitset};
use teleop_runtime::{Resume, Throttle, warn_throttled};

use teleop_driver::{CommandCheck, DriverStage, ReplayLog, Robot, SceneFeed};

/// Runs `stage` until SIGINT/SIGTERM. A driver that replaces one that
/// stopped gets the group's progress in `resume` (its stage built from
/// it too).
///
/// With a `replay_log`, the driver logs every period there, and a
/// replacement goes on with the episode its predecessor was running (a
/// simulation replays it bit for bit, a hardware robot is taken over where
/// it is); without one, or when that fails, the episode is announced
/// aborted.
pub fn run<R: Robot>(
    ctx: &IpcContext,
    mut stage: DriverStage<R>,
    resume: &Resume,
    replay_log: Option<&Path>,
) -> Result<()> {
    let ticks = ctx.subscribe::<Tick>(Role::Driver)?;
    let commands = ctx.subscribe::<Command>(Role::Driver)?;
    // A reset or skip is taken when it comes (also while paused) and ends
    // the episode at the next tick.
    let run_controls = ctx.subscribe::<RunControl>(Role::Driver)?;
    let observations = ctx.publish::<Observation>(Role::Driver)?;
    let receipts = ctx.publish::<CommandReceipt>(Role::Driver)?;
    let episode_events = ctx.publish::<EpisodeEvent>(Role::Driver)?;
    // For viewers: polled, so sent without a wake-up.
    let scene_shapes = ctx.publish::<SceneShapes>(Role::Driver)?;
    let scene_poses = ctx.publish::<ScenePoses>(Role::Driver)?;
    let mut scene = SceneFeed::new();

    let resumed = open_replay_log(&mut stage, replay_log, resume.lost_episode);
    if let Some(lost) = resume.lost_episode
        && !resumed
    {
        // The episode the previous driver was running cannot go on (the
        // robot state went with it): say so, so every stage drops it.
        episode_events.send(&stage.runner().aborted_event(lost, resume.next_tick))?;
        tracing::info!(episode = lost, "episode of the previous driver aborted");
    }

    let waitset = new_waitset().context("creating the driver's WaitSet")?;
    let _tick_guard = waitset
        .attach_notification(ticks.listener())
        .context("attaching ticks")?;
    let _command_guard = waitset
        .attach_notification(commands.listener())
        .context("attaching commands")?;
    let _run_control_guard = waitset
        .attach_notification(run_controls.listener())
        .context("attaching run controls")?;

    let mut stale_warning = Throttle::per_second();
    let mut malformed_warning = Throttle::per_second();
    let mut spinner = ctx.spinner();
    loop {
        let ready = || ticks.has_pending() || commands.has_pending();
        if !spinner.wait(&waitset, ready)? {
            break;
        }
        commands.drain_events();
        ticks.drain_events();
        run_controls.drain_events();
        run_controls.for_each(|c| {
            if let Some(request) = stage.on_run_control(c) {
                tracing::info!(?request, "the episode ends at the next tick, on request");
            }
        })?;

        let mut arrived = Vec::new();
        commands.for_each(|c| arrived.push(*c))?;
        for mut command in arrived {
            command.stamps.mark(Stage::CommandReceived, monotonic_ns());
            let (receipt, check) = stage.on_command(&command);
            match check {
                CommandCheck::Accepted => {}
                CommandCheck::Stale => warn_throttled!(
                    stale_warning,
                    tick = command.tick,
                    "stale command (not for the last observation) dropped"
                ),
                CommandCheck::Malformed => warn_throttled!(
                    malformed_warning,
                    tick = command.tick,
                    len = command.action().len(),
                    "malformed command rejected, holding"
                ),
            }
            receipts.send(&receipt)?;
        }
        // The coming period's physics, now that the receipts are out: the
        // next tick publishes its observation at once.
        stage.advance();

        let mut due = Vec::new();
        ticks.for_each(|t| due.push(*t))?;
        if !due.is_empty() {
            spinner.paced();
            // A recorder that (re)connected gets the episode events it
            // missed now, not at the next episode's end; a console the
            // scene's shapes.
            episode_events.deliver_history()?;
            scene_shapes.deliver_history()?;
        }
        for tick in due {
            let outcome = stage.on_tick(tick.tick);
            for event in &outcome.events {
                episode_events.send(event)?;
                tracing::info!(
                    tick = tick.tick,
                    episode = event.episode,
                    kind = event.kind,
                    steps = event.steps,
                    "episode event"
                );
                if event.kind == EpisodeEventKind::Started as u32
                    && let Some(shapes) =
                        scene.on_episode_started(stage.runner().robot(), event.episode)
                {
                    scene_shapes.publish(shapes)?;
                }
            }
            let not_ready = stage.counters().not_ready;
            if !stage.runner().robot().ready() && not_ready % 100 == 1 {
                tracing::error!(
                    tick = tick.tick,
                    ticks = not_ready,
                    "the robot is not ready (its controller has not acknowledged the episode's reset): no observation published"
                );
            }
            if let Some(mut obs) = outcome.observation {
                obs.stamps = tick.stamps;
                obs.stamps.mark_now(Stage::Observation);
                observations.send(&obs)?;
                let robot = stage.runner().robot();
                if let Some(poses) = scene.on_observed(robot, obs.tick, obs.episode, monotonic_ns())
                {
                    scene_poses.publish(poses)?;
                }
            }
        }
    }
    let c = stage.counters();
    tracing::info!(
        rejected = c.rejected,
        held = c.held,
        stale = c.stale,
        not_ready = c.not_ready,
        "driver stopped"
    );
    Ok(())
}

/// Opens the replay log at `path` (if any), resumes `lost` from it when it
/// holds that episode and replays, and attaches it for the periods to
/// come. Returns whether `lost` was resumed. A log that cannot be used is
/// said and costs only the resume.
fn open_replay_log<R: Robot>(
    stage: &mut DriverStage<R>,
    path: Option<&Path>,
    lost: Option<u64>,
) -> bool {
    let Some(path) = path else {
        return false;
    };
    let action_dim = stage.runner().robot().task().spec().action_dim;
    let (log, logged) = match ReplayLog::open(path, action_dim) {
        Ok(opened) => opened,
        Err(e) => {
            tracing::error!(error = %e, "replay log not usable: episodes cannot be resumed after a driver restart");
            return false;
        }
    };
    let mut resumed = false;
    if let (Some(lost), Some(logged)) = (lost, logged)
        && logged.episode == lost
    {
        let started = Instant::now();
        match stage.resume_episode(&logged) {
            Ok(()) => {
                resumed = true;
                tracing::info!(
                    episode = lost,
                    periods = logged.periods.len(),
                    replay_ms = started.elapsed().as_secs_f64() * 1e3,
                    "episode of the previous driver resumed from the replay log"
                );
            }
            Err(e) => tracing::warn!(episode = lost, error = %e, "episode not resumed"),
        }
    }
    stage.attach_log(log);
    resumed
}
