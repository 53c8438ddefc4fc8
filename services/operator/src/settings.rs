//! `[operator]`: which surrogate operator drives the robot.

use serde::{Deserialize, Serialize};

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
}

/// `[operator]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct OperatorSettings {
    /// Surrogate skill.
    pub profile: OperatorSkill,
}

impl OperatorSettings {
    /// The settings of a surrogate of `skill`.
    pub fn of_skill(skill: OperatorSkill) -> Self {
        Self { profile: skill }
    }
}
