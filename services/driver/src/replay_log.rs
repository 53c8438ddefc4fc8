//! The replay log of the episode in progress: what the simulated driver
//! did, period by period, so that a driver started in place of one that
//! died rebuilds the episode bit for bit and goes on with it. The hardware
//! driver keeps one too ([`HARDWARE_FILE_NAME`]): its robot outlives it, so
//! a replacement does not replay but takes the robot over in the logged
//! episode ([`crate::Robot::rejoin`]) and goes on counting its periods.
//!
//! The simulation is deterministic for a seed and a sequence of applied
//! commands, so the episode's seed and each period's command (or none, when
//! the period held) are the whole state. Replaying them costs the physics
//! of the periods so far, once, in the replacement (`benches/benches/
//! resume.rs`, 20 Hz pick-and-place on this project's 2-core VM: 34 ms one
//! second into an episode, 0.28 s at 8 s, 1.1 s at 30 s, about 3.5% of the
//! simulated time), while logging costs one small write per period (2.2
//! us). A per-tick snapshot of the rapier world would instead put a
//! serialization of every body, collider, joint and contact on each tick
//! (and needs rapier's `serde-serialize` feature); the log keeps the tick
//! path as it was.
//! Each period also logs a hash of the observation it produced, so a replay
//! that does not come out bit-identical is refused, never resumed.
//!
//! Format (little endian): a 32-byte header per episode (magic, episode,
//! seed, task, action size), then one record per period stepped: step
//! (u64), what was done with the command (u8), the step's status (u8), two
//! reserved bytes, the observation hash (u64), then the action (f32 each).
//! The file holds one episode: a new episode truncates it. Each record is
//! one `write` (a kill leaves whole records); a torn tail is cut off when
//! the file is opened again. Nothing is synced: a killed process leaves its
//! writes in the page cache; a machine that loses power loses the robot's
//! state as well.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use shared_types::{ACTION_CAPACITY, Observation};

use crate::robot::StepStatus;

/// The simulated driver's log's file name in a run directory.
pub const FILE_NAME: &str = "driver-episode.log";
/// The hardware driver's: a log of its own, so that after a live swap
/// neither kind takes the other's episode for its own.
pub const HARDWARE_FILE_NAME: &str = "driver-hw-episode.log";

const MAGIC: [u8; 8] = *b"TLDRVLG1";
const HEADER_LEN: usize = 32;
const RECORD_FIXED_LEN: usize = 20;

/// What the driver did with a period's command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeriodCommand {
    /// No command: the setpoints held.
    Held,
    /// The command was applied.
    Applied,
    /// The robot refused the command: the setpoints held.
    Rejected,
}

impl PeriodCommand {
    fn code(self) -> u8 {
        match self {
            Self::Held => 0,
            Self::Applied => 1,
            Self::Rejected => 2,
        }
    }

    fn from_code(code: u8) -> Option<Self> {
        Some(match code {
            0 => Self::Held,
            1 => Self::Applied,
            2 => Self::Rejected,
            _ => return None,
        })
    }
}

fn status_code(status: StepStatus) -> u8 {
    match status {
        StepStatus::Running => 0,
        StepStatus::Succeeded => 1,
        StepStatus::TimedOut => 2,
        StepStatus::Aborted => 3,
    }
}

fn status_from_code(code: u8) -> Option<StepStatus> {
    Some(match code {
        0 => StepStatus::Running,
        1 => StepStatus::Succeeded,
        2 => StepStatus::TimedOut,
        3 => StepStatus::Aborted,
        _ => return None,
    })
}

/// One control period as logged.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedPeriod {
    /// What was done with the command.
    pub command: PeriodCommand,
    /// The command's values (empty when it held).
    pub action: Vec<f32>,
    /// The step's status.
    pub status: StepStatus,
    /// [`observation_hash`] of the state after the step.
    pub observation_hash: u64,
}

