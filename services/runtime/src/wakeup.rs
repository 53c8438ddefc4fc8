//! An `eventfd` a WaitSet can wait on: lets a thread of the process (the
//! recorder's writer, say) wake the process's event loop without polling.

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};

/// Creating the eventfd failed.
#[derive(Debug, thiserror::Error)]
#[error("eventfd creation failed: {0}")]
pub struct WakeupError(#[from] std::io::Error);

/// A counter file descriptor: [`Wakeup::wake`] makes it readable,
/// [`Wakeup::take`] consumes the wake-ups. Shareable between threads.
#[derive(Debug)]
pub struct Wakeup {
    fd: FileDescriptor,
}

impl Wakeup {
    /// A new, non-readable wake-up.
    pub fn new() -> Result<Self, WakeupError> {
        // SAFETY: plain syscall; the result is checked.
        let raw = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
        if raw < 0 {
            return Err(WakeupError(std::io::Error::last_os_error()));
        }
        let fd = FileDescriptor::new(raw)
            .ok_or_else(|| WakeupError(std::io::Error::other("invalid fd")))?;
        Ok(Self { fd })
    }

    fn raw(&self) -> i32 {
        // SAFETY: the descriptor is owned by `self` and open while it lives.
        unsafe { self.fd.native_handle() }
    }

    /// Makes the descriptor readable (wakes a waiting WaitSet).
    pub fn wake(&self) {
        let one: u64 = 1;
        // SAFETY: writes 8 bytes from a valid u64 to the owned eventfd; a
        // failure (counter overflow) still leaves it readable.
        unsafe { libc::write(self.raw(), (&one as *const u64).cast(), 8) };
    }

    /// Consumes the pending wake-ups; returns how many there were.
    pub fn take(&self) -> u64 {
        let mut n: u64 = 0;
        // SAFETY: reads 8 bytes into a valid u64 from the owned eventfd.
        let r = unsafe { libc::read(self.raw(), (&mut n as *mut u64).cast(), 8) };
        if r == 8 { n } else { 0 }
    }
}

impl FileDescriptorBased for Wakeup {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for Wakeup {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wakes_across_threads() {
        let w = std::sync::Arc::new(Wakeup::new().expect("eventfd"));
        assert_eq!(w.take(), 0);
        let w2 = w.clone();
        std::thread::spawn(move || {
            w2.wake();
            w2.wake();
        })
        .join()
        .expect("thread");
        assert_eq!(w.take(), 2);
        assert_eq!(w.take(), 0);
    }
}
