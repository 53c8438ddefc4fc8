//! The `teleop` command line (clap): the front door, one subcommand per
//! job; the per-stage binaries are what `teleop run` starts.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;
use clap::{Parser, Subcommand};
use shared_types::{DriverKind, RunAction};
use teleop_launcher::Overrides;
use teleop_launcher::args::parse_gamma;

/// `teleop`: shared-control teleoperation with a diffusion assistive agent.
#[derive(Debug, Parser)]
#[command(
    name = "teleop",
    version,
    propagate_version = true,
    about = "Shared-control teleoperation: start the process group, steer it while it runs, evaluate, learn, run the paper's experiments."
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: LaunchArgs,
}

fn parse_driver(text: &str) -> Result<DriverKind, String> {
    match text {
        "sim" => Ok(DriverKind::Sim),
        "hardware" => Ok(DriverKind::Hardware),
        other => Err(format!("unknown driver {other:?} (sim, hardware)")),
    }
}

fn parse_action(text: &str) -> Result<RunAction, String> {
    [
        RunAction::Pause,
        RunAction::Resume,
        RunAction::ResetEpisode,
        RunAction::SkipEpisode,
    ]
    .into_iter()
    .find(|a| a.name() == text)
    .ok_or_else(|| format!("unknown action {text:?} (pause, resume, reset, skip)"))
}

fn parse_duration(text: &str) -> Result<f64, String> {
    let s: f64 = text
        .parse()
        .map_err(|_| format!("{text:?} is not a number of seconds"))?;
    if s.is_finite() && s >= 0.0 {
        Ok(s)
    } else {
        Err("must be a non-negative number of seconds".to_owned())
    }
}

/// A `teleop` subcommand.
#[derive(Debug, Clone, PartialEq, Subcommand)]
pub enum LaunchArgs {
    /// Start the process group from a profile and supervise it (restarts,
    /// driver swaps) until the run ends; prints the summary.
    Run {
        /// The profile (TOML; deploy/profiles/ has one per job).
        #[arg(long, value_name = "PATH")]
        profile: PathBuf,
        /// Overrides of the profile's fields.
        #[command(flatten)]
        overrides: Overrides,
        /// The run's iceoryx2 prefix (default: unique per run).
        #[arg(long, value_name = "NAME")]
        prefix: Option<String>,
        /// No live status line, only the final summary.
        #[arg(long)]
        quiet: bool,
        /// Stop after this long of ticking (0: no limit).
        #[arg(long = "duration-s", value_name = "SECONDS", value_parser = parse_duration)]
        duration_s: Option<f64>,
    },
    /// Validate a profile and print it resolved.
    Check {
        /// The profile.
        #[arg(long, value_name = "PATH")]
        profile: PathBuf,
    },
    /// Change gamma of a running group.
    SetGamma {
        /// The run's iceoryx2 prefix (printed by teleop run).
        #[arg(long, value_name = "NAME")]
        prefix: String,
        /// The new control ratio, in [0, 1].
        #[arg(value_parser = parse_gamma)]
        gamma: f32,
    },
    /// Replace the running group's driver (sim or hardware) while the rest
    /// keeps running.
    SwapDriver {
        /// The run's iceoryx2 prefix.
        #[arg(long, value_name = "NAME")]
        prefix: String,
        /// The driver to run from now on: sim or hardware.
        #[arg(value_parser = parse_driver)]
        driver: DriverKind,
    },
    /// Pause or resume the running group's clock, or end its episode and
    /// start it again (reset) or the next one (skip).
    Control {
        /// The run's iceoryx2 prefix.
        #[arg(long, value_name = "NAME")]
        prefix: String,
        /// pause, resume, reset or skip.
        #[arg(value_parser = parse_action)]
        action: RunAction,
    },
    /// Make a two-host link's certificates into a new directory: the link's
    /// own authority (`ca.pem`) and a certificate and key per host
    /// (`main.pem`/`main.key`, `remote.pem`/`remote.key`); copy `ca.pem` and
    /// the remote pair to the other host and set `link.certificates`.
    LinkCerts {
        /// The directory to write (files in it are never overwritten).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// The main host's address (or name) on the link, as in
        /// `link.endpoint`: the other host checks it when it connects.
        /// Repeatable.
        #[arg(long = "main-address", value_name = "ADDRESS", required = true)]
        main_address: Vec<String>,
    },
    /// Evaluate a policy or shared-control mode in process: success,
    /// effort and alignment per cell.
    Eval(teleop_experiment::eval_cli::EvalArgs),
    /// Measure offline, from held-out episodes, how close the assist keeps
    /// the operator's actions and how far it moves corrupted ones back.
    Fidelity(teleop_experiment::fidelity_cli::FidelityArgs),
    /// Run the joint-learning rounds of rising gamma (resumable).
    Learn(teleop_research::learn::LearnArgs),
    /// Run the paper's Tables I-III and Figs. 1 and 4 into a report
    /// (resumable).
    Report(teleop_research::report::ReportArgs),
    /// Train the diffusion agent (or a BC baseline) on a recorded dataset.
    Train(teleop_train::cli::TrainArgs),
    /// Run a profile's episodes in one process (no iceoryx2) and print them.
    Experiment(teleop_experiment::experiment_cli::ExperimentArgs),
    /// Run a benchmark: the whole pipeline's latency, or one IPC hop
    /// (`teleop bench pipeline --help` is the benchmark's own help).
    #[command(disable_help_flag = true, disable_version_flag = true)]
    Bench {
        /// Which: pipeline (teleop-bench-pipeline) or ipc
        /// (teleop-bench-ipc).
        #[arg(value_enum)]
        which: BenchKind,
        /// Its own options (see `teleop bench pipeline --help`).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Export recorded episodes as a LeRobot v3.0 dataset, or import one
    /// (teleop-dataset; `teleop dataset --help` is its own help).
    #[command(disable_help_flag = true, disable_version_flag = true)]
    Dataset {
        /// export or import, and their options.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

/// A benchmark binary `teleop bench` runs (built beside `teleop` by
/// `cargo build --release --bins`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchKind {
    /// The process group through the launcher: tick-to-command percentiles,
    /// misses, every hop.
    Pipeline,
    /// One iceoryx2 hop between two processes.
    Ipc,
}

impl BenchKind {
    /// Its binary.
    pub fn binary(self) -> &'static str {
        match self {
            BenchKind::Pipeline => "teleop-bench-pipeline",
            BenchKind::Ipc => "teleop-bench-ipc",
        }
    }
}

impl LaunchArgs {
    /// Parses the arguments after the program name (for tests and tools;
    /// `teleop` itself uses [`Cli::parse`], which prints help and exits).
    #[cfg(test)]
    pub fn parse(args: impl IntoIterator<Item = String>) -> Result<Self> {
        let cli = Cli::try_parse_from(std::iter::once("teleop".to_owned()).chain(args))?;
        Ok(cli.command)
    }

