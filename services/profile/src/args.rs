//! The arguments every service process takes: `--profile PATH` and,
//! optionally, `--run-dir DIR` (or `TELEOP_RUN_DIR`), both set by the
//! launcher; `--resume ...` when the launcher restarts it; and its
//! iceoryx2 prefix from `TELEOP_IOX_PREFIX`.

use std::path::PathBuf;

use shared_types::graph::Process;

use teleop_runtime::ipc::{IpcContext, NodeError};
use teleop_runtime::logging::{LogGuard, RUN_DIR_ENV};
use teleop_runtime::resume::{Resume, ResumeParseError};

use crate::profile::{Profile, ProfileError};

/// A service's command line could not be used.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// An argument is unknown or lacks its value.
    #[error("{0}\nusage: {1} --profile PATH [--run-dir DIR] [--resume STATE]")]
    Usage(String, String),
    /// The `--resume` value is malformed.
    #[error(transparent)]
    Resume(#[from] ResumeParseError),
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

impl ServiceArgs {
    /// Parses `args` (without the program name) for `process`.
    pub fn parse(
        process: Process,
        args: impl IntoIterator<Item = String>,
    ) -> Result<Self, CliError> {
        let usage = |msg: String| CliError::Usage(msg, process.name().to_owned());
        let mut profile_path = None;
        let mut run_dir = std::env::var_os(RUN_DIR_ENV).map(PathBuf::from);
        let mut resume = Resume::default();
        let mut args = args.into_iter();
        while let Some(arg) = args.next() {
            match arg.as_str() {
                "--profile" => {
                    profile_path = Some(PathBuf::from(
                        args.next()
                            .ok_or_else(|| usage("--profile needs a path".into()))?,
                    ))
                }
                "--run-dir" => {
                    run_dir = Some(PathBuf::from(
                        args.next()
                            .ok_or_else(|| usage("--run-dir needs a path".into()))?,
                    ))
                }
                "--resume" => {
                    resume = args
                        .next()
                        .ok_or_else(|| usage("--resume needs a value".into()))?
                        .parse()?
                }
                other => return Err(usage(format!("unknown argument {other:?}"))),
            }
        }
        let profile_path = profile_path.ok_or_else(|| usage("missing --profile".into()))?;
        let profile = Profile::load(&profile_path)?;
        Ok(Self {
            process,
            profile,
            profile_path,
            run_dir,
            resume,
        })
    }

    /// Parses the process's own arguments, installs logging (as
    /// `process`'s log) and creates its iceoryx2 node: the common start of
    /// every service `main`. Keep the returned [`LogGuard`] alive until the
    /// process ends.
    pub fn start(process: Process) -> Result<(Self, IpcContext, LogGuard), CliError> {
        let args = Self::parse(process, std::env::args().skip(1))?;
        let guard = teleop_runtime::logging::init(process.name(), args.run_dir.as_deref(), "warn")?;
        let mut ctx = IpcContext::from_env(process.name())?;
        let p = &args.profile;
        ctx.set_spin(
            p.realtime.spin(p.clock.is_fixed_rate()),
            std::time::Duration::from_secs_f64(p.tick_period_s()),
        );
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
