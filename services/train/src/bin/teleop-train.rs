//! Trains the diffusion agent (or, with `--policy bc` / `bc-rnn`, a BC
//! baseline) on a recorded dataset and writes a model file.
//!
//! `teleop-train --dataset DIR --out PATH [--policy diffusion|bc|bc-rnn] [--task NAME (default: the dataset's)] [--epochs N] [--seed N] [--batch N] [--noise-ratio R] [--horizon T] [--previous-action on|off (default: on below 15 Hz)] [--previous-action-dropout P] [--action-norm minmax|pct:P|z:C]`

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use shared_types::TaskId;
use teleop_agent::NormalizationKind;
use teleop_dataset::Dataset;
use teleop_train::{BcConfig, BcRnnConfig, Recipe, TrainConfig, TrainingData, train_and_save};

const USAGE: &str = "usage: teleop-train --dataset DIR --out PATH [--policy diffusion|bc|bc-rnn] [--task NAME (default: the dataset's)] [--epochs N] [--seed N] [--batch N] [--noise-ratio R] [--horizon T] [--previous-action on|off (default: on below 15 Hz)] [--previous-action-dropout P] [--action-norm minmax|pct:P|z:C]";

fn main() -> Result<()> {
    // SAFETY: the first statement of main; no other thread exists yet.
    unsafe { teleop_train::process::one_matmul_thread_by_default() };
    let mut dataset = None;
    let mut out = None;
    let mut task = None;
    let mut config = TrainConfig::default();
    let mut previous_action = None;
    let mut kind = "diffusion";
    let mut epochs = None;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = || {
            args.next()
                .with_context(|| format!("{arg} needs a value\n{USAGE}"))
        };
        match arg.as_str() {
            "--dataset" => dataset = Some(PathBuf::from(value()?)),
            "--out" => out = Some(PathBuf::from(value()?)),
            "--task" => {
                let name = value()?;
                task = Some(
                    TaskId::from_name(&name).with_context(|| format!("unknown task {name:?}"))?,
                );
            }
            "--policy" => {
                kind = match value()?.as_str() {
                    "diffusion" => "diffusion",
                    "bc" => "bc",
                    "bc-rnn" => "bc-rnn",
                    other => bail!("--policy: unknown policy {other:?} (diffusion, bc, bc-rnn)"),
                }
            }
            "--epochs" => epochs = Some(value()?.parse().context("--epochs takes a count")?),
            "--seed" => config.seed = value()?.parse().context("--seed takes an integer")?,
            "--batch" => config.batch_size = value()?.parse().context("--batch takes a count")?,
            "--noise-ratio" => {
                config.noise_ratio = value()?.parse().context("--noise-ratio takes a number")?
            }
            "--horizon" => {
                config.horizon = value()?
                    .parse()
                    .ok()
                    .filter(|&t: &usize| t > 0)
                    .context("--horizon takes a positive count of actions")?
            }
            "--previous-action" => {
                previous_action = Some(match value()?.as_str() {
                    "on" => true,
                    "off" => false,
                    other => bail!("--previous-action takes on or off, not {other:?}"),
                })
            }
            "--previous-action-dropout" => {
                config.previous_action_dropout = value()?
                    .parse()
                    .ok()
                    .filter(|p: &f32| (0.0..=1.0).contains(p))
                    .context("--previous-action-dropout takes a fraction in [0, 1]")?
            }
            "--action-norm" => config.action_normalization = parse_norm(&value()?)?,
            other => bail!("unknown argument {other:?}\n{USAGE}"),
        }
    }
    let diffusion_only = config.horizon != 1
        || previous_action.is_some()
        || config.previous_action_dropout != TrainConfig::default().previous_action_dropout;
    if kind != "diffusion" && diffusion_only {
        bail!(
            "--horizon and --previous-action(-dropout) are options of the diffusion agent, not of --policy {kind}"
        );
    }
    let dataset_dir = dataset.with_context(|| format!("missing --dataset\n{USAGE}"))?;
    let out = out.with_context(|| format!("missing --out\n{USAGE}"))?;
    let data = Dataset::open(&dataset_dir)
        .with_context(|| format!("opening {}", dataset_dir.display()))?;
    if data.is_empty() {
        bail!("{} holds no episodes", dataset_dir.display());
    }
    // The dataset's own task unless named: a file of another task is then
    // refused while reading the pairs.
    let task = match task {
        Some(task) => task,
        None => {
            let first = data.load(0).context("reading the first episode")?;
            TaskId::from_name(&first.meta.task).with_context(|| {
                format!(
                    "{}: unknown task {:?}",
                    dataset_dir.display(),
                    first.meta.task
                )
            })?
        }
    };
    let records = data.load_all().context("reading the episodes")?;
    // Conditioning on the previous command is the default for the rate
    // the episodes were recorded at (all share one; the pairs check it).
    config.previous_action = previous_action.unwrap_or_else(|| {
        records
            .first()
            .is_some_and(|r| TrainConfig::for_rate(r.meta.rate_hz).previous_action)
    });
    let recipe = match kind {
        "bc-rnn" => Recipe::BcRnn(BcRnnConfig {
            batch_size: config.batch_size,
            seed: config.seed,
            action_normalization: config.action_normalization,
            ..BcRnnConfig::default()
        }),
        "bc" => Recipe::Bc(BcConfig {
            batch_size: config.batch_size,
            seed: config.seed,
            action_normalization: config.action_normalization,
            ..BcConfig::default()
        }),
        _ => Recipe::Diffusion(config.clone()),
    }
    .with_epochs(epochs);
    let training =
        TrainingData::new(&recipe, &records, task).context("reading the training pairs")?;
    let epochs = recipe.epochs_for(training.pairs().len());
    let noise = match &recipe {
        Recipe::Diffusion(c) => format!(
            ", r {}, horizon {}{}",
            c.noise_ratio,
            c.horizon,
            if c.previous_action {
                ", previous command in the state"
            } else {
                ""
            }
        ),
        _ => String::new(),
    };
    eprintln!(
        "teleop-train: {}; {} episodes, {} (state, action) pairs from {}; {epochs} epochs, batch {}{noise}, action norm {:?}, seed {}",
        recipe.name(),
        data.len(),
        training.pairs().len(),
        dataset_dir.display(),
        config.batch_size,
        config.action_normalization,
        config.seed
    );
    let trained = train_and_save(&recipe, &training, &out, epoch_progress(epochs))
        .with_context(|| format!("training {} into {}", recipe.name(), out.display()))?;
    println!(
        "model written to {} ({:.1} s, final loss {:.4})",
        out.display(),
        trained.elapsed.as_secs_f64(),
        trained.final_loss
    );
    Ok(())
}

