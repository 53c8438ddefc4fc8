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

use std::net::SocketAddr;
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
    /// A robot controller over UDP (`[hardware]`): a real arm, or
    /// `teleop-robot-emulator` (`[emulator]`).
    Hardware,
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

/// `[hardware]`: how the hardware driver reaches the robot controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct HardwareSection {
    /// The controller's UDP address (`IP:port`).
    pub controller: SocketAddr,
    /// The driver's own UDP address (`IP:port`; port 0 picks a free one).
    pub bind: SocketAddr,
    /// How long a control period waits for the controller's state (ms)
    /// before it reuses the last one and counts a watchdog miss. Keep it
    /// below the tick period in fixed-rate mode.
    pub state_timeout_ms: f64,
    /// How long a reset waits for the controller's acknowledgement (ms).
    pub reset_timeout_ms: u64,
    /// Allow `controller` and `bind` off loopback (a robot on the network).
    pub allow_non_loopback: bool,
}

impl Default for HardwareSection {
    fn default() -> Self {
        Self {
            controller: SocketAddr::from(([127, 0, 0, 1], 49200)),
            bind: SocketAddr::from(([127, 0, 0, 1], 0)),
            state_timeout_ms: 10.0,
            reset_timeout_ms: 2000,
            allow_non_loopback: false,
        }
    }
}

/// `[emulator]`: the robot controller `teleop-robot-emulator` plays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct EmulatorSection {
    /// Whether the launcher starts the emulator with the group (before the
    /// drivers, so `teleop swap-driver hardware` finds a robot).
    pub enabled: bool,
    /// UDP port it listens on (loopback).
    pub port: u16,
    /// Delay from a command's arrival to the state reply (ms).
    pub latency_ms: f64,
    /// Uniform extra delay in [0, jitter-ms] on each reply (ms).
    pub jitter_ms: f64,
    /// Probability of losing a packet, each direction, in [0, 1).
    pub loss: f64,
    /// Control periods without a valid command before the safety stop.
    pub watchdog_cycles: u32,
    /// Seed of the jitter and the losses.
    pub seed: u64,
}

