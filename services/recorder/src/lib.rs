//! The recorder and the dataset format.
//!
//! A dataset is a directory of episodes, one safetensors file each (tensors
//! plus string metadata; readable by candle, numpy and torch). An episode
//! appears only when complete: it is written to a hidden temporary file,
//! synced and renamed, so a crash never leaves a partial file under a
//! final name; the [`journal`] lets a restarted recorder finish the episode
//! in progress.
//!
//! - [`format`]: [`EpisodeRecord`], [`write_episode`], [`read_episode`],
//!   [`Dataset`] — the API the tests and the trainer use.
//! - [`assembler`]: turns the per-tick messages into complete episodes.
//! - [`journal`]: every message the recorder took, for its replacement.
//! - [`stage`]: the assembler as the graph drives it, one message at a time.
//! - the recorder process loop is `teleop_processes::loops::recorder`.
//!
//! ```
//! use teleop_recorder::{Dataset, EpisodeRecord, EpisodeMeta, write_episode};
//!
//! let dir = tempfile::tempdir()?;
//! let mut record = EpisodeRecord::new(EpisodeMeta::example(), 27, 8);
//! record.push_row(&teleop_recorder::format::Row::zeros(27, 8));
//! write_episode(dir.path(), &record)?;
//! let dataset = Dataset::open(dir.path())?;
//! assert_eq!(dataset.len(), 1);
//! assert_eq!(dataset.load(0)?.len(), 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

pub mod assembler;
pub mod journal;
pub mod progress;
mod run_id;
mod settings;
pub mod stage;

pub use assembler::{Discarded, EpisodeAssembler, PersonaOf};
pub use run_id::{RUN_ID_ENV, run_id_from_env};
pub use settings::RecorderSettings;
pub use stage::RecorderStage;
/// The episode format the recorder writes (the `teleop-dataset` crate,
/// which readers such as the trainer use without linking any IPC).
pub use teleop_dataset::{
    self as format, Dataset, EpisodeMeta, EpisodeRecord, RecordError, read_episode,
    remove_unfinished, write_episode,
};
