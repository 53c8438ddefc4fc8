//! The operator as the graph drives it ([`Stage`]): each observation is
//! answered with the input of the same tick.

use shared_types::graph::{Message, Role, ServiceId};
use teleop_stage_kit::{Outgoing, Stage};

use crate::OperatorStage;

impl Stage for OperatorStage {
    fn role(&self) -> Role {
        Role::Operator
    }

    /// The observations; the device samples are the device bridge's.
    fn takes(&self, service: ServiceId) -> bool {
        service == ServiceId::Observation
    }

    fn on_message(&mut self, message: &Message, out: &mut Outgoing) {
        if let Message::Observation(obs) = message {
            out.send(self.on_observation(obs));
        }
    }
}
