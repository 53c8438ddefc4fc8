//! `teleop train` and `teleop-train`: trains the diffusion agent (or, with
//! `--policy bc` / `bc-rnn`, a BC baseline) on a recorded dataset and
//! writes a model file.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use shared_types::TaskId;
use teleop_agent::NormalizationKind;
use teleop_dataset::Dataset;

use crate::{
    ActionLabel, BcConfig, BcRnnConfig, Recipe, TrainConfig, TrainingData, train_and_save,
};

/// The policy to train.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PolicyKind {
    /// The diffusion agent (the assist's).
    Diffusion,
    /// Behaviour cloning, one MLP step.
    Bc,
    /// Behaviour cloning with a recurrent network.
    BcRnn,
}

/// What to train, on what.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct TrainArgs {
    /// The dataset directory (one file per episode).
    #[arg(long, value_name = "DIR")]
    pub dataset: PathBuf,
    /// The model file to write.
    #[arg(long, value_name = "PATH")]
    pub out: PathBuf,
    /// The policy to train.
    #[arg(long, value_enum, default_value_t = PolicyKind::Diffusion)]
    pub policy: PolicyKind,
    /// The task (default: the dataset's; episodes of another are refused).
    #[arg(long, value_name = "NAME", value_parser = TaskId::parse)]
    pub task: Option<TaskId>,
    /// Training epochs (default: the recipe's for the data's size).
    #[arg(long, value_name = "N")]
    pub epochs: Option<usize>,
    /// The training seed.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Pairs per batch.
    #[arg(long, value_name = "N")]
    pub batch: Option<usize>,
    /// Hidden width of the diffusion agent's network (default 128, the
    /// paper's).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=4096))]
    pub hidden: Option<u64>,
    /// The diffusion noise ratio r.
    #[arg(long, value_name = "R")]
    pub noise_ratio: Option<f32>,
    /// Actions the diffusion agent predicts per state.
    #[arg(long, value_name = "T", value_parser = clap::value_parser!(u64).range(1..))]
    pub horizon: Option<u64>,
    /// Condition on the previous command: on or off (default: on below
    /// 15 Hz).
    #[arg(long, value_name = "on|off", value_parser = parse_on_off)]
    pub previous_action: Option<bool>,
    /// Dropout of the previous command while training, in [0, 1].
    #[arg(long, value_name = "P", value_parser = parse_fraction)]
    pub previous_action_dropout: Option<f32>,
    /// Action normalisation: minmax, pct:P or z:C.
    #[arg(long, value_name = "KIND", value_parser = parse_norm)]
    pub action_norm: Option<NormalizationKind>,
    /// Let the diffusion agent read the task catalog's relative positions
    /// (e.g. the hammer from the wrist): on or off (default on; tasks
    /// whose observation is relative already declare none).
    #[arg(long, value_name = "on|off", value_parser = parse_on_off)]
    pub relative_positions: Option<bool>,
    /// The action each pair teaches: the command the robot executed, or
    /// the operator's own action (they differ in assisted episodes).
    #[arg(long, value_enum, default_value_t = ActionLabel::Command)]
    pub label: ActionLabel,
}

fn parse_on_off(text: &str) -> Result<bool, String> {
    match text {
        "on" => Ok(true),
        "off" => Ok(false),
        other => Err(format!("takes on or off, not {other:?}")),
    }
}

fn parse_fraction(text: &str) -> Result<f32, String> {
    match text.parse::<f32>() {
        Ok(p) if (0.0..=1.0).contains(&p) => Ok(p),
        _ => Err(format!("{text:?} is not a fraction in [0, 1]")),
    }
}

