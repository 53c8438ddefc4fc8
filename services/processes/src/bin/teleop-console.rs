//! The console process: the scene and the group's figures in a browser,
//! and the person's controls.

use anyhow::Context;
use teleop_profile::ServiceArgs;

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    // Outside the loop: never promoted to real-time scheduling.
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::Console)?;
    teleop_processes::loops::console::run(&ctx, &args.profile.console, args.run_dir.as_deref())
        .context("console failed")
}
