//! The assist as the graph drives it ([`teleop_stage_kit::Stage`]): each
//! request is answered with the shared action of its tick, unless its
//! deadline has passed.

use shared_types::graph::{Message, Role};
use shared_types::monotonic_ns;
use teleop_stage_kit::Outgoing;

use crate::AssistStage;

impl teleop_stage_kit::Stage for AssistStage {
    fn role(&self) -> Role {
        Role::Assist
    }

    fn on_message(&mut self, message: &Message, out: &mut Outgoing) {
        if let Message::AssistRequest(request) = message {
            match self.reply(request, monotonic_ns()) {
                Some(reply) => out.send(reply),
                None => teleop_stage_kit::warn_throttled!(
                    self.expired_warning,
                    tick = request.tick,
                    expired = self.counters().expired,
                    "assist request past its deadline: dropped"
                ),
            }
        }
    }

    fn on_stop(&mut self) {
        let c = self.counters();
        tracing::info!(
            answered = c.answered,
            rejected = c.rejected,
            expired = c.expired,
            "assist stopped"
        );
    }
}