/// Prints about 20 epochs' losses of `epochs`.
fn epoch_progress(epochs: usize) -> impl FnMut(usize, f32, std::time::Duration) {
    let every = (epochs / 20).max(1);
    move |epoch, loss, elapsed| {
        if epoch % every == 0 || epoch + 1 == epochs {
            eprintln!(
                "  epoch {:>5}/{epochs}  loss {loss:.4}  {:.1} s",
                epoch + 1,
                elapsed.as_secs_f64()
            );
        }
    }
}

/// `minmax`, `pct:P` (P-th..(100-P)-th percentile) or `z:C` (mean -+ C std).
fn parse_norm(v: &str) -> Result<NormalizationKind> {
    let num = |x: &str| -> Result<f32> {
        let n: f32 = x
            .parse()
            .with_context(|| format!("--action-norm: {x:?} is not a number"))?;
        if !(n.is_finite() && n >= 0.0) {
            bail!("--action-norm: {x:?} must be a non-negative number");
        }
        Ok(n)
    };
    Ok(match v.split_once(':') {
        None if v == "minmax" => NormalizationKind::MinMax,
        Some(("pct", p)) if num(p)? < 50.0 => NormalizationKind::Percentile(num(p)?),
        Some(("z", c)) if num(c)? > 0.0 => NormalizationKind::ZScore(num(c)?),
        _ => bail!("--action-norm takes minmax, pct:P (0 <= P < 50) or z:C (C > 0), got {v:?}"),
    })
}
