//! Training the diffusion agent of [`teleop_agent`]: epsilon-prediction
//! training with state noise, AdamW and EMA weights on candle tensors
//! ([`train`], [`TrainingPairs`] from recorded datasets), and `CandleNet`,
//! the network as candle tensors (the reference the fast sampler is checked
//! against), and the BC and BC-RNN baselines ([`train_bc`],
//! [`train_bc_rnn`]). The sampler and the
//! model files stay in `teleop-agent`, so
//! the assist process links no candle.

#![warn(missing_docs)]

pub mod bc;
pub mod bc_rnn;
pub mod candle_net;
pub mod cli;
pub mod label;
pub mod process;
pub mod recipe;
pub mod train;

pub use bc::{BcConfig, TrainedBc, train_bc};
pub use bc_rnn::{BcRnnConfig, SequencePairs, TrainedBcRnn, train_bc_rnn};
pub use candle_net::CandleNet;
pub use label::ActionLabel;
pub use recipe::{Recipe, Trained, TrainingData, train_and_save};
pub use train::{
    Normalized, PREVIOUS_ACTION_BELOW_HZ, TrainConfig, TrainedAgent, TrainingPairs, task_epochs,
    train, train_runs,
};

/// Everything that can go wrong while training.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A candle operation failed.
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
    /// Training data or parameters are unusable.
    #[error("invalid data: {0}")]
    Data(String),
    /// The dataset could not be read.
    #[error("dataset: {0}")]
    Dataset(#[from] teleop_dataset::RecordError),
    /// Building or checking the agent failed.
    #[error(transparent)]
    Agent(#[from] teleop_agent::AgentError),
}
