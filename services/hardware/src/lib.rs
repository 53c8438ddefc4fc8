//! The hardware side of the driver seam.
//!
//! - [`wire`]: the UDP packet format between the driver and an arm
//!   controller (the shape of Franka FCI or UR RTDE at up to 1 kHz).
//! - [`validate`]: drop reasons, their [`Counters`] and the sequence
//!   check, shared by both ends.
//! - [`UdpRobot`]: the driver's [`teleop_driver::Robot`] that talks to a
//!   controller over UDP; `teleop-driver-hw` runs it in the process group.
//! - the emulator (crate `teleop-emulator`): a controller that plays the
//!   robot on loopback with its own physics, latency, jitter, loss and a
//!   watchdog safety stop; `teleop-robot-emulator` runs it as a program.
//!   This crate links neither rapier nor the simulator.
//!
//! - [`auth`]: the shared key and the HMAC-SHA256 tag on every datagram.
//!
//! Both ends bind to loopback unless the profile allows otherwise
//! (`hardware.allow-non-loopback`), and off loopback only with a key
//! (`hardware.key-file`).

#![warn(missing_docs)]

pub mod auth;
pub mod config;
mod error;
mod link;
mod settings;
mod udp_robot;
pub mod validate;
pub mod wire;

pub use auth::{Framing, KeyError, LinkKey};
pub use config::{EmulatorConfig, UdpRobotConfig};
pub use error::{HardwareError, io_err};
pub use link::LinkStats;
pub use settings::{EmulatorSettings, HardwareSettings};
pub use udp_robot::{SILENT_PERIODS_ABORT, UdpRobot};
pub use validate::{Counters, DropReason};
