//! The operator process: the surrogate operator of the profile, or, with
//! `operator.source = "device"`, the device bridge of a person's input.

use anyhow::Context;
use teleop_operator::OperatorInputSource;
use teleop_operator::device::DeviceBridge;
use teleop_processes::loops::device_bridge::run_device;
use teleop_processes::runner::{self, RunnerOptions};
use teleop_profile::{ServiceArgs, stages};

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run())
}

fn run() -> anyhow::Result<()> {
    let (args, ctx, _log) = ServiceArgs::start(shared_types::graph::Process::Operator)?;
    args.promote();
    let p = &args.profile;
    match p.operator.source {
        OperatorInputSource::Surrogate => {
            let mut stage = stages::operator(p)?;
            runner::run(&ctx, &mut stage, RunnerOptions::default()).context("operator failed")
        }
        OperatorInputSource::Device => {
            let bridge = DeviceBridge::new(p.task, p.tick_period_s());
            let udp = p.operator.device_udp_address()?;
            run_device(&ctx, bridge, udp).context("operator (device bridge) failed")
        }
        OperatorInputSource::External => anyhow::bail!(
            "the profile's operator is external (another program publishes OperatorInput): \
             the group runs no teleop-operator"
        ),
    }
}
