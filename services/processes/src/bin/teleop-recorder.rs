//! The recorder process.

use anyhow::Context;
use teleop_profile::{ServiceArgs, stages};

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::Recorder)?;
    let p = &args.profile;
    let assembler = stages::assembler(p, p.clock.mode_name(), teleop_recorder::run_id_from_env())?;
    teleop_processes::loops::recorder::run(&ctx, assembler, &p.recorder.dataset)
        .context("recorder failed")
}
