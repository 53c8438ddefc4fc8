//! `[operator]`: which surrogate operator drives the robot.

use serde::{Deserialize, Serialize};
use teleop_runtime::InvalidSetting;

/// How skilled the surrogate operator is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OperatorSkill {
    /// Smooth, accurate, quick to react.
    #[default]
    Skilled,
    /// Noisy, laggy, hesitant, overshoots, sometimes wrong.
    Unskilled,
}

impl OperatorSkill {
    /// The kebab-case name.
    pub const fn name(self) -> &'static str {
        match self {
            OperatorSkill::Skilled => "skilled",
            OperatorSkill::Unskilled => "unskilled",
        }
    }

    /// The skill named `name` (`skilled`, `unskilled`): what the command
    /// lines take.
    pub fn parse(name: &str) -> Result<Self, String> {
        [OperatorSkill::Skilled, OperatorSkill::Unskilled]
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| format!("unknown operator {name:?} (skilled, unskilled)"))
    }
}

/// Who operates: the surrogate or a person's device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OperatorInputSource {
    /// The surrogate operator of `profile`'s skill.
    #[default]
    Surrogate,
    /// A person: the console's keyboard, gamepad or headset, or an external
    /// tracker over UDP, through the device bridge.
    Device,
    /// Another program publishes `OperatorInput` itself (a tracker script
    /// through the Python client): the group runs no operator process, and
    /// the clock's first tick waits for that publisher.
    External,
}

/// `[operator]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct OperatorSettings {
    /// Surrogate skill.
    pub profile: OperatorSkill,
    /// Who operates (`device`: a person, through the device bridge;
    /// `external`: another program's `OperatorInput`).
    pub source: OperatorInputSource,
    /// With `source = "device"`: where the bridge takes JSON datagrams from
    /// external trackers (loopback by default; "" takes none).
    pub device_udp: String,
}

impl Default for OperatorSettings {
    fn default() -> Self {
        Self {
            profile: OperatorSkill::default(),
            source: OperatorInputSource::default(),
            device_udp: "127.0.0.1:8641".to_owned(),
        }
    }
}

impl OperatorSettings {
    /// The settings of a surrogate of `skill`.
    pub fn of_skill(skill: OperatorSkill) -> Self {
        Self {
            profile: skill,
            ..Self::default()
        }
    }

    /// The device bridge's UDP address, when it takes datagrams.
    pub fn device_udp_address(&self) -> Result<Option<std::net::SocketAddr>, InvalidSetting> {
        if self.device_udp.is_empty() {
            return Ok(None);
        }
        self.device_udp.parse().map(Some).map_err(|e| {
            InvalidSetting::new(
                "operator.device-udp",
                format!("{:?} is not an address and port ({e})", self.device_udp),
            )
        })
    }

    /// The UDP address parses.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        self.device_udp_address().map(|_| ())
    }
}
