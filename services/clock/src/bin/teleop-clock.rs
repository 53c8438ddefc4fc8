//! The clock process.

use anyhow::Context;
use teleop_runtime::ServiceArgs;

fn main() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::Clock)?;
    teleop_runtime::realtime::promote_and_log(&args.profile, args.process.name());
    teleop_clock::run(&args.profile, &ctx, &args.resume).context("clock failed")
}