impl Default for EmulatorSection {
    fn default() -> Self {
        Self {
            enabled: false,
            port: 49200,
            latency_ms: 0.5,
            jitter_ms: 0.1,
            loss: 0.0,
            watchdog_cycles: 10,
            seed: 0,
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
    /// assist process whenever it is set. It must exist, unless
    /// `bootstrap-episodes` says how to make it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<PathBuf>,
    /// When `model` names a file that does not exist yet: collect this many
    /// human-only episodes first, train the agent on the successful ones,
    /// write the model, then run the profile with it (human-agent joint
    /// learning from scratch). 0: no bootstrap, the model must exist.
    pub bootstrap_episodes: u64,
}

impl Default for AgentSection {
    fn default() -> Self {
        Self {
            gamma: 0.0,
            assist_deadline_ms: 2.0,
            model: None,
            bootstrap_episodes: 0,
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
    /// `[hardware]`.
    pub hardware: HardwareSection,
    /// `[emulator]`.
    pub emulator: EmulatorSection,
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
            hardware: HardwareSection::default(),
            emulator: EmulatorSection::default(),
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
                    "task {:?} is in the catalog but not simulated yet; simulated: {}",
                    self.task,
                    simulated_names().join(", ")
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
        self.validate_hardware()?;
        self.validate_emulator()?;
        self.validate_state_timeout()?;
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
            && self.agent.bootstrap_episodes == 0
        {
            return Err(invalid(
                "agent.model",
                format!(
                    "model file {} does not exist (train one with teleop-train, or set agent.bootstrap-episodes to collect and train it first)",
                    model.display()
                ),
            ));
        }
        if self.agent.bootstrap_episodes > 0 && self.agent.model.is_none() {
            return Err(invalid(
                "agent.bootstrap-episodes",
                "needs agent.model: the file the bootstrap writes",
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

    /// `[hardware]`: addresses on loopback unless allowed off it, timeouts.
    fn validate_hardware(&self) -> Result<(), ProfileError> {
        let hw = &self.hardware;
        // The wire format carries the pick-and-place action (7 joints +
        // gripper) and its 27-value observation.
        let uses_hardware = self.driver.kind == DriverSetting::Hardware || self.emulator.enabled;
        if uses_hardware && self.task_id()? != TaskId::GripperPickPlace {
            return Err(invalid(
                "driver.kind",
                format!(
                    "the hardware driver and its emulator speak gripper-pick-place only, not {:?}",
                    self.task
                ),
            ));
        }
        for (field, addr) in [
            ("hardware.controller", hw.controller),
            ("hardware.bind", hw.bind),
        ] {
            if !hw.allow_non_loopback && !addr.ip().is_loopback() {
                return Err(invalid(
                    field,
                    format!(
                        "{addr} is not a loopback address; set hardware.allow-non-loopback = true to reach a robot on the network"
                    ),
                ));
            }
        }
        if hw.controller.port() == 0 || hw.controller.ip().is_unspecified() {
            return Err(invalid(
                "hardware.controller",
                format!("{} needs a concrete IP and a port", hw.controller),
            ));
        }
        let state = hw.state_timeout_ms;
        if !(state.is_finite() && state > 0.0 && state <= 10_000.0) {
            return Err(invalid(
                "hardware.state-timeout-ms",
                format!("{state} is outside (0, 10000]"),
            ));
        }
        if !(1..=60_000).contains(&hw.reset_timeout_ms) {
            return Err(invalid(
                "hardware.reset-timeout-ms",
                format!("{} is outside 1..=60000", hw.reset_timeout_ms),
            ));
        }
        Ok(())
    }

    /// The hardware driver waits up to `hardware.state-timeout-ms` inside
    /// each tick for the robot's state: at a fixed rate that wait must fit
    /// in the period, and with the emulator it must outlast the emulated
    /// reply delay, or every period is a miss. Checked when the group can
    /// run the hardware driver (after the other ranges, so both are sane).
    fn validate_state_timeout(&self) -> Result<(), ProfileError> {
        if self.driver.kind != DriverSetting::Hardware && !self.emulator.enabled {
            return Ok(());
        }
        let state = self.hardware.state_timeout_ms;
        let period_ms = 1000.0 * self.tick_period_s();
        if self.clock.mode == ClockModeSetting::FixedRate && state >= period_ms {
            return Err(invalid(
                "hardware.state-timeout-ms",
                format!(
                    "{state} ms does not fit in the {period_ms} ms tick of clock.rate-hz = {}: the driver would wait past its own period",
                    self.clock.rate_hz
                ),
            ));
        }
        let em = &self.emulator;
        let reply_ms = em.latency_ms + em.jitter_ms;
        if em.enabled && state <= reply_ms {
            return Err(invalid(
                "hardware.state-timeout-ms",
                format!(
                    "{state} ms is not longer than the emulator's reply delay ({} ms latency + {} ms jitter): every state would be late",
                    em.latency_ms, em.jitter_ms
                ),
            ));
        }
        Ok(())
    }

    /// `[emulator]`: delays, loss and the watchdog within sane ranges.
    fn validate_emulator(&self) -> Result<(), ProfileError> {
        let em = &self.emulator;
        if em.port == 0 {
            return Err(invalid("emulator.port", "must be 1..=65535"));
        }
        for (field, ms) in [
            ("emulator.latency-ms", em.latency_ms),
            ("emulator.jitter-ms", em.jitter_ms),
        ] {
            if !(ms.is_finite() && (0.0..=1000.0).contains(&ms)) {
                return Err(invalid(field, format!("{ms} is outside [0, 1000]")));
            }
        }
        if !(em.loss.is_finite() && (0.0..1.0).contains(&em.loss)) {
            return Err(invalid(
                "emulator.loss",
                format!("{} is outside [0, 1)", em.loss),
            ));
        }
        if !(1..=10_000).contains(&em.watchdog_cycles) {
            return Err(invalid(
                "emulator.watchdog-cycles",
                format!("{} is outside 1..=10000", em.watchdog_cycles),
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

/// Names of the catalog's simulated tasks.
fn simulated_names() -> Vec<&'static str> {
    shared_types::tasks::CATALOG
        .iter()
        .filter(|t| t.simulated)
        .map(|t| t.name)
        .collect()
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
    fn hardware_and_emulator_fields_are_checked_and_named() {
        let p = Profile::from_toml_str(
            "[driver]\nkind = \"hardware\"\n[hardware]\ncontroller = \"127.0.0.1:50000\"\n[emulator]\nport = 50000\nloss = 0.1\n",
        )
        .expect("parses");
        assert_eq!(p.driver.kind, DriverSetting::Hardware);
        assert_eq!(p.hardware.controller.port(), 50000);
        assert_eq!(p.hardware.bind, HardwareSection::default().bind);
        for (text, field) in [
            (
                "[hardware]\ncontroller = \"10.0.0.2:49200\"\n",
                "hardware.controller",
            ),
            ("[hardware]\nbind = \"0.0.0.0:0\"\n", "hardware.bind"),
            (
                "[hardware]\ncontroller = \"127.0.0.1:0\"\n",
                "hardware.controller",
            ),
            (
                "[hardware]\nstate-timeout-ms = 0\n",
                "hardware.state-timeout-ms",
            ),
            (
                "[hardware]\nreset-timeout-ms = 0\n",
                "hardware.reset-timeout-ms",
            ),
            ("[emulator]\nport = 0\n", "emulator.port"),
            ("[emulator]\nlatency-ms = -1\n", "emulator.latency-ms"),
            ("[emulator]\njitter-ms = nan\n", "emulator.jitter-ms"),
            ("[emulator]\nloss = 1.0\n", "emulator.loss"),
            (
                "[emulator]\nwatchdog-cycles = 0\n",
                "emulator.watchdog-cycles",
            ),
        ] {
            let e = Profile::from_toml_str(text).expect_err(text);
            assert!(e.to_string().contains(&format!("`{field}`")), "{text}: {e}");
        }
        let e = Profile::from_toml_str("[hardware]\nport = 1\n").expect_err("unknown");
        assert!(e.to_string().contains("unknown field `port`"), "{e}");
        let remote = Profile::from_toml_str(
            "[hardware]\ncontroller = \"10.0.0.2:49200\"\nbind = \"0.0.0.0:0\"\nallow-non-loopback = true\n",
        )
        .expect("allowed off loopback");
        assert_eq!(
            Profile::from_toml_str(&remote.to_toml_string()).expect("round trip"),
            remote
        );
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
        // A missing model is fine when the bootstrap will make it.
        let text = "[agent]\nmodel = \"/nonexistent/a.safetensors\"\nbootstrap-episodes = 5\n";
        let p = Profile::from_toml_str(text).expect("bootstrapped model");
        assert_eq!(p.agent.bootstrap_episodes, 5);
        let e = Profile::from_toml_str("[agent]\nbootstrap-episodes = 5\n").expect_err("no model");
        assert!(e.to_string().contains("agent.bootstrap-episodes"), "{e}");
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

    #[test]
    fn the_state_timeout_fits_the_tick_and_outlasts_the_emulated_reply() {
        let parse = |text: &str| Profile::from_toml_str(text).and_then(|p| p.validate().map(|_| p));
        let hw = "[driver]\nkind = \"hardware\"\n";
        // 20 ms at 100 Hz (10 ms ticks): refused, naming the field.
        let err = parse(&format!(
            "{hw}[clock]\nrate-hz = 100\n[hardware]\nstate-timeout-ms = 20.0\n"
        ))
        .expect_err("too long for the tick");
        assert!(
            err.to_string().contains("hardware.state-timeout-ms"),
            "{err}"
        );
        assert!(
            parse(&format!(
                "{hw}[clock]\nrate-hz = 100\n[hardware]\nstate-timeout-ms = 5.0\n"
            ))
            .is_ok()
        );
        // Shorter than the emulator's reply delay: refused.
        let err = parse(&format!(
            "{hw}[hardware]\nstate-timeout-ms = 1.0\n[emulator]\nenabled = true\nlatency-ms = 2.0\n"
        ))
        .expect_err("shorter than the reply");
        assert!(err.to_string().contains("reply delay"), "{err}");
        // A simulated group is not held to it.
        assert!(parse("[clock]\nrate-hz = 1000\n").is_ok());
    }
}
