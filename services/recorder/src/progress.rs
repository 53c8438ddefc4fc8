//! What the recorder has done with each episode, and the journal kept in
//! step with it: an episode leaves the journal once it is on disk or
//! discarded, never before.

use std::collections::{BTreeMap, VecDeque};

use shared_types::RecorderStatus;

use crate::journal::{Entry, Journal, JournalError};

/// Concluded episodes the compacted journal keeps markers of.
const MARKERS_KEPT: usize = 64;

/// The recorder's progress: its status and the episodes between being
/// assembled and being on disk.
#[derive(Debug)]
pub struct Progress {
    /// What the recorder reports.
    pub status: RecorderStatus,
    journal: Journal,
    /// Episodes handed to the writer: episode -> (first tick, end tick,
    /// rows with gaps).
    writing: BTreeMap<u64, (u64, u64, u64)>,
    /// The latest concluded episodes, for the journal's markers.
    concluded: VecDeque<u64>,
    /// Ticks before this belong to concluded episodes.
    done_before: u64,
    /// An episode concluded since the last compaction.
    compact: bool,
}

impl Progress {
    /// Progress kept in `journal`.
    pub fn new(journal: Journal) -> Self {
        Self {
            status: RecorderStatus::default(),
            journal,
            writing: BTreeMap::new(),
            concluded: VecDeque::new(),
            done_before: 0,
            compact: false,
        }
    }

    /// Journals what the recorder took, before it is fed on.
    pub fn journal(
        &mut self,
        entries: impl IntoIterator<Item = Entry>,
    ) -> Result<(), JournalError> {
        self.journal.append(entries)
    }

    /// An episode of ticks `first..end`, `gap_rows` of its rows with a
    /// part missing, went to the writer.
    pub fn on_sent(&mut self, episode: u64, first: u64, end: u64, gap_rows: u64) {
        self.writing.insert(episode, (first, end, gap_rows));
    }

    /// An episode an earlier recorder of the run wrote (seen again in the
    /// journal or the publishers' history): done, skipped, not written or
    /// discarded again.
    pub fn on_already_written(&mut self, episode: u64, end: u64) {
        self.status.episodes_skipped += 1;
        self.status.last_episode = self.status.last_episode.max(episode);
        self.conclude(episode, end);
    }

    /// The writer wrote (or failed to write) `episode`.
    pub fn on_written(&mut self, episode: u64, ok: bool) {
        let (_, end, gap_rows) = self.writing.remove(&episode).unwrap_or_default();
        if ok {
            self.status.episodes_written += 1;
            self.status.rows_with_gaps += gap_rows;
        } else {
            self.status.episodes_discarded += 1;
        }
        self.status.last_episode = self.status.last_episode.max(episode);
        self.conclude(episode, end);
    }

    /// `episode`, ending at tick `end`, was aborted: nothing to record.
    pub fn on_aborted(&mut self, episode: u64, end: u64) {
        self.status.episodes_aborted += 1;
        self.status.last_episode = self.status.last_episode.max(episode);
        self.conclude(episode, end);
    }

    /// `episode`, ending at tick `end`, was discarded with `missing_rows`.
    pub fn on_discarded(&mut self, episode: u64, end: u64, missing_rows: u64) {
        self.status.episodes_discarded += 1;
        self.status.last_episode = self.status.last_episode.max(episode);
        self.status.samples_lost += missing_rows;
        self.conclude(episode, end);
    }

    fn conclude(&mut self, episode: u64, end: u64) {
        self.concluded.push_back(episode);
        while self.concluded.len() > MARKERS_KEPT {
            self.concluded.pop_front();
        }
        self.done_before = self.done_before.max(end);
        self.compact = true;
    }

    /// Compacts the journal to what no concluded episode covers, when an
    /// episode concluded since the last time.
    pub fn compact_journal(&mut self) -> Result<(), JournalError> {
        if !std::mem::take(&mut self.compact) {
            return Ok(());
        }
        // Episodes still being written stay whole, end event included: a
        // recorder killed now writes them again from the journal.
        let keep_from = self
            .writing
            .values()
            .map(|(first, _, _)| *first)
            .min()
            .unwrap_or(self.done_before)
            .min(self.done_before);
        let markers: Vec<u64> = self.concluded.iter().copied().collect();
        self.journal.compact(&markers, |e| match e {
            Entry::Event(ev) => !markers.contains(&ev.episode),
            other => other.tick().is_some_and(|t| t >= keep_from),
        })
    }

    /// The recorder stopped cleanly: nothing is left to resume.
    pub fn finish(self) -> Result<(), JournalError> {
        self.journal.remove()
    }
}
