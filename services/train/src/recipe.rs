//! One entry point for training any kind of model and writing its file:
//! the recipe (the kind and its hyper-parameters), the data it learns
//! from, [`train_and_save`]. `teleop-train`, the launcher's bootstrap,
//! `teleop learn` and `teleop report` all train through it.

use std::path::Path;
use std::time::Duration;

use shared_types::TaskId;
use teleop_agent::{save, save_bc, save_bc_rnn};
use teleop_dataset::EpisodeRecord;

use crate::{
    BcConfig, BcRnnConfig, SequencePairs, TrainConfig, TrainError, TrainingPairs, train, train_bc,
    train_bc_rnn, train_runs,
};

/// A kind of model with its hyper-parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum Recipe {
    /// The diffusion agent.
    Diffusion(TrainConfig),
    /// The BC baseline.
    Bc(BcConfig),
    /// The BC-RNN baseline.
    BcRnn(BcRnnConfig),
}

impl Recipe {
    /// The same with exactly `epochs` when given (for the diffusion
    /// agent: no least number of steps).
    pub fn with_epochs(mut self, epochs: Option<usize>) -> Self {
        if let Some(n) = epochs {
            match &mut self {
                Recipe::Diffusion(c) => {
                    c.epochs = n;
                    c.min_steps = 0;
                }
                Recipe::Bc(c) => c.epochs = n,
                Recipe::BcRnn(c) => c.epochs = n,
            }
        }
        self
    }

    /// The epochs it runs on `pairs` pairs.
    pub fn epochs_for(&self, pairs: usize) -> usize {
        match self {
            Recipe::Diffusion(c) => c.epochs_for(pairs),
            Recipe::Bc(c) => c.epochs,
            Recipe::BcRnn(c) => c.epochs,
        }
    }

    /// Whether the model reads the previous command in its state (the
    /// diffusion agent below 15 Hz by default): its training then takes each
    /// pair's previous action as that command.
    pub fn conditions_on_previous_command(&self) -> bool {
        matches!(self, Recipe::Diffusion(c) if c.previous_action)
    }

    /// Its name in messages.
    pub fn name(&self) -> &'static str {
        match self {
            Recipe::Diffusion(_) => "the diffusion agent",
            Recipe::Bc(_) => "the BC policy",
            Recipe::BcRnn(_) => "the BC-RNN policy",
        }
    }
}

/// The training data a recipe learns from: pairs, or runs of pairs.
#[derive(Debug, Clone)]
pub enum TrainingData {
    /// `(state, action)` pairs (the diffusion agent and BC).
    Pairs(TrainingPairs),
    /// Runs of consecutive pairs (BC-RNN; the diffusion agent with action
    /// chunks or the previous command).
    Sequences(SequencePairs),
}

impl TrainingData {
    /// The data `recipe` needs from `records` (all of them: the caller
    /// chooses which episodes), checked to be `task`'s.
    pub fn new(
        recipe: &Recipe,
        records: &[EpisodeRecord],
        task: TaskId,
    ) -> Result<Self, TrainError> {
        Ok(match recipe {
            Recipe::BcRnn(_) => Self::Sequences(SequencePairs::from_records(records, task)?),
            // Action chunks and previous commands must not run from one
            // episode into the next.
            Recipe::Diffusion(c) if c.horizon > 1 || c.previous_action => {
                Self::Sequences(SequencePairs::from_records(records, task)?)
            }
            _ => Self::Pairs(TrainingPairs::from_records(records, task)?),
        })
    }

    /// The same data, recorded as teaching `label` (the records were
    /// relabelled with [`crate::ActionLabel::apply`] before): the model
    /// file then says which action it learned.
    pub fn labelled(mut self, label: crate::ActionLabel) -> Self {
        let pairs = match &mut self {
            Self::Pairs(p) => p,
            Self::Sequences(s) => &mut s.pairs,
        };
        pairs.label = Some(label);
        self
    }

    /// Its pairs.
    pub fn pairs(&self) -> &TrainingPairs {
        match self {
            Self::Pairs(p) => p,
            Self::Sequences(s) => &s.pairs,
        }
    }
}

/// What [`train_and_save`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Trained {
    /// Wall time of the training loop.
    pub elapsed: Duration,
    /// The last epoch's mean loss.
    pub final_loss: f32,
    /// Epochs trained.
    pub epochs: usize,
}

/// Trains `recipe` on `data`, calling `progress(epoch, mean loss,
/// elapsed)` after each epoch, and writes the model to `path` (its
/// directory created).
pub fn train_and_save(
    recipe: &Recipe,
    data: &TrainingData,
    path: &Path,
    progress: impl FnMut(usize, f32, Duration),
) -> Result<Trained, TrainError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| TrainError::Data(format!("creating {}: {e}", dir.display())))?;
    }
    let (elapsed, losses) = match (recipe, data) {
        (Recipe::Diffusion(config), TrainingData::Pairs(pairs)) => {
            let trained = train(pairs, config, progress)?;
            save(&trained.agent, path)?;
            (trained.elapsed, trained.epoch_losses)
        }
        (Recipe::Diffusion(config), TrainingData::Sequences(seq)) => {
            let trained = train_runs(&seq.pairs, &seq.runs, config, progress)?;
            save(&trained.agent, path)?;
            (trained.elapsed, trained.epoch_losses)
        }
        (Recipe::Bc(config), TrainingData::Pairs(pairs)) => {
            let trained = train_bc(pairs, config, progress)?;
            save_bc(&trained.policy, path)?;
            (trained.elapsed, trained.epoch_losses)
        }
        (Recipe::BcRnn(config), TrainingData::Sequences(runs)) => {
            let trained = train_bc_rnn(runs, config, progress)?;
            save_bc_rnn(&trained.policy, path)?;
            (trained.elapsed, trained.epoch_losses)
        }
        _ => {
            return Err(TrainError::Data(
                "the training data is not the kind the recipe learns from".into(),
            ));
        }
    };
    Ok(Trained {
        elapsed,
        final_loss: losses.last().copied().unwrap_or(f32::NAN),
        epochs: losses.len(),
    })
}
