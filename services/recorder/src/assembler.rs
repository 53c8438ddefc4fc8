//! Builds complete episodes from the per-tick messages.
//!
//! Messages of one tick arrive on different services; rows are keyed by
//! tick and filled as parts arrive. The driver publishes an episode's end
//! after it received the command of the episode's last tick, so by the time
//! the end event is handled (after draining every other service) all rows
//! of the episode are present. The episode is the `steps` rows of its
//! episode before the end event, by episode step from 0 (from the
//! observations): the start event is not needed, so a recorder that
//! subscribed to episode events a moment late loses nothing, and a tick the
//! driver missed (stalled) is simply not a row.
//!
//! A row whose control period the driver stepped on held setpoints (the
//! next observation, or the end, says so) is written with a zero command of
//! source [`CommandSource::Held`], whatever arrived for it: that is what
//! the robot did while the operator, ik-blend or assist was down or late.
//! A row missing its operator input, human action or command (their sender
//! restarted between sending and the recorder reading them) is written with
//! the missing part zero and marked in the row's `gaps`, so training and
//! the alignment skip what is unknown and the completed episode is kept.
//! Only an episode whose first tick or an observation never arrived is
//! discarded and counted: a step without its observation has no row.

use std::collections::{BTreeMap, BTreeSet};

/// Episodes remembered as concluded, against a replayed or repeated end.
const CONCLUDED_KEPT: usize = 64;

use shared_types::{
    AssistReply, Command, CommandSource, DriverKind, EpisodeEvent, EpisodeEventKind, HumanAction,
    Observation, OperatorInput, TaskId,
};

use teleop_dataset::{EpisodeMeta, EpisodeRecord, Row, gaps, proposal, robot_state_row};

/// Who operated the episode of a seed (a surrogate persona's name), for
/// [`EpisodeMeta::persona`].
pub type PersonaOf = Box<dyn Fn(u64) -> String + Send>;

#[derive(Debug, Default, Clone)]
struct PartialRow {
    episode: u64,
    episode_step: u64,
    driver: u32,
    observation: Option<Row>,
    /// The observation says the period before it held.
    held_before: bool,
    operator_input: bool,
    human_action: bool,
    command: bool,
}

/// Why an episode was not written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Discarded {
    /// The episode.
    pub episode: u64,
    /// What was missing.
    pub reason: String,
    /// Rows that were missing a part (for an aborted episode: its rows).
    pub missing_rows: u64,
    /// The episode was aborted (not completed), not lost.
    pub aborted: bool,
}

/// Episode assembly state: the recorder stage, one entry point per message
/// kind. Feed a tick's observation before its other parts, and every part
/// of a tick before the episode events that follow it (the recorder
/// process feeds them in that order; so does the in-process runner): a
/// part whose observation has not been fed is not recorded.
///
/// Time budget: each `on_*` call copies one message into its row (well
/// under 10 us); an episode's end builds its record (about 1 ms for a
/// 30 s episode), off the loop's critical path in the recorder process.
pub struct EpisodeAssembler {
    task: TaskId,
    template: EpisodeMeta,
    persona_of: Option<PersonaOf>,
    rows: BTreeMap<u64, PartialRow>,
    started: BTreeMap<u64, EpisodeEvent>,
    concluded: BTreeSet<u64>,
}

impl std::fmt::Debug for EpisodeAssembler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EpisodeAssembler")
            .field("task", &self.task)
            .field("template", &self.template)
            .field("persona_of", &self.persona_of.is_some())
            .field("rows", &self.rows.len())
            .field("started", &self.started.len())
            .finish()
    }
}

impl EpisodeAssembler {
    /// An assembler whose episodes get `template`'s metadata (episode,
    /// seed and outcome are filled per episode).
    pub fn new(task: TaskId, template: EpisodeMeta) -> Self {
        Self {
            task,
            template,
            persona_of: None,
            rows: BTreeMap::new(),
            started: BTreeMap::new(),
            concluded: BTreeSet::new(),
        }
    }

    /// Names each episode's operator with `persona_of(episode seed)`.
    pub fn with_persona_of(mut self, persona_of: PersonaOf) -> Self {
        self.persona_of = Some(persona_of);
        self
    }

    /// Marks `episode` as done (written or discarded by an earlier
    /// recorder of the run): its end event, seen again, is ignored.
    pub fn mark_concluded(&mut self, episode: u64) {
        self.concluded.insert(episode);
        while self.concluded.len() > CONCLUDED_KEPT {
            self.concluded.pop_first();
        }
    }

