//! `[hardware]` (how the driver reaches the robot controller) and
//! `[emulator]` (the controller `teleop-robot-emulator` plays).

use std::net::SocketAddr;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use teleop_stage_kit::InvalidSetting;

use crate::auth::{KeyError, LinkKey};

/// `[hardware]`: how the hardware driver reaches the robot controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct HardwareSettings {
    /// The controller's UDP address (`IP:port`).
    pub controller: SocketAddr,
    /// The driver's own UDP address (`IP:port`; port 0 picks a free one).
    pub bind: SocketAddr,
    /// How long a control period waits for the controller's state (ms)
    /// before it reuses the last one and counts a watchdog miss. Keep it
    /// below the tick period in fixed-rate mode.
    pub state_timeout_ms: f64,
    /// How long a reset waits for the controller's acknowledgement (ms).
    pub reset_timeout_ms: u64,
    /// Allow `controller` and `bind` off loopback (a robot on the network;
    /// needs `key-file`).
    pub allow_non_loopback: bool,
    /// The key the driver and the controller share (64 hex digits in a
    /// file only its owner can read): every datagram then carries an
    /// HMAC-SHA256 tag. Without it, datagrams are plain and loopback only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub key_file: Option<PathBuf>,
}

impl Default for HardwareSettings {
    fn default() -> Self {
        Self {
            controller: SocketAddr::from(([127, 0, 0, 1], 49200)),
            bind: SocketAddr::from(([127, 0, 0, 1], 0)),
            state_timeout_ms: 10.0,
            reset_timeout_ms: 2000,
            allow_non_loopback: false,
            key_file: None,
        }
    }
}

impl HardwareSettings {
    /// Addresses on loopback unless allowed off it with a key, a usable
    /// key file, a concrete controller address, timeouts in range.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let key = self
            .key()
            .map_err(|e| InvalidSetting::new("hardware.key-file", e.to_string()))?;
        for (field, addr) in [
            ("hardware.controller", self.controller),
            ("hardware.bind", self.bind),
        ] {
            if addr.ip().is_loopback() {
                continue;
            }
            if !self.allow_non_loopback {
                return Err(InvalidSetting::new(
                    field,
                    format!(
                        "{addr} is not a loopback address; set hardware.allow-non-loopback = true (and hardware.key-file) to reach a robot on the network"
                    ),
                ));
            }
            if key.is_none() {
                return Err(InvalidSetting::new(
                    field,
                    format!(
                        "{addr} is off loopback and the link has no key: set hardware.key-file, so datagrams are authenticated"
                    ),
                ));
            }
        }
        if self.controller.port() == 0 || self.controller.ip().is_unspecified() {
            return Err(InvalidSetting::new(
                "hardware.controller",
                format!("{} needs a concrete IP and a port", self.controller),
            ));
        }
        let state = self.state_timeout_ms;
        if !(state.is_finite() && state > 0.0 && state <= 10_000.0) {
            return Err(InvalidSetting::new(
                "hardware.state-timeout-ms",
                format!("{state} is outside (0, 10000]"),
            ));
        }
        if !(1..=60_000).contains(&self.reset_timeout_ms) {
            return Err(InvalidSetting::new(
                "hardware.reset-timeout-ms",
                format!("{} is outside 1..=60000", self.reset_timeout_ms),
            ));
        }
        Ok(())
    }

    /// The key of `key-file`, read and checked (None without one).
    pub fn key(&self) -> Result<Option<LinkKey>, KeyError> {
        self.key_file.as_deref().map(LinkKey::load).transpose()
    }
}

/// `[emulator]`: the robot controller `teleop-robot-emulator` plays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct EmulatorSettings {
    /// Whether the launcher starts the emulator with the group (before the
    /// drivers, so `teleop swap-driver hardware` finds a robot).
    pub enabled: bool,
    /// UDP port it listens on (loopback).
    pub port: u16,
    /// Delay from a command's arrival to the state reply (ms).
    pub latency_ms: f64,
    /// Uniform extra delay in [0, jitter-ms] on each reply (ms).
    pub jitter_ms: f64,
    /// Probability of losing a packet, each direction, in [0, 1).
    pub loss: f64,
    /// Control periods without a valid command before the safety stop.
    pub watchdog_cycles: u32,
    /// Seed of the jitter and the losses.
    pub seed: u64,
}

impl Default for EmulatorSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            port: 49200,
            latency_ms: 0.5,
            jitter_ms: 0.1,
            loss: 0.0,
            watchdog_cycles: 10,
            seed: 0,
        }
    }
}

impl EmulatorSettings {
    /// Delays, loss and the watchdog within sane ranges.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        if self.port == 0 {
            return Err(InvalidSetting::new("emulator.port", "must be 1..=65535"));
        }
        for (field, ms) in [
            ("emulator.latency-ms", self.latency_ms),
            ("emulator.jitter-ms", self.jitter_ms),
        ] {
            teleop_stage_kit::settings::check_range(field, ms, 0.0..=1000.0)?;
        }
        if !(self.loss.is_finite() && (0.0..1.0).contains(&self.loss)) {
            return Err(InvalidSetting::new(
                "emulator.loss",
                format!("{} is outside [0, 1)", self.loss),
            ));
        }
        if !(1..=10_000).contains(&self.watchdog_cycles) {
            return Err(InvalidSetting::new(
                "emulator.watchdog-cycles",
                format!("{} is outside 1..=10000", self.watchdog_cycles),
            ));
        }
        Ok(())
    }

    /// The longest delay before a state reply (ms): latency plus jitter.
    pub fn reply_delay_ms(&self) -> f64 {
        self.latency_ms + self.jitter_ms
    }
}
