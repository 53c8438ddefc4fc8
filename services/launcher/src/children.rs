//! Starting, watching and stopping the service processes.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use shared_types::graph::Process;

/// A service process of the group.
#[derive(Debug)]
pub struct Service {
    /// Which process it is (its name is also its log file's).
    pub process: Process,
    child: Child,
    exited: Option<ExitStatus>,
}

/// Where the service binaries are: beside the launcher's own executable.
pub fn bin_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the launcher executable")?;
    exe.parent()
        .map(Path::to_path_buf)
        .context("the launcher executable has no directory")
}

/// What every service is started with.
#[derive(Debug, Clone)]
pub struct SpawnContext {
    /// Directory of the binaries.
    pub bin_dir: PathBuf,
    /// The effective profile file.
    pub profile: PathBuf,
    /// The run directory.
    pub run_dir: PathBuf,
    /// The run's iceoryx2 prefix.
    pub prefix: String,
    /// The run id.
    pub run_id: String,
}

impl Service {
    /// Starts `process` from its binary.
    pub fn spawn(process: Process, ctx: &SpawnContext) -> Result<Self> {
        Self::spawn_with(process, ctx, &[])
    }

    /// Starts `process` from its binary, with `extra` arguments after the
    /// common ones.
    pub fn spawn_with(process: Process, ctx: &SpawnContext, extra: &[String]) -> Result<Self> {
        let path = ctx.bin_dir.join(process.binary());
        let mut command = Command::new(&path);
        command
            .arg("--profile")
            .arg(&ctx.profile)
            .arg("--run-dir")
            .arg(&ctx.run_dir)
            .args(extra)
            .env(teleop_runtime::ipc::PREFIX_ENV, &ctx.prefix)
            .env("TELEOP_RUN_ID", &ctx.run_id)
            .stdin(Stdio::null())
            // Its own process group: a terminal's Ctrl-C reaches the launcher
            // only, which then stops the services in order.
            .process_group(0);
        die_with_launcher(&mut command);
        let child = command.spawn().with_context(|| {
            format!(
                "starting {process} ({}); build it with `cargo build --release`",
                path.display()
            )
        })?;
        Ok(Self {
            process,
            child,
            exited: None,
        })
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The exit status, if the process has exited (reaps it).
    pub fn poll_exit(&mut self) -> Option<ExitStatus> {
        poll_child(&mut self.child, &mut self.exited)
    }

    /// Asks the process to stop (SIGTERM), waits up to `grace`, then kills
    /// it. Always reaps it. Returns its exit status and whether it had to
    /// be killed.
    pub fn stop(&mut self, grace: Duration) -> (Option<ExitStatus>, bool) {
        stop_child(&mut self.child, &mut self.exited, grace)
    }
}

/// Makes the child `command` starts get SIGTERM when the launcher dies, so
/// nothing of a group outlives it.
pub(crate) fn die_with_launcher(command: &mut Command) {
    // SAFETY: the closure runs in the child between fork and exec and
    // only calls prctl, which is async-signal-safe.
    unsafe {
        command.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// The exit status of `child`, once it has exited (reaps it, remembering
/// it in `exited`).
pub(crate) fn poll_child(child: &mut Child, exited: &mut Option<ExitStatus>) -> Option<ExitStatus> {
    if exited.is_none()
        && let Ok(Some(status)) = child.try_wait()
    {
        *exited = Some(status);
    }
    *exited
}

/// Asks `child` to stop (SIGTERM), waits up to `grace`, then kills it.
/// Always reaps it. Returns its exit status and whether it had to be
/// killed.
pub(crate) fn stop_child(
    child: &mut Child,
    exited: &mut Option<ExitStatus>,
    grace: Duration,
) -> (Option<ExitStatus>, bool) {
    if let Some(status) = poll_child(child, exited) {
        return (Some(status), false);
    }
    // SAFETY: signalling our own, not yet reaped child by pid.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let deadline = Instant::now() + grace;
    while Instant::now() < deadline {
        if let Some(status) = poll_child(child, exited) {
            return (Some(status), false);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = child.kill();
    *exited = child.wait().ok();
    (*exited, true)
}
