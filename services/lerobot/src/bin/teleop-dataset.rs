//! `teleop-dataset` (`teleop dataset`): exports our episodes as a LeRobot
//! v3.0 dataset, or imports one into episode files. Its own binary: the
//! parquet and arrow crates it links stay out of the stage binaries.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use shared_types::TaskId;
use teleop_lerobot::{ExportOptions, ImportOptions};

/// Export recorded episodes to another dataset format, or import one.
#[derive(Debug, Parser)]
#[command(name = "teleop-dataset", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// A dataset format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    /// LeRobot dataset v3.0 (parquet; what lerobot's LeRobotDataset loads).
    Lerobot,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Write the episodes of a dataset directory as a dataset of FORMAT at OUT.
    Export {
        /// The format to write.
        #[arg(long, value_enum, default_value_t = Format::Lerobot)]
        format: Format,
        /// Our dataset directory (one episode file each).
        #[arg(long, value_name = "DIR")]
        dataset: PathBuf,
        /// Only the episodes that succeeded.
        #[arg(long)]
        successful_only: bool,
        /// Replace an earlier export at OUT.
        #[arg(long)]
        overwrite: bool,
        /// The directory to write.
        #[arg(value_name = "OUT")]
        out: PathBuf,
    },
    /// Read a dataset of FORMAT at IN into episode files in a dataset directory.
    Import {
        /// The format to read.
        #[arg(long, value_enum, default_value_t = Format::Lerobot)]
        format: Format,
        /// Our dataset directory to write the episodes into.
        #[arg(long, value_name = "DIR")]
        dataset: PathBuf,
        /// The task, for a dataset that does not name one of ours.
        #[arg(long, value_name = "NAME", value_parser = TaskId::parse)]
        task: Option<TaskId>,
        /// The dataset to read.
        #[arg(value_name = "IN")]
        input: PathBuf,
    },
}

fn main() -> ExitCode {
    teleop_stage_kit::cli::exit_code(run(Cli::parse().command))
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Export {
            format: Format::Lerobot,
            dataset,
            successful_only,
            overwrite,
            out,
        } => {
            let options = ExportOptions {
                successful_only,
                overwrite,
            };
            let total = teleop_dataset::Dataset::open(&dataset)
                .map(|d| d.len() as u64)
                .unwrap_or(0);
            let mut bar = teleop_progress::Progress::new("exporting", total, "episodes");
            let summary = teleop_lerobot::export(&dataset, &out, &options, &mut |done, _| {
                bar.advance(done as u64 - bar.done(), "");
            })
            .with_context(|| format!("exporting {} to LeRobot", dataset.display()))?;
            bar.finish();
            eprintln!(
                "{}: LeRobot v3.0 dataset of {} episodes, {} frames at {} fps ({}; {} left out, {} data file{})",
                summary.out.display(),
                summary.episodes,
                summary.frames,
                summary.fps,
                summary.task,
                summary.skipped,
                summary.data_files,
                if summary.data_files == 1 { "" } else { "s" }
            );
            Ok(())
        }
        Command::Import {
            format: Format::Lerobot,
            dataset,
            task,
            input,
        } => {
            let summary = teleop_lerobot::import(&input, &dataset, &ImportOptions { task })
                .with_context(|| format!("importing {}", input.display()))?;
            eprintln!(
                "{}: {} episodes, {} frames of {} written",
                dataset.display(),
                summary.files.len(),
                summary.frames,
                summary.task
            );
            if !summary.filled.is_empty() {
                eprintln!(
                    "the dataset has no {}: filled with defaults (see teleop-lerobot's import docs)",
                    summary.filled.join(", ")
                );
            }
            Ok(())
        }
    }
}
