//! `[console]`: whether the console runs, where it listens and how often
//! the page is sent a frame.

use std::net::SocketAddr;

use serde::{Deserialize, Serialize};
use teleop_stage_kit::InvalidSetting;
use teleop_stage_kit::settings::check_range;

/// `[console]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct ConsoleSettings {
    /// Whether the launcher starts the console.
    pub enabled: bool,
    /// Address the web server listens on. Loopback by default: the console
    /// takes controls, so opening it to a network (`0.0.0.0:8640`) lets
    /// anyone on that network change gamma; do it on a network you trust.
    pub bind: String,
    /// Frames a second sent to each page (the scene and the figures).
    pub frame_rate_hz: f64,
}

impl Default for ConsoleSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            bind: "127.0.0.1:8640".to_owned(),
            frame_rate_hz: 30.0,
        }
    }
}

impl ConsoleSettings {
    /// The address to listen on.
    pub fn address(&self) -> Result<SocketAddr, InvalidSetting> {
        self.bind.parse().map_err(|e| {
            InvalidSetting::new(
                "console.bind",
                format!(
                    "{:?} is not an address and port ({e}); e.g. 127.0.0.1:8640",
                    self.bind
                ),
            )
        })
    }

    /// The address parses and the frame rate is one a browser can show.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        self.address()?;
        check_range("console.frame-rate-hz", self.frame_rate_hz, 1.0..=120.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_bind_loopback_and_bad_values_are_refused_by_name() {
        let s = ConsoleSettings::default();
        assert!(s.validate().is_ok());
        assert!(s.address().expect("address").ip().is_loopback());
        let bad = ConsoleSettings {
            bind: "localhost".to_owned(),
            ..ConsoleSettings::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "console.bind");
        let slow = ConsoleSettings {
            frame_rate_hz: 0.0,
            ..ConsoleSettings::default()
        };
        assert_eq!(slow.validate().unwrap_err().field, "console.frame-rate-hz");
    }
}
