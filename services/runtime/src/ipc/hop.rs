//! The ports of `teleop-bench-ipc`'s typed hop: an [`Observation`] ping and
//! pong through [`Outbox`] and [`Inbox`], exactly as the graph's services
//! send, on two services of their own outside the graph (so the bench
//! never meets a running group's traffic). The only ports opened by name
//! outside this crate's tests; the graph's go through
//! [`IpcContext::publish`] and [`IpcContext::subscribe`].

use shared_types::Observation;

use super::{Inbox, InboxError, IpcContext, Outbox, OutboxError};

/// The ping's service.
const PING: &str = "bench/ping";
/// The pong's service.
const PONG: &str = "bench/pong";
/// Samples either side buffers: one is in flight at a time.
const BUFFER: usize = 4;

/// The measuring side: sends pings, reads pongs.
#[derive(Debug)]
pub struct HopProbe {
    /// Where pings go.
    pub ping: Outbox<Observation>,
    /// Where pongs come from.
    pub pong: Inbox<Observation>,
}

/// The echo side: reads pings, sends pongs.
#[derive(Debug)]
pub struct HopEcho {
    /// Where pings come from.
    pub ping: Inbox<Observation>,
    /// Where pongs go.
    pub pong: Outbox<Observation>,
}

impl IpcContext {
    /// The measuring side's ports.
    pub fn hop_probe(&self) -> Result<HopProbe, HopError> {
        Ok(HopProbe {
            ping: self.outbox(PING)?,
            pong: self.inbox(PONG, BUFFER)?,
        })
    }

    /// The echo side's ports.
    pub fn hop_echo(&self) -> Result<HopEcho, HopError> {
        Ok(HopEcho {
            ping: self.inbox(PING, BUFFER)?,
            pong: self.outbox(PONG)?,
        })
    }
}

/// The hop's ports could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum HopError {
    /// A sender could not be created.
    #[error(transparent)]
    Outbox(#[from] OutboxError),
    /// A receiver could not be created.
    #[error(transparent)]
    Inbox(#[from] InboxError),
}
