//! The emulator on a thread of this process (tests, tools).

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use super::{Emulator, EmulatorReport};
use teleop_hardware::{EmulatorConfig, HardwareError, io_err};

/// A running emulator; [`Self::stop`] ends it and returns its report.
#[derive(Debug)]
pub struct EmulatorThread {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<EmulatorReport, HardwareError>>>,
}

impl EmulatorThread {
    /// Binds the emulator and starts it on a thread.
    pub fn spawn(config: EmulatorConfig) -> Result<Self, HardwareError> {
        let emulator = Emulator::bind(config)?;
        let addr = emulator.local_addr();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("robot-emulator".into())
            .spawn(move || emulator.run(|| flag.load(Ordering::Relaxed)))
            .map_err(io_err("spawn the emulator thread"))?;
        Ok(Self {
            addr,
            stop,
            thread: Some(thread),
        })
    }

    /// Where the emulator listens.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops the emulator and returns its report.
    pub fn stop(mut self) -> Result<EmulatorReport, HardwareError> {
        self.stop.store(true, Ordering::Relaxed);
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(report)) => report,
            Some(Err(_)) => Err(HardwareError::Socket {
                what: "emulator thread",
                source: std::io::Error::other("the emulator thread panicked"),
            }),
            None => Ok(EmulatorReport::default()),
        }
    }
}

impl Drop for EmulatorThread {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