    /// The duration limit of `teleop run` (None: none).
    pub fn duration_limit(duration_s: Option<f64>) -> Option<Duration> {
        duration_s.filter(|s| *s > 0.0).map(Duration::from_secs_f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_profile::{ClockModeSetting, Profile};

    fn parse(s: &str) -> Result<LaunchArgs> {
        LaunchArgs::parse(s.split_whitespace().map(String::from))
    }

    #[test]
    fn run_with_overrides() {
        let a =
            parse("run --profile p.toml --episodes 3 --operator unskilled --mode lockstep --quiet")
                .expect("ok");
        let LaunchArgs::Run {
            profile,
            overrides,
            quiet,
            ..
        } = a
        else {
            panic!("not run")
        };
        assert_eq!(profile, PathBuf::from("p.toml"));
        assert_eq!(overrides.episodes, Some(3));
        assert_eq!(
            overrides.operator,
            Some(teleop_profile::OperatorSkill::Unskilled.into())
        );
        assert!(quiet);
        let mut p = Profile::default();
        overrides.apply(&mut p).expect("valid");
        assert_eq!((p.episodes, p.clock.mode), (3, ClockModeSetting::Lockstep));
    }

    #[test]
    fn set_gamma_takes_a_prefix_and_a_ratio() {
        let a = parse("set-gamma --prefix tlp1_ 0.5").expect("ok");
        assert_eq!(
            a,
            LaunchArgs::SetGamma {
                prefix: "tlp1_".into(),
                gamma: 0.5
            }
        );
        for bad in [
            "set-gamma 0.5",
            "set-gamma --prefix p",
            "set-gamma --prefix p 1.5",
            "set-gamma --prefix p x",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn control_takes_a_prefix_and_an_action() {
        assert_eq!(
            parse("control --prefix p reset").expect("ok"),
            LaunchArgs::Control {
                prefix: "p".into(),
                action: shared_types::RunAction::ResetEpisode
            }
        );
        for bad in [
            "control --prefix p",
            "control pause",
            "control --prefix p stop",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn agent_options_and_no_agent() {
        let LaunchArgs::Run { overrides, .. } =
            parse("run --profile p --gamma 0.25 --model m.safetensors --bootstrap-episodes 7")
                .expect("ok")
        else {
            panic!("not run")
        };
        let mut p = Profile::default();
        overrides.apply(&mut p).expect("valid");
        assert_eq!(p.agent.gamma, 0.25);
        assert_eq!(p.agent.bootstrap_episodes, 7);
        assert_eq!(p.agent.model, Some(PathBuf::from("m.safetensors")));
        let LaunchArgs::Run { overrides, .. } =
            parse("run --profile p --model m.safetensors --no-agent").expect("ok")
        else {
            panic!("not run")
        };
        overrides.apply(&mut p).expect("valid");
        assert_eq!((p.agent.model, p.agent.bootstrap_episodes), (None, 0));
        let LaunchArgs::Run { overrides, .. } = parse("run --profile p --gamma 2").expect("ok")
        else {
            panic!("not run")
        };
        let e = overrides.apply(&mut Profile::default()).expect_err("range");
        assert!(format!("{e:#}").contains("agent.gamma"), "{e:#}");
    }

    #[test]
    fn swap_driver_takes_a_prefix_and_a_driver_kind() {
        assert_eq!(
            parse("swap-driver --prefix tlp1_ hardware").expect("ok"),
            LaunchArgs::SwapDriver {
                prefix: "tlp1_".into(),
                driver: DriverKind::Hardware
            }
        );
        for bad in [
            "swap-driver sim",
            "swap-driver --prefix p",
            "swap-driver --prefix p mars",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn bad_arguments_are_named() {
        for (line, needle) in [
            ("run", "--profile"),
            ("fly --profile p", "unrecognized subcommand"),
            ("run --profile p --episodes x", "--episodes"),
            ("run --profile p --operator expert", "expert"),
            ("run --profile p --bogus", "--bogus"),
        ] {
            let e = parse(line).expect_err(line);
            assert!(format!("{e:#}").contains(needle), "{line}: {e:#}");
        }
        let mut p = Profile::default();
        let e = Overrides {
            rate_hz: Some(5000.0),
            ..Overrides::default()
        }
        .apply(&mut p)
        .expect_err("range");
        assert!(format!("{e:#}").contains("clock.rate-hz"), "{e:#}");
    }
}
