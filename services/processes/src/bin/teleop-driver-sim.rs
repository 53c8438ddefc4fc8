//! The simulated driver process: the rapier3d scene of the profile's task.

use anyhow::Context;
use teleop_processes::runner::RunnerOptions;
use teleop_profile::{ServiceArgs, stages};

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::DriverSim)?;
    args.promote();
    let p = &args.profile;
    let robot = stages::sim_robot(p).context("building the simulation")?;
    // The simulation replays bit for bit: a replacement goes on with the
    // episode in progress.
    let replay_log = args
        .run_dir
        .as_ref()
        .map(|d| d.join(teleop_driver::replay_log::FILE_NAME));
    let mut stage = stages::driver(p, robot, &args.resume).send_scene();
    stage.take_over(replay_log.as_deref(), &args.resume);
    teleop_processes::runner::run(&ctx, &mut stage, RunnerOptions::default())
        .context("driver failed")
}
