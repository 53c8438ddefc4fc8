//! What a page may ask of the console, checked before anything acts on it:
//! one JSON object of a known type, short, with values in range, at a
//! limited rate. Anything else is dropped and counted, and nothing moves.

use serde::Deserialize;
use shared_types::{DeviceSample, RunAction, is_valid_gamma};
use teleop_operator::device::wire::{MAX_DEVICE_MESSAGE, WireError};

/// Longest message a page may send (bytes).
pub const MAX_MESSAGE_BYTES: usize = 1024;
/// Controls a page may send per second; more are dropped.
pub const MAX_CONTROLS_PER_SECOND: u32 = 20;

/// Device messages a page may send per second (a 60 Hz display's worth,
/// twice); more are dropped. The operator's bridge has its own limit.
pub const MAX_DEVICE_MESSAGES_PER_SECOND: u32 = 120;

/// A control a page asked for, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Control {
    /// Set gamma to this (in [0, 1]), as `teleop set-gamma` does.
    SetGamma(f32),
    /// A device report (keyboard, gamepad, headset) for the operator's
    /// device bridge, which checks its values.
    Device(DeviceSample),
    /// Pause, resume, reset or skip, as `teleop control` does.
    Run(RunAction),
}

/// What a page's message is, by its `type`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MessageKind {
    /// `set-gamma`, `run` (and anything that is not a device report).
    Control,
    /// `device`.
    Device,
}

#[derive(Deserialize)]
struct TypeOnly<'a> {
    #[serde(rename = "type", borrow)]
    kind: Option<&'a str>,
}

/// The kind of `text` (a device report or a control), for its rate limit.
pub fn kind(text: &str) -> MessageKind {
    let device = text.len() <= MAX_DEVICE_MESSAGE
        && serde_json::from_str::<TypeOnly<'_>>(text)
            .ok()
            .and_then(|t| t.kind)
            == Some("device");
    if device {
        MessageKind::Device
    } else {
        MessageKind::Control
    }
}

/// Reads one message from a page that `kind` calls a device report, as
/// the sample of device `device` numbered `sequence`, received at `now_ns`.
pub fn parse_device(
    text: &str,
    device: u32,
    sequence: u64,
    now_ns: u64,
) -> Result<Control, DropReason> {
    match teleop_operator::device::wire::parse(text, device, sequence, now_ns) {
        Ok(sample) => Ok(Control::Device(sample)),
        Err(WireError::TooLong(n)) => Err(DropReason::TooLong(n)),
        Err(WireError::Malformed(why)) => Err(DropReason::Malformed(why)),
    }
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
    Run { action: RunWire },
}

#[derive(Deserialize)]
#[serde(rename_all = "kebab-case")]
enum RunWire {
    Pause,
    Resume,
    Reset,
    Skip,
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
        Wire::Run { action } => Ok(Control::Run(match action {
            RunWire::Pause => RunAction::Pause,
            RunWire::Resume => RunAction::Resume,
            RunWire::Reset => RunAction::ResetEpisode,
            RunWire::Skip => RunAction::SkipEpisode,
        })),
    }
}

/// At most `per_second` messages in any second.
#[derive(Debug)]
pub struct RateLimit {
    per_second: u32,
    window_start_ns: u64,
    in_window: u32,
}

impl Default for RateLimit {
    fn default() -> Self {
        Self::per_second(MAX_CONTROLS_PER_SECOND)
    }
}

impl RateLimit {
    /// A limit of `per_second` messages a second.
    pub fn per_second(per_second: u32) -> Self {
        Self {
            per_second,
            window_start_ns: 0,
            in_window: 0,
        }
    }

    /// Whether a message arriving at `now_ns` may pass.
    pub fn allow(&mut self, now_ns: u64) -> bool {
        if now_ns.saturating_sub(self.window_start_ns) >= 1_000_000_000 {
            self.window_start_ns = now_ns;
            self.in_window = 0;
        }
        self.in_window += 1;
        self.in_window <= self.per_second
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
    fn pause_resume_reset_and_skip_are_controls() {
        for (text, action) in [
            ("pause", RunAction::Pause),
            ("resume", RunAction::Resume),
            ("reset", RunAction::ResetEpisode),
            ("skip", RunAction::SkipEpisode),
        ] {
            let message = format!(r#"{{"type":"run","action":"{text}"}}"#);
            assert_eq!(parse(&message), Ok(Control::Run(action)));
        }
        for bad in [
            r#"{"type":"run"}"#,
            r#"{"type":"run","action":"stop"}"#,
            r#"{"type":"run","action":"pause","episode":3}"#,
        ] {
            assert!(matches!(parse(bad), Err(DropReason::Malformed(_))), "{bad}");
        }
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
    fn device_reports_are_told_from_controls_and_read_as_samples() {
        let text = r#"{"type":"device","device":"keyboard","clutch":true,"linear":[1,0,0]}"#;
        assert_eq!(kind(text), MessageKind::Device);
        assert_eq!(
            kind(r#"{"type":"set-gamma","gamma":0.5}"#),
            MessageKind::Control
        );
        assert_eq!(kind("garbage"), MessageKind::Control);
        match parse_device(text, 3, 9, 100) {
            Ok(Control::Device(s)) => assert_eq!((s.device, s.sequence, s.linear[0]), (3, 9, 1.0)),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            parse_device(r#"{"type":"device","device":"mouse"}"#, 1, 1, 0),
            Err(DropReason::Malformed(_))
        ));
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
