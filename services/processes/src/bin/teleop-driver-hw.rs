//! The hardware driver process: a robot controller over UDP (`[hardware]`).

use anyhow::Context;
use teleop_profile::{ServiceArgs, stages};

fn main() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::DriverHw)?;
    args.promote();
    let p = &args.profile;
    let robot = stages::udp_robot(p).context("binding the hardware driver's socket")?;
    teleop_driver::run(p.seed, p.episodes, &ctx, robot, &args.resume, None).context("driver failed")
}
