//! ik-blend as the graph drives it ([`Stage`]): observations are kept by
//! tick; an operator input makes the human action and, when the agent has
//! a say, a request whose reply (or the runner's deadline) makes the
//! command; a control update sets gamma. The process runner adds the
//! deadline on the wire and the stamps.

use shared_types::graph::{Message, Role, ServiceId};
use teleop_stage_kit::{Outgoing, Stage};

use crate::IkBlendStage;

impl Stage for IkBlendStage {
    fn role(&self) -> Role {
        Role::IkBlend
    }

    fn on_group(&mut self, roles: &[Role]) {
        self.messages.agent_connected = roles.contains(&Role::Assist);
    }

    fn on_message(&mut self, message: &Message, out: &mut Outgoing) {
        match message {
            Message::Observation(obs) => self.messages.recent.push(**obs),
            Message::OperatorInput(input) => {
                // A reply still awaited is past its deadline: the next
                // input is here.
                self.on_deadline(out);
                let Some(obs) = self.messages.recent.of_tick(input.tick).copied() else {
                    teleop_stage_kit::warn_throttled!(
                        self.missing_warning,
                        tick = input.tick,
                        "operator input without its observation: holding"
                    );
                    out.send(self.on_missing_observation(input));
                    return;
                };
                let step = self.on_input(&obs, input, self.messages.agent_connected);
                out.send(step.human);
                match step.request {
                    Some(request) => {
                        self.messages.awaiting = Some(request.tick);
                        out.send(request);
                    }
                    None => out.send(self.on_reply(None)),
                }
            }
            Message::AssistReply(reply) if self.messages.awaiting == Some(reply.tick) => {
                self.messages.awaiting = None;
                out.send(self.on_reply(Some(reply)));
            }
            Message::Control(update) => {
                let tick = self.messages.recent.newest_tick();
                self.on_control(update, tick);
            }
            _ => {}
        }
    }

    fn awaiting(&self) -> Option<ServiceId> {
        self.messages.awaiting.map(|_| ServiceId::AssistReply)
    }

    fn on_deadline(&mut self, out: &mut Outgoing) {
        if self.messages.awaiting.take().is_some() {
            out.send(self.on_reply(None));
        }
    }

    fn on_stop(&mut self) {
        let c = self.counters();
        tracing::info!(
            non_finite = c.non_finite_rejected,
            clamped = c.clamped,
            fallbacks = c.assist_fallbacks,
            stale = c.stale_inputs,
            "ik-blend stopped"
        );
    }
}

#[cfg(test)]
mod tests {
    use shared_types::{AssistReply, Observation, OperatorInput, TaskId};

    use super::*;
    use crate::SafetyLimits;

    /// A pick-and-place stage at gamma 0.5 with an assist in the group, and
    /// the observation and input of tick `t` at the home pose.
    fn setup() -> (IkBlendStage, impl Fn(u64) -> (Message, Message)) {
        let limits = SafetyLimits::for_period(0.05, 0.5, 0.1);
        let mut stage = IkBlendStage::new(TaskId::GripperPickPlace, 0.5, limits).expect("stage");
        stage.on_group(&[Role::IkBlend, Role::Assist]);
        let home = teleop_kinematics::panda::HOME;
        let tcp = teleop_kinematics::fk::forward_kinematics(&home);
        let (p, r) = (tcp.translation.vector, tcp.rotation);
        let tick = move |t: u64| {
            let mut obs = Observation {
                tick: t,
                ..Observation::default()
            };
            obs.set_values(&[0.0; 27]);
            for (q, h) in obs.robot.joint_positions.iter_mut().zip(home) {
                *q = h as f32;
            }
            let input = OperatorInput {
                tick: t,
                valid: 1,
                wrist_position: [p.x as f32, p.y as f32, p.z as f32],
                wrist_orientation: [r.i as f32, r.j as f32, r.k as f32, r.w as f32],
                ..OperatorInput::default()
            };
            (obs.into(), input.into())
        };
        (stage, tick)
    }

    fn handle(stage: &mut IkBlendStage, message: &Message) -> Vec<(ServiceId, u64)> {
        let mut out = Outgoing::new(Role::IkBlend);
        stage.on_message(message, &mut out);
        out.take()
            .into_iter()
            .map(|m| {
                let tick = match &m {
                    Message::HumanAction(h) => h.tick,
                    Message::AssistRequest(r) => r.tick,
                    Message::Command(c) => c.tick,
                    other => panic!("ik-blend sent {other:?}"),
                };
                (m.service(), tick)
            })
            .collect()
    }

    #[test]
    fn an_input_asks_the_agent_and_its_reply_makes_the_command() {
        let (mut stage, tick) = setup();
        let (obs, input) = tick(3);
        assert!(handle(&mut stage, &obs).is_empty());
        let sent = handle(&mut stage, &input);
        assert_eq!(
            sent,
            [(ServiceId::HumanAction, 3), (ServiceId::AssistRequest, 3)]
        );
        assert_eq!(stage.awaiting(), Some(ServiceId::AssistReply));
        // A reply for another tick is not the one awaited.
        let stale = AssistReply {
            tick: 2,
            ..AssistReply::default()
        };
        assert!(handle(&mut stage, &stale.into()).is_empty());
        let reply = AssistReply {
            tick: 3,
            ..AssistReply::default()
        };
        assert_eq!(handle(&mut stage, &reply.into()), [(ServiceId::Command, 3)]);
        assert_eq!(stage.awaiting(), None);
    }

    #[test]
    fn every_input_gets_its_command_even_when_no_reply_comes() {
        let (mut stage, tick) = setup();
        for t in [0, 1] {
            let (obs, _) = tick(t);
            handle(&mut stage, &obs);
        }
        handle(&mut stage, &tick(0).1);
        // The next input comes before any reply: tick 0 is commanded
        // without the agent first.
        let sent = handle(&mut stage, &tick(1).1);
        assert_eq!(
            sent,
            [
                (ServiceId::Command, 0),
                (ServiceId::HumanAction, 1),
                (ServiceId::AssistRequest, 1)
            ]
        );
        let mut out = Outgoing::new(Role::IkBlend);
        stage.on_deadline(&mut out);
        assert_eq!(out.take().len(), 1, "the deadline commands tick 1");
        assert_eq!(stage.awaiting(), None);
    }

    #[test]
    fn an_input_without_its_observation_holds_and_asks_nothing() {
        let (mut stage, tick) = setup();
        assert_eq!(handle(&mut stage, &tick(7).1), [(ServiceId::Command, 7)]);
        assert_eq!(stage.awaiting(), None);
    }
}
