//! The ik-blend process loop: woken by each operator input, it pairs it
//! with the observation of the same tick, runs [`IkBlendStage`], sends the
//! assist request and waits for the reply up to the deadline when the
//! stage asks for one, and publishes `a_h` and the command.

use core::time::Duration;

use anyhow::{Context, Result};
use shared_types::graph::Role;
use shared_types::{
    AssistReply, AssistRequest, Command, ControlUpdate, HumanAction, Observation, OperatorInput,
    Stage, monotonic_ns,
};
use teleop_runtime::ipc::{Inbox, IpcContext, ServiceWaitSet, new_waitset, wait_spinning};
use teleop_runtime::{Throttle, warn_throttled};

use teleop_ik_blend::{IkBlendStage, RecentObservations};

/// Waits for the assist reply to `tick` until `deadline_ns`, polling for
/// up to `spin` before each block.
fn await_reply(
    waitset: &ServiceWaitSet,
    replies: &Inbox<AssistReply>,
    tick: u64,
    deadline_ns: u64,
    spin: Duration,
) -> Result<Option<AssistReply>> {
    loop {
        replies.drain_events();
        let mut found = None;
        // Any reply for the tick ends the wait (a rejected sample too):
        // the stage decides what it is worth.
        replies.for_each(|r| {
            if r.tick == tick {
                found = Some(*r);
            }
        })?;
        if found.is_some() {
            return Ok(found);
        }
        let now = monotonic_ns();
        if now >= deadline_ns {
            return Ok(None);
        }
        let left = Some(Duration::from_nanos(deadline_ns - now));
        if !wait_spinning(waitset, left, spin, || replies.has_pending())? {
            return Ok(None);
        }
    }
}

/// Runs `stage` until SIGINT/SIGTERM, waiting up to `assist_deadline` for
/// each assist reply. Gamma starts at the stage's and follows
/// `teleop set-gamma` while running.
pub fn run(ctx: &IpcContext, mut stage: IkBlendStage, assist_deadline: Duration) -> Result<()> {
    let assist_deadline = assist_deadline.as_nanos() as u64;

    let observations = ctx.subscribe::<Observation>(Role::IkBlend)?;
    let inputs = ctx.subscribe::<OperatorInput>(Role::IkBlend)?;
    let replies = ctx.subscribe::<AssistReply>(Role::IkBlend)?;
    let requests = ctx.publish::<AssistRequest>(Role::IkBlend)?;
    let human_actions = ctx.publish::<HumanAction>(Role::IkBlend)?;
    let commands = ctx.publish::<Command>(Role::IkBlend)?;
    let controls = ctx.subscribe::<ControlUpdate>(Role::IkBlend)?;

    let waitset = new_waitset().context("creating ik-blend's WaitSet")?;
    let _input_guard = waitset
        .attach_notification(inputs.listener())
        .context("attaching operator inputs")?;
    let reply_waitset = new_waitset().context("creating the reply WaitSet")?;
    let _reply_guard = reply_waitset
        .attach_notification(replies.listener())
        .context("attaching assist replies")?;

    // Observations of the last few ticks, by tick: a late input is paired
    // with its own observation, not the newest one.
    let mut recent = RecentObservations::default();
    let mut missing_warning = Throttle::per_second();

    let mut spinner = ctx.spinner();
    loop {
        if !spinner.wait(&waitset, || inputs.has_pending())? {
            break;
        }
        inputs.drain_events();
        observations.drain_events();
        observations.for_each(|o| recent.push(*o))?;
        let mut pending = Vec::new();
        inputs.for_each(|i| pending.push(*i))?;
        if !pending.is_empty() {
            spinner.paced();
        }
        if let Some(update) = controls.latest()? {
            stage.on_control(&update, pending.first().map(|i| i.tick));
        }
        for input in pending {
            let Some(obs) = recent.of_tick(input.tick).copied() else {
                warn_throttled!(
                    missing_warning,
                    tick = input.tick,
                    "operator input without its observation: holding"
                );
                let mut command = stage.on_missing_observation(&input);
                command.stamps.mark_now(Stage::Command);
                commands.send(&command)?;
                continue;
            };
            let step = stage.on_input(&obs, &input, requests.subscribers() > 0);
            let mut human = step.human;
            human.stamps.mark_now(Stage::HumanAction);
            human_actions.publish(&human)?;
            let mut stamps = human.stamps;

            let reply = match step.request {
                Some(mut request) => {
                    let now = monotonic_ns();
                    request.deadline_ns = now + assist_deadline;
                    stamps.mark(Stage::AssistRequest, now);
                    request.stamps = stamps;
                    requests.send(&request)?;
                    let reply = await_reply(
                        &reply_waitset,
                        &replies,
                        obs.tick,
                        request.deadline_ns,
                        ctx.spin(),
                    )?;
                    if let Some(t) = reply
                        .as_ref()
                        .and_then(|r| r.stamps.get(Stage::AssistReply))
                    {
                        stamps.mark(Stage::AssistReply, t);
                    }
                    reply
                }
                None => None,
            };
            let mut command = stage.on_reply(reply.as_ref());
            command.stamps = stamps;
            command.stamps.mark_now(Stage::Command);
            commands.send(&command)?;
        }
    }
    let c = stage.counters();
    tracing::info!(
        non_finite = c.non_finite_rejected,
        clamped = c.clamped,
        fallbacks = c.assist_fallbacks,
        stale = c.stale_inputs,
        "ik-blend stopped"
    );
    Ok(())
}
