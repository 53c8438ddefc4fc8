//! One `teleop swap-driver` at a time per group: a second call while one is
//! in progress is refused at once, naming the one in progress, instead of
//! both racing and one waiting in vain for a driver that was swapped away.
//!
//! The lock is an advisory `flock` on a file named after the group's
//! prefix: the kernel drops it when its holder exits, killed or not, so a
//! crashed call never blocks the next.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::PathBuf;

/// Why the lock was not taken.
#[derive(Debug, thiserror::Error)]
pub enum SwapLockError {
    /// Another call holds it.
    #[error(
        "another `teleop swap-driver` (pid {holder}) is swapping the driver of group {prefix:?}; try again when it has finished"
    )]
    InProgress {
        /// The group's prefix.
        prefix: String,
        /// The pid written by the holder (`?` if unreadable).
        holder: String,
    },
    /// The lock file could not be opened or locked.
    #[error("the swap lock {path}: {source}")]
    Io {
        /// The lock file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
}

/// The held lock; dropping it (or exiting) releases it.
#[derive(Debug)]
pub struct SwapLock {
    _file: File,
}

impl SwapLock {
    /// The lock file of the group under `prefix` (a validated iceoryx2
    /// prefix: letters, digits, `_` and `-`).
    pub fn path(prefix: &str) -> PathBuf {
        std::env::temp_dir().join(format!("teleop-swap-driver-{prefix}.lock"))
    }

    /// Takes the lock of the group under `prefix`, or says who holds it.
    pub fn acquire(prefix: &str) -> Result<Self, SwapLockError> {
        let path = Self::path(prefix);
        let io = |source| SwapLockError::Io {
            path: path.clone(),
            source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .open(&path)
            .map_err(io)?;
        // SAFETY: flock on a descriptor this function owns.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                return Err(SwapLockError::InProgress {
                    prefix: prefix.to_owned(),
                    holder: if holder.is_empty() { "?" } else { holder }.to_owned(),
                });
            }
            return Err(io(e));
        }
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        write!(file, "{}", std::process::id()).map_err(io)?;
        Ok(Self { _file: file })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_until_the_first_lets_go() {
        let prefix = format!("tlswaplock{}_", std::process::id());
        let first = SwapLock::acquire(&prefix).expect("first");
        match SwapLock::acquire(&prefix) {
            Err(SwapLockError::InProgress { holder, .. }) => {
                assert_eq!(holder, std::process::id().to_string());
            }
            other => panic!("second call not refused: {other:?}"),
        }
        drop(first);
        let again = SwapLock::acquire(&prefix).expect("free again");
        drop(again);
        let _ = std::fs::remove_file(SwapLock::path(&prefix));
    }
}
