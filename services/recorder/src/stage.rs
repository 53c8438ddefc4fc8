//! The recorder's stage: every part of a tick goes into its episode's row,
//! an episode's end gives the finished episode (or why it was not kept).
//! One entry point, [`RecorderStage::feed`], for live messages and for the
//! journal's replay; as the graph drives it ([`Stage`]) the ended episodes
//! are held until the runner takes them. The process loop adds the
//! journal, the writer thread and the progress.

use shared_types::EpisodeEvent;
use shared_types::graph::{Message, Role};
use teleop_stage_kit::{Outgoing, Stage};

use crate::journal::Entry;
use crate::{Discarded, EpisodeAssembler, EpisodeRecord};

/// An episode that ended: its end event and what became of it.
pub type Ended = (EpisodeEvent, Result<EpisodeRecord, Discarded>);

/// The [`EpisodeAssembler`] fed one message at a time.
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

    /// The assembler (its run id, the episodes in progress).
    pub fn assembler(&self) -> &EpisodeAssembler {
        &self.assembler
    }

    /// Feeds one message, live or replayed; an episode's end returns it.
    pub fn feed(&mut self, entry: &Entry) -> Option<Ended> {
        let a = &mut self.assembler;
        match entry {
            Entry::Observation(o) => a.on_observation(o),
            Entry::OperatorInput(i) => a.on_operator_input(i),
            Entry::HumanAction(h) => a.on_human_action(h),
            Entry::Command(c) => a.on_command(c),
            Entry::AssistReply(r) => a.on_assist_reply(r),
            Entry::Concluded(e) => a.mark_concluded(*e),
            Entry::Event(e) => return a.on_episode_event(e).map(|o| (*e, o)),
        }
        None
    }

    /// The episodes that ended since the last call, in order (those
    /// [`Stage::on_message`] fed).
    pub fn take_ended(&mut self) -> Vec<Ended> {
        std::mem::take(&mut self.ended)
    }
}

impl Stage for RecorderStage {
    fn role(&self) -> Role {
        Role::Recorder
    }

    fn on_message(&mut self, message: &Message, _out: &mut Outgoing) {
        let entry = match message {
            Message::Observation(o) => Entry::Observation(**o),
            Message::OperatorInput(i) => Entry::OperatorInput(**i),
            Message::HumanAction(h) => Entry::HumanAction(**h),
            Message::AssistReply(r) => Entry::AssistReply(**r),
            Message::Command(c) => Entry::Command(**c),
            Message::EpisodeEvent(e) => Entry::Event(**e),
            _ => return,
        };
        if let Some(ended) = self.feed(&entry) {
            self.ended.push(ended);
        }
    }
}
