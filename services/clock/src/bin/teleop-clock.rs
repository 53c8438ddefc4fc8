//! The clock process.

use anyhow::Context;
use teleop_runtime::ServiceArgs;

fn main() -> anyhow::Result<()> {
    let (args, ctx) = ServiceArgs::start("clock")?;
    teleop_clock::run(&args.profile, &ctx).context("clock failed")
}
