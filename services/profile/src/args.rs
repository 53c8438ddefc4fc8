//! The arguments every service process takes: `--profile PATH` and,
//! optionally, `--run-dir DIR` (or `TELEOP_RUN_DIR`), both set by the
//! launcher; `--resume ...` when the launcher restarts it; and its
//! iceoryx2 prefix from `TELEOP_IOX_PREFIX`.

use std::path::PathBuf;

use shared_types::graph::Process;

use teleop_runtime::ipc::{IpcContext, NodeError};
use teleop_runtime::logging::{LogGuard, RUN_DIR_ENV};
use teleop_runtime::resume::Resume;

use crate::profile::{Profile, ProfileError};

/// A service's command line could not be used.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// An argument is unknown, lacks its value or is malformed (the
    /// `--resume` state included); also `--help` and `--version`, which
    /// are no failure.
    #[error("{}", .0.to_string().trim_end())]
    Usage(#[source] clap::Error),
    /// The profile is unreadable or invalid.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// The log file could not be opened.
    #[error("cannot open the log directory: {0}")]
    Log(#[from] std::io::Error),
    /// The iceoryx2 node could not be created.
    #[error(transparent)]
    Ipc(#[from] NodeError),
}

/// What a service process starts from.
#[derive(Debug)]
pub struct ServiceArgs {
    /// Which process this is.
    pub process: Process,
    /// The validated profile.
    pub profile: Profile,
    /// Where the profile was read from.
    pub profile_path: PathBuf,
    /// The run directory (logs), if any.
    pub run_dir: Option<PathBuf>,
    /// Where the group is, when the launcher restarted this service.
    pub resume: Resume,
}

/// The command line of every service process (clap): what the launcher
/// passes.
#[derive(Debug, clap::Parser)]
#[command(
    version,
    about = "A stage of the teleop process group. The launcher (teleop run) starts it; run by hand only to debug."
)]
struct StageCli {
    /// The run's effective profile (TOML).
    #[arg(long, value_name = "PATH")]
    profile: PathBuf,
    /// The run directory: the log goes to <DIR>/logs/<process>.log.
    #[arg(long, value_name = "DIR", env = RUN_DIR_ENV)]
    run_dir: Option<PathBuf>,
    /// Where the group is, for a replacement the launcher restarts
    /// (tick=N,episode=N,completed=N[,lost=N][,paused]).
    #[arg(long, value_name = "STATE", default_value_t = Resume::default())]
    resume: Resume,
}

impl ServiceArgs {
    /// Parses `args` (without the program name) for `process`. `--help`
    /// and `--version` come back as [`CliError::Usage`] with clap's text
    /// (see [`CliError::exit_code`]).
    pub fn parse(
        process: Process,
        args: impl IntoIterator<Item = String>,
    ) -> Result<Self, CliError> {
        use clap::{CommandFactory as _, FromArgMatches as _};
        // Named after the binary, not this crate (its --version and usage).
        let matches = StageCli::command()
            .name(process.binary())
            .try_get_matches_from(std::iter::once(process.binary().to_owned()).chain(args))
            .map_err(CliError::Usage)?;
        let cli = StageCli::from_arg_matches(&matches).map_err(CliError::Usage)?;
        let profile = Profile::load(&cli.profile)?;
        Ok(Self {
            process,
            profile,
            profile_path: cli.profile,
            run_dir: cli.run_dir,
            resume: cli.resume,
        })
    }

    /// Parses the process's own arguments (printing help, the version or
    /// a usage error and exiting, as clap does), installs logging (as
    /// `process`'s log) and creates its iceoryx2 node: the common start of
    /// every service `main`. Keep the returned [`LogGuard`] alive until the
    /// process ends.
    pub fn start(process: Process) -> Result<(Self, IpcContext, LogGuard), CliError> {
        let args = match Self::parse(process, std::env::args().skip(1)) {
            // Help, version or a usage error: clap's text and exit code.
            Err(CliError::Usage(e)) => e.exit(),
            other => other?,
        };
        let guard = teleop_runtime::logging::init(process.name(), args.run_dir.as_deref(), "warn")?;
        let mut ctx = IpcContext::from_env(process.name())?;
        let p = &args.profile;
        ctx.set_spin(
            p.realtime.spin(p.clock.is_fixed_rate()),
            std::time::Duration::from_secs_f64(p.tick_period_s()),
        );
        if p.link.is_linked() {
            teleop_runtime::ipc::set_link_poll(std::time::Duration::from_millis(
                p.link.stage_poll_ms,
            ));
        }
        if args.resume.is_fresh() {
            tracing::info!(profile = %args.profile_path.display(), "{process} starting");
        } else {
            tracing::info!(
                profile = %args.profile_path.display(),
                resume = %args.resume,
                "{process} restarted by the launcher"
            );
        }
        Ok((args, ctx, guard))
    }

    /// Puts this process under `SCHED_FIFO` when the profile asks for it
    /// (fixed-rate runs), logging the outcome.
    pub fn promote(&self) {
        let p = &self.profile;
        teleop_runtime::realtime::promote_and_log(
            &p.realtime,
            p.clock.is_fixed_rate(),
            self.process.name(),
        );
    }
}
