//! `[driver]`: which driver runs the robot, and the episode timeout.

use serde::{Deserialize, Serialize};
use teleop_stage_kit::InvalidSetting;

/// Which driver process runs the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DriverSetting {
    /// The rapier3d simulation.
    #[default]
    Sim,
    /// A robot controller over UDP (`[hardware]`): a real arm, or
    /// `teleop-robot-emulator` (`[emulator]`).
    Hardware,
}

/// `[driver]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct DriverSettings {
    /// Which driver.
    pub kind: DriverSetting,
    /// Simulated seconds before an episode times out.
    pub episode_timeout_s: f64,
}

impl Default for DriverSettings {
    fn default() -> Self {
        Self {
            kind: DriverSetting::Sim,
            episode_timeout_s: 30.0,
        }
    }
}

impl DriverSettings {
    /// Checks the episode timeout: (0, 3600] seconds.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let timeout = self.episode_timeout_s;
        if timeout.is_finite() && timeout > 0.0 && timeout <= 3600.0 {
            Ok(())
        } else {
            Err(InvalidSetting::new(
                "driver.episode-timeout-s",
                format!("{timeout} is outside (0, 3600]"),
            ))
        }
    }
}
