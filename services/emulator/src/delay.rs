//! The reply path's delay line: states wait here for their latency on a
//! thread of their own, so the receive path never sleeps.

use std::net::{SocketAddr, UdpSocket};
use std::thread::JoinHandle;
use std::time::Instant;

use crossbeam_channel::{Sender, TrySendError};

use teleop_hardware::auth::MAX_DATAGRAM;
use teleop_hardware::{HardwareError, io_err};

/// Replies the line may hold before new ones are dropped.
const QUEUE: usize = 4096;

struct Delayed {
    due: Instant,
    bytes: [u8; MAX_DATAGRAM],
    len: usize,
    to: SocketAddr,
}

/// Sends datagrams at their due time, in the order they were queued.
#[derive(Debug)]
pub(crate) struct DelayLine {
    tx: Option<Sender<Delayed>>,
    thread: Option<JoinHandle<()>>,
    last_due: Option<Instant>,
}

impl DelayLine {
    /// A line sending from a clone of `socket`.
    pub(crate) fn new(socket: &UdpSocket) -> Result<Self, HardwareError> {
        let out = socket
            .try_clone()
            .map_err(io_err("clone for the delay line"))?;
        let (tx, rx) = crossbeam_channel::bounded::<Delayed>(QUEUE);
        let thread = std::thread::Builder::new()
            .name("emulator-delay".into())
            .spawn(move || {
                while let Ok(d) = rx.recv() {
                    if let Some(wait) = d.due.checked_duration_since(Instant::now()) {
                        std::thread::sleep(wait);
                    }
                    if let Err(e) = out.send_to(&d.bytes[..d.len], d.to) {
                        tracing::debug!(error = %e, "sending a state failed");
                    }
                }
            })
            .map_err(io_err("spawn the delay line"))?;
        Ok(Self {
            tx: Some(tx),
            thread: Some(thread),
            last_due: None,
        })
    }

    /// Queues `bytes` for `to` at `due` (never before an earlier reply:
    /// UDP on one link does not reorder). False when the line is full.
    pub(crate) fn push(&mut self, due: Instant, datagram: &[u8], to: SocketAddr) -> bool {
        let due = self.last_due.map_or(due, |last| due.max(last));
        self.last_due = Some(due);
        let Some(tx) = &self.tx else { return false };
        let len = datagram.len().min(MAX_DATAGRAM);
        let mut bytes = [0u8; MAX_DATAGRAM];
        bytes[..len].copy_from_slice(&datagram[..len]);
        match tx.try_send(Delayed {
            due,
            bytes,
            len,
            to,
        }) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
        }
    }
}

impl Drop for DelayLine {
    fn drop(&mut self) {
        // Closing the channel ends the thread once it has sent the rest.
        self.tx.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
