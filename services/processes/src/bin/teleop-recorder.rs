//! The recorder process.

use anyhow::Context;
use teleop_profile::ServiceArgs;

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::Recorder)?;
    let p = &args.profile;
    let template = p.episode_meta(p.clock.mode_name(), teleop_recorder::run_id_from_env());
    let persona_of = p.persona_of()?;
    teleop_processes::loops::recorder::run(&ctx, p.task, &p.recorder.dataset, template, persona_of)
        .context("recorder failed")
}