/// The episode a log holds.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedEpisode {
    /// Its number.
    pub episode: u64,
    /// Its seed.
    pub seed: u64,
    /// Its [`shared_types::TaskId`] as u32.
    pub task: u32,
    /// The periods stepped, in order.
    pub periods: Vec<LoggedPeriod>,
}

/// A replay log could not be opened or read.
#[derive(Debug, thiserror::Error)]
pub enum ReplayLogError {
    /// The file could not be opened, read or cut to its whole records.
    #[error("replay log {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a replay log of this driver's task size.
    #[error("replay log {path}: {reason}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// A hash (FNV-1a, 64 bit) of an observation's task values and joint
/// state, bit for bit: equal hashes say a replay reproduced the state.
pub fn observation_hash(obs: &Observation) -> u64 {
    let robot = &obs.robot;
    let words = obs
        .values()
        .iter()
        .chain(&robot.joint_positions)
        .chain(&robot.joint_velocities)
        .chain(std::iter::once(&robot.gripper_width))
        .map(|v| v.to_bits());
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for word in words {
        for byte in word.to_le_bytes() {
            h ^= u64::from(byte);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// The writer of a run's replay log (the simulated driver owns one).
///
/// Time budget: one `write` of 20 + 4 x action size bytes per period (a
/// few microseconds into the page cache).
#[derive(Debug)]
pub struct ReplayLog {
    path: PathBuf,
    /// None once a write failed: the file is removed then, so no driver
    /// resumes from a log that misses periods.
    file: Option<File>,
    action_dim: usize,
    buffer: Vec<u8>,
}

impl ReplayLog {
    /// Opens (or creates) the log at `path` for a task with `action_dim`
    /// action values, and returns the episode it holds, if any. A torn
    /// last record is cut off; a file that is not a log of this action
    /// size is an error (and is left as it is).
    pub fn open(
        path: &Path,
        action_dim: usize,
    ) -> Result<(Self, Option<LoggedEpisode>), ReplayLogError> {
        let io = |source| ReplayLogError::Io {
            path: path.to_owned(),
            source,
        };
        if action_dim > ACTION_CAPACITY {
            return Err(ReplayLogError::Malformed {
                path: path.to_owned(),
                reason: format!("action size {action_dim} exceeds {ACTION_CAPACITY}"),
            });
        }
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(io)?;
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).map_err(io)?;
        let (logged, whole) =
            parse(&bytes, action_dim).map_err(|reason| ReplayLogError::Malformed {
                path: path.to_owned(),
                reason,
            })?;
        file.set_len(whole as u64).map_err(io)?;
        file.seek(SeekFrom::End(0)).map_err(io)?;
        Ok((
            Self {
                path: path.to_owned(),
                file: Some(file),
                action_dim,
                buffer: Vec::with_capacity(RECORD_FIXED_LEN + 4 * action_dim),
            },
            logged,
        ))
    }

    /// Whether writes still go to the file.
    pub fn is_writing(&self) -> bool {
        self.file.is_some()
    }

    /// A new episode: the log holds it alone from now on.
    pub fn start(&mut self, episode: u64, seed: u64, task: u32) {
        let Some(file) = self.file.as_mut() else {
            return;
        };
        let mut header = [0u8; HEADER_LEN];
        header[..8].copy_from_slice(&MAGIC);
        header[8..16].copy_from_slice(&episode.to_le_bytes());
        header[16..24].copy_from_slice(&seed.to_le_bytes());
        header[24..28].copy_from_slice(&task.to_le_bytes());
        header[28..32].copy_from_slice(&(self.action_dim as u32).to_le_bytes());
        let result = file
            .set_len(0)
            .and_then(|()| file.seek(SeekFrom::Start(0)))
            .and_then(|_| file.write_all(&header));
        self.check(result);
    }

    /// Period `step` (1 for the first) was stepped: `command` done with
    /// `action`, ending in `status` with the state `after`.
    pub fn period(
        &mut self,
        step: u64,
        command: PeriodCommand,
        action: &[f32],
        status: StepStatus,
        after: &Observation,
    ) {
        let Some(file) = self.file.as_mut() else {
            return;
        };
        let b = &mut self.buffer;
        b.clear();
        b.extend_from_slice(&step.to_le_bytes());
        b.extend_from_slice(&[command.code(), status_code(status), 0, 0]);
        b.extend_from_slice(&observation_hash(after).to_le_bytes());
        for i in 0..self.action_dim {
            let v = if command == PeriodCommand::Held {
                0.0
            } else {
                action.get(i).copied().unwrap_or(0.0)
            };
            b.extend_from_slice(&v.to_le_bytes());
        }
        let result = file.write_all(b);
        self.check(result);
    }

    fn check(&mut self, result: std::io::Result<()>) {
        if let Err(e) = result {
            tracing::error!(
                path = %self.path.display(),
                error = %e,
                "replay log write failed: the episode in progress can no longer be resumed after a driver restart"
            );
            self.file = None;
            if let Err(e) = std::fs::remove_file(&self.path) {
                tracing::error!(path = %self.path.display(), error = %e, "removing the replay log");
            }
        }
    }
}

fn u64_at(bytes: &[u8], at: usize) -> u64 {
    let mut word = [0u8; 8];
    word.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(word)
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    let mut word = [0u8; 4];
    word.copy_from_slice(&bytes[at..at + 4]);
    u32::from_le_bytes(word)
}

/// The episode in `bytes` and the length of its whole records.
fn parse(bytes: &[u8], action_dim: usize) -> Result<(Option<LoggedEpisode>, usize), String> {
    if bytes.len() < HEADER_LEN {
        // Empty, or a header torn by a kill: nothing to resume.
        return Ok((None, 0));
    }
    if bytes[..8] != MAGIC {
        return Err("not a replay log (bad magic)".to_owned());
    }
    let logged_dim = u32_at(bytes, 28) as usize;
    if logged_dim != action_dim {
        return Err(format!(
            "logged with {logged_dim} action values, this task has {action_dim}"
        ));
    }
    let mut episode = LoggedEpisode {
        episode: u64_at(bytes, 8),
        seed: u64_at(bytes, 16),
        task: u32_at(bytes, 24),
        periods: Vec::new(),
    };
    let record_len = RECORD_FIXED_LEN + 4 * action_dim;
    let mut at = HEADER_LEN;
    while at + record_len <= bytes.len() {
        let r = &bytes[at..at + record_len];
        let step = u64_at(r, 0);
        let expected = episode.periods.len() as u64 + 1;
        if step != expected {
            return Err(format!("record {expected} says step {step}"));
        }
        let command = PeriodCommand::from_code(r[8])
            .ok_or_else(|| format!("step {step}: bad command code {}", r[8]))?;
        let status = status_from_code(r[9])
            .ok_or_else(|| format!("step {step}: bad status code {}", r[9]))?;
        let action = if command == PeriodCommand::Held {
            Vec::new()
        } else {
            (0..action_dim)
                .map(|i| f32::from_bits(u32_at(r, RECORD_FIXED_LEN + 4 * i)))
                .collect()
        };
        episode.periods.push(LoggedPeriod {
            command,
            action,
            status,
            observation_hash: u64_at(r, 12),
        });
        at += record_len;
    }
    Ok((Some(episode), at))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(v: f32) -> Observation {
        let mut o = Observation::default();
        o.set_values(&[v, 2.0]);
        o
    }

    #[test]
    fn an_episode_reads_back_as_written() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join(FILE_NAME);
        let (mut log, none) = ReplayLog::open(&path, 2).expect("open");
        assert!(none.is_none());
        log.start(3, 99, 2);
        log.period(
            1,
            PeriodCommand::Applied,
            &[0.5, -0.25],
            StepStatus::Running,
            &obs(1.0),
        );
        log.period(2, PeriodCommand::Held, &[], StepStatus::Running, &obs(2.0));
        log.period(
            3,
            PeriodCommand::Rejected,
            &[f32::NAN, 1.0],
            StepStatus::Succeeded,
            &obs(3.0),
        );
        drop(log);
        let (_, logged) = ReplayLog::open(&path, 2).expect("reopen");
        let logged = logged.expect("an episode");
        assert_eq!((logged.episode, logged.seed, logged.task), (3, 99, 2));
        let p = &logged.periods;
        assert_eq!(p.len(), 3);
        assert_eq!(
            (p[0].command, p[0].action.as_slice()),
            (PeriodCommand::Applied, &[0.5, -0.25][..])
        );
        assert!(p[1].action.is_empty());
        assert!(p[2].action[0].is_nan() && p[2].status == StepStatus::Succeeded);
        assert_eq!(p[1].observation_hash, observation_hash(&obs(2.0)));
        assert_ne!(p[0].observation_hash, p[1].observation_hash);
    }

    #[test]
    fn a_new_episode_replaces_the_last_and_a_torn_tail_is_cut() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join(FILE_NAME);
        let (mut log, _) = ReplayLog::open(&path, 1).expect("open");
        log.start(0, 1, 2);
        log.period(
            1,
            PeriodCommand::Applied,
            &[0.1],
            StepStatus::Running,
            &obs(1.0),
        );
        log.start(1, 5, 2);
        log.period(1, PeriodCommand::Held, &[], StepStatus::Running, &obs(1.0));
        drop(log);
        // A kill in the middle of a record.
        let mut file = OpenOptions::new().append(true).open(&path).expect("file");
        file.write_all(&[2, 0, 0]).expect("torn bytes");
        drop(file);
        let (mut log, logged) = ReplayLog::open(&path, 1).expect("reopen");
        let logged = logged.expect("episode 1");
        assert_eq!((logged.episode, logged.periods.len()), (1, 1));
        // Appending goes on after the whole records.
        log.period(
            2,
            PeriodCommand::Applied,
            &[0.2],
            StepStatus::Running,
            &obs(2.0),
        );
        drop(log);
        let (_, logged) = ReplayLog::open(&path, 1).expect("again");
        assert_eq!(logged.expect("episode").periods.len(), 2);
    }

    #[test]
    fn foreign_or_mismatched_files_are_refused() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join(FILE_NAME);
        std::fs::write(&path, [7u8; 64]).expect("write");
        let err = ReplayLog::open(&path, 1).expect_err("bad magic");
        assert!(err.to_string().contains("bad magic"), "{err}");
        // Left as it is.
        assert_eq!(std::fs::read(&path).expect("read").len(), 64);

        std::fs::remove_file(&path).expect("rm");
        let (mut log, _) = ReplayLog::open(&path, 3).expect("open");
        log.start(0, 1, 2);
        drop(log);
        let err = ReplayLog::open(&path, 8).expect_err("another task's size");
        assert!(err.to_string().contains("3 action values"), "{err}");

        // A step out of order is not a log this driver wrote.
        let (mut log, _) = ReplayLog::open(&path, 3).expect("open");
        log.period(2, PeriodCommand::Held, &[], StepStatus::Running, &obs(1.0));
        drop(log);
        assert!(ReplayLog::open(&path, 3).is_err());
    }

    #[test]
    fn a_failed_write_removes_the_log() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join(FILE_NAME);
        let (mut log, _) = ReplayLog::open(&path, 1).expect("open");
        log.start(0, 1, 2);
        // Swap in a read-only handle: the next write fails.
        log.file = Some(File::open(&path).expect("read-only"));
        log.period(1, PeriodCommand::Held, &[], StepStatus::Running, &obs(1.0));
        assert!(!log.is_writing());
        assert!(!path.exists());
    }
}
