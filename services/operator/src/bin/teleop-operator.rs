//! The operator process (surrogate human).

use anyhow::Context;
use teleop_runtime::ServiceArgs;

fn main() -> anyhow::Result<()> {
    let (args, ctx) = ServiceArgs::start("operator")?;
    teleop_operator::run(&args.profile, &ctx).context("operator failed")
}
