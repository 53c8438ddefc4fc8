//! Trains the kind of model a profile's `agent.mode` needs and writes it:
//! one call for the bootstrap and for `teleop learn`'s rounds.

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use teleop_agent::{save, save_bc};
use teleop_profile::SharedControl;
use teleop_train::{BcConfig, TrainConfig, TrainingPairs, train, train_bc};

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

/// Trains the model `mode` needs on `pairs` (seeded by `seed`; the
/// default epochs unless `epochs`), printing about 5 epochs unless
/// `quiet`, and writes it to `path` (its directory created).
pub fn train_and_save(
    mode: SharedControl,
    pairs: &TrainingPairs,
    seed: u64,
    epochs: Option<usize>,
    path: &Path,
    quiet: bool,
) -> Result<Trained> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let epochs = epochs.unwrap_or(match mode {
        SharedControl::Diffusion => TrainConfig::default().epochs,
        SharedControl::BcBlend => BcConfig::default().epochs,
    });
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
    let (elapsed, losses) = match mode {
        SharedControl::Diffusion => {
            let config = TrainConfig {
                seed,
                epochs,
                ..TrainConfig::default()
            };
            let trained = train(pairs, &config, progress).context("training")?;
            save(&trained.agent, path).with_context(writing)?;
            (trained.elapsed, trained.epoch_losses)
        }
        SharedControl::BcBlend => {
            let config = BcConfig {
                seed,
                epochs,
                ..BcConfig::default()
            };
            let trained = train_bc(pairs, &config, progress).context("training")?;
            save_bc(&trained.policy, path).with_context(writing)?;
            (trained.elapsed, trained.epoch_losses)
        }
    };
    Ok(Trained {
        elapsed,
        final_loss: losses.last().copied().unwrap_or(f32::NAN),
        epochs,
    })
}
