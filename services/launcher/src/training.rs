//! The model a profile's `agent.mode` needs, and training with progress
//! lines for the launcher's commands (the bootstrap, `teleop learn`,
//! `teleop report`), through [`teleop_train::recipe`].

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use shared_types::TaskId;
use teleop_profile::SharedControl;
use teleop_train::{BcConfig, TrainConfig};

pub use teleop_train::{Recipe, Trained, TrainingData};

/// The recipe of the model `mode` needs with its defaults for `task`'s
/// episodes at `rate_hz`, seeded by `seed`, with exactly `epochs` when
/// given.
pub fn recipe_for_mode(
    mode: SharedControl,
    task: TaskId,
    rate_hz: f64,
    seed: u64,
    epochs: Option<usize>,
) -> Recipe {
    let recipe = match mode {
        SharedControl::Diffusion => Recipe::Diffusion(TrainConfig {
            seed,
            ..TrainConfig::for_task(task, rate_hz)
        }),
        SharedControl::BcBlend => Recipe::Bc(BcConfig {
            seed,
            ..BcConfig::default()
        }),
    };
    recipe.with_epochs(epochs)
}

/// The kind of model `mode` needs, for messages.
pub fn model_kind(mode: SharedControl) -> &'static str {
    match mode {
        SharedControl::Diffusion => "the agent",
        SharedControl::BcBlend => "the BC policy",
    }
}

/// Trains `recipe` on `data`, printing about 5 epochs unless `quiet`, and
/// writes the model to `path`.
pub fn train_and_save(
    recipe: &Recipe,
    data: &TrainingData,
    path: &Path,
    quiet: bool,
) -> Result<Trained> {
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
    teleop_train::train_and_save(recipe, data, path, progress)
        .with_context(|| format!("training {} into {}", recipe.name(), path.display()))
}
