//! Runs a profile's episodes in one process and prints the outcomes.
//!
//! `teleop-experiment --profile PATH [--episodes N] [--operator skilled|unskilled] [--dataset DIR]
//!  [--model PATH [--gamma G | --autonomous]]`

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use teleop_experiment::{AgentMode, InProcessGroup, success_stats};
use teleop_profile::{OperatorSkill, Profile};

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let mut profile_path = None;
    let mut episodes = None;
    let mut operator = None;
    let mut dataset: Option<PathBuf> = None;
    let mut model: Option<PathBuf> = None;
    let mut gamma = None;
    let mut autonomous = false;
    while let Some(arg) = args.next() {
        let mut value = |name: &str| args.next().with_context(|| format!("{name} needs a value"));
        match arg.as_str() {
            "--profile" => profile_path = Some(PathBuf::from(value("--profile")?)),
            "--episodes" => {
                episodes = Some(value("--episodes")?.parse::<u64>().context("--episodes")?)
            }
            "--operator" => {
                operator = Some(match value("--operator")?.as_str() {
                    "skilled" => OperatorSkill::Skilled,
                    "unskilled" => OperatorSkill::Unskilled,
                    other => bail!("--operator: unknown profile {other:?} (skilled, unskilled)"),
                })
            }
            "--dataset" => dataset = Some(PathBuf::from(value("--dataset")?)),
            "--model" => model = Some(PathBuf::from(value("--model")?)),
            "--gamma" => {
                gamma = Some(
                    value("--gamma")?
                        .parse::<f32>()
                        .context("--gamma takes a number")?,
                )
            }
            "--autonomous" => autonomous = true,
            other => bail!(
                "unknown argument {other:?}\nusage: teleop-experiment --profile PATH [--episodes N] [--operator skilled|unskilled] [--dataset DIR]"
            ),
        }
    }
    let path = profile_path.context("missing --profile")?;
    let mut profile = Profile::load(&path)?;
    if let Some(n) = episodes {
        profile.episodes = n;
    }
    if profile.episodes == 0 {
        profile.episodes = 10;
    }
    if let Some(o) = operator {
        profile.operator.profile = o;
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
                teleop_agent::load_policy_for_rate(path, profile.task_id()?, profile.clock.rate_hz)
                    .with_context(|| format!("loading {}", path.display()))?;
            group = group.with_policy(policy, mode)?;
        }
        None if autonomous || profile.agent.gamma > 0.0 => {
            bail!("--autonomous and gamma > 0 need --model")
        }
        None => {}
    }
    let start = Instant::now();
    let (summaries, records) = group.run(|s| {
        eprintln!(
            "episode {:>4}  seed {:>20}  {:<10} {:>5} ticks",
            s.episode,
            s.seed,
            s.outcome.name(),
            s.steps
        );
    })?;
    let (rate, mean) = success_stats(&summaries);
    let ticks: u64 = summaries.iter().map(|s| s.steps).sum();
    println!(
        "{} episodes, operator {}, {}, success {:.0}%, mean ticks per success {:.1}, {:.1} s ({:.0} ticks/s)",
        summaries.len(),
        profile.operator.profile.name(),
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
