//! The hardware driver process: a robot controller over UDP (`[hardware]`).

use anyhow::Context;
use teleop_processes::runner::RunnerOptions;
use teleop_profile::{ServiceArgs, stages};

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::DriverHw)?;
    args.promote();
    let p = &args.profile;
    let robot = stages::udp_robot(p).context("binding the hardware driver's socket")?;
    // The robot outlives the driver: a replacement attaches to the episode
    // in progress, which the log names (and counts the periods of).
    let episode_log = args
        .run_dir
        .as_ref()
        .map(|d| d.join(teleop_driver::replay_log::HARDWARE_FILE_NAME));
    let mut stage = stages::driver(p, robot, &args.resume).send_scene();
    stage.take_over(episode_log.as_deref(), &args.resume);
    teleop_processes::runner::run(&ctx, &mut stage, RunnerOptions::default())
        .context("driver failed")
}