    /// The run id episodes are written under.
    pub fn run_id(&self) -> &str {
        &self.template.run_id
    }

    fn row(&mut self, tick: u64) -> &mut PartialRow {
        self.rows.entry(tick).or_default()
    }

    /// Records the observation of its tick. An observation of another task
    /// (a driver of another task) is not recorded, so its episode is
    /// discarded as incomplete rather than written under the wrong layout.
    /// One seen again (from the journal and the publisher's history after
    /// a restart) leaves its row as it is. Every other part is idempotent.
    pub fn on_observation(&mut self, obs: &Observation) {
        let spec = self.task.spec();
        if obs.task != self.task as u32 || obs.values().len() != spec.observation_dim {
            return;
        }
        if self
            .rows
            .get(&obs.tick)
            .is_some_and(|r| r.observation.is_some() && r.episode == obs.episode)
        {
            return;
        }
        let mut row = Row::zeros(spec.observation_dim, spec.action_dim);
        row.tick = obs.tick;
        row.observation = obs.values().to_vec();
        row.robot_state = robot_state_row(self.task, &obs.robot);
        row.stamps = obs.stamps.ns;
        let r = self.row(obs.tick);
        r.episode = obs.episode;
        r.episode_step = obs.episode_step;
        r.driver = obs.driver;
        r.held_before = obs.held_before();
        r.observation = Some(row);
    }

    /// Records the operator input of its tick.
    pub fn on_operator_input(&mut self, input: &OperatorInput) {
        let r = self.row(input.tick);
        if let Some(row) = &mut r.observation {
            row.operator_input[..3].copy_from_slice(&input.wrist_position);
            row.operator_input[3..7].copy_from_slice(&input.wrist_orientation);
            row.operator_input[7] = input.grip;
            row.phase = input.phase;
            r.operator_input = true;
        }
    }

    /// Records the human action of its tick.
    pub fn on_human_action(&mut self, action: &HumanAction) {
        let r = self.row(action.tick);
        if let Some(row) = &mut r.observation {
            row.human_action = action.action().to_vec();
            r.human_action = true;
        }
    }

    /// Records the command of its tick.
    pub fn on_command(&mut self, command: &Command) {
        let r = self.row(command.tick);
        if let Some(row) = &mut r.observation {
            row.command = command.action().to_vec();
            row.command_source = command.source;
            row.gamma = command.gamma;
            row.command_flags = command.flags;
            // The command's stamps are a superset of the earlier stages'.
            for (dst, src) in row.stamps.iter_mut().zip(command.stamps.ns) {
                if src != 0 {
                    *dst = src;
                }
            }
            r.command = true;
        }
    }

    /// Records the agent's reply of its tick: its proposal and the network
    /// evaluations it spent (k).
    pub fn on_assist_reply(&mut self, reply: &AssistReply) {
        let r = self.row(reply.tick);
        if let Some(row) = &mut r.observation {
            row.denoise_steps = reply.denoise_steps;
            if reply.status == 0 {
                row.agent_action = reply.action().to_vec();
                row.proposal = proposal::PROPOSED;
            } else {
                row.agent_action.clear();
                row.proposal = proposal::REFUSED;
            }
        }
    }