/// Trains as `args` says, with progress on stderr; prints where the model
/// went.
pub fn main(args: TrainArgs) -> Result<()> {
    let mut config = TrainConfig::default();
    if let Some(v) = args.seed {
        config.seed = v;
    }
    if let Some(v) = args.batch {
        config.batch_size = v;
    }
    if let Some(v) = args.noise_ratio {
        config.noise_ratio = v;
    }
    if let Some(v) = args.hidden {
        config.hidden = v as usize;
    }
    if let Some(v) = args.horizon {
        config.horizon = v as usize;
    }
    if let Some(v) = args.previous_action_dropout {
        config.previous_action_dropout = v;
    }
    if let Some(v) = args.action_norm {
        config.action_normalization = v;
    }
    if let Some(v) = args.relative_positions {
        config.relative_positions = v;
    }
    let previous_action = args.previous_action;
    let task = args.task;
    let epochs = args.epochs;
    let label = args.label;
    let kind = match args.policy {
        PolicyKind::Diffusion => "diffusion",
        PolicyKind::Bc => "bc",
        PolicyKind::BcRnn => "bc-rnn",
    };
    let dataset_dir = args.dataset;
    let out = args.out;
    let diffusion_only = config.horizon != 1
        || args.hidden.is_some()
        || previous_action.is_some()
        || args.relative_positions.is_some()
        || config.previous_action_dropout != TrainConfig::default().previous_action_dropout;
    if kind != "diffusion" && diffusion_only {
        bail!(
            "--hidden, --horizon, --previous-action(-dropout) and --relative-positions are options of the diffusion agent, not of --policy {kind}"
        );
    }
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
    let mut records = data.load_all().context("reading the episodes")?;
    let Some(first) = records.first() else {
        bail!("{} holds no episodes", dataset_dir.display());
    };
    // The defaults of the task and of the rate its episodes were recorded
    // at (all share one; the pairs check it): the diffusion agent's epochs
    // and conditioning on the previous command. --epochs and
    // --previous-action override them.
    let defaults = TrainConfig::for_task(task, first.meta.rate_hz);
    config.epochs = defaults.epochs;
    config.previous_action = previous_action.unwrap_or(defaults.previous_action);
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
    if label != ActionLabel::Command && recipe.conditions_on_previous_command() {
        bail!(
            "--label {} with the previous command in the state: training would take it from the operator's actions, not the executed ones (not supported; --previous-action off)",
            label.name()
        );
    }
    let relabelled = label.apply(&mut records);
    if label != ActionLabel::Command {
        eprintln!(
            "teleop-train: labels: the operator's actions ({relabelled} rows differ from the executed command)"
        );
    }
    let training = TrainingData::new(&recipe, &records, task)
        .context("reading the training pairs")?
        .labelled(label);
    let epochs = recipe.epochs_for(training.pairs().len());
    let noise = match &recipe {
        Recipe::Diffusion(c) => format!(
            ", hidden {}, r {}, horizon {}{}{}",
            c.hidden,
            c.noise_ratio,
            c.horizon,
            if c.previous_action {
                ", previous command in the state"
            } else {
                ""
            },
            if c.relative_positions && !task.spec().relative_positions.is_empty() {
                ", relative positions in the state"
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
    let mut progress = teleop_progress::Progress::new("training", epochs as u64, "epochs");
    let mut losses = Vec::with_capacity(epochs);
    let trained = train_and_save(&recipe, &training, &out, |epoch, loss, _| {
        losses.push(((epoch + 1) as f64, f64::from(loss)));
        progress.advance(1, format!("loss {loss:.4}"))
    })
    .with_context(|| format!("training {} into {}", recipe.name(), out.display()));
    progress.finish();
    let trained = trained?;
    let curve = out.with_extension("loss.png");
    let axes = teleop_plots::Axes {
        caption: format!("{}: training loss", recipe.name()),
        x: "epoch".into(),
        y: "loss".into(),
        y_range: None,
    };
    let series = [teleop_plots::Series {
        label: format!("{} pairs", training.pairs().len()),
        points: losses,
        ..Default::default()
    }];
    match teleop_plots::line_chart(&curve, &axes, &series) {
        Ok(_) => eprintln!("learning curve: {}", curve.display()),
        // The model is written: a missing figure is no failure of it.
        Err(e) => eprintln!("warning: {e}"),
    }
    println!(
        "model written to {} ({:.1} s, final loss {:.4})",
        out.display(),
        trained.elapsed.as_secs_f64(),
        trained.final_loss
    );
    Ok(())
}

/// `minmax`, `pct:P` (P-th..(100-P)-th percentile) or `z:C` (mean -+ C std).
fn parse_norm(v: &str) -> Result<NormalizationKind, String> {
    parse_norm_checked(v).map_err(|e| e.to_string())
}

fn parse_norm_checked(v: &str) -> Result<NormalizationKind> {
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
