//! What a page may ask of the console, checked before anything acts on it:
//! one JSON object of a known type, short, with values in range, at a
//! limited rate. Anything else is dropped and counted, and nothing moves.

use serde::Deserialize;
use shared_types::is_valid_gamma;

/// Longest message a page may send (bytes).
pub const MAX_MESSAGE_BYTES: usize = 1024;
/// Controls a page may send per second; more are dropped.
pub const MAX_CONTROLS_PER_SECOND: u32 = 20;

/// A control a page asked for, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Control {
    /// Set gamma to this (in [0, 1]), as `teleop set-gamma` does.
    SetGamma(f32),
}

/// Why a message from a page was dropped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DropReason {
    /// Longer than [`MAX_MESSAGE_BYTES`].
    #[error("message of {0} bytes is longer than {MAX_MESSAGE_BYTES}")]
    TooLong(usize),
    /// Not a JSON object of a known type with the fields it takes.
    #[error("not a control message: {0}")]
    Malformed(String),
    /// A value out of its range.
    #[error("{0}")]
    OutOfRange(String),
    /// Binary, or a frame of no use.
    #[error("binary frames are not controls")]
    Binary,
    /// More than [`MAX_CONTROLS_PER_SECOND`].
    #[error("more than {MAX_CONTROLS_PER_SECOND} controls a second")]
    RateLimited,
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
enum Wire {
    SetGamma { gamma: f64 },
}

/// Reads one text message from a page.
pub fn parse(text: &str) -> Result<Control, DropReason> {
    if text.len() > MAX_MESSAGE_BYTES {
        return Err(DropReason::TooLong(text.len()));
    }
    let wire: Wire =
        serde_json::from_str(text).map_err(|e| DropReason::Malformed(e.to_string()))?;
    match wire {
        Wire::SetGamma { gamma } => {
            let g = gamma as f32;
            if is_valid_gamma(g) {
                Ok(Control::SetGamma(g))
            } else {
                Err(DropReason::OutOfRange(format!(
                    "gamma {gamma} is outside [0, 1]"
                )))
            }
        }
    }
}

/// At most [`MAX_CONTROLS_PER_SECOND`] controls in any second, per page.
#[derive(Debug, Default)]
pub struct RateLimit {
    window_start_ns: u64,
    in_window: u32,
}

impl RateLimit {
    /// Whether a control arriving at `now_ns` may pass.
    pub fn allow(&mut self, now_ns: u64) -> bool {
        if now_ns.saturating_sub(self.window_start_ns) >= 1_000_000_000 {
            self.window_start_ns = now_ns;
            self.in_window = 0;
        }
        self.in_window += 1;
        self.in_window <= MAX_CONTROLS_PER_SECOND
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gamma_in_range_is_a_control() {
        assert_eq!(
            parse(r#"{"type":"set-gamma","gamma":0.5}"#),
            Ok(Control::SetGamma(0.5))
        );
        assert_eq!(
            parse(r#"{"type":"set-gamma","gamma":1}"#),
            Ok(Control::SetGamma(1.0))
        );
    }

    #[test]
    fn hostile_and_malformed_messages_are_dropped_with_a_reason() {
        for bad in [
            "",
            "not json",
            "[1,2,3]",
            r#"{"type":"set-gamma"}"#,
            r#"{"type":"set-gamma","gamma":"0.5"}"#,
            r#"{"type":"set-gamma","gamma":0.5,"extra":1}"#,
            r#"{"type":"launch-missiles"}"#,
            r#"{"gamma":0.5}"#,
        ] {
            assert!(
                matches!(parse(bad), Err(DropReason::Malformed(_))),
                "{bad}: {:?}",
                parse(bad)
            );
        }
        for out in [-0.1, 1.5, 1e300] {
            let text = format!(r#"{{"type":"set-gamma","gamma":{out}}}"#);
            assert!(
                matches!(parse(&text), Err(DropReason::OutOfRange(_))),
                "{text}"
            );
        }
        let long = format!(
            r#"{{"type":"set-gamma","gamma":0.5,"x":"{}"}}"#,
            "a".repeat(2000)
        );
        assert!(matches!(parse(&long), Err(DropReason::TooLong(_))));
    }

    #[test]
    fn the_rate_limit_passes_twenty_a_second() {
        let mut limit = RateLimit::default();
        let passed = (0..100u64)
            .filter(|i| limit.allow(1_000_000_000 + i * 5_000_000))
            .count();
        assert_eq!(passed, MAX_CONTROLS_PER_SECOND as usize);
        assert!(limit.allow(2_100_000_000), "a new second");
    }
}
