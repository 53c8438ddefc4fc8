//! The assist process (diffusion shared-control agent).

use anyhow::Context;
use teleop_runtime::ServiceArgs;

fn main() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::Assist)?;
    // Load before the promotion: reading the model is no real-time work.
    let stage = teleop_assist::load_stage(&args.profile)?;
    teleop_runtime::realtime::promote_and_log(&args.profile, args.process.name());
    teleop_assist::serve(&ctx, stage).context("assist failed")
}
