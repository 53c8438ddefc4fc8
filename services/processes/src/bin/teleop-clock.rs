//! The clock process.

use anyhow::Context;
use teleop_profile::{ServiceArgs, stages};

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::Clock)?;
    args.promote();
    teleop_processes::loops::clock::run(&stages::clock(&args.profile), &ctx, &args.resume)
        .context("clock failed")
}
