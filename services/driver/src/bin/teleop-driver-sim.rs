//! The simulated driver process: the rapier3d scene of the profile's task.

use anyhow::Context;
use teleop_driver::SimRobot;
use teleop_runtime::ServiceArgs;

fn main() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::DriverSim)?;
    teleop_runtime::realtime::promote_and_log(&args.profile, args.process.name());
    let p = &args.profile;
    let robot = SimRobot::for_profile(p).context("building the simulation")?;
    teleop_driver::run(p, &ctx, robot, &args.resume).context("driver failed")
}
