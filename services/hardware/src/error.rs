//! The errors of the hardware side.

use std::net::SocketAddr;

/// Setting up the driver's or the emulator's socket or robot failed.
#[derive(Debug, thiserror::Error)]
pub enum HardwareError {
    /// The UDP socket could not be bound.
    #[error("cannot bind UDP {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The OS error.
        source: std::io::Error,
    },
    /// A socket operation failed.
    #[error("UDP socket {what}: {source}")]
    Socket {
        /// What was being done.
        what: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// An address is off loopback and that was not allowed (it needs
    /// `hardware.allow-non-loopback` and a key).
    #[error(
        "`{field}` = {addr} is not a loopback address: off loopback needs hardware.allow-non-loopback = true and a hardware.key-file"
    )]
    NonLoopback {
        /// The setting that holds the address.
        field: &'static str,
        /// The address.
        addr: SocketAddr,
    },
    /// The profile's task is not the one the wire format carries (a swap to
    /// the hardware driver in a run of another task is refused here).
    #[error("the hardware driver speaks gripper-pick-place only; the profile's task is `{0}`")]
    WrongTask(String),
    /// The link key could not be used.
    #[error(transparent)]
    Key(#[from] crate::auth::KeyError),
    /// The emulator's simulation could not be built (the simulator's error;
    /// this crate does not link the simulator).
    #[error("building the emulated robot: {0}")]
    Sim(#[source] Box<dyn std::error::Error + Send + Sync>),
}

/// Wraps an OS error of a socket operation (`what` names it).
pub fn io_err(what: &'static str) -> impl FnOnce(std::io::Error) -> HardwareError {
    move |source| HardwareError::Socket { what, source }
}
