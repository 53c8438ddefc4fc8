//! `[recorder]`: whether the recorder runs and where it writes.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use teleop_stage_kit::InvalidSetting;

/// `[recorder]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct RecorderSettings {
    /// Whether the recorder runs.
    pub enabled: bool,
    /// Dataset directory (created if missing); relative paths are relative
    /// to the working directory.
    pub dataset: PathBuf,
}

impl Default for RecorderSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            dataset: PathBuf::from("datasets/default"),
        }
    }
}

impl RecorderSettings {
    /// An enabled recorder needs a dataset directory.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        if self.enabled && self.dataset.as_os_str().is_empty() {
            return Err(InvalidSetting::new(
                "recorder.dataset",
                "must not be empty while the recorder is enabled",
            ));
        }
        Ok(())
    }
}
