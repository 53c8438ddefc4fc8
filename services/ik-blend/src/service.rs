//! The ik-blend process loop: woken by each operator input, it pairs it
//! with the observation of the same tick, asks the agent when gamma > 0 and
//! an assist process is connected, and publishes `a_h` and the command.

use core::time::Duration;
use std::collections::VecDeque;

use anyhow::{Context, Result};
use shared_types::{
    AssistReply, AssistRequest, Command, ControlUpdate, HumanAction, Observation, OperatorInput,
    Stage, monotonic_ns, services,
};
use teleop_kinematics::panda::DOF;
use teleop_runtime::ipc::{Inbox, IpcContext, ServiceWaitSet, new_waitset, wait_for_events};
use teleop_runtime::profile::Profile;

use crate::{ACTION_DIM, HumanActionOutput, IkBlend, MeasuredArm, Retargeting, SafetyLimits};

/// The gamma after a control update: the update's when it is a valid
/// control ratio, else the current one (the update is logged and ignored).
pub fn apply_control(current: f32, update: &ControlUpdate, tick: Option<u64>) -> f32 {
    if shared_types::is_valid_gamma(update.gamma) {
        if update.gamma != current {
            tracing::info!(tick = ?tick, from = current, to = update.gamma, "gamma changed");
        }
        update.gamma
    } else {
        tracing::warn!(tick = ?tick, gamma = update.gamma, "control update with a gamma outside [0, 1] ignored");
        current
    }
}

/// How many past observations ik-blend keeps to pair late inputs.
const RECENT_OBSERVATIONS: usize = 8;

/// The measured arm in an observation.
pub fn measured_arm(obs: &Observation) -> MeasuredArm {
    let mut q = [0.0; DOF];
    q.copy_from_slice(&obs.robot.joint_positions[..DOF]);
    MeasuredArm {
        q,
        gripper_width: obs.robot.gripper_width,
    }
}

