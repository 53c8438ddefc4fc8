//! `teleop eval`: the command line of the evaluation harness ([`crate::eval`]).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use teleop_profile::{OperatorSpec, Profile};

use crate::agents;
use crate::eval::EvalSpec;
use crate::eval_files::{to_markdown, write_results};
use crate::held_out;
use shared_types::seeds::SeedSet;

/// `teleop eval`'s arguments.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct EvalArgs {
    /// The profile (task, rate, agent).
    #[arg(long, value_name = "PATH")]
    pub profile: PathBuf,
    /// The policy's model file (default: the profile's); several, comma
    /// separated, are several agents (each trained from its own seeds):
    /// every assisted cell runs once per agent and the tables give their
    /// mean and spread.
    #[arg(
        long = "model",
        alias = "models",
        value_name = "PATH,..",
        value_delimiter = ','
    )]
    pub models: Vec<PathBuf>,
    /// The surrogate operators, one row of cells each: skilled, unskilled,
    /// a persona (ada .. eli) or held-out, noisy[-RATE], laggy[-RATE].
    #[arg(long, value_name = "NAME,..", value_delimiter = ',', default_value = "skilled", value_parser = OperatorSpec::parse)]
    pub operators: Vec<OperatorSpec>,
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
        models,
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
    let profile = Profile::load(&path)?;
    // The models of the command line, else the profile's.
    let files: Vec<PathBuf> = if models.is_empty() {
        profile.agent.model.iter().cloned().collect()
    } else {
        models
    };
    let mut policies = Vec::with_capacity(files.len());
    for m in &files {
        if !m.is_file() {
            bail!("model file {} does not exist", m.display());
        }
        let mut p = profile.clone();
        p.agent.model = Some(m.clone());
        policies.push((teleop_profile::stages::policy(&p)?, m.clone()));
    }
    let spec = EvalSpec {
        profile,
        policy: None,
        operators,
        gammas,
        autonomous,
        episodes,
        seed,
        allow_unrecorded_seeds,
    };
    for (p, m) in &policies {
        let held_out = held_out::check(p, m, seed, episodes, allow_unrecorded_seeds)?;
        if let Some(w) = held_out.warning() {
            eprintln!("teleop eval: warning: {w}");
        }
    }
    let alone = spec.operators.len() * spec.gammas.iter().filter(|g| **g == 0.0).count();
    let per_agent = spec.operators.len() * spec.gammas.iter().filter(|g| **g > 0.0).count()
        + usize::from(spec.autonomous);
    let cells = alone + per_agent * policies.len().max(1);
    eprintln!(
        "teleop eval: {} at {} Hz, {cells} cells x {episodes} episodes, run seed {seed} ({} seeds){}",
        spec.profile.task,
        spec.profile.clock.rate_hz,
        spec.seed_set(),
        match policies.as_slice() {
            [] => String::new(),
            [(p, m)] => format!(", {} {}", p.kind(), m.display()),
            many => format!(", {} agents ({})", many.len(), many[0].0.kind()),
        }
    );
    let start = Instant::now();
    let progress = std::cell::RefCell::new(teleop_progress::Progress::new(
        "evaluating",
        cells as u64 * episodes,
        "episodes",
    ));
    let results = agents::run(
        &spec,
        &policies,
        |cell, cells, _| {
            progress
                .borrow_mut()
                .advance(1, format!("cell {}/{cells}", cell + 1))
        },
        |c| {
            progress.borrow().say(&format!(
                "  {} {} {} gamma {:.2}: {}/{} succeeded ({:.1} s)",
                c.mode,
                c.policy_label(),
                c.operator,
                c.gamma,
                c.successes,
                c.episodes,
                c.wall_s
            ))
        },
    );
    progress.into_inner().finish();
    let results = results?;
    print!("{}", to_markdown(&results));
    if policies.len() > 1 {
        print!("\n{}", agents::to_markdown(&agents::spread(&results)));
    }
    if let Some(dir) = out {
        let files = write_results(&dir, &spec, &files, &results)?;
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
