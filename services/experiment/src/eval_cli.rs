//! `teleop eval`: the command line of the evaluation harness ([`crate::eval`]).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use teleop_profile::{OperatorSkill, Profile};

use crate::eval::{DEFAULT_EVAL_SEED, EvalSpec, run, to_markdown, write_results};

/// The usage line.
pub const USAGE: &str = "usage: teleop eval --profile PATH [--model PATH] [--operators skilled,unskilled] [--gammas 0,0.25,0.5,0.75] [--autonomous] [--episodes N (40)] [--seed N] [--out DIR]";

/// Parses `args` (after `eval`), runs the grid with progress on stderr,
/// prints the markdown table and writes the files into `--out`.
pub fn main(args: impl IntoIterator<Item = String>) -> Result<()> {
    let mut args = args.into_iter();
    let mut profile_path = None;
    let mut model: Option<PathBuf> = None;
    let mut operators = vec![OperatorSkill::Skilled];
    let mut gammas = vec![0.0];
    let mut autonomous = false;
    let mut episodes = 40;
    let mut seed = DEFAULT_EVAL_SEED;
    let mut out: Option<PathBuf> = None;
    while let Some(arg) = args.next() {
        let mut value = || {
            args.next()
                .with_context(|| format!("{arg} needs a value\n{USAGE}"))
        };
        match arg.as_str() {
            "--profile" => profile_path = Some(PathBuf::from(value()?)),
            "--model" => model = Some(PathBuf::from(value()?)),
            "--operators" => {
                operators = value()?
                    .split(',')
                    .map(|o| match o {
                        "skilled" => Ok(OperatorSkill::Skilled),
                        "unskilled" => Ok(OperatorSkill::Unskilled),
                        other => {
                            bail!("--operators: unknown profile {other:?} (skilled, unskilled)")
                        }
                    })
                    .collect::<Result<_>>()?
            }
            "--gammas" => {
                gammas = value()?
                    .split(',')
                    .map(|g| {
                        g.parse::<f32>()
                            .with_context(|| format!("--gammas: {g:?} is not a number"))
                    })
                    .collect::<Result<_>>()?
            }
            "--autonomous" => autonomous = true,
            "--episodes" => episodes = value()?.parse().context("--episodes takes a count")?,
            "--seed" => seed = value()?.parse().context("--seed takes an integer")?,
            "--out" => out = Some(PathBuf::from(value()?)),
            "--help" | "-h" => {
                println!("{USAGE}");
                return Ok(());
            }
            other => bail!("unknown argument {other:?}\n{USAGE}"),
        }
    }
    let path = profile_path.with_context(|| format!("missing --profile\n{USAGE}"))?;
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
    };
    let cells = spec.operators.len() * spec.gammas.len() + usize::from(spec.autonomous);
    eprintln!(
        "teleop eval: {} at {} Hz, {cells} cells x {episodes} episodes, run seed {seed}{}",
        spec.profile.task,
        spec.profile.clock.rate_hz,
        spec.policy
            .as_ref()
            .map(|(p, m)| format!(", {} {}", p.kind(), m.display()))
            .unwrap_or_default()
    );
    let start = Instant::now();
    let every = (episodes / 4).max(1);
    let results = run(
        &spec,
        |cell, cells, done| {
            if done % every == 0 && done < episodes {
                eprintln!("  cell {}/{cells}: {done}/{episodes} episodes", cell + 1);
            }
        },
        |c| {
            eprintln!(
                "  {} {} {} gamma {:.2}: {}/{} succeeded ({:.1} s)",
                c.mode, c.policy, c.operator, c.gamma, c.successes, c.episodes, c.wall_s
            )
        },
    )?;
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
