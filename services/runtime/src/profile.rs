//! The profile: one TOML file that configures a whole run.
//!
//! Every field has a default, so a profile names only what it changes.
//! Unknown fields are errors (a typo must not silently fall back to a
//! default), and every error names the field.
//!
//! ```
//! use teleop_runtime::profile::{Profile, ClockModeSetting};
//!
//! let p = Profile::from_toml_str("seed = 3\n[clock]\nmode = \"lockstep\"\nrate-hz = 20\n")?;
//! assert_eq!(p.clock.mode, ClockModeSetting::Lockstep);
//! assert_eq!(p.seed, 3);
//! let e = Profile::from_toml_str("[clock]\nrate-hz = 5000\n").unwrap_err();
//! assert!(e.to_string().contains("clock.rate-hz"));
//! # Ok::<(), teleop_runtime::ProfileError>(())
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use shared_types::TaskId;

/// The profile is unreadable or invalid.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// The file could not be read.
    #[error("cannot read profile {path}: {source}")]
    Read {
        /// The profile path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The TOML is malformed or has an unknown or mistyped field.
    #[error("malformed profile{}: {message}", origin.as_ref().map(|p| format!(" {}", p.display())).unwrap_or_default())]
    Parse {
        /// The profile path, when read from a file.
        origin: Option<PathBuf>,
        /// The TOML parser's message (it names the field and line).
        message: String,
    },
    /// A field has a value outside its range.
    #[error("invalid profile field `{field}`: {reason}")]
    Invalid {
        /// Dotted path of the field, as written in the TOML.
        field: &'static str,
        /// What is wrong and what is allowed.
        reason: String,
    },
}

/// How the clock paces the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ClockModeSetting {
    /// Wall-time ticks at `rate-hz`.
    #[default]
    FixedRate,
    /// As fast as the stages allow, deterministic for a seed.
    Lockstep,
}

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

/// Which driver process runs the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DriverSetting {
    /// The rapier3d simulation.
    #[default]
    Sim,
}

/// `[clock]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct ClockSection {
    /// `fixed-rate` or `lockstep`.
    pub mode: ClockModeSetting,
    /// Ticks per second; in lockstep, the simulated control rate.
    pub rate_hz: f64,
    /// Lockstep: a tick whose command has not reached the driver after this
    /// long counts as a miss and the next tick goes out anyway.
    pub lockstep_timeout_ms: u64,
}

impl Default for ClockSection {
    fn default() -> Self {
        Self {
            mode: ClockModeSetting::FixedRate,
            rate_hz: 10.0,
            lockstep_timeout_ms: 1000,
        }
    }
}

impl ClockSection {
    /// The clock mode's kebab-case name.
    pub fn mode_name(&self) -> &'static str {
        match self.mode {
            ClockModeSetting::FixedRate => "fixed-rate",
            ClockModeSetting::Lockstep => "lockstep",
        }
    }
}

/// `[driver]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct DriverSection {
    /// Which driver.
    pub kind: DriverSetting,
    /// Simulated seconds before an episode times out.
    pub episode_timeout_s: f64,
}

impl Default for DriverSection {
    fn default() -> Self {
        Self {
            kind: DriverSetting::Sim,
            episode_timeout_s: 30.0,
        }
    }
}

/// `[operator]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct OperatorSection {
    /// Surrogate skill.
    pub profile: OperatorSkill,
}

/// `[agent]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct AgentSection {
    /// Control ratio gamma in [0, 1]; 0 is pure human control.
    pub gamma: f32,
    /// How long ik-blend waits for an assist reply (ms) before falling back.
    pub assist_deadline_ms: f64,
    /// The agent's model file (`teleop_agent::save` format; relative paths
    /// are relative to the working directory). The launcher starts the
    /// assist process when it is set and gamma > 0; it must exist then.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<PathBuf>,
}

impl Default for AgentSection {
    fn default() -> Self {
        Self {
            gamma: 0.0,
            assist_deadline_ms: 2.0,
            model: None,
        }
    }
}

/// `[ik-blend]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct IkBlendSection {
    /// Largest joint change per tick, as a fraction of the joint's velocity
    /// limit times the tick period (1.0 = the full velocity limit).
    pub max_velocity_fraction: f64,
    /// Largest gripper width change per second (m/s).
    pub gripper_speed: f64,
}

impl Default for IkBlendSection {
    fn default() -> Self {
        Self {
            max_velocity_fraction: 0.5,
            gripper_speed: 0.1,
        }
    }
}

/// `[recorder]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct RecorderSection {
    /// Whether the recorder runs.
    pub enabled: bool,
    /// Dataset directory (created if missing); relative paths are relative
    /// to the working directory.
    pub dataset: PathBuf,
}

