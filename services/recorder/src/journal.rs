//! The recorder's journal: every message it takes, appended as it takes
//! it, so a recorder that is killed and restarted rebuilds the episode in
//! progress and loses no tick of it. (The ticks it missed while it was
//! down come from the publishers' history, [`shared_types::graph::RECORDER_HISTORY`].)
//!
//! One file per run, `<dataset>/.journal-<run id>.bin` (a dot file: not an
//! episode to dataset readers). Entries are `kind (u8) | length (u32 LE) |
//! the message's bytes`, after an 8-byte magic. The kernel keeps what a
//! killed process wrote, so no fsync per tick: the journal is for process
//! crashes, not power loss. A torn last entry (killed mid-write) is cut
//! off when the journal is opened; so is anything after an entry that
//! does not parse, with a warning.
//!
//! Once an episode is on disk (or discarded) the journal is compacted to
//! what comes after it, plus a marker that the episode is done, so a
//! replay never writes or counts it twice.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use shared_types::{AssistReply, Command, EpisodeEvent, HumanAction, Observation, OperatorInput};

// 02: episode events grew to 56 bytes (flags).
const MAGIC: &[u8; 8] = b"TLJRNL02";
const HEADER: usize = 5;

/// One journaled message.
// Unboxed on purpose: entries live for one wake of the recorder, and a box
// would allocate per message.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Entry {
    /// An observation.
    Observation(Observation),
    /// An operator input.
    OperatorInput(OperatorInput),
    /// A human action.
    HumanAction(HumanAction),
    /// A command.
    Command(Command),
    /// The agent's reply.
    AssistReply(AssistReply),
    /// An episode event.
    Event(EpisodeEvent),
    /// The episode is written or discarded: a replay skips its end.
    Concluded(u64),
}

/// Errors of the journal's file.
#[derive(Debug, thiserror::Error)]
#[error("the recorder's journal {path}: {source}")]
pub struct JournalError {
    /// The journal file.
    pub path: PathBuf,
    /// The error.
    #[source]
    pub source: std::io::Error,
}

/// The messages whose bytes the journal stores.
///
/// # Safety
/// Implementors are `repr(C)` with no padding and valid for every bit
/// pattern (integers and floats only): shared-types' layout tests pin each
/// size and offset.
unsafe trait Raw: Copy {
    fn bytes(&self) -> &[u8] {
        // SAFETY: no padding (trait contract), so every byte is initialised.
        unsafe { std::slice::from_raw_parts((self as *const Self).cast::<u8>(), size_of::<Self>()) }
    }

    fn from_bytes(bytes: &[u8]) -> Option<Self> {
        (bytes.len() == size_of::<Self>())
            // SAFETY: the length matches and every bit pattern is valid
            // (trait contract); read_unaligned needs no alignment.
            .then(|| unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<Self>()) })
    }
}

// SAFETY: plain u64/u32/f32 fields and arrays of them, laid out without
// padding (shared-types `layout` tests).
unsafe impl Raw for Observation {}
// SAFETY: as above.
unsafe impl Raw for OperatorInput {}
// SAFETY: as above.
unsafe impl Raw for HumanAction {}
// SAFETY: as above.
unsafe impl Raw for Command {}
// SAFETY: as above.
unsafe impl Raw for EpisodeEvent {}
// SAFETY: as above (its `_reserved` word keeps the arrays aligned).
unsafe impl Raw for AssistReply {}

impl Entry {
    fn kind(&self) -> u8 {
        match self {
            Entry::Observation(_) => 1,
            Entry::OperatorInput(_) => 2,
            Entry::HumanAction(_) => 3,
            Entry::Command(_) => 4,
            Entry::Event(_) => 5,
            Entry::Concluded(_) => 6,
            Entry::AssistReply(_) => 7,
        }
    }

    fn encode(&self, out: &mut Vec<u8>) {
        let concluded;
        let payload: &[u8] = match self {
            Entry::Observation(m) => m.bytes(),
            Entry::OperatorInput(m) => m.bytes(),
            Entry::HumanAction(m) => m.bytes(),
            Entry::Command(m) => m.bytes(),
            Entry::AssistReply(m) => m.bytes(),
            Entry::Event(m) => m.bytes(),
            Entry::Concluded(e) => {
                concluded = e.to_le_bytes();
                &concluded
            }
        };
        out.push(self.kind());
        out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
        out.extend_from_slice(payload);
    }

