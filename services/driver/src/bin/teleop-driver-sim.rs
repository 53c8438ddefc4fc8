//! The simulated driver process: the rapier3d pick-and-place scene.

use anyhow::Context;
use teleop_driver::SimRobot;
use teleop_runtime::ServiceArgs;

fn main() -> anyhow::Result<()> {
    let (args, ctx) = ServiceArgs::start("driver-sim")?;
    let p = &args.profile;
    let robot = SimRobot::new(p.tick_period_s(), p.driver.episode_timeout_s)
        .context("building the simulation")?;
    teleop_driver::run(p, &ctx, robot).context("driver failed")
}
