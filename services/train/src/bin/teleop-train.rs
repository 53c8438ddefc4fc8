//! Trains the diffusion agent (or a BC baseline) on a recorded dataset and
//! writes a model file: `teleop train` as a binary of its own.

use clap::Parser;
use teleop_train::cli::TrainArgs;

/// Train a policy on a recorded dataset and write its model file.
#[derive(Parser)]
#[command(name = "teleop-train", version)]
struct Cli {
    #[command(flatten)]
    args: TrainArgs,
}

fn main() -> std::process::ExitCode {
    // SAFETY: the first statement of main; no other thread exists yet.
    unsafe { teleop_train::process::one_matmul_thread_by_default() };
    let cli = Cli::parse();
    teleop_stage_kit::cli::exit_code(teleop_train::cli::main(cli.args))
}