    fn decode(kind: u8, payload: &[u8]) -> Option<Self> {
        Some(match kind {
            1 => Entry::Observation(Raw::from_bytes(payload)?),
            2 => Entry::OperatorInput(Raw::from_bytes(payload)?),
            3 => Entry::HumanAction(Raw::from_bytes(payload)?),
            4 => Entry::Command(Raw::from_bytes(payload)?),
            5 => Entry::Event(Raw::from_bytes(payload)?),
            6 => Entry::Concluded(u64::from_le_bytes(payload.try_into().ok()?)),
            7 => Entry::AssistReply(Raw::from_bytes(payload)?),
            _ => return None,
        })
    }

    /// The tick the message belongs to (`None` for a marker).
    pub fn tick(&self) -> Option<u64> {
        match self {
            Entry::Observation(m) => Some(m.tick),
            Entry::OperatorInput(m) => Some(m.tick),
            Entry::HumanAction(m) => Some(m.tick),
            Entry::Command(m) => Some(m.tick),
            Entry::AssistReply(m) => Some(m.tick),
            Entry::Event(m) => Some(m.tick),
            Entry::Concluded(_) => None,
        }
    }
}

/// What opening a journal found.
#[derive(Debug, Default)]
pub struct Replay {
    /// The entries, in the order they were taken.
    pub entries: Vec<Entry>,
    /// Bytes cut off the end (a torn or unreadable tail).
    pub cut_bytes: usize,
}

/// An open journal, appending.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: File,
    buffer: Vec<u8>,
}

impl Journal {
    /// The journal of run `run_id` in `dataset`.
    pub fn path(dataset: &Path, run_id: &str) -> PathBuf {
        dataset.join(format!(".journal-{run_id}.bin"))
    }

    /// Opens (or creates) the journal at `path`, returning what an earlier
    /// recorder of the run left in it; a torn tail is cut off.
    pub fn open(path: &Path) -> Result<(Self, Replay), JournalError> {
        let err = |source| JournalError {
            path: path.to_owned(),
            source,
        };
        let mut bytes = Vec::new();
        match File::open(path) {
            Ok(mut f) => {
                f.read_to_end(&mut bytes).map_err(err)?;
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(err(e)),
        }
        let (entries, good) = parse(&bytes);
        let replay = Replay {
            entries,
            cut_bytes: bytes.len() - good,
        };
        let mut file = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(false)
            .open(path)
            .map_err(err)?;
        if good < MAGIC.len() {
            file.set_len(0).map_err(err)?;
            file.write_all(MAGIC).map_err(err)?;
        } else {
            file.set_len(good as u64).map_err(err)?;
        }
        let file = OpenOptions::new().append(true).open(path).map_err(err)?;
        Ok((
            Self {
                path: path.to_owned(),
                file,
                buffer: Vec::new(),
            },
            replay,
        ))
    }

    /// Appends `entries` in one write.
    pub fn append(&mut self, entries: impl IntoIterator<Item = Entry>) -> Result<(), JournalError> {
        self.buffer.clear();
        for e in entries {
            e.encode(&mut self.buffer);
        }
        if self.buffer.is_empty() {
            return Ok(());
        }
        self.file
            .write_all(&self.buffer)
            .map_err(|source| JournalError {
                path: self.path.clone(),
                source,
            })
    }

    /// Rewrites the journal with the entries `keep` keeps, after the
    /// `concluded` markers: written to a temporary file and renamed over
    /// the journal, so a kill during compaction leaves the old or the new
    /// journal whole.
    pub fn compact(
        &mut self,
        concluded: &[u64],
        keep: impl Fn(&Entry) -> bool,
    ) -> Result<(), JournalError> {
        let err = |source| JournalError {
            path: self.path.clone(),
            source,
        };
        let bytes = std::fs::read(&self.path).map_err(err)?;
        let (entries, _) = parse(&bytes);
        let mut out = MAGIC.to_vec();
        for e in concluded {
            Entry::Concluded(*e).encode(&mut out);
        }
        for e in entries
            .iter()
            .filter(|e| !matches!(e, Entry::Concluded(_)) && keep(e))
        {
            e.encode(&mut out);
        }
        let tmp = self.path.with_extension("bin.tmp");
        std::fs::write(&tmp, &out).map_err(err)?;
        std::fs::rename(&tmp, &self.path).map_err(err)?;
        self.file = OpenOptions::new()
            .append(true)
            .open(&self.path)
            .map_err(err)?;
        Ok(())
    }

    /// Removes the journal (the recorder stopped cleanly: nothing to
    /// resume).
    pub fn remove(self) -> Result<(), JournalError> {
        std::fs::remove_file(&self.path).map_err(|source| JournalError {
            path: self.path.clone(),
            source,
        })
    }
}

/// The entries of a journal's bytes and how many bytes they span (the
/// rest is a torn or unreadable tail).
fn parse(bytes: &[u8]) -> (Vec<Entry>, usize) {
    let mut entries = Vec::new();
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return (entries, 0);
    }
    let mut at = MAGIC.len();
    while bytes.len() - at >= HEADER {
        let kind = bytes[at];
        let len = u32::from_le_bytes([bytes[at + 1], bytes[at + 2], bytes[at + 3], bytes[at + 4]])
            as usize;
        let Some(payload) = bytes.get(at + HEADER..at + HEADER + len) else {
            break;
        };
        let Some(entry) = Entry::decode(kind, payload) else {
            break;
        };
        entries.push(entry);
        at += HEADER + len;
    }
    (entries, at)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn observation(tick: u64) -> Entry {
        let mut o = Observation {
            tick,
            episode: 2,
            ..Observation::default()
        };
        o.set_values(&[tick as f32; 27]);
        Entry::Observation(o)
    }

