//! `teleop`: start the process group from a profile (`teleop run`), check
//! a profile (`teleop check`), or steer a running group (`teleop set-gamma`,
//! `teleop swap-driver`), evaluate a policy in process (`teleop eval`), or
//! run the joint-learning rounds (`teleop learn`), run the paper's
//! experiments into a report (`teleop report`), or export and import
//! datasets (`teleop dataset`, the teleop-dataset binary).

use std::io::Write as _;
use std::process::ExitCode;

use anyhow::Result;
use clap::Parser as _;
use teleop_launcher::launch;

mod args;

use args::{Cli, LaunchArgs};
use teleop_profile::Profile;

fn main() -> ExitCode {
    // Training (the bootstrap, `learn`, `report`) runs candle on one thread
    // per model. SAFETY: the first statement of main; no other thread
    // exists yet.
    unsafe { teleop_train::process::one_matmul_thread_by_default() };
    // Help, the version and usage errors: clap prints and exits.
    let cli = Cli::parse();
    teleop_runtime::cli::exit_code(run(cli.command))
}

fn run(command: LaunchArgs) -> Result<()> {
    match command {
        LaunchArgs::Eval(args) => teleop_experiment::eval_cli::main(args),
        LaunchArgs::Fidelity(args) => teleop_experiment::fidelity_cli::main(args),
        LaunchArgs::Train(args) => teleop_train::cli::main(args),
        LaunchArgs::Experiment(args) => teleop_experiment::experiment_cli::main(args),
        LaunchArgs::Bench { which, args } => beside(which.binary(), &args),
        LaunchArgs::Dataset { args } => beside("teleop-dataset", &args),
        LaunchArgs::Learn(args) => {
            let reports = teleop_research::learn::learn(&args)?;
            print!("{}", teleop_research::learn::to_markdown(&reports));
            Ok(())
        }
        LaunchArgs::Report(args) => {
            let path = teleop_research::report::report(&args)?;
            println!("{}", path.display());
            Ok(())
        }
        LaunchArgs::SetGamma { prefix, gamma } => {
            let tick = teleop_launcher::tools::set_gamma(&prefix, gamma)?;
            eprintln!("gamma {gamma} in force under {prefix} from tick {tick}");
            Ok(())
        }
        LaunchArgs::Control { prefix, action } => {
            use teleop_launcher::tools::ControlSeen;
            match teleop_launcher::tools::run_control(&prefix, action)? {
                ControlSeen::Paused {
                    last_tick: Some(tick),
                } => eprintln!("paused under {prefix} after tick {tick}"),
                ControlSeen::Paused { last_tick: None } => {
                    eprintln!("paused under {prefix} (no tick came since the request)")
                }
                ControlSeen::Resumed { first_tick } => {
                    eprintln!("ticking again under {prefix} from tick {first_tick}")
                }
                ControlSeen::Ended { episode, tick } => eprintln!(
                    "episode {episode} ended on request at tick {tick}: {}",
                    if action == shared_types::RunAction::ResetEpisode {
                        "it starts again from its first state"
                    } else {
                        "the next one starts"
                    }
                ),
                ControlSeen::Waiting => eprintln!(
                    "{} taken; no tick is coming (paused?): it is done at the first tick after a resume",
                    action.name()
                ),
            }
            Ok(())
        }
        LaunchArgs::SwapDriver { prefix, driver } => {
            let seen = teleop_launcher::tools::swap_driver(&prefix, driver)?;
            let from = if seen.gap_from_observation {
                "since the old driver's last observation"
            } else {
                "since the request"
            };
            eprintln!(
                "{} driver running under {prefix} from tick {}, first observation {:.0} ms {from}",
                driver.name(),
                seen.first_tick,
                seen.gap_ms
            );
            Ok(())
        }
        LaunchArgs::LinkCerts { out, main_address } => {
            for path in teleop_launcher::link_certs::generate(&out, &main_address)? {
                println!("{}", path.display());
            }
            eprintln!(
                "the link's certificates are in {}: keep ca.pem, main.pem and main.key on the main host; \
                 copy ca.pem, remote.pem and remote.key to the other; set link.certificates on both",
                out.display()
            );
            Ok(())
        }
        LaunchArgs::Check { profile } => {
            let p = Profile::load(&profile)?;
            print!("{}", p.to_toml_string());
            eprintln!("{}: valid", profile.display());
            Ok(())
        }
        LaunchArgs::Run {
            profile,
            overrides,
            prefix,
            quiet,
            duration_s,
        } => {
            let duration = LaunchArgs::duration_limit(duration_s);
            let summary = launch(&profile, &overrides, prefix, quiet, duration)?;
            // The summary is on disk already: a closed stdout (a parent
            // that died) is no reason to fail the run.
            let _ = writeln!(std::io::stdout(), "{}", summary.report());
            if summary.ended.starts_with("failed") {
                std::process::exit(1);
            }
            Ok(())
        }
    }
}

/// Runs `binary` (built beside this one) with `args`, as its own process:
/// its exit status is this one's.
fn beside(binary: &str, args: &[String]) -> Result<()> {
    use anyhow::Context as _;
    let exe = std::env::current_exe().context("finding the teleop executable")?;
    let path = exe.with_file_name(binary);
    anyhow::ensure!(
        path.is_file(),
        "{} is not built (cargo build --release --bins)",
        path.display()
    );
    let status = std::process::Command::new(&path)
        .args(args)
        .status()
        .with_context(|| format!("running {}", path.display()))?;
    if !status.success() {
        // It said why; pass its status on without another line.
        std::process::exit(status.code().unwrap_or(1));
    }
    Ok(())
}