impl Default for RecorderSection {
    fn default() -> Self {
        Self {
            enabled: true,
            dataset: PathBuf::from("datasets/default"),
        }
    }
}

/// `[realtime]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct RealtimeSection {
    /// Run the loop's stages under `SCHED_FIFO` in fixed-rate mode.
    pub enabled: bool,
    /// Their `SCHED_FIFO` priority (1..=99).
    pub priority: i32,
}

impl Default for RealtimeSection {
    fn default() -> Self {
        Self {
            enabled: true,
            priority: 20,
        }
    }
}

/// `[logging]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct LoggingSection {
    /// Parent of the per-run directories (logs, status).
    pub runs_dir: PathBuf,
}

impl Default for LoggingSection {
    fn default() -> Self {
        Self {
            runs_dir: PathBuf::from("runs"),
        }
    }
}

/// A whole run's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct Profile {
    /// Task name from the catalog (`gripper-pick-place`).
    pub task: String,
    /// Seed of the run: every episode seed and operator noise derive from it.
    pub seed: u64,
    /// Stop after this many episodes; 0 runs until stopped.
    pub episodes: u64,
    /// `[clock]`.
    pub clock: ClockSection,
    /// `[driver]`.
    pub driver: DriverSection,
    /// `[operator]`.
    pub operator: OperatorSection,
    /// `[agent]`.
    pub agent: AgentSection,
    /// `[ik-blend]`.
    pub ik_blend: IkBlendSection,
    /// `[recorder]`.
    pub recorder: RecorderSection,
    /// `[realtime]`.
    pub realtime: RealtimeSection,
    /// `[logging]`.
    pub logging: LoggingSection,
}

impl Default for Profile {
    fn default() -> Self {
        Self {
            task: TaskId::GripperPickPlace.spec().name.to_owned(),
            seed: 0,
            episodes: 0,
            clock: ClockSection::default(),
            driver: DriverSection::default(),
            operator: OperatorSection::default(),
            agent: AgentSection::default(),
            ik_blend: IkBlendSection::default(),
            recorder: RecorderSection::default(),
            realtime: RealtimeSection::default(),
            logging: LoggingSection::default(),
        }
    }
}

fn invalid(field: &'static str, reason: impl Into<String>) -> ProfileError {
    ProfileError::Invalid {
        field,
        reason: reason.into(),
    }
}

