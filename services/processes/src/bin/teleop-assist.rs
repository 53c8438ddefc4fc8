//! The assist process (diffusion shared-control agent).

use anyhow::Context;
use teleop_processes::runner::{self, RunnerOptions};
use teleop_profile::{ServiceArgs, stages};

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::Assist)?;
    // Load before the promotion: reading the model is no real-time work.
    let mut stage = stages::assist(&args.profile)?;
    args.promote();
    runner::run(&ctx, &mut stage, RunnerOptions::default()).context("assist failed")
}
