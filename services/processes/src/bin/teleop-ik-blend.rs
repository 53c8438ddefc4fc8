//! The ik-blend process: retargeting, the IK, the blend with the agent and
//! the safety stage.

use anyhow::Context;
use teleop_processes::runner::{self, RunnerOptions};
use teleop_profile::{ServiceArgs, stages};

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::IkBlend)?;
    args.promote();
    let mut stage = stages::ik_blend(&args.profile)?;
    let options = RunnerOptions {
        reply_deadline: stages::assist_wait(&args.profile),
    };
    runner::run(&ctx, &mut stage, options).context("ik-blend failed")
}
