//! The operator process (surrogate human).

use anyhow::Context;
use teleop_runtime::ServiceArgs;

fn main() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::Operator)?;
    teleop_runtime::realtime::promote_and_log(&args.profile, args.process.name());
    teleop_operator::run(&args.profile, &ctx).context("operator failed")
}