    fn command(tick: u64) -> Entry {
        let mut c = Command {
            tick,
            episode: 2,
            ..Command::default()
        };
        c.set_action(&[0.25; 8]);
        Entry::Command(c)
    }

    #[test]
    fn what_was_appended_comes_back_in_order() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = Journal::path(dir.path(), "r1");
        let (mut j, replay) = Journal::open(&path).expect("open");
        assert!(replay.entries.is_empty());
        j.append([observation(5), command(5)]).expect("append");
        j.append([Entry::Concluded(1), observation(6)])
            .expect("append");
        drop(j);
        let (_, replay) = Journal::open(&path).expect("reopen");
        assert_eq!(
            replay.entries,
            vec![
                observation(5),
                command(5),
                Entry::Concluded(1),
                observation(6)
            ]
        );
        assert_eq!(replay.cut_bytes, 0);
    }

    #[test]
    fn a_torn_tail_is_cut_and_appending_goes_on_after_the_last_whole_entry() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = Journal::path(dir.path(), "r1");
        let (mut j, _) = Journal::open(&path).expect("open");
        j.append([observation(5), command(5)]).expect("append");
        drop(j);
        // Killed halfway through writing the command.
        let len = std::fs::metadata(&path).expect("meta").len();
        let f = OpenOptions::new().write(true).open(&path).expect("open");
        f.set_len(len - 100).expect("truncate");
        let (mut j, replay) = Journal::open(&path).expect("reopen");
        assert_eq!(replay.entries, vec![observation(5)]);
        assert!(replay.cut_bytes > 0);
        j.append([command(6)]).expect("append");
        drop(j);
        let (_, replay) = Journal::open(&path).expect("reopen");
        assert_eq!(replay.entries, vec![observation(5), command(6)]);
    }

    #[test]
    fn garbage_is_not_a_journal_and_is_replaced() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = Journal::path(dir.path(), "r1");
        std::fs::write(&path, b"not a journal at all").expect("write");
        let (mut j, replay) = Journal::open(&path).expect("open");
        assert!(replay.entries.is_empty());
        assert_eq!(replay.cut_bytes, 20);
        j.append([observation(1)]).expect("append");
        drop(j);
        assert_eq!(
            Journal::open(&path).expect("reopen").1.entries,
            vec![observation(1)]
        );
    }

    #[test]
    fn compaction_keeps_what_is_asked_after_the_markers() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = Journal::path(dir.path(), "r1");
        let (mut j, _) = Journal::open(&path).expect("open");
        j.append((1..=4).flat_map(|t| [observation(t), command(t)]))
            .expect("append");
        j.compact(&[7], |e| e.tick().is_some_and(|t| t >= 3))
            .expect("compact");
        j.append([observation(5)]).expect("append after compaction");
        drop(j);
        let (_, replay) = Journal::open(&path).expect("reopen");
        assert_eq!(
            replay.entries,
            vec![
                Entry::Concluded(7),
                observation(3),
                command(3),
                observation(4),
                command(4),
                observation(5)
            ]
        );
    }
}