    /// Handles an episode event. An end event returns the finished episode,
    /// or why it could not be assembled; the end of an episode already
    /// concluded returns nothing.
    pub fn on_episode_event(
        &mut self,
        event: &EpisodeEvent,
    ) -> Option<Result<EpisodeRecord, Discarded>> {
        let kind = EpisodeEventKind::try_from(event.kind).ok()?;
        if self.concluded.contains(&event.episode) {
            return None;
        }
        if kind == EpisodeEventKind::Started {
            self.started.insert(event.episode, *event);
            return None;
        }
        self.started.remove(&event.episode);
        self.mark_concluded(event.episode);
        if kind == EpisodeEventKind::Aborted {
            // Its driver stopped mid-episode, or a person ended it: whatever
            // arrived is dropped.
            let before = self.rows.len();
            self.rows.retain(|_, r| r.episode != event.episode);
            let reason = if event.flags & EpisodeEvent::ON_REQUEST != 0 {
                "aborted on request (reset or skipped by the operator)"
            } else {
                "aborted (its driver stopped mid-episode)"
            };
            return Some(Err(Discarded {
                episode: event.episode,
                reason: reason.to_owned(),
                missing_rows: (before - self.rows.len()) as u64,
                aborted: true,
            }));
        }
        let end_tick = event.tick;
        // Rows before the end belong to this or older episodes: done with
        // them. This episode's are keyed by step: a tick the driver missed
        // (stalled) has no row, an observation the recorder lost leaves a
        // step without one.
        let later = self.rows.split_off(&end_tick);
        let mut steps: BTreeMap<u64, (u64, PartialRow)> = std::mem::replace(&mut self.rows, later)
            .into_iter()
            .filter(|(_, r)| r.episode == event.episode && r.observation.is_some())
            .map(|(tick, r)| (r.episode_step, (tick, r)))
            .collect();
        let begins_at_step_zero = steps.contains_key(&0);
        let driver = steps.get(&0).map(|(_, r)| r.driver);
        let spec = self.task.spec();
        let mut meta = self.template.clone();
        if let Some(kind) = driver.and_then(|d| DriverKind::try_from(d).ok()) {
            meta.driver = kind.name().to_owned();
        }
        meta.episode = event.episode;
        meta.seed = event.seed;
        meta.outcome = kind.name().to_owned();
        if let Some(persona_of) = &self.persona_of {
            meta.persona = persona_of(event.seed);
        }
        let mut record = EpisodeRecord::new(meta, spec.observation_dim, spec.action_dim);
        let mut missing = 0u64;
        let mut first_missing = None;
        for step in 0..event.steps {
            // Whether the driver stepped this row's period on held setpoints:
            // the next observation says so, or the end for the last one.
            let held = match steps.get(&(step + 1)) {
                Some((_, next)) => next.held_before,
                None => step + 1 == event.steps && event.last_period_held(),
            };
            match steps.remove(&step).map(|(_, r)| r) {
                Some(PartialRow {
                    observation: Some(mut row),
                    operator_input,
                    human_action,
                    command,
                    ..
                }) => {
                    row.gaps = gap_bits(operator_input, human_action, command || held);
                    if held {
                        // What the robot did: nothing was applied.
                        row.command.fill(0.0);
                        row.command_source = CommandSource::Held as u32;
                    }
                    record.push_row(&row);
                }
                other => {
                    missing += 1;
                    first_missing.get_or_insert_with(|| (step, missing_parts(other.as_ref())));
                }
            }
        }
        if !begins_at_step_zero {
            return Some(Err(Discarded {
                episode: event.episode,
                reason: "its first tick was not seen (the recorder joined mid-episode)".to_owned(),
                missing_rows: missing,
                aborted: false,
            }));
        }
        if missing > 0 || record.len() as u64 != event.steps {
            return Some(Err(Discarded {
                episode: event.episode,
                reason: match first_missing {
                    Some((step, parts)) => format!(
                        "{missing} of {} steps incomplete (ending at tick {end_tick}; first: step {step}, missing {parts})",
                        event.steps
                    ),
                    None => format!("{missing} of {} steps incomplete", event.steps),
                },
                missing_rows: missing,
                aborted: false,
            }));
        }
        Some(Ok(record))
    }

    /// Episodes started but not finished (what a shutdown discards).
    pub fn in_progress(&self) -> usize {
        self.started.len()
    }
}

/// A row's [`gaps`] bits from which of its parts arrived.
fn gap_bits(operator_input: bool, human_action: bool, command: bool) -> u32 {
    [
        (operator_input, gaps::OPERATOR_INPUT),
        (human_action, gaps::HUMAN_ACTION),
        (command, gaps::COMMAND),
    ]
    .into_iter()
    .filter(|(arrived, _)| !arrived)
    .fold(0, |bits, (_, bit)| bits | bit)
}

