//! `teleop eval`: the command line of the evaluation harness ([`crate::eval`]).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use teleop_profile::{OperatorSkill, Profile};

use crate::eval::{EvalSpec, run, to_markdown, write_results};
use crate::held_out;
use shared_types::seeds::SeedSet;

/// `teleop eval`'s arguments.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct EvalArgs {
    /// The profile (task, rate, agent).
    #[arg(long, value_name = "PATH")]
    pub profile: PathBuf,
    /// The policy's model file (default: the profile's).
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,
    /// The surrogate operators, one row of cells each.
    #[arg(long, value_name = "NAME,..", value_delimiter = ',', default_value = "skilled", value_parser = OperatorSkill::parse)]
    pub operators: Vec<OperatorSkill>,
    /// The gammas, one column of cells each.
    #[arg(long, value_name = "G,..", value_delimiter = ',', default_value = "0")]
    pub gammas: Vec<f32>,
    /// Also the policy alone, with no operator.
    #[arg(long)]
    pub autonomous: bool,
    /// Episodes per cell.
    #[arg(long, value_name = "N", default_value_t = 40)]
    pub episodes: u64,
    /// The seed set whose default run seed the evaluation uses: tuning
    /// (choosing) or test (reported figures only).
    #[arg(long, value_name = "SET", default_value = "tuning", value_parser = SeedSet::parse)]
    pub seed_set: SeedSet,
    /// The evaluation's run seed (default: the seed set's; never the
    /// model's training episodes).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Evaluate a model that records no training seeds anyway.
    #[arg(long)]
    pub allow_unrecorded_seeds: bool,
    /// Where results.json and results.md go.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Runs the grid of `args` with progress on stderr, prints the markdown
/// table and writes the files into `--out`.
pub fn main(args: EvalArgs) -> Result<()> {
    let EvalArgs {
        profile: path,
        model,
        operators,
        gammas,
        autonomous,
        episodes,
        seed_set,
        seed,
        allow_unrecorded_seeds,
        out,
    } = args;
    let seed = seed.unwrap_or(seed_set.default_seed());
    let mut profile = Profile::load(&path)?;
    // The model of the command line, else the profile's.
    if let Some(m) = model {
        profile.agent.model = Some(m);
    }
    let policy = match &profile.agent.model {
        Some(m) if m.is_file() => Some((teleop_profile::stages::policy(&profile)?, m.clone())),
        Some(m) => bail!("model file {} does not exist", m.display()),
        None => None,
    };
    let spec = EvalSpec {
        profile,
        policy,
        operators,
        gammas,
        autonomous,
        episodes,
        seed,
        allow_unrecorded_seeds,
    };
    if let Some((p, m)) = &spec.policy {
        let held_out = held_out::check(p, m, seed, episodes, allow_unrecorded_seeds)?;
        if let Some(w) = held_out.warning() {
            eprintln!("teleop eval: warning: {w}");
        }
    }
    let cells = spec.operators.len() * spec.gammas.len() + usize::from(spec.autonomous);
    eprintln!(
        "teleop eval: {} at {} Hz, {cells} cells x {episodes} episodes, run seed {seed} ({} seeds){}",
        spec.profile.task,
        spec.profile.clock.rate_hz,
        spec.seed_set(),
        spec.policy
            .as_ref()
            .map(|(p, m)| format!(", {} {}", p.kind(), m.display()))
            .unwrap_or_default()
    );
    let start = Instant::now();
    let progress = std::cell::RefCell::new(teleop_progress::Progress::new(
        "evaluating",
        cells as u64 * episodes,
        "episodes",
    ));
    let results = run(
        &spec,
        |cell, cells, _| {
            progress
                .borrow_mut()
                .advance(1, format!("cell {}/{cells}", cell + 1))
        },
        |c| {
            progress.borrow().say(&format!(
                "  {} {} {} gamma {:.2}: {}/{} succeeded ({:.1} s)",
                c.mode, c.policy, c.operator, c.gamma, c.successes, c.episodes, c.wall_s
            ))
        },
    );
    progress.into_inner().finish();
    let results = results?;
    print!("{}", to_markdown(&results));
    if let Some(dir) = out {
        let files = write_results(&dir, &spec, &results)?;
        for f in files {
            eprintln!("  wrote {}", f.display());
        }
    }
    eprintln!(
        "teleop eval: done in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
