//! The hardware driver process: a robot controller over UDP (`[hardware]`).

use anyhow::Context;
use teleop_hardware::UdpRobot;
use teleop_runtime::ServiceArgs;

fn main() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::DriverHw)?;
    teleop_runtime::realtime::promote_and_log(&args.profile, args.process.name());
    let p = &args.profile;
    let robot = UdpRobot::from_profile(p).context("binding the hardware driver's socket")?;
    teleop_driver::run(p, &ctx, robot, &args.resume).context("driver failed")
}
