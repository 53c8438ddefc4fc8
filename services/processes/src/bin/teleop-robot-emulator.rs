//! Plays the robot controller on loopback for `teleop-driver-hw`:
//!
//! ```text
//! teleop-robot-emulator --profile PATH [--port N] [--seed N] [--loss P]
//!     [--latency-ms X] [--jitter-ms Y] [--watchdog-cycles N] [--bind IP]
//!     [--run-dir DIR]
//! ```
//!
//! Options override the profile's `[emulator]` section and are checked by
//! the same rules. `--bind` leaves loopback only where the profile sets
//! `hardware.allow-non-loopback` and a `hardware.key-file` (the key the
//! emulated controller shares with the driver). Stops on SIGINT/SIGTERM and
//! logs its counters.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Parser;
use iceoryx2_bb_posix::signal::SignalHandler;
use teleop_emulator::Emulator;
use teleop_profile::{Profile, stages};
use teleop_runtime::logging::RUN_DIR_ENV;

/// Plays the robot controller for teleop-driver-hw on loopback.
#[derive(Debug, Parser)]
#[command(name = "teleop-robot-emulator", version)]
struct Cli {
    /// The profile (its [emulator] and [hardware] sections).
    #[arg(long, value_name = "PATH")]
    profile: PathBuf,
    /// The UDP port to serve on (emulator.port).
    #[arg(long)]
    port: Option<u16>,
    /// The seed of the emulated losses and delays (emulator.seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Share of datagrams dropped, in [0, 1) (emulator.loss).
    #[arg(long)]
    loss: Option<f64>,
    /// Added one-way latency (emulator.latency-ms).
    #[arg(long, value_name = "MS")]
    latency_ms: Option<f64>,
    /// Jitter on the latency (emulator.jitter-ms).
    #[arg(long, value_name = "MS")]
    jitter_ms: Option<f64>,
    /// Control cycles without a command before the robot stops
    /// (emulator.watchdog-cycles).
    #[arg(long, value_name = "N")]
    watchdog_cycles: Option<u32>,
    /// Address to bind instead of loopback (needs
    /// hardware.allow-non-loopback and hardware.key-file).
    #[arg(long, value_name = "IP")]
    bind: Option<IpAddr>,
    /// The run directory: the log goes to <DIR>/logs/.
    #[arg(long, value_name = "DIR", env = RUN_DIR_ENV)]
    run_dir: Option<PathBuf>,
}

struct Args {
    profile: Profile,
    bind: Option<IpAddr>,
    run_dir: Option<PathBuf>,
}

fn parse() -> Result<Args> {
    let cli = Cli::parse();
    let mut profile = Profile::load(&cli.profile)?;
    let em = &mut profile.emulator;
    if let Some(v) = cli.port {
        em.port = v;
    }
    if let Some(v) = cli.seed {
        em.seed = v;
    }
    if let Some(v) = cli.loss {
        em.loss = v;
    }
    if let Some(v) = cli.latency_ms {
        em.latency_ms = v;
    }
    if let Some(v) = cli.jitter_ms {
        em.jitter_ms = v;
    }
    if let Some(v) = cli.watchdog_cycles {
        em.watchdog_cycles = v;
    }
    profile.validate().context("checking the options")?;
    Ok(Args {
        profile,
        bind: cli.bind,
        run_dir: cli.run_dir,
    })
}

fn main() -> std::process::ExitCode {
    teleop_runtime::cli::exit_code(run())
}

fn run() -> Result<()> {
    let args = parse()?;
    let _log = teleop_runtime::logging::init(
        shared_types::graph::Process::RobotEmulator.name(),
        args.run_dir.as_deref(),
        "info",
    )
    .context("opening the log")?;
    let mut config = stages::emulator(&args.profile)?;
    if let Some(ip) = args.bind {
        config.bind = SocketAddr::new(ip, config.bind.port());
        config.allow_non_loopback = args.profile.hardware.allow_non_loopback;
    }
    // Installs the SIGINT/SIGTERM handlers before the loop starts.
    let _ = SignalHandler::termination_requested();
    let emulator = Emulator::bind(config).context("starting the emulator")?;
    let report = emulator
        .run(SignalHandler::termination_requested)
        .context("emulator failed")?;
    println!("teleop-robot-emulator: {report}");
    Ok(())
}
