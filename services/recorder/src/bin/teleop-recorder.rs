//! The recorder process.

use anyhow::Context;
use teleop_runtime::ServiceArgs;

fn main() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::Recorder)?;
    teleop_recorder::run(&args.profile, &ctx).context("recorder failed")
}
