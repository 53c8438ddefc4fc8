//! The recorder as the graph drives it ([`Stage`]): every part of a tick
//! goes into its episode's row, an episode's end gives the finished
//! episode (or why it was not kept), held until the runner takes it. The
//! process loop adds the journal, the writer thread and the progress.

use shared_types::EpisodeEvent;
use shared_types::graph::{Message, Role};
use teleop_stage_kit::{Outgoing, Stage};

use crate::{Discarded, EpisodeAssembler, EpisodeRecord};

/// An episode that ended: its end event and what became of it.
pub type Ended = (EpisodeEvent, Result<EpisodeRecord, Discarded>);

/// The [`EpisodeAssembler`] fed by the graph's messages.
#[derive(Debug)]
pub struct RecorderStage {
    assembler: EpisodeAssembler,
    ended: Vec<Ended>,
}

impl RecorderStage {
    /// The stage around `assembler`.
    pub fn new(assembler: EpisodeAssembler) -> Self {
        Self {
            assembler,
            ended: Vec::new(),
        }
    }

    /// The episodes that ended since the last call, in order.
    pub fn take_ended(&mut self) -> Vec<Ended> {
        std::mem::take(&mut self.ended)
    }
}

impl Stage for RecorderStage {
    fn role(&self) -> Role {
        Role::Recorder
    }

    fn on_message(&mut self, message: &Message, _out: &mut Outgoing) {
        let a = &mut self.assembler;
        match message {
            Message::Observation(o) => a.on_observation(o),
            Message::OperatorInput(i) => a.on_operator_input(i),
            Message::HumanAction(h) => a.on_human_action(h),
            Message::AssistReply(r) => a.on_assist_reply(r),
            Message::Command(c) => a.on_command(c),
            Message::EpisodeEvent(e) => {
                if let Some(outcome) = a.on_episode_event(e) {
                    self.ended.push((**e, outcome));
                }
            }
            _ => {}
        }
    }
}
