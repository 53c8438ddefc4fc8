//! `[console]`: whether the console runs, where it listens, how often the
//! page is sent a frame, and whether a page needs the run's secret and TLS.

use std::net::SocketAddr;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use teleop_stage_kit::InvalidSetting;
use teleop_stage_kit::settings::check_range;

use crate::tls::{CertificateSource, TlsSetupError};

/// `[console]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct ConsoleSettings {
    /// Whether the launcher starts the console.
    pub enabled: bool,
    /// Address the web server listens on. Loopback by default; any other
    /// address (`0.0.0.0:8640` for a headset across the room) needs
    /// `login` and `tls`, since the console moves the robot.
    pub bind: String,
    /// Frames a second sent to each page (the scene and the figures).
    pub frame_rate_hz: f64,
    /// Whether a page needs the run's secret (exchanged once for a session
    /// cookie) before it may read or control anything.
    pub login: bool,
    /// A file holding the secret (at least 16 characters); none: the
    /// launcher makes one per run, prints it once and keeps it in the run
    /// directory's `console-secret`, readable by its owner only.
    pub secret_file: Option<PathBuf>,
    /// Whether the console serves HTTPS (a headset's browser opens WebXR on
    /// a secure context only).
    pub tls: bool,
    /// The certificate (PEM) to serve; none: a self-signed one, made on
    /// first use and kept for this host (`~/.local/share/teleop/console-tls`).
    pub tls_cert: Option<PathBuf>,
    /// The certificate's private key (PEM); with `tls-cert` only.
    pub tls_key: Option<PathBuf>,
}

impl Default for ConsoleSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            bind: "127.0.0.1:8640".to_owned(),
            frame_rate_hz: 30.0,
            login: false,
            secret_file: None,
            tls: false,
            tls_cert: None,
            tls_key: None,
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

    /// Where the TLS certificate comes from, when the console serves TLS.
    pub fn certificate(&self) -> Result<Option<CertificateSource>, TlsSetupError> {
        if !self.tls {
            return Ok(None);
        }
        Ok(Some(match (&self.tls_cert, &self.tls_key) {
            (Some(cert), Some(key)) => CertificateSource::Files {
                cert: cert.clone(),
                key: key.clone(),
            },
            _ => CertificateSource::kept_for_this_host()?,
        }))
    }

    /// The address parses, the frame rate is one a browser can show, a
    /// certificate comes with its key, and an address beyond this host has
    /// the login and TLS.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let address = self.address()?;
        check_range("console.frame-rate-hz", self.frame_rate_hz, 1.0..=120.0)?;
        if self.tls_cert.is_some() != self.tls_key.is_some() {
            return Err(InvalidSetting::new(
                "console.tls-cert",
                "console.tls-cert and console.tls-key come together (or neither, for a self-signed certificate)",
            ));
        }
        if self.tls_cert.is_some() && !self.tls {
            return Err(InvalidSetting::new(
                "console.tls",
                "console.tls-cert is set but console.tls is false; set console.tls = true",
            ));
        }
        if self.secret_file.is_some() && !self.login {
            return Err(InvalidSetting::new(
                "console.login",
                "console.secret-file is set but console.login is false; set console.login = true",
            ));
        }
        if !address.ip().is_loopback() && (!self.login || !self.tls) {
            return Err(InvalidSetting::new(
                "console.bind",
                format!(
                    "{address} is reachable beyond this host, and the console moves the robot: \
                     set console.login = true and console.tls = true to bind it there"
                ),
            ));
        }
        Ok(())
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

    #[test]
    fn a_console_beyond_loopback_needs_the_login_and_tls() {
        let open = ConsoleSettings {
            bind: "0.0.0.0:8640".to_owned(),
            ..ConsoleSettings::default()
        };
        let err = open.validate().unwrap_err();
        assert_eq!(err.field, "console.bind");
        assert!(err.to_string().contains("console.login"), "{err}");
        let login_only = ConsoleSettings {
            login: true,
            ..open.clone()
        };
        assert_eq!(login_only.validate().unwrap_err().field, "console.bind");
        let safe = ConsoleSettings {
            login: true,
            tls: true,
            ..open
        };
        assert!(safe.validate().is_ok());
        let half = ConsoleSettings {
            tls: true,
            tls_cert: Some("cert.pem".into()),
            ..ConsoleSettings::default()
        };
        assert_eq!(half.validate().unwrap_err().field, "console.tls-cert");
        let unused = ConsoleSettings {
            secret_file: Some("secret".into()),
            ..ConsoleSettings::default()
        };
        assert_eq!(unused.validate().unwrap_err().field, "console.login");
    }
}
