//! Builds complete episodes from the per-tick messages.
//!
//! Messages of one tick arrive on different services; rows are keyed by
//! tick and filled as parts arrive. The driver publishes an episode's end
//! after it received the command of the episode's last tick, so by the time
//! the end event is handled (after draining every other service) all rows
//! of the episode are present. The episode spans the `steps` ticks before
//! the end event, and its first row must be the episode's step 0 (from the
//! observation): the start event is not needed, so a recorder that
//! subscribed to episode events a moment late loses nothing. An episode with
//! a missing part is discarded and counted, never written half.

use std::collections::{BTreeMap, BTreeSet};

/// Episodes remembered as concluded, against a replayed or repeated end.
const CONCLUDED_KEPT: usize = 64;

use shared_types::{
    Command, DriverKind, EpisodeEvent, EpisodeEventKind, HumanAction, Observation, OperatorInput,
    TaskId,
};

use teleop_dataset::{EpisodeMeta, EpisodeRecord, Row};

#[derive(Debug, Default, Clone)]
struct PartialRow {
    episode: u64,
    episode_step: u64,
    driver: u32,
    observation: Option<Row>,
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
    /// Rows that were missing a part.
    pub missing_rows: u64,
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
#[derive(Debug)]
pub struct EpisodeAssembler {
    task: TaskId,
    template: EpisodeMeta,
    rows: BTreeMap<u64, PartialRow>,
    started: BTreeMap<u64, EpisodeEvent>,
    concluded: BTreeSet<u64>,
}

impl EpisodeAssembler {
    /// An assembler whose episodes get `template`'s metadata (episode,
    /// seed and outcome are filled per episode).
    pub fn new(task: TaskId, template: EpisodeMeta) -> Self {
        Self {
            task,
            template,
            rows: BTreeMap::new(),
            started: BTreeMap::new(),
            concluded: BTreeSet::new(),
        }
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
        row.robot_state[..7].copy_from_slice(&obs.robot.joint_positions[..7]);
        row.robot_state[7] = obs.robot.gripper_width;
        row.stamps = obs.stamps.ns;
        let r = self.row(obs.tick);
        r.episode = obs.episode;
        r.episode_step = obs.episode_step;
        r.driver = obs.driver;
        r.observation = Some(row);
    }

    /// Records the operator input of its tick.
    pub fn on_operator_input(&mut self, input: &OperatorInput) {
        let r = self.row(input.tick);
        if let Some(row) = &mut r.observation {
            row.operator_input[..3].copy_from_slice(&input.wrist_position);
            row.operator_input[3..7].copy_from_slice(&input.wrist_orientation);
            row.operator_input[7] = input.grip;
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
            // The command's stamps are a superset of the earlier stages'.
            for (dst, src) in row.stamps.iter_mut().zip(command.stamps.ns) {
                if src != 0 {
                    *dst = src;
                }
            }
            r.command = true;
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
            // Its driver stopped mid-episode: whatever arrived is dropped.
            let before = self.rows.len();
            self.rows.retain(|_, r| r.episode != event.episode);
            return Some(Err(Discarded {
                episode: event.episode,
                reason: "aborted (its driver stopped mid-episode)".to_owned(),
                missing_rows: (before - self.rows.len()) as u64,
            }));
        }
        let end_tick = event.tick;
        let first_tick = end_tick.saturating_sub(event.steps);
        let begins_at_step_zero = self.rows.get(&first_tick).is_some_and(|r| {
            r.episode == event.episode && r.episode_step == 0 && r.observation.is_some()
        });
        let driver = self.rows.get(&first_tick).map(|r| r.driver);
        let spec = self.task.spec();
        let mut meta = self.template.clone();
        if let Some(kind) = driver.and_then(|d| DriverKind::try_from(d).ok()) {
            meta.driver = kind.name().to_owned();
        }
        meta.episode = event.episode;
        meta.seed = event.seed;
        meta.outcome = kind.name().to_owned();
        let mut record = EpisodeRecord::new(meta, spec.observation_dim, spec.action_dim);
        let mut missing = 0u64;
        let mut first_missing = None;
        for tick in first_tick..end_tick {
            match self.rows.remove(&tick) {
                Some(PartialRow {
                    episode,
                    observation: Some(row),
                    operator_input: true,
                    human_action: true,
                    command: true,
                    ..
                }) if episode == event.episode => record.push_row(&row),
                other => {
                    missing += 1;
                    first_missing.get_or_insert_with(|| (tick, missing_parts(other.as_ref())));
                }
            }
        }
        // Rows before the end belong to this or older episodes: done with them.
        self.rows = self.rows.split_off(&end_tick);
        if !begins_at_step_zero {
            return Some(Err(Discarded {
                episode: event.episode,
                reason: "its first tick was not seen (the recorder joined mid-episode)".to_owned(),
                missing_rows: missing,
            }));
        }
        if missing > 0 || record.len() as u64 != event.steps {
            return Some(Err(Discarded {
                episode: event.episode,
                reason: match first_missing {
                    Some((tick, parts)) => format!(
                        "{missing} of {} ticks incomplete (ticks {first_tick}..{end_tick}; first: tick {tick}, missing {parts})",
                        event.steps
                    ),
                    None => format!("{missing} of {} ticks incomplete", event.steps),
                },
                missing_rows: missing,
            }));
        }
        Some(Ok(record))
    }

    /// Episodes started but not finished (what a shutdown discards).
    pub fn in_progress(&self) -> usize {
        self.started.len()
    }
}

/// Which parts a row lacks, for the discard's reason.
fn missing_parts(row: Option<&PartialRow>) -> String {
    let Some(r) = row else {
        return "every part".to_owned();
    };
    let mut parts = Vec::new();
    if r.observation.is_none() {
        parts.push("observation");
    }
    if !r.operator_input {
        parts.push("operator input");
    }
    if !r.human_action {
        parts.push("human action");
    }
    if !r.command {
        parts.push("command");
    }
    if parts.is_empty() {
        parts.push("nothing (another episode's row)");
    }
    parts.join(", ")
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
        }
    }

    /// Feeds every part of `tick`, of an episode that began at `first`.
    fn feed_tick(
        a: &mut EpisodeAssembler,
        episode: u64,
        tick: u64,
        first: u64,
        skip_command: bool,
    ) {
        let mut obs = Observation {
            tick,
            episode,
            episode_step: tick - first,
            task: TaskId::GripperPickPlace as u32,
            ..Observation::default()
        };
        obs.set_values(&[tick as f32; 27]);
        obs.stamps.mark(Stage::Tick, 10 + tick);
        a.on_observation(&obs);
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
        if !skip_command {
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
    fn an_episode_with_a_missing_command_is_discarded() {
        let mut a = assembler();
        a.on_episode_event(&event(EpisodeEventKind::Started, 0, 0, 0));
        for t in 0..4 {
            feed_tick(&mut a, 0, t, 0, t == 2);
        }
        let d = a
            .on_episode_event(&event(EpisodeEventKind::TimedOut, 0, 4, 4))
            .expect("end")
            .expect_err("gap");
        assert_eq!(d.missing_rows, 1);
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
