//! Processes a bench starts that never outlive it. Each gets SIGTERM when
//! the bench's thread that started it ends, however it ends
//! (`PR_SET_PDEATHSIG`: a launcher stops its group on SIGTERM), and is
//! stopped (SIGTERM, a grace, SIGKILL) and reaped when its guard drops.
//! After [`stop_on_signals`], SIGINT and SIGTERM to the bench only set a
//! flag its waits watch, so Ctrl-C unwinds through the guards (and removes
//! what the bench made) instead of ending the bench before its clean-up.

use std::os::unix::process::CommandExt;
use std::process::{Child, Command, ExitStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// From now on SIGINT and SIGTERM set [`interrupted`] instead of ending
/// this process.
pub fn stop_on_signals() -> Result<()> {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores an atomic.
        let previous =
            unsafe { libc::signal(signal, on_signal as *const () as libc::sighandler_t) };
        if previous == libc::SIG_ERR {
            return Err(std::io::Error::last_os_error()).context("installing a signal handler");
        }
    }
    Ok(())
}

/// Whether SIGINT or SIGTERM came since [`stop_on_signals`].
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// A child process, stopped and reaped when dropped.
#[derive(Debug)]
pub struct Guarded {
    child: Option<Child>,
    what: String,
}

impl Guarded {
    /// Starts `command` (`what` names it in errors); it gets SIGTERM when
    /// the calling thread ends.
    pub fn start(command: &mut Command, what: &str) -> Result<Self> {
        die_with_parent(command);
        let child = command
            .spawn()
            .with_context(|| format!("starting {what}"))?;
        Ok(Self {
            child: Some(child),
            what: what.to_owned(),
        })
    }

    /// Sends `signal` to it while it runs.
    pub fn signal(&mut self, signal: libc::c_int) {
        if let Some(child) = self.child.as_mut()
            && matches!(child.try_wait(), Ok(None))
        {
            // SAFETY: signalling our own child, not yet reaped, by pid.
            unsafe { libc::kill(child.id() as libc::pid_t, signal) };
        }
    }

    /// Waits up to `limit` for it to exit by itself. Fails when the limit
    /// passes or the bench is [`interrupted`] (dropping the guard then
    /// stops it).
    pub fn wait(&mut self, limit: Duration) -> Result<ExitStatus> {
        let start = Instant::now();
        let child = self.child.as_mut().context("waited for twice")?;
        loop {
            if let Some(status) = child.try_wait()? {
                self.child = None;
                return Ok(status);
            }
            if interrupted() {
                bail!("interrupted while {} ran", self.what);
            }
            if start.elapsed() > limit {
                bail!("{} did not end within {limit:?}", self.what);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// SIGTERM unless it exited, SIGKILL after `grace`; reaped. Its exit
    /// status (None once reaped before).
    pub fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        let mut child = self.child.take()?;
        if matches!(child.try_wait(), Ok(None)) {
            // SAFETY: signalling our own child, not yet reaped, by pid.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
            let deadline = Instant::now() + grace;
            while matches!(child.try_wait(), Ok(None)) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = child.kill();
        }
        child.wait().ok()
    }
}

impl Drop for Guarded {
    fn drop(&mut self) {
        // A launcher gives each of its services 5 s.
        self.stop(Duration::from_secs(10));
    }
}

/// Makes the process `command` starts get SIGTERM when the calling thread
/// ends, however it ends (a panic, or the process killed); the start fails
/// if the parent died before the child could ask for it.
pub fn die_with_parent(command: &mut Command) -> &mut Command {
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: the closure runs in the child between fork and exec and only
    // calls prctl and getppid, which are async-signal-safe.
    unsafe {
        command.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent may have died before the prctl: then no signal comes.
            if libc::getppid() != parent {
                return Err(std::io::Error::other(
                    "the parent died before its child started",
                ));
            }
            Ok(())
        })
    }
}