/// Waits for the assist reply to `tick` until `deadline_ns`.
fn await_reply(
    waitset: &ServiceWaitSet,
    replies: &Inbox<AssistReply>,
    tick: u64,
    deadline_ns: u64,
) -> Result<Option<AssistReply>> {
    loop {
        replies.drain_events();
        let mut found = None;
        replies.for_each(|r| {
            if r.tick == tick && r.status == 0 {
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
        if !wait_for_events(waitset, Some(Duration::from_nanos(deadline_ns - now)))? {
            return Ok(None);
        }
    }
}

/// Runs ik-blend until SIGINT/SIGTERM.
pub fn run(profile: &Profile, ctx: &IpcContext) -> Result<()> {
    let limits = SafetyLimits::for_period(
        profile.tick_period_s(),
        profile.ik_blend.max_velocity_fraction,
        profile.ik_blend.gripper_speed,
    );
    let mut ik_blend = IkBlend::new(Retargeting::default(), limits);
    // From the profile, then from `teleop set-gamma` while running.
    let mut gamma = profile.agent.gamma;
    let assist_deadline = (profile.agent.assist_deadline_ms * 1e6) as u64;

    let observations = ctx.inbox::<Observation>(services::OBSERVATION, 8)?;
    let inputs = ctx.inbox::<OperatorInput>(services::OPERATOR_INPUT, 8)?;
    let replies = ctx.inbox::<AssistReply>(services::ASSIST_REPLY, 8)?;
    let requests = ctx.outbox::<AssistRequest>(services::ASSIST_REQUEST)?;
    let human_actions = ctx.outbox::<HumanAction>(services::HUMAN_ACTION)?;
    let commands = ctx.outbox::<Command>(services::COMMAND)?;
    let controls = ctx.inbox::<ControlUpdate>(services::CONTROL, 4)?;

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
    let mut recent: VecDeque<Observation> = VecDeque::with_capacity(RECENT_OBSERVATIONS);
    let mut request = AssistRequest::default();
    let mut human_msg = HumanAction::default();
    let mut command = Command::default();

    loop {
        if !wait_for_events(&waitset, None)? {
            break;
        }
        inputs.drain_events();
        observations.drain_events();
        observations.for_each(|o| {
            if recent.len() == RECENT_OBSERVATIONS {
                recent.pop_front();
            }
            recent.push_back(*o);
        })?;
        let mut pending = Vec::new();
        inputs.for_each(|i| pending.push(*i))?;
        if let Some(update) = controls.latest()? {
            gamma = apply_control(gamma, &update, pending.first().map(|i| i.tick));
        }
        for input in pending {
            let obs = match recent.iter().rev().find(|o| o.tick == input.tick) {
                Some(o) => *o,
                None => {
                    // Keep the loop flowing (the driver and the recorder
                    // expect a command per tick): hold still this tick.
                    ik_blend.count_stale_input();
                    tracing::warn!(
                        tick = input.tick,
                        "operator input without its observation: holding"
                    );
                    command = Command {
                        tick: input.tick,
                        episode: input.episode,
                        stamps: input.stamps,
                        ..Command::default()
                    };
                    command.set_action(&[0.0; ACTION_DIM]);
                    command.stamps.mark_now(Stage::Command);
                    commands.send(&command)?;
                    continue;
                }
            };
            let arm = measured_arm(&obs);
            let human = ik_blend.human_action(&arm, &input);
            let mut stamps = input.stamps;
            stamps.mark_now(Stage::HumanAction);

            human_msg.tick = input.tick;
            human_msg.episode = input.episode;
            human_msg.ik_converged = u32::from(human.converged);
            human_msg.set_action(&human.action);
            human_msg.stamps = stamps;
            human_actions.publish(&human_msg)?;

            let reply = ask_agent(&mut AgentCall {
                requests: &requests,
                replies: &replies,
                waitset: &reply_waitset,
                request: &mut request,
                obs: &obs,
                human: &human,
                gamma,
                deadline_ns: assist_deadline,
                stamps: &mut stamps,
            })?;
            let out = ik_blend.command(&arm, &human, gamma, reply.as_ref().map(|r| r.action()));

            command.tick = input.tick;
            command.episode = input.episode;
            command.set_action(&out.command);
            command.source = out.source as u32;
            command.gamma = gamma;
            command.flags = out.flags;
            command.stamps = stamps;
            command.stamps.mark_now(Stage::Command);
            commands.send(&command)?;
            if out.flags & Command::FLAG_NON_FINITE != 0 {
                tracing::warn!(tick = input.tick, "non-finite action rejected, holding");
            }
        }
    }
    let c = ik_blend.counters();
    tracing::info!(
        non_finite = c.non_finite_rejected,
        clamped = c.clamped,
        fallbacks = c.assist_fallbacks,
        stale = c.stale_inputs,
        "ik-blend stopped"
    );
    Ok(())
}

struct AgentCall<'a> {
    requests: &'a teleop_runtime::Outbox<AssistRequest>,
    replies: &'a Inbox<AssistReply>,
    waitset: &'a ServiceWaitSet,
    request: &'a mut AssistRequest,
    obs: &'a Observation,
    human: &'a HumanActionOutput,
    gamma: f32,
    deadline_ns: u64,
    stamps: &'a mut shared_types::StageStamps,
}

/// Sends the assist request and waits for its reply, when the agent has a
/// say (gamma > 0, input valid) and an assist process is connected.
fn ask_agent(call: &mut AgentCall<'_>) -> Result<Option<AssistReply>> {
    if call.gamma <= 0.0 || !call.human.valid || call.requests.subscribers() == 0 {
        return Ok(None);
    }
    let now = monotonic_ns();
    call.request.tick = call.obs.tick;
    call.request.episode = call.obs.episode;
    call.request.gamma = call.gamma;
    call.request
        .set(call.obs.values(), &call.human.action[..ACTION_DIM]);
    call.request.deadline_ns = now + call.deadline_ns;
    call.stamps.mark(Stage::AssistRequest, now);
    call.request.stamps = *call.stamps;
    call.requests.send(call.request)?;
    let reply = await_reply(
        call.waitset,
        call.replies,
        call.obs.tick,
        call.request.deadline_ns,
    )?;
    if let Some(r) = &reply
        && let Some(t) = r.stamps.get(Stage::AssistReply)
    {
        call.stamps.mark(Stage::AssistReply, t);
    }
    Ok(reply)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_valid_update_sets_gamma_and_a_bad_one_is_ignored() {
        let update = |gamma| ControlUpdate {
            sequence: 1,
            gamma,
            _reserved: 0,
        };
        assert_eq!(apply_control(0.0, &update(0.5), Some(3)), 0.5);
        for bad in [f32::NAN, -0.1, 1.5, f32::INFINITY] {
            assert_eq!(apply_control(0.25, &update(bad), None), 0.25, "{bad}");
        }
    }
}
