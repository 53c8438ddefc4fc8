//! `teleop experiment` and `teleop-experiment`: runs a profile's episodes
//! in one process (the in-process runner, no iceoryx2) and prints the
//! outcomes; optionally writes them as a dataset.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use teleop_profile::{OperatorSpec, Profile};

use crate::{AgentMode, InProcessGroup, success_stats};

/// What to run.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct ExperimentArgs {
    /// The profile (task, rate, seed, operator).
    #[arg(long, value_name = "PATH")]
    pub profile: PathBuf,
    /// Episodes to run (default: the profile's, 10 if it has none).
    #[arg(long, value_name = "N")]
    pub episodes: Option<u64>,
    /// The surrogate operator: skilled, unskilled, a persona (ada .. eli)
    /// or held-out, noisy[-RATE], laggy[-RATE].
    #[arg(long, value_name = "NAME", value_parser = OperatorSpec::parse)]
    pub operator: Option<OperatorSpec>,
    /// Write the episodes here as a dataset.
    #[arg(long, value_name = "DIR")]
    pub dataset: Option<PathBuf>,
    /// The policy's model file (diffusion or BC).
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,
    /// The control ratio, in [0, 1] (needs --model above 0).
    #[arg(long, value_name = "G")]
    pub gamma: Option<f32>,
    /// The policy alone, with no operator (needs --model).
    #[arg(long)]
    pub autonomous: bool,
    /// Run a model that records no training seeds anyway.
    #[arg(long)]
    pub allow_unrecorded_seeds: bool,
}

/// Runs the episodes of `args`, one line each on stderr, the totals on
/// stdout.
pub fn main(args: ExperimentArgs) -> Result<()> {
    let ExperimentArgs {
        profile: path,
        episodes,
        operator,
        dataset,
        model,
        gamma,
        autonomous,
        allow_unrecorded_seeds,
    } = args;
    let mut profile = Profile::load(&path)?;
    if let Some(n) = episodes {
        profile.episodes = n;
    }
    if profile.episodes == 0 {
        profile.episodes = 10;
    }
    if let Some(o) = operator {
        o.apply(&mut profile.operator);
    }
    if let Some(g) = gamma {
        profile.agent.gamma = g;
    }
    profile.validate()?;
    let mut group = InProcessGroup::new(&profile, dataset.is_some())?;
    let mode = if autonomous {
        AgentMode::Autonomous
    } else {
        AgentMode::Shared
    };
    match &model {
        Some(path) => {
            // Either kind: a BC policy shares control by blending.
            let policy =
                teleop_agent::load_policy_for_rate(path, profile.task, profile.clock.rate_hz)
                    .with_context(|| format!("loading {}", path.display()))?;
            // The model is measured here: never on its own training episodes.
            let held_out = crate::held_out::check(
                &policy,
                path,
                profile.seed,
                profile.episodes,
                allow_unrecorded_seeds,
            )?;
            if let Some(w) = held_out.warning() {
                eprintln!("teleop experiment: warning: {w}");
            }
            group = group.with_policy(policy, mode)?;
        }
        None if autonomous || profile.agent.gamma > 0.0 => {
            bail!("--autonomous and gamma > 0 need --model")
        }
        None => {}
    }
    let start = Instant::now();
    // A bar with the rate and time left on a terminal, the episode lines
    // above it; plain lines (and a count every tenth) in a log.
    let mut progress = teleop_progress::Progress::new("collecting", profile.episodes, "episodes");
    let mut succeeded = 0u64;
    let (summaries, records) = group.run(|s| {
        progress.say(&format!(
            "episode {:>4}  seed {:>20}  {:<10} {:>5} ticks",
            s.episode,
            s.seed,
            s.outcome.name(),
            s.steps
        ));
        succeeded += u64::from(s.outcome == shared_types::EpisodeEventKind::Succeeded);
        let done = progress.done() + 1;
        progress.advance(1, format!("{succeeded}/{done} succeeded"));
    })?;
    progress.finish();
    let (rate, mean) = success_stats(&summaries);
    let ticks: u64 = summaries.iter().map(|s| s.steps).sum();
    println!(
        "{} episodes, operator {}, {}, success {:.0}%, mean ticks per success {:.1}, {:.1} s ({:.0} ticks/s)",
        summaries.len(),
        profile.operator.label(),
        if autonomous {
            "autonomous agent".to_owned()
        } else {
            format!("gamma {:.2}", profile.agent.gamma)
        },
        rate * 100.0,
        mean,
        start.elapsed().as_secs_f64(),
        ticks as f64 / start.elapsed().as_secs_f64()
    );
    if let Some(dir) = dataset {
        for r in &records {
            teleop_recorder::write_episode(&dir, r)?;
        }
        println!("{} episodes written to {}", records.len(), dir.display());
    }
    Ok(())
}
