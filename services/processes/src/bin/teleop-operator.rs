//! The operator process: the surrogate operator of the profile.

use anyhow::Context;
use teleop_profile::{ServiceArgs, stages};

fn main() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::Operator)?;
    args.promote();
    let stage = stages::operator(&args.profile)?;
    teleop_operator::run(&ctx, stage).context("operator failed")
}