impl Profile {
    /// Parses and validates a profile from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, ProfileError> {
        let profile: Profile = toml::from_str(text).map_err(|e| ProfileError::Parse {
            origin: None,
            message: e.to_string(),
        })?;
        profile.validate()?;
        Ok(profile)
    }

    /// Reads, parses and validates the profile at `path`.
    pub fn load(path: &Path) -> Result<Self, ProfileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ProfileError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|e| match e {
            ProfileError::Parse { message, .. } => ProfileError::Parse {
                origin: Some(path.to_owned()),
                message,
            },
            other => other,
        })
    }

    /// The task, resolved from the catalog.
    pub fn task_id(&self) -> Result<TaskId, ProfileError> {
        TaskId::from_name(&self.task).ok_or_else(|| {
            let names: Vec<_> = shared_types::tasks::CATALOG
                .iter()
                .map(|t| t.name)
                .collect();
            invalid(
                "task",
                format!(
                    "unknown task {:?}; known tasks: {}",
                    self.task,
                    names.join(", ")
                ),
            )
        })
    }

    /// Checks every range; the error names the first bad field.
    pub fn validate(&self) -> Result<(), ProfileError> {
        let task = self.task_id()?;
        if !task.spec().simulated {
            return Err(invalid(
                "task",
                format!(
                    "task {:?} is in the catalog but not simulated yet; use gripper-pick-place",
                    self.task
                ),
            ));
        }
        let rate = self.clock.rate_hz;
        if !(rate.is_finite() && (1.0..=1000.0).contains(&rate)) {
            return Err(invalid(
                "clock.rate-hz",
                format!("{rate} is outside 1..=1000"),
            ));
        }
        if self.clock.lockstep_timeout_ms == 0 {
            return Err(invalid("clock.lockstep-timeout-ms", "must be at least 1"));
        }
        let timeout = self.driver.episode_timeout_s;
        if !(timeout.is_finite() && timeout > 0.0 && timeout <= 3600.0) {
            return Err(invalid(
                "driver.episode-timeout-s",
                format!("{timeout} is outside (0, 3600]"),
            ));
        }
        let gamma = self.agent.gamma;
        if !shared_types::is_valid_gamma(gamma) {
            return Err(invalid("agent.gamma", format!("{gamma} is outside [0, 1]")));
        }
        let deadline = self.agent.assist_deadline_ms;
        if !(deadline.is_finite() && deadline > 0.0) {
            return Err(invalid(
                "agent.assist-deadline-ms",
                format!("{deadline} must be positive"),
            ));
        }
        // A named model is loaded by the assist process even at gamma 0, since
        // gamma can be raised while running.
        if let Some(model) = &self.agent.model
            && !model.is_file()
        {
            return Err(invalid(
                "agent.model",
                format!("model file {} does not exist", model.display()),
            ));
        }
        let fraction = self.ik_blend.max_velocity_fraction;
        if !(fraction.is_finite() && fraction > 0.0 && fraction <= 1.0) {
            return Err(invalid(
                "ik-blend.max-velocity-fraction",
                format!("{fraction} is outside (0, 1]"),
            ));
        }
        let speed = self.ik_blend.gripper_speed;
        if !(speed.is_finite() && speed > 0.0 && speed <= 0.2) {
            return Err(invalid(
                "ik-blend.gripper-speed",
                format!("{speed} is outside (0, 0.2] m/s"),
            ));
        }
        if !(1..=99).contains(&self.realtime.priority) {
            return Err(invalid(
                "realtime.priority",
                format!("{} is outside 1..=99", self.realtime.priority),
            ));
        }
        if self.recorder.enabled && self.recorder.dataset.as_os_str().is_empty() {
            return Err(invalid(
                "recorder.dataset",
                "must not be empty while the recorder is enabled",
            ));
        }
        Ok(())
    }

    /// Seconds of simulated time per tick.
    pub fn tick_period_s(&self) -> f64 {
        1.0 / self.clock.rate_hz
    }

    /// The profile as TOML (for the run directory, so a run can be redone).
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_profile_is_the_default() {
        assert_eq!(
            Profile::from_toml_str("").expect("parses"),
            Profile::default()
        );
    }

    #[test]
    fn unknown_field_is_named() {
        let e = Profile::from_toml_str("[clock]\nrate = 10\n").expect_err("typo");
        let text = e.to_string();
        assert!(text.contains("unknown field `rate`"), "{text}");
    }

    #[test]
    fn wrong_type_is_named() {
        let e = Profile::from_toml_str("seed = \"seven\"\n").expect_err("type");
        assert!(e.to_string().contains("seed"), "{e}");
    }

    #[test]
    fn out_of_range_values_name_their_field() {
        for (text, field) in [
            ("[clock]\nrate-hz = 0\n", "clock.rate-hz"),
            ("[agent]\ngamma = 1.5\n", "agent.gamma"),
            (
                "[driver]\nepisode-timeout-s = -1\n",
                "driver.episode-timeout-s",
            ),
            ("task = \"juggling\"\n", "task"),
            ("task = \"hand-pick-place\"\n", "task"),
            (
                "[ik-blend]\nmax-velocity-fraction = 2\n",
                "ik-blend.max-velocity-fraction",
            ),
        ] {
            let e = Profile::from_toml_str(text).expect_err(text);
            assert!(e.to_string().contains(&format!("`{field}`")), "{text}: {e}");
        }
    }

    #[test]
    fn round_trips_through_toml() {
        let mut p = Profile {
            seed: 11,
            ..Profile::default()
        };
        p.operator.profile = OperatorSkill::Unskilled;
        p.clock.mode = ClockModeSetting::Lockstep;
        assert_eq!(
            Profile::from_toml_str(&p.to_toml_string()).expect("parses"),
            p
        );
    }

    #[test]
    fn a_named_agent_model_must_exist() {
        for gamma in ["0.0", "0.5"] {
            let text =
                format!("[agent]\ngamma = {gamma}\nmodel = \"/nonexistent/agent.safetensors\"\n");
            let e = Profile::from_toml_str(&text).expect_err("missing model");
            assert!(e.to_string().contains("`agent.model`"), "{e}");
        }
        let file = tempfile::NamedTempFile::new().expect("temp file");
        let text = format!(
            "[agent]\nmodel = {:?}\n",
            file.path().to_str().expect("utf-8")
        );
        let p = Profile::from_toml_str(&text).expect("existing model");
        assert_eq!(p.agent.model.as_deref(), Some(file.path()));
        assert_eq!(
            Profile::from_toml_str(&p.to_toml_string()).expect("round trip"),
            p
        );
    }

    #[test]
    fn load_names_the_missing_file() {
        let e = Profile::load(Path::new("/nonexistent/profile.toml")).expect_err("missing");
        assert!(e.to_string().contains("/nonexistent/profile.toml"), "{e}");
    }
}
