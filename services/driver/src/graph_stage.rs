//! The driver as the graph drives it ([`Stage`]): a tick observes, a
//! command is checked, receipted and stepped at once, a run control asks
//! for the episode's end. The process loop adds what only a process has
//! (stamps, the scene for viewers, its log lines).

use shared_types::graph::{Message, Role};
use teleop_stage_kit::{Outgoing, Stage};

use crate::{DriverStage, Robot};

impl<R: Robot> Stage for DriverStage<R> {
    fn role(&self) -> Role {
        Role::Driver
    }

    fn on_message(&mut self, message: &Message, out: &mut Outgoing) {
        match message {
            Message::Tick(tick) => {
                let outcome = self.on_tick(tick.tick);
                for event in outcome.events {
                    out.send(event);
                }
                if let Some(mut obs) = outcome.observation {
                    obs.stamps = tick.stamps;
                    out.send(obs);
                }
            }
            Message::Command(command) => {
                let (receipt, _) = self.on_command(command);
                out.send(receipt);
                // The coming period's physics now, as the process does once
                // the receipt is out.
                self.advance();
            }
            Message::RunControl(control) => {
                self.on_run_control(control);
            }
            _ => {}
        }
    }
}
