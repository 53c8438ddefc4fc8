//! ik-blend as the graph drives it ([`Stage`]): observations are kept by
//! tick; an operator input makes the human action and, when the agent has
//! a say, a request whose reply (or the runner's deadline) makes the
//! command; a control update sets gamma. The process loop adds the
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
                let Some(obs) = self.messages.recent.of_tick(input.tick).copied() else {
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
            Message::Control(update) => self.on_control(update, None),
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
}
