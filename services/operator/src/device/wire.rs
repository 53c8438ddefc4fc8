//! The JSON a device source sends (the console's page over its WebSocket,
//! an external tracker over UDP), read into a [`DeviceSample`]. One schema
//! for both:
//!
//! ```json
//! {"type": "device", "device": "keyboard", "clutch": true,
//!  "linear": [1, 0, 0], "angular": [0, 0, 0], "grip": 0.0}
//! {"type": "device", "device": "external", "clutch": true,
//!  "position": [0.1, 0.0, 0.3], "orientation": [0, 0, 0, 1], "grip": 0.2,
//!  "fingertips": [15 numbers: first, middle, ring, little, thumb; m]}
//! ```
//!
//! `keyboard` and `gamepad` are velocity devices (`linear`, `angular`,
//! each in [-1, 1] of the bridge's top speed); `xr-hand`,
//! `xr-controller` and `external` are pose devices (`position` in metres,
//! `orientation` a unit quaternion x, y, z, w, in the device's own frame).
//! Only the shape is checked here; the ranges are the bridge's.

use serde::Deserialize;
use shared_types::{DeviceKind, DeviceMode, DeviceSample, FINGERTIP_VALUES};

/// Longest message a device source may send (bytes).
pub const MAX_DEVICE_MESSAGE: usize = 2048;

#[derive(Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
struct Wire {
    #[serde(rename = "type")]
    kind: String,
    device: String,
    #[serde(default)]
    clutch: bool,
    #[serde(default)]
    linear: Option<[f32; 3]>,
    #[serde(default)]
    angular: Option<[f32; 3]>,
    #[serde(default)]
    position: Option<[f32; 3]>,
    #[serde(default)]
    orientation: Option<[f32; 4]>,
    #[serde(default)]
    grip: f32,
    #[serde(default)]
    fingertips: Option<Vec<f32>>,
}

/// Why a message is not a device sample.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// Longer than [`MAX_DEVICE_MESSAGE`].
    #[error("message of {0} bytes is longer than {MAX_DEVICE_MESSAGE}")]
    TooLong(usize),
    /// Not the schema.
    #[error("not a device message: {0}")]
    Malformed(String),
}

fn device_kind(name: &str) -> Option<DeviceKind> {
    [
        DeviceKind::Keyboard,
        DeviceKind::Gamepad,
        DeviceKind::XrHand,
        DeviceKind::XrController,
        DeviceKind::External,
    ]
    .into_iter()
    .find(|k| k.name() == name)
}

/// Reads `text` as the sample of device `device`, numbered `sequence`,
/// received at `received_ns`.
pub fn parse(
    text: &str,
    device: u32,
    sequence: u64,
    received_ns: u64,
) -> Result<DeviceSample, WireError> {
    if text.len() > MAX_DEVICE_MESSAGE {
        return Err(WireError::TooLong(text.len()));
    }
    let w: Wire = serde_json::from_str(text).map_err(|e| WireError::Malformed(e.to_string()))?;
    if w.kind != "device" {
        return Err(WireError::Malformed(format!(
            "type {:?} is not \"device\"",
            w.kind
        )));
    }
    let kind = device_kind(&w.device)
        .ok_or_else(|| WireError::Malformed(format!("unknown device {:?}", w.device)))?;
    let velocity = matches!(kind, DeviceKind::Keyboard | DeviceKind::Gamepad);
    let mut sample = DeviceSample {
        sequence,
        received_ns,
        device,
        kind: kind as u32,
        clutch: u32::from(w.clutch),
        grip: w.grip,
        ..DeviceSample::default()
    };
    if velocity {
        sample.mode = DeviceMode::Velocity as u32;
        sample.linear = w.linear.unwrap_or([0.0; 3]);
        sample.angular = w.angular.unwrap_or([0.0; 3]);
    } else {
        sample.mode = DeviceMode::Pose as u32;
        sample.position = w
            .position
            .ok_or_else(|| WireError::Malformed(format!("a {} sends its position", w.device)))?;
        sample.orientation = w.orientation.unwrap_or([0.0, 0.0, 0.0, 1.0]);
        if let Some(tips) = w.fingertips {
            if tips.len() != FINGERTIP_VALUES {
                return Err(WireError::Malformed(format!(
                    "{} fingertip values, not {FINGERTIP_VALUES}",
                    tips.len()
                )));
            }
            sample.fingertips.copy_from_slice(&tips);
            sample.has_fingertips = 1;
        }
    }
    Ok(sample)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keyboard_and_tracker_messages_become_samples() {
        let k = parse(
            r#"{"type":"device","device":"keyboard","clutch":true,"linear":[1,0,-0.5],"grip":1}"#,
            3,
            7,
            99,
        )
        .expect("keyboard");
        assert_eq!((k.device, k.sequence, k.received_ns), (3, 7, 99));
        assert_eq!(k.mode, DeviceMode::Velocity as u32);
        assert_eq!((k.clutch, k.linear, k.grip), (1, [1.0, 0.0, -0.5], 1.0));
        let tips = vec![0.01f32; 15];
        let text = serde_json::json!({"type": "device", "device": "external", "clutch": true,
            "position": [0.1, 0.2, 0.3], "orientation": [0, 0, 0, 1], "fingertips": tips})
        .to_string();
        let e = parse(&text, 1, 1, 0).expect("external");
        assert_eq!(e.mode, DeviceMode::Pose as u32);
        assert_eq!((e.position, e.has_fingertips), ([0.1, 0.2, 0.3], 1));
    }

    #[test]
    fn anything_else_is_refused() {
        for bad in [
            "",
            "{",
            r#"{"type":"device"}"#,
            r#"{"type":"device","device":"joystick"}"#,
            r#"{"type":"set-gamma","device":"keyboard"}"#,
            r#"{"type":"device","device":"keyboard","linear":[1,0]}"#,
            r#"{"type":"device","device":"keyboard","linear":"fast"}"#,
            r#"{"type":"device","device":"keyboard","speed":3}"#,
            r#"{"type":"device","device":"external","clutch":true}"#,
            r#"{"type":"device","device":"external","position":[0,0,0],"fingertips":[1,2]}"#,
        ] {
            assert!(parse(bad, 0, 0, 0).is_err(), "{bad}");
        }
        let long = format!(
            r#"{{"type":"device","device":"keyboard","x":"{}"}}"#,
            "a".repeat(3000)
        );
        assert!(matches!(parse(&long, 0, 0, 0), Err(WireError::TooLong(_))));
    }
}
