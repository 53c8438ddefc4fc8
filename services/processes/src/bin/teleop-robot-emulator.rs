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
use std::str::FromStr;

use anyhow::{Context, Result, bail};
use iceoryx2_bb_posix::signal::SignalHandler;
use teleop_hardware::Emulator;
use teleop_profile::{Profile, stages};
use teleop_runtime::logging::RUN_DIR_ENV;

const USAGE: &str = "usage: teleop-robot-emulator --profile PATH [--port N] [--seed N] [--loss P] \
[--latency-ms X] [--jitter-ms Y] [--watchdog-cycles N] [--bind IP] [--run-dir DIR]";

struct Args {
    profile: Profile,
    bind: Option<IpAddr>,
    run_dir: Option<PathBuf>,
}

fn value<T: FromStr>(flag: &str, v: Option<String>) -> Result<T>
where
    T::Err: std::fmt::Display,
{
    let v = v.with_context(|| format!("{flag} needs a value\n{USAGE}"))?;
    v.parse()
        .map_err(|e| anyhow::anyhow!("{flag} {v:?}: {e}\n{USAGE}"))
}

fn parse() -> Result<Args> {
    let mut profile_path = None;
    let mut run_dir = std::env::var_os(RUN_DIR_ENV).map(PathBuf::from);
    let mut bind = None;
    let mut overrides: Vec<(String, Option<String>)> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--profile" => profile_path = Some(value::<PathBuf>(&arg, args.next())?),
            "--run-dir" => run_dir = Some(value::<PathBuf>(&arg, args.next())?),
            "--bind" => bind = Some(value::<IpAddr>(&arg, args.next())?),
            "--port" | "--seed" | "--loss" | "--latency-ms" | "--jitter-ms"
            | "--watchdog-cycles" => overrides.push((arg.clone(), args.next())),
            "--help" | "-h" => {
                println!("{USAGE}");
                std::process::exit(0);
            }
            other => bail!("unknown argument {other:?}\n{USAGE}"),
        }
    }
    let path = profile_path.with_context(|| format!("missing --profile\n{USAGE}"))?;
    let mut profile = Profile::load(&path)?;
    let em = &mut profile.emulator;
    for (flag, v) in overrides {
        match flag.as_str() {
            "--port" => em.port = value(&flag, v)?,
            "--seed" => em.seed = value(&flag, v)?,
            "--loss" => em.loss = value(&flag, v)?,
            "--latency-ms" => em.latency_ms = value(&flag, v)?,
            "--jitter-ms" => em.jitter_ms = value(&flag, v)?,
            _ => em.watchdog_cycles = value(&flag, v)?,
        }
    }
    profile.validate().context("checking the options")?;
    Ok(Args {
        profile,
        bind,
        run_dir,
    })
}

fn main() -> Result<()> {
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
