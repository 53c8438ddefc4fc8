//! The diffusion shared-control agent (seed section I.C, after Yoneda et al.,
//! "To the Noise and Back", RSS 2023).
//!
//! - [`schedule`]: the sigmoid DDPM noise schedule and `gamma -> k`.
//! - [`normalize`]: per-dimension normalisation to `[-1, 1]` (min-max,
//!   percentile or z-score bounds).
//! - [`model`]: the noise predictor `eps_theta(a_k, k, s)`: its weights and
//!   the plain-f32 fast path (inference). Training and the candle version of
//!   the network are the `teleop-train` crate's, so a process that samples
//!   (the assist) links no candle.
//! - [`agent`]: the [`Agent`] and its shared-control and autonomous samplers;
//!   [`sampler`]: which reverse process (DDPM, few-step DDIM); [`fit`]: how
//!   well an operator's action fits the agent (adaptive gamma);
//!   [`confidence`]: an operator's action in units of the agent's own
//!   spread (confidence gamma);
//!   [`previous`]: the previous command an agent may be conditioned on.
//! - [`mod@file`]: model files (safetensors weights plus JSON metadata).
//! - [`bc`], [`bc_rnn`], [`bc_file`]: the behaviour-cloning baselines
//!   (seed I.B) and their files; [`policy`]: any kind, loaded by the
//!   file's format.

#![warn(missing_docs)]

pub mod agent;
pub mod bc;
pub mod bc_file;
pub mod bc_rnn;
pub mod condition;
pub mod confidence;
pub mod file;
pub mod fit;
pub mod model;
pub mod normalize;
pub mod policy;
pub mod sampler;
pub mod schedule;

use std::path::PathBuf;

pub use agent::{Agent, AgentMeta, HUMAN_CLIP, Scratch, TrainingSummary};
pub use bc::{BcMeta, BcPolicy, BcScratch, BcWeights, blend_into};
pub use bc_file::{load_bc_any, load_bc_for_rate, load_bc_rnn_for_rate, save_bc, save_bc_rnn};
pub use bc_rnn::{BcRnnMemory, BcRnnMeta, BcRnnPolicy, BcRnnScratch, BcRnnWeights};
pub use condition::{Condition, RelativePosition, append_relative_positions};
pub use confidence::{ReleaseHold, spread_score};
pub use file::{FORMAT_VERSION, load, load_any, load_for_rate, save};
pub use fit::{FIT_GAMMA, FitCalibration, adaptive_gamma, ramp_gamma};
pub use model::{FastNet, Weights};
pub use normalize::{NormalizationKind, Normalizer};
pub use policy::{Policy, load_policy_for_rate};
pub use sampler::Sampler;
pub use schedule::NoiseSchedule;

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// Training data or parameters are unusable.
    #[error("invalid data: {0}")]
    Data(String),
    /// A model file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A model file is not a valid agent model file.
    #[error("{path}: malformed agent model file: {what}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A model file is for another task.
    #[error("{path}: model is for task '{found}', expected '{expected}'")]
    WrongTask {
        /// The file.
        path: PathBuf,
        /// The task asked for.
        expected: String,
        /// The task in the file.
        found: String,
    },
    /// A model was trained at another control rate than the run's: its
    /// actions are per-tick deltas, so they mean other speeds.
    #[error(
        "{path}: model was trained on {trained_hz} Hz episodes, the run ticks at {run_hz} Hz (actions are per-tick deltas); train one for {run_hz} Hz"
    )]
    WrongRate {
        /// The file.
        path: PathBuf,
        /// The rate of the training episodes.
        trained_hz: f64,
        /// The run's rate.
        run_hz: f64,
    },
    /// A model file's dimensions do not match the task.
    #[error(
        "{path}: model dimensions are state {found_state} / action {found_action}, task '{task}' needs {expected_state} / {expected_action}"
    )]
    WrongDims {
        /// The file.
        path: PathBuf,
        /// The task.
        task: String,
        /// Task state dimensions.
        expected_state: usize,
        /// Task action dimensions.
        expected_action: usize,
        /// File state dimensions.
        found_state: usize,
        /// File action dimensions.
        found_action: usize,
    },
}

/// Seed of the agent's sampling noise for one request: derived from the run
/// seed, the episode and the tick, so the assist process and an in-process
/// run draw the same noise for the same tick.
pub fn sampling_seed(run_seed: u64, episode: u64, tick: u64) -> u64 {
    let mut z = run_seed
        ^ episode.wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ tick.wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
