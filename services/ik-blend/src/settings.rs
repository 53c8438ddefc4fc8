//! `[ik-blend]`: the safety stage's per-tick limits and how the hand's
//! orientation is mapped.

use serde::{Deserialize, Serialize};
use teleop_stage_kit::InvalidSetting;

use crate::{OrientationMapping, Retargeting, SafetyLimits};

/// `[ik-blend]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct IkBlendSettings {
    /// Largest joint change per tick, as a fraction of the joint's velocity
    /// limit times the tick period (1.0 = the full velocity limit).
    pub max_velocity_fraction: f64,
    /// Largest gripper width change per second (m/s).
    pub gripper_speed: f64,
    /// `"relative"` (the TCP turns by the hand's turn each tick, the
    /// default) or `"absolute"` (the TCP turns to the hand's orientation):
    /// see [`crate::retarget`].
    pub orientation: OrientationMapping,
}

impl Default for IkBlendSettings {
    fn default() -> Self {
        Self {
            max_velocity_fraction: 0.5,
            gripper_speed: 0.1,
            orientation: OrientationMapping::Relative,
        }
    }
}

impl IkBlendSettings {
    /// Checks the fraction, (0, 1], and the gripper speed, (0, 0.2] m/s.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let fraction = self.max_velocity_fraction;
        if !(fraction.is_finite() && fraction > 0.0 && fraction <= 1.0) {
            return Err(InvalidSetting::new(
                "ik-blend.max-velocity-fraction",
                format!("{fraction} is outside (0, 1]"),
            ));
        }
        let speed = self.gripper_speed;
        if !(speed.is_finite() && speed > 0.0 && speed <= 0.2) {
            return Err(InvalidSetting::new(
                "ik-blend.gripper-speed",
                format!("{speed} is outside (0, 0.2] m/s"),
            ));
        }
        Ok(())
    }

    /// The retargeting of the surrogate's and the devices' base frame with
    /// this orientation mapping.
    pub fn retargeting(&self) -> Retargeting {
        Retargeting {
            orientation: self.orientation,
            ..Retargeting::default()
        }
    }

    /// The per-tick limits at `period` seconds per tick.
    pub fn limits(&self, period: f64) -> SafetyLimits {
        SafetyLimits::for_period(period, self.max_velocity_fraction, self.gripper_speed)
    }
}
