//! A run's directory: `runs/<run id>/` with the effective `profile.toml`,
//! `logs/` and `summary.json`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use teleop_profile::Profile;

use crate::summary::RunSummary;

/// The directory of one run.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// Its path.
    pub path: PathBuf,
    /// The run id (its name).
    pub id: String,
}

impl RunDir {
    /// Creates a new run directory (and its `logs/`) under `runs_dir`.
    pub fn create(runs_dir: &Path) -> Result<Self> {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        let id = format!("run{:x}-{}", now.as_millis(), std::process::id());
        let path = runs_dir.join(&id);
        std::fs::create_dir_all(path.join("logs"))
            .with_context(|| format!("creating the run directory {}", path.display()))?;
        Ok(Self { path, id })
    }

    /// Writes the effective profile, the one every service reads; returns
    /// its path.
    pub fn write_profile(&self, profile: &Profile) -> Result<PathBuf> {
        let effective = self.path.join("profile.toml");
        std::fs::write(&effective, profile.to_toml_string())
            .context("writing the effective profile")?;
        Ok(effective)
    }

    /// Writes `summary.json`.
    pub fn write_summary(&self, summary: &RunSummary) -> Result<()> {
        let json = serde_json::to_string_pretty(summary).context("serialising the summary")?;
        std::fs::write(self.path.join("summary.json"), json).context("writing summary.json")
    }
}
