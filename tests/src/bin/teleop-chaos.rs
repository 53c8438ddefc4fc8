//! The chaos soak: the deploy script's group under the 100 Hz profile and
//! the 20 Hz profile with the assist (the default profile, episodes of 8 s),
//! each service SIGKILLed 20 times and stalled 5 times for 0.5-2 s at
//! seeded moments, then every check of `teleop_integration_tests::chaos`.
//! Exits 1 when a check fails.
//!
//! `cargo run --release -p teleop-integration-tests --bin teleop-chaos -- [--case 100hz|20hz-assist|all] [--seed N] [--kills N] [--stalls N] [--quick] [--model PATH] [--out DIR]`
//!
//! `--quick` is CI's plan (one kill and one stall per service). The assist
//! case uses `--model` (default `models/default.safetensors`), else trains
//! a small one first (the faults do not depend on how well it learned).
//! Each case's runs directory (logs, `summary.json`) and dataset stay in
//! `--out` (default: `chaos-<pid>` in the temporary directory).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use teleop_integration_tests::chaos::{self, CASES, Case, Fault, Order, Plan, Soak};
use teleop_integration_tests::{build_binaries, trained_model, workspace_root};

/// The chaos soak: kills and stalls the group's services at seeded times
/// and checks the loop recovers.
#[derive(Debug, clap::Parser)]
#[command(name = "teleop-chaos", version)]
struct Cli {
    /// 100hz, 20hz-assist, 20hz or all.
    #[arg(long, default_value = "all")]
    case: String,
    /// The seed of the fault times and targets.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Kills per case (default: the plan's).
    #[arg(long, value_name = "N")]
    kills: Option<usize>,
    /// Stalls per case (default: the plan's).
    #[arg(long, value_name = "N")]
    stalls: Option<usize>,
    /// The short plan (as CI runs it) instead of the soak.
    #[arg(long)]
    quick: bool,
    /// Kills only, in a rotation with the recorder every other one, 2.5 s
    /// apart (20 kills by default), instead of the shuffled plan.
    #[arg(long, conflicts_with = "quick")]
    rotation: bool,
    /// The assist case's model (default: models/default.safetensors, or a
    /// small one trained first).
    #[arg(long, value_name = "PATH")]
    model: Option<PathBuf>,
    /// Where the runs go (default: a directory under the system's temp).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

struct Args {
    cases: Vec<Case>,
    plan: Plan,
    model: Option<PathBuf>,
    out: PathBuf,
}

fn parse() -> Result<Args> {
    use clap::Parser as _;
    let Cli {
        case,
        seed,
        kills,
        stalls,
        quick,
        rotation,
        model,
        out,
    } = Cli::parse();
    let out =
        out.unwrap_or_else(|| std::env::temp_dir().join(format!("chaos-{}", std::process::id())));
    let cases: Vec<Case> = CASES
        .into_iter()
        .filter(|c| case == "all" || c.name == case)
        .collect();
    if cases.is_empty() {
        bail!("--case: unknown case {case:?} (100hz, 20hz-assist, 20hz, all)");
    }
    let mut plan = if rotation {
        Plan::rotation()
    } else if quick {
        Plan::short(seed)
    } else {
        Plan::soak(seed)
    };
    plan.kills = kills.unwrap_or(plan.kills);
    plan.stalls = stalls.unwrap_or(plan.stalls);
    Ok(Args {
        cases,
        plan,
        model,
        out,
    })
}

/// The agent for the assist case.
fn model_for(case: &Case, given: Option<&Path>, out: &Path) -> Result<PathBuf> {
    if let Some(m) = given {
        if !m.exists() {
            bail!("--model {} does not exist", m.display());
        }
        return Ok(m.to_owned());
    }
    let default = workspace_root().join("models/default.safetensors");
    if default.exists() {
        return Ok(default);
    }
    eprintln!(
        "{} is missing: training a small agent first",
        default.display()
    );
    Ok(trained_model(out, case.rate_hz))
}

fn run_case(case: &Case, args: &Args, n: usize) -> Result<bool> {
    let dir = args.out.join(case.name);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let model = match case.assist {
        true => Some(model_for(case, args.model.as_deref(), &dir)?),
        false => None,
    };
    let prefix = format!("tlpch{}_{n}_", std::process::id());
    let runs_dir = dir.join("runs");
    let dataset = dir.join("dataset");
    let log = std::fs::File::create(dir.join("deploy.log")).context("deploy.log")?;
    let profile = case.write_profile(&dir)?;
    let mut group = Command::new(workspace_root().join("deploy/run.sh"));
    group
        .arg(&profile)
        .args(case.args(model.as_deref()))
        .arg("--runs-dir")
        .arg(&runs_dir)
        .arg("--dataset")
        .arg(&dataset)
        .args(["--prefix", &prefix, "--quiet"])
        .env("TELEOP_SKIP_BUILD", "1")
        .current_dir(workspace_root())
        .stdout(Stdio::from(log.try_clone().context("deploy.log")?))
        .stderr(Stdio::from(log));
    let soak = Soak {
        prefix: &prefix,
        runs_dir: &runs_dir,
        dataset: &dataset,
        plan: &args.plan,
        episode_within: Duration::from_secs(120),
    };
    println!(
        "{}: {} kills and {} stalls {}, seed {}",
        case.name,
        args.plan.kills,
        args.plan.stalls,
        match args.plan.order {
            Order::Shuffled => "per service",
            Order::Rotation(_) => "in all, in a rotation",
        },
        args.plan.seed
    );
    let outcome = chaos::run(group, &soak, |i, e| {
        let what = match e.fault {
            Fault::Kill => "kill".to_owned(),
            Fault::Stall(d) => format!("stall {} ms", d.as_millis()),
        };
        eprintln!("  [{:>3}] {what} {}", i + 1, e.process.name());
    });
    let _ = teleop_runtime::ipc::remove_run_resources(&prefix);
    let outcome = outcome.with_context(|| format!("{}: see {}", case.name, dir.display()))?;
    let i = &outcome.injected;
    println!(
        "{}: {} kills, {} stalls ({:.1} s stopped), slowest restart {} ms",
        case.name,
        i.kills.values().sum::<u64>(),
        i.stalls.values().sum::<u64>(),
        i.stalled.as_secs_f64(),
        i.slowest_restart.as_millis()
    );
    println!("{}: {}", case.name, outcome.report);
    let violations = outcome.report.violations();
    for v in &violations {
        println!("  FAIL {v}");
    }
    println!("{}: run directory {}", case.name, outcome.run_dir.display());
    Ok(violations.is_empty())
}

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run())
}

fn run() -> Result<()> {
    let args = parse()?;
    build_binaries();
    let mut passed = true;
    for (n, case) in args.cases.iter().enumerate() {
        passed &= run_case(case, &args, n)?;
    }
    if !passed {
        bail!("chaos checks failed");
    }
    println!("every check passed");
    Ok(())
}
