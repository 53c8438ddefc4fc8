//! `teleop fidelity`: the command line of the offline fidelity measure
//! ([`crate::fidelity`]).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use shared_types::TaskId;
use teleop_recorder::Dataset;

use crate::fidelity::{measure, to_markdown};

/// `teleop fidelity`'s arguments.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct FidelityArgs {
    /// Held-out episodes (the operator's own actions: human-only, ideally
    /// of personas that trained nothing).
    #[arg(long, value_name = "DIR")]
    pub dataset: PathBuf,
    /// The diffusion agent's model file.
    #[arg(long, value_name = "PATH")]
    pub model: PathBuf,
    /// The control ratios.
    #[arg(
        long,
        value_name = "G,..",
        value_delimiter = ',',
        default_value = "0.1,0.25,0.5,0.75"
    )]
    pub gammas: Vec<f32>,
    /// Probability a row's action is replaced by a random one for the
    /// repair measure.
    #[arg(long, value_name = "P", default_value_t = 0.5)]
    pub noisy_rate: f64,
    /// Seed of the sampler's noise and of the corruption.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub seed: u64,
    /// The reverse process in this many network evaluations (deterministic
    /// DDIM) instead of DDPM's `k + 1`.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..=1000))]
    pub ddim_steps: Option<u16>,
    /// Measure a model that records no training seeds anyway.
    #[arg(long)]
    pub allow_unrecorded_seeds: bool,
    /// Where fidelity.json and fidelity.md go.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Measures, prints the table, writes the files.
pub fn main(args: FidelityArgs) -> Result<()> {
    for &g in &args.gammas {
        if !shared_types::is_valid_gamma(g) {
            bail!("gamma {g} is outside [0, 1]");
        }
    }
    if !(0.0..=1.0).contains(&args.noisy_rate) {
        bail!("--noisy-rate {} is outside [0, 1]", args.noisy_rate);
    }
    let records = Dataset::open(&args.dataset)
        .and_then(|d| d.load_all())
        .with_context(|| format!("reading {}", args.dataset.display()))?;
    let Some(first) = records.first() else {
        bail!("{} holds no episode", args.dataset.display());
    };
    let task = TaskId::parse(&first.meta.task).map_err(anyhow::Error::msg)?;
    let mut agent = teleop_agent::load_for_rate(&args.model, task, first.meta.rate_hz)
        .with_context(|| format!("loading {}", args.model.display()))?;
    if let Some(steps) = args.ddim_steps {
        agent.set_sampler(teleop_agent::Sampler::Ddim {
            steps: usize::from(steps),
        });
    }
    let sampler = agent.sampler().label();
    eprintln!(
        "teleop fidelity: {} episodes of {} at {} Hz, {} gammas, sampler {sampler}",
        records.len(),
        task.spec().name,
        first.meta.rate_hz,
        args.gammas.len()
    );
    let rows = measure(
        &agent,
        &records,
        &args.gammas,
        args.noisy_rate,
        args.seed,
        args.allow_unrecorded_seeds,
    )?;
    let md = to_markdown(&rows);
    print!("{md}");
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let json = serde_json::json!({
            "dataset": args.dataset.display().to_string(),
            "model": args.model.display().to_string(),
            "episodes": records.len(),
            "noisy_rate": args.noisy_rate,
            "seed": args.seed,
            "sampler": sampler,
            "rows": rows,
        });
        for (name, text) in [
            ("fidelity.json", serde_json::to_string_pretty(&json)?),
            ("fidelity.md", md),
        ] {
            let path = dir.join(name);
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            eprintln!("  wrote {}", path.display());
        }
    }
    Ok(())
}