/// What a step without a row lacked, for the discard's reason: its parts
/// that arrived are no row without the observation.
fn missing_parts(row: Option<&PartialRow>) -> &'static str {
    match row {
        None => "every part",
        Some(_) => "its observation",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::Stage;

    fn event(kind: EpisodeEventKind, episode: u64, tick: u64, steps: u64) -> EpisodeEvent {
        EpisodeEvent {
            episode,
            seed: 40 + episode,
            tick,
            steps,
            kind: kind as u32,
            task: 3,
            time_ns: 1,
            ..EpisodeEvent::default()
        }
    }

    /// Which parts of a tick arrive.
    #[derive(Clone, Copy, PartialEq)]
    enum Parts {
        All,
        NoCommand,
        ObservationOnly,
    }

    /// Feeds every part of `tick`, of an episode that began at `first`.
    fn feed_tick(
        a: &mut EpisodeAssembler,
        episode: u64,
        tick: u64,
        first: u64,
        skip_command: bool,
    ) {
        let parts = if skip_command {
            Parts::NoCommand
        } else {
            Parts::All
        };
        feed_row(a, episode, tick, tick - first, false, parts);
    }

    /// Feeds `parts` of `tick`, episode step `step`; `held_before`: the
    /// driver held in the period before it.
    fn feed_row(
        a: &mut EpisodeAssembler,
        episode: u64,
        tick: u64,
        step: u64,
        held_before: bool,
        parts: Parts,
    ) {
        let mut obs = Observation {
            tick,
            episode,
            episode_step: step,
            task: TaskId::GripperPickPlace as u32,
            flags: if held_before {
                Observation::HELD_BEFORE
            } else {
                0
            },
            ..Observation::default()
        };
        obs.set_values(&[tick as f32; 27]);
        obs.stamps.mark(Stage::Tick, 10 + tick);
        a.on_observation(&obs);
        if parts == Parts::ObservationOnly {
            return;
        }
        a.on_operator_input(&OperatorInput {
            tick,
            episode,
            grip: 0.5,
            ..OperatorInput::default()
        });
        let mut h = HumanAction {
            tick,
            episode,
            ..HumanAction::default()
        };
        h.set_action(&[0.1; 8]);
        a.on_human_action(&h);
        if parts == Parts::All {
            let mut c = Command {
                tick,
                episode,
                ..Command::default()
            };
            c.set_action(&[0.2; 8]);
            c.stamps.mark(Stage::Command, 20 + tick);
            a.on_command(&c);
        }
    }

    fn assembler() -> EpisodeAssembler {
        EpisodeAssembler::new(TaskId::GripperPickPlace, EpisodeMeta::example())
    }

    #[test]
    fn a_complete_episode_is_assembled_in_tick_order() {
        let mut a = assembler();
        assert!(
            a.on_episode_event(&event(EpisodeEventKind::Started, 0, 0, 0))
                .is_none()
        );
        assert_eq!(a.in_progress(), 1);
        for t in 0..5 {
            feed_tick(&mut a, 0, t, 0, false);
        }
        let r = a
            .on_episode_event(&event(EpisodeEventKind::Succeeded, 0, 5, 5))
            .expect("end")
            .expect("complete");
        assert_eq!(r.ticks, vec![0, 1, 2, 3, 4]);
        assert_eq!(r.observation(3), &[3.0; 27]);
        assert_eq!(r.command(4), &[0.2; 8]);
        assert_eq!(r.stamps_of(2)[Stage::Tick as usize], 12);
        assert_eq!(r.stamps_of(2)[Stage::Command as usize], 22);
        assert!(r.meta.success() && r.meta.seed == 40);
        assert_eq!(a.in_progress(), 0);
    }

    #[test]
    fn each_row_keeps_the_agents_proposal_k_gamma_and_the_persona() {
        let mut a = assembler().with_persona_of(Box::new(|seed| format!("persona-of-{seed}")));
        for t in 0..3 {
            feed_tick(&mut a, 0, t, 0, false);
        }
        // Tick 1: a proposal of 4 network evaluations; tick 2: a refusal.
        let mut reply = AssistReply {
            tick: 1,
            episode: 0,
            denoise_steps: 4,
            ..AssistReply::default()
        };
        reply.set_action(&[0.7; 8]);
        a.on_assist_reply(&reply);
        a.on_assist_reply(&AssistReply {
            tick: 2,
            episode: 0,
            status: 3,
            ..AssistReply::default()
        });
        let mut c = Command {
            tick: 1,
            episode: 0,
            gamma: 0.5,
            flags: Command::FLAG_CLAMPED,
            ..Command::default()
        };
        c.set_action(&[0.3; 8]);
        a.on_command(&c);
        let r = a
            .on_episode_event(&event(EpisodeEventKind::Succeeded, 0, 3, 3))
            .expect("end")
            .expect("complete");
        assert_eq!(r.agent_action(0), None);
        assert_eq!(r.agent_action(1), Some(&[0.7; 8][..]));
        assert_eq!(r.agent_action(2), None);
        assert_eq!(
            r.proposals,
            [proposal::NONE, proposal::PROPOSED, proposal::REFUSED]
        );
        assert_eq!(r.denoise_steps, [0, 4, 0]);
        assert_eq!(r.gammas, [0.0, 0.5, 0.0]);
        assert_eq!(r.command_flags, [0, Command::FLAG_CLAMPED, 0]);
        assert_eq!(r.command(1), &[0.3; 8]);
        assert_eq!(r.meta.persona, "persona-of-40");
    }

    #[test]
    fn the_start_event_is_not_needed() {
        let mut a = assembler();
        for t in 0..4 {
            feed_tick(&mut a, 0, t, 0, false);
        }
        let r = a
            .on_episode_event(&event(EpisodeEventKind::Succeeded, 0, 4, 4))
            .expect("end")
            .expect("complete");
        assert_eq!(r.ticks, vec![0, 1, 2, 3]);
    }

    #[test]
    fn messages_seen_twice_make_one_episode_and_a_repeated_end_nothing() {
        // A restarted recorder: the journal's copy of ticks 0..3, then the
        // publishers' history from tick 2, then the rest.
        let mut a = assembler();
        for t in 0..3 {
            feed_tick(&mut a, 0, t, 0, false);
        }
        for t in 2..6 {
            feed_tick(&mut a, 0, t, 0, false);
        }
        let end = event(EpisodeEventKind::Succeeded, 0, 6, 6);
        let r = a.on_episode_event(&end).expect("end").expect("complete");
        assert_eq!(r.ticks, vec![0, 1, 2, 3, 4, 5]);
        assert_eq!(
            r.command(2),
            &[0.2; 8],
            "a repeated observation keeps its row"
        );
        assert!(a.on_episode_event(&end).is_none(), "written once");
    }

    #[test]
    fn an_episode_marked_concluded_is_not_assembled_again() {
        let mut a = assembler();
        a.mark_concluded(0);
        for t in 0..3 {
            feed_tick(&mut a, 0, t, 0, false);
        }
        assert!(
            a.on_episode_event(&event(EpisodeEventKind::Succeeded, 0, 3, 3))
                .is_none()
        );
    }

    #[test]
    fn an_episode_with_a_missing_command_is_kept_with_the_gap_marked() {
        let mut a = assembler();
        a.on_episode_event(&event(EpisodeEventKind::Started, 0, 0, 0));
        for t in 0..4 {
            feed_tick(&mut a, 0, t, 0, t == 2);
        }
        let r = a
            .on_episode_event(&event(EpisodeEventKind::TimedOut, 0, 4, 4))
            .expect("end")
            .expect("kept");
        assert_eq!(r.gaps, [0, 0, gaps::COMMAND, 0]);
        assert_eq!(r.command(2), &[0.0; 8], "unknown: zero");
        assert!(!r.command_applied(2) && r.command_applied(3));
        assert!(r.human_action_known(2));
    }

    #[test]
    fn a_restarted_operators_lost_inputs_are_gaps_and_the_episode_is_kept() {
        // The operator died after sending ticks 2 and 3's inputs; ik-blend
        // made their commands, the recorder never read the inputs.
        let mut a = assembler();
        for t in 0..6 {
            feed_row(&mut a, 0, t, t, false, Parts::All);
        }
        for t in [2, 3] {
            a.rows.get_mut(&t).expect("row").operator_input = false;
        }
        let r = a
            .on_episode_event(&event(EpisodeEventKind::Succeeded, 0, 6, 6))
            .expect("end")
            .expect("kept");
        let input = gaps::OPERATOR_INPUT;
        assert_eq!(r.gaps, [0, 0, input, input, 0, 0]);
        assert_eq!(r.rows_with_gaps(), 2);
        assert!(r.command_applied(2) && !r.human_action_known(2));
    }

    #[test]
    fn periods_the_driver_held_are_written_as_held_whatever_arrived() {
        // Step 1: the operator was down (nothing but the observation);
        // step 2: its command came too late and was not applied; step 3,
        // the last: nothing came, the end says it held.
        let mut a = assembler();
        feed_row(&mut a, 0, 0, 0, false, Parts::All);
        feed_row(&mut a, 0, 1, 1, false, Parts::ObservationOnly);
        feed_row(&mut a, 0, 2, 2, true, Parts::All);
        feed_row(&mut a, 0, 3, 3, true, Parts::ObservationOnly);
        let mut end = event(EpisodeEventKind::Succeeded, 0, 4, 4);
        end.flags = EpisodeEvent::LAST_PERIOD_HELD;
        let r = a.on_episode_event(&end).expect("end").expect("written");
        let held = CommandSource::Held as u32;
        let sent = Command::default().source;
        assert_eq!(r.command_sources, [sent, held, held, held]);
        assert_eq!(r.command(0), &[0.2; 8]);
        for t in 1..4 {
            assert_eq!(r.command(t), &[0.0; 8], "row {t}");
        }
        // What did arrive is kept: the late command's human action.
        assert_eq!(r.human_action(2), &[0.1; 8]);
        // What never came is marked: the operator was down at steps 1, 3.
        let down = gaps::OPERATOR_INPUT | gaps::HUMAN_ACTION;
        assert_eq!(r.gaps, [0, down, 0, down]);
        assert!((0..4).all(|t| t == 0 || !r.command_applied(t)));
    }

    #[test]
    fn a_missing_command_the_driver_did_not_hold_for_is_a_gap_training_skips() {
        // The command reached the driver (no held flag after it) but not the
        // recorder: what the robot did in that period is unknown.
        let mut a = assembler();
        feed_row(&mut a, 0, 0, 0, false, Parts::All);
        feed_row(&mut a, 0, 1, 1, false, Parts::NoCommand);
        feed_row(&mut a, 0, 2, 2, false, Parts::All);
        let r = a
            .on_episode_event(&event(EpisodeEventKind::Succeeded, 0, 3, 3))
            .expect("end")
            .expect("kept");
        assert_eq!(r.gaps, [0, gaps::COMMAND, 0]);
        assert!(!r.command_applied(1));
    }

    #[test]
    fn ticks_the_driver_missed_are_not_rows_but_a_lost_observation_is_a_gap() {
        // The driver was stalled over ticks 2..=4: its steps go on from 2
        // at tick 5.
        let mut a = assembler();
        for (tick, step) in [(0, 0), (1, 1), (5, 2), (6, 3)] {
            feed_row(&mut a, 0, tick, step, false, Parts::All);
        }
        let r = a
            .on_episode_event(&event(EpisodeEventKind::Succeeded, 0, 7, 4))
            .expect("end")
            .expect("written");
        assert_eq!(r.ticks, [0, 1, 5, 6]);
        // Step 2's observation never reached the recorder.
        for (tick, step) in [(7, 0), (8, 1), (10, 3)] {
            feed_row(&mut a, 1, tick, step, false, Parts::All);
        }
        let d = a
            .on_episode_event(&event(EpisodeEventKind::Succeeded, 1, 11, 4))
            .expect("end")
            .expect_err("gap");
        assert!(d.reason.contains("step 2"), "{}", d.reason);
    }

    #[test]
    fn an_episode_joined_midway_is_discarded_and_the_next_is_kept() {
        let mut a = assembler();
        // Ticks 3..6 of an episode that began at tick 0: its start is missing.
        for t in 3..6 {
            feed_tick(&mut a, 0, t, 0, false);
        }
        let d = a
            .on_episode_event(&event(EpisodeEventKind::Succeeded, 0, 6, 6))
            .expect("end")
            .expect_err("partial");
        assert!(d.reason.contains("first tick"), "{}", d.reason);
        a.on_episode_event(&event(EpisodeEventKind::Started, 1, 6, 0));
        for t in 6..9 {
            feed_tick(&mut a, 1, t, 6, false);
        }
        let r = a
            .on_episode_event(&event(EpisodeEventKind::TimedOut, 1, 9, 3))
            .expect("end")
            .expect("ok");
        assert_eq!(r.ticks, vec![6, 7, 8]);
        assert!(!r.meta.success());
    }

    #[test]
    fn an_aborted_episode_is_dropped_and_the_next_one_is_kept() {
        let mut a = assembler();
        a.on_episode_event(&event(EpisodeEventKind::Started, 0, 0, 0));
        for t in 0..3 {
            feed_tick(&mut a, 0, t, 0, false);
        }
        // The driver died at tick 3; its replacement aborts episode 0 and
        // starts episode 1 at tick 10 (on the hardware driver).
        let d = a
            .on_episode_event(&event(EpisodeEventKind::Aborted, 0, 10, 0))
            .expect("end")
            .expect_err("aborted");
        assert_eq!(d.missing_rows, 3);
        assert!(d.reason.contains("aborted"), "{}", d.reason);
        assert_eq!(a.in_progress(), 0);
        for t in 10..13 {
            feed_tick(&mut a, 1, t, 10, false);
            a.rows.get_mut(&t).expect("row").driver = DriverKind::Hardware as u32;
        }
        let r = a
            .on_episode_event(&event(EpisodeEventKind::Succeeded, 1, 13, 3))
            .expect("end")
            .expect("ok");
        assert_eq!(r.ticks, vec![10, 11, 12]);
        assert_eq!(r.meta.driver, "hardware");
    }
}
