//! A periodic `timerfd` that a WaitSet can wait on.
//!
//! iceoryx2's WaitSet waits with epoll, whose timeout has millisecond
//! resolution; a timer file descriptor wakes it at the exact deadline, which
//! a 1 kHz loop needs.

use core::time::Duration;

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};

/// Creating or arming the timer failed.
#[derive(Debug, thiserror::Error)]
#[error("timerfd {op} failed: {source}")]
pub struct TimerError {
    /// The call that failed.
    pub op: &'static str,
    /// The OS error.
    pub source: std::io::Error,
}

/// A `CLOCK_MONOTONIC` timer that becomes readable at each period.
#[derive(Debug)]
pub struct PeriodicTimer {
    fd: FileDescriptor,
}

fn timespec(ns: u64) -> libc::timespec {
    libc::timespec {
        tv_sec: (ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (ns % 1_000_000_000) as libc::c_long,
    }
}

impl PeriodicTimer {
    /// A timer that first fires at monotonic time `first_ns` and then every
    /// `period`.
    pub fn new(first_ns: u64, period: Duration) -> Result<Self, TimerError> {
        // SAFETY: plain syscall with constant flags; the result is checked.
        let raw = unsafe {
            libc::timerfd_create(
                libc::CLOCK_MONOTONIC,
                libc::TFD_NONBLOCK | libc::TFD_CLOEXEC,
            )
        };
        if raw < 0 {
            return Err(TimerError {
                op: "create",
                source: std::io::Error::last_os_error(),
            });
        }
        let fd = FileDescriptor::new(raw).ok_or_else(|| TimerError {
            op: "wrap",
            source: std::io::Error::other("invalid fd"),
        })?;
        let spec = libc::itimerspec {
            it_interval: timespec(period.as_nanos() as u64),
            it_value: timespec(first_ns),
        };
        // SAFETY: `raw` is the timerfd just created and owned by `fd`; `spec`
        // is a valid itimerspec and the old-value pointer may be null.
        let rc = unsafe {
            libc::timerfd_settime(raw, libc::TFD_TIMER_ABSTIME, &spec, core::ptr::null_mut())
        };
        if rc < 0 {
            return Err(TimerError {
                op: "settime",
                source: std::io::Error::last_os_error(),
            });
        }
        Ok(Self { fd })
    }

    /// Consumes the pending expirations and returns how many periods passed
    /// since the last call (0 when the timer has not fired).
    pub fn expirations(&self) -> u64 {
        let mut count: u64 = 0;
        // SAFETY: reads 8 bytes into `count` from the owned, non-blocking
        // timerfd; a short or failed read leaves `count` at 0.
        let n = unsafe {
            libc::read(
                self.fd.native_handle(),
                (&mut count as *mut u64).cast(),
                core::mem::size_of::<u64>(),
            )
        };
        if n == core::mem::size_of::<u64>() as isize {
            count
        } else {
            0
        }
    }
}

impl FileDescriptorBased for PeriodicTimer {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for PeriodicTimer {}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::monotonic_ns;

    #[test]
    fn fires_every_period() {
        let start = monotonic_ns() + 1_000_000;
        let timer = PeriodicTimer::new(start, Duration::from_millis(2)).expect("timer");
        assert_eq!(timer.expirations(), 0);
        std::thread::sleep(Duration::from_millis(12));
        let n = timer.expirations();
        // 1 ms to the first expiry, then every 2 ms: 5 or 6 by 12 ms.
        assert!((4..=7).contains(&n), "{n}");
        assert_eq!(timer.expirations(), 0);
    }
}
