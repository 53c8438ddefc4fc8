//! What the driver and the emulator are configured with, from their
//! settings (`[hardware]`, `[emulator]`) or set directly by tests and tools.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::time::Duration;

use crate::settings::{EmulatorSettings, HardwareSettings};

use crate::auth::LinkKey;
use crate::error::HardwareError;

/// How [`crate::UdpRobot`] reaches its controller.
#[derive(Debug, Clone, PartialEq)]
pub struct UdpRobotConfig {
    /// The controller's address.
    pub controller: SocketAddr,
    /// The driver's own address (port 0: any free one).
    pub bind: SocketAddr,
    /// How long a step waits for the controller's state.
    pub state_timeout: Duration,
    /// How long a reset waits for the acknowledgement.
    pub reset_timeout: Duration,
    /// Seconds per control period (the driver's per-tick rate limits).
    pub control_period: f64,
    /// Allow addresses off loopback (only with a `key`).
    pub allow_non_loopback: bool,
    /// The key shared with the controller: every datagram is
    /// authenticated. None: plain datagrams, loopback only.
    pub key: Option<LinkKey>,
}

impl UdpRobotConfig {
    /// `[hardware]` at `control_period` seconds per tick, with the key
    /// read from `hardware.key-file` (if set).
    pub fn from_settings(hw: &HardwareSettings, control_period: f64, key: Option<LinkKey>) -> Self {
        Self {
            controller: hw.controller,
            bind: hw.bind,
            state_timeout: Duration::from_secs_f64(hw.state_timeout_ms / 1000.0),
            reset_timeout: Duration::from_millis(hw.reset_timeout_ms),
            control_period,
            allow_non_loopback: hw.allow_non_loopback,
            key,
        }
    }

    /// A loopback config for a controller at `controller`.
    pub fn loopback(controller: SocketAddr, control_period: f64) -> Self {
        Self {
            controller,
            bind: SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), 0),
            state_timeout: Duration::from_millis(10),
            reset_timeout: Duration::from_millis(2000),
            control_period,
            allow_non_loopback: false,
            key: None,
        }
    }

    pub(crate) fn check(&self) -> Result<(), HardwareError> {
        let allowed = self.allow_non_loopback && self.key.is_some();
        check_loopback("hardware.controller", self.controller, allowed)?;
        check_loopback("hardware.bind", self.bind, allowed)
    }
}

/// How the emulator (`teleop_emulator::Emulator`) plays the controller.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorConfig {
    /// Where it listens (port 0: any free one).
    pub bind: SocketAddr,
    /// Allow `bind` off loopback.
    pub allow_non_loopback: bool,
    /// Seconds per control period: each command steps this much.
    pub control_period: f64,
    /// Simulated seconds before an episode times out.
    pub episode_timeout: f64,
    /// Delay from a command's arrival to its state reply.
    pub latency: Duration,
    /// Uniform extra delay in [0, jitter] per reply.
    pub jitter: Duration,
    /// Probability of losing a packet, each direction.
    pub loss: f64,
    /// Control periods without a valid command before the safety stop.
    pub watchdog_cycles: u32,
    /// Seed of the jitter and the losses.
    pub seed: u64,
    /// The key shared with the driver (None: plain datagrams, loopback
    /// only).
    pub key: Option<LinkKey>,
}

impl EmulatorConfig {
    /// `[emulator]` on loopback, at `control_period` seconds per tick,
    /// with episodes of at most `episode_timeout` seconds, sharing `key`
    /// with the driver.
    pub fn from_settings(
        em: &EmulatorSettings,
        control_period: f64,
        episode_timeout: f64,
        key: Option<LinkKey>,
    ) -> Self {
        Self {
            bind: SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), em.port),
            allow_non_loopback: false,
            control_period,
            episode_timeout,
            latency: Duration::from_secs_f64(em.latency_ms / 1000.0),
            jitter: Duration::from_secs_f64(em.jitter_ms / 1000.0),
            loss: em.loss,
            watchdog_cycles: em.watchdog_cycles,
            seed: em.seed,
            key,
        }
    }

    /// An emulator on an ephemeral loopback port at `control_period`
    /// seconds per tick: no latency, jitter or loss, hour-long episodes, a
    /// 10-period watchdog, no key (tests, benches, tools).
    pub fn loopback(control_period: f64) -> Self {
        Self {
            bind: SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), 0),
            allow_non_loopback: false,
            control_period,
            episode_timeout: 3600.0,
            latency: Duration::ZERO,
            jitter: Duration::ZERO,
            loss: 0.0,
            watchdog_cycles: 10,
            seed: 0,
            key: None,
        }
    }

    /// The watchdog's patience.
    pub fn watchdog(&self) -> Duration {
        Duration::from_secs_f64(self.control_period * f64::from(self.watchdog_cycles))
    }

    /// Refuses a bind address off loopback unless allowed and keyed.
    pub fn check(&self) -> Result<(), HardwareError> {
        let allowed = self.allow_non_loopback && self.key.is_some();
        check_loopback("emulator bind address", self.bind, allowed)
    }
}

fn check_loopback(
    field: &'static str,
    addr: SocketAddr,
    allowed: bool,
) -> Result<(), HardwareError> {
    if allowed || addr.ip().is_loopback() {
        Ok(())
    } else {
        Err(HardwareError::NonLoopback { field, addr })
    }
}
