//! What a person's input device reports, as the console (or another
//! device source) hands it to the operator stage's device bridge, which
//! checks it and turns it into the [`crate::OperatorInput`] of each tick.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use crate::messages::{FINGERTIP_VALUES, UnknownDiscriminant};

wire_enum! {
    /// The device a sample comes from.
    DeviceKind {
        /// A keyboard: velocities while keys are held.
        Keyboard = 0 => "keyboard",
        /// A gamepad (the browser's Gamepad API): sticks and buttons.
        Gamepad = 1 => "gamepad",
        /// Tracked hands (WebXR hand tracking): wrist pose and fingertips.
        XrHand = 2 => "xr-hand",
        /// A tracked controller (WebXR): its pose and trigger.
        XrController = 3 => "xr-controller",
        /// An external tracker over UDP (a MediaPipe or Leap Motion script).
        External = 4 => "external",
    }
}

wire_enum! {
    /// How a sample moves the robot.
    DeviceMode {
        /// `linear` and `angular` are velocities (a fraction of the
        /// bridge's top speed, each in [-1, 1]) while `clutch` is held.
        Velocity = 0 => "velocity",
        /// `position` and `orientation` are the device's pose; while
        /// `clutch` is held the robot follows its motion from where the
        /// clutch engaged (clutched relative motion).
        Pose = 1 => "pose",
    }
}

/// One report of a device.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | sequence | u64 (increasing per device) |
/// | 8 | received_ns | u64 (monotonic, when the bridge's source got it) |
/// | 16 | device | u32 (an id per device: one drives at a time) |
/// | 20 | kind | u32 ([`DeviceKind`]) |
/// | 24 | mode | u32 ([`DeviceMode`]) |
/// | 28 | clutch | u32 (1 while engaged) |
/// | 32 | linear | [f32; 3] (velocity mode, base frame, each in [-1, 1]) |
/// | 44 | angular | [f32; 3] (velocity mode, about base x, y, z) |
/// | 56 | position | [f32; 3] (pose mode, m, the device's frame) |
/// | 68 | orientation | [f32; 4] (pose mode, x, y, z, w) |
/// | 84 | grip | f32 (0 open .. 1 closed) |
/// | 88 | fingertips | [f32; 15] (pose mode with tracked hands: m, device frame; zero otherwise) |
/// | 148 | has_fingertips | u32 (1 when `fingertips` is set) |
///
/// Size 152, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.DeviceSample.v1"))]
#[repr(C)]
pub struct DeviceSample {
    /// Sequence number, increasing per device.
    pub sequence: u64,
    /// When the bridge's source received it (monotonic ns).
    pub received_ns: u64,
    /// The device's id.
    pub device: u32,
    /// Its [`DeviceKind`].
    pub kind: u32,
    /// Its [`DeviceMode`].
    pub mode: u32,
    /// 1 while the clutch is engaged (the robot follows).
    pub clutch: u32,
    /// Velocity mode: translation, each in [-1, 1].
    pub linear: [f32; 3],
    /// Velocity mode: rotation about the base axes, each in [-1, 1].
    pub angular: [f32; 3],
    /// Pose mode: the device's position (m).
    pub position: [f32; 3],
    /// Pose mode: the device's orientation.
    pub orientation: [f32; 4],
    /// Hand closure: 0 open, 1 closed.
    pub grip: f32,
    /// Pose mode with tracked hands: the fingertips (m, device frame).
    pub fingertips: [f32; FINGERTIP_VALUES],
    /// 1 when `fingertips` holds tracked fingertips.
    pub has_fingertips: u32,
}

impl Default for DeviceSample {
    fn default() -> Self {
        Self {
            sequence: 0,
            received_ns: 0,
            device: 0,
            kind: DeviceKind::Keyboard as u32,
            mode: DeviceMode::Velocity as u32,
            clutch: 0,
            linear: [0.0; 3],
            angular: [0.0; 3],
            position: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
            grip: 0.0,
            fingertips: [0.0; FINGERTIP_VALUES],
            has_fingertips: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};

    #[test]
    fn the_layout_is_as_documented() {
        assert_eq!(
            (size_of::<DeviceSample>(), align_of::<DeviceSample>()),
            (152, 8)
        );
        assert_eq!(offset_of!(DeviceSample, linear), 32);
        assert_eq!(offset_of!(DeviceSample, position), 56);
        assert_eq!(offset_of!(DeviceSample, grip), 84);
        assert_eq!(offset_of!(DeviceSample, fingertips), 88);
        assert_eq!(offset_of!(DeviceSample, has_fingertips), 148);
        assert_eq!(DeviceKind::try_from(2), Ok(DeviceKind::XrHand));
        assert!(DeviceMode::try_from(2).is_err());
    }
}
