//! The ik-blend process.

use anyhow::Context;
use teleop_runtime::ServiceArgs;

fn main() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::IkBlend)?;
    teleop_runtime::realtime::promote_and_log(&args.profile, args.process.name());
    teleop_ik_blend::run(&args.profile, &ctx).context("ik-blend failed")
}
