//! Trains a model and writes it: one call for the bootstrap, `teleop
//! learn`'s rounds and `teleop report`'s models.

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use shared_types::TaskId;
use teleop_agent::{save, save_bc, save_bc_rnn};
use teleop_profile::SharedControl;
use teleop_recorder::EpisodeRecord;
use teleop_train::{
    BcConfig, BcRnnConfig, SequencePairs, TrainConfig, TrainingPairs, train, train_bc, train_bc_rnn,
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
    /// The model `mode` needs with its defaults, seeded by `seed`, with
    /// `epochs` when given.
    pub fn for_mode(mode: SharedControl, seed: u64, epochs: Option<usize>) -> Self {
        let recipe = match mode {
            SharedControl::Diffusion => Recipe::Diffusion(TrainConfig {
                seed,
                ..TrainConfig::default()
            }),
            SharedControl::BcBlend => Recipe::Bc(BcConfig {
                seed,
                ..BcConfig::default()
            }),
        };
        recipe.with_epochs(epochs)
    }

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
}

/// The training data a recipe learns from: pairs, or runs of pairs.
#[derive(Debug, Clone)]
pub enum TrainingData {
    /// `(state, action)` pairs (the diffusion agent and BC).
    Pairs(TrainingPairs),
    /// Runs of consecutive pairs (BC-RNN).
    Sequences(SequencePairs),
}

impl TrainingData {
    /// The data `recipe` needs from `records` (all of them: the caller
    /// chooses which episodes), checked to be `task`'s.
    pub fn new(recipe: &Recipe, records: &[EpisodeRecord], task: TaskId) -> Result<Self> {
        Ok(match recipe {
            Recipe::BcRnn(_) => Self::Sequences(
                SequencePairs::from_records(records, task).context("building the sequences")?,
            ),
            _ => Self::Pairs(
                TrainingPairs::from_records(records, task)
                    .context("building the training pairs")?,
            ),
        })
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

/// The kind of model `mode` needs, for messages.
pub fn model_kind(mode: SharedControl) -> &'static str {
    match mode {
        SharedControl::Diffusion => "the agent",
        SharedControl::BcBlend => "the BC policy",
    }
}

/// Trains `recipe` on `data`, printing about 5 epochs unless `quiet`, and
/// writes the model to `path` (its directory created).
pub fn train_and_save(
    recipe: &Recipe,
    data: &TrainingData,
    path: &Path,
    quiet: bool,
) -> Result<Trained> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let epochs = recipe.epochs_for(data.pairs().len());
    let every = (epochs / 5).max(1);
    let progress = |epoch: usize, loss: f32, elapsed: Duration| {
        if !quiet && (epoch % every == every - 1 || epoch + 1 == epochs) {
            eprintln!(
                "  epoch {:>4}/{epochs}  loss {loss:.4}  {:.1} s",
                epoch + 1,
                elapsed.as_secs_f64()
            );
        }
    };
    let writing = || format!("writing the model {}", path.display());
    let (elapsed, losses) = match (recipe, data) {
        (Recipe::Diffusion(config), TrainingData::Pairs(pairs)) => {
            let trained = train(pairs, config, progress).context("training")?;
            save(&trained.agent, path).with_context(writing)?;
            (trained.elapsed, trained.epoch_losses)
        }
        (Recipe::Bc(config), TrainingData::Pairs(pairs)) => {
            let trained = train_bc(pairs, config, progress).context("training")?;
            save_bc(&trained.policy, path).with_context(writing)?;
            (trained.elapsed, trained.epoch_losses)
        }
        (Recipe::BcRnn(config), TrainingData::Sequences(runs)) => {
            let trained = train_bc_rnn(runs, config, progress).context("training")?;
            save_bc_rnn(&trained.policy, path).with_context(writing)?;
            (trained.elapsed, trained.epoch_losses)
        }
        _ => anyhow::bail!("the training data is not the kind the recipe learns from"),
    };
    Ok(Trained {
        elapsed,
        final_loss: losses.last().copied().unwrap_or(f32::NAN),
        epochs,
    })
}
