//! Runs a profile's episodes in one process and prints the outcomes:
//! `teleop experiment` as a binary of its own.

use clap::Parser;
use teleop_experiment::experiment_cli::ExperimentArgs;

/// Run a profile's episodes in one process (no iceoryx2) and print them.
#[derive(Parser)]
#[command(name = "teleop-experiment", version)]
struct Cli {
    #[command(flatten)]
    args: ExperimentArgs,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    teleop_runtime::cli::exit_code(teleop_experiment::experiment_cli::main(cli.args))
}
