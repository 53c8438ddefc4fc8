//! The profile: one TOML file that configures a whole run, composed of
//! the stages' own settings (each section's type, defaults and range
//! checks live in the stage that uses it).
//!
//! Every field has a default, so a profile names only what it changes.
//! Unknown fields are errors (a typo must not silently fall back to a
//! default), and every error names the field.
//!
//! ```
//! use teleop_profile::{ClockModeSetting, Profile};
//!
//! let p = Profile::from_toml_str("seed = 3\n[clock]\nmode = \"lockstep\"\nrate-hz = 20\n")?;
//! assert_eq!(p.clock.mode, ClockModeSetting::Lockstep);
//! assert_eq!(p.seed, 3);
//! let e = Profile::from_toml_str("[clock]\nrate-hz = 5000\n").unwrap_err();
//! assert!(e.to_string().contains("clock.rate-hz"));
//! # Ok::<(), teleop_profile::ProfileError>(())
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use shared_types::TaskId;
use shared_types::graph::GroupOptions;
use teleop_assist::AgentSettings;
use teleop_clock::{ClockModeSetting, ClockSettings};
use teleop_console::ConsoleSettings;
use teleop_driver::{DriverSetting, DriverSettings};
use teleop_hardware::{EmulatorSettings, HardwareSettings};
use teleop_ik_blend::IkBlendSettings;
use teleop_operator::OperatorSettings;
use teleop_recorder::EpisodeMeta;
use teleop_recorder::RecorderSettings;
use teleop_runtime::InvalidSetting;
use teleop_runtime::logging::LoggingSettings;
use teleop_runtime::realtime::RealtimeSettings;

use crate::link::LinkSettings;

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
    /// A field has a value outside its range (the error names it).
    #[error(transparent)]
    Invalid(#[from] InvalidSetting),
}

/// A whole run's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct Profile {
    /// The task, by its name in the catalog (`gripper-pick-place`): an
    /// unknown name is refused when the profile is read.
    #[serde(with = "task_name")]
    pub task: TaskId,
    /// Seed of the run: every episode seed and operator noise derive from it.
    pub seed: u64,
    /// Stop after this many episodes; 0 runs until stopped.
    pub episodes: u64,
    /// `[clock]`.
    pub clock: ClockSettings,
    /// `[driver]`.
    pub driver: DriverSettings,
    /// `[hardware]`.
    pub hardware: HardwareSettings,
    /// `[emulator]`.
    pub emulator: EmulatorSettings,
    /// `[operator]`.
    pub operator: OperatorSettings,
    /// `[agent]`.
    pub agent: AgentSettings,
    /// `[ik-blend]`.
    pub ik_blend: IkBlendSettings,
    /// `[recorder]`.
    pub recorder: RecorderSettings,
    /// `[console]`.
    pub console: ConsoleSettings,
    /// `[realtime]`.
    pub realtime: RealtimeSettings,
    /// `[logging]`.
    pub logging: LoggingSettings,
    /// `[link]`: the group over two hosts.
    pub link: LinkSettings,
}

impl Default for Profile {
    fn default() -> Self {
        Self {
            task: TaskId::GripperPickPlace,
            seed: 0,
            episodes: 0,
            clock: ClockSettings::default(),
            driver: DriverSettings::default(),
            hardware: HardwareSettings::default(),
            emulator: EmulatorSettings::default(),
            operator: OperatorSettings::default(),
            agent: AgentSettings::default(),
            ik_blend: IkBlendSettings::default(),
            recorder: RecorderSettings::default(),
            console: ConsoleSettings::default(),
            realtime: RealtimeSettings::default(),
            logging: LoggingSettings::default(),
            link: LinkSettings::default(),
        }
    }
}

fn invalid(field: &'static str, reason: impl Into<String>) -> ProfileError {
    ProfileError::Invalid(InvalidSetting::new(field, reason))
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

    /// Checks every range; the error names the first bad field. Each
    /// section checks its own fields; what spans sections is checked here.
    pub fn validate(&self) -> Result<(), ProfileError> {
        let task = self.task;
        if !task.spec().simulated {
            return Err(invalid(
                "task",
                format!(
                    "task {:?} is in the catalog but not simulated yet; simulated: {}",
                    task.spec().name,
                    simulated_names().join(", ")
                ),
            ));
        }
        self.clock.validate()?;
        self.driver.validate()?;
        self.hardware.validate()?;
        self.emulator.validate()?;
        self.validate_hardware_task(task)?;
        self.validate_state_timeout()?;
        self.agent.validate()?;
        self.operator.validate()?;
        self.ik_blend.validate()?;
        self.realtime.validate()?;
        self.recorder.validate()?;
        self.console.validate()?;
        self.link.validate()?;
        self.validate_link_roles()?;
        Ok(())
    }

    /// The hardware driver and its emulator speak the pick-and-place wire
    /// format (7 joints + gripper, a 27-value observation) only.
    fn validate_hardware_task(&self, task: TaskId) -> Result<(), ProfileError> {
        let uses_hardware = self.driver.kind == DriverSetting::Hardware || self.emulator.enabled;
        if uses_hardware && task != TaskId::GripperPickPlace {
            return Err(invalid(
                "driver.kind",
                format!(
                    "the hardware driver and its emulator speak gripper-pick-place only, not {:?}",
                    task.spec().name
                ),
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
        let reply_ms = em.reply_delay_ms();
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

    /// Seconds of simulated time per tick.
    pub fn tick_period_s(&self) -> f64 {
        self.clock.period_s()
    }

    /// The metadata every episode of a run of this profile shares (episode,
    /// seed and outcome are filled per episode), for a run whose clock is
    /// `clock_mode` (`fixed-rate`, `lockstep`, `in-process`).
    pub fn episode_meta(&self, clock_mode: &str, run_id: String) -> EpisodeMeta {
        EpisodeMeta {
            task: self.task.spec().name.to_owned(),
            episode: 0,
            seed: 0,
            outcome: String::new(),
            operator_profile: self.operator.label(),
            gamma: self.agent.gamma,
            rate_hz: self.clock.rate_hz,
            clock_mode: clock_mode.to_owned(),
            driver: "sim".to_owned(),
            run_id,
            profile: self.to_toml_string(),
            persona: String::new(),
            assist_seed: self.seed,
        }
    }

    /// Who operates each episode, by its seed, when the operator is this
    /// profile's surrogate (the persona's name, `demonstrator` for the plan
    /// as written); None for a person or another program, whose name the
    /// profile does not know.
    pub fn persona_of(&self) -> Result<Option<teleop_recorder::PersonaOf>, ProfileError> {
        if self.operator.source != teleop_operator::OperatorInputSource::Surrogate {
            return Ok(None);
        }
        let choice = self.operator.persona_choice()?;
        Ok(Some(Box::new(move |seed| {
            choice
                .for_episode(seed)
                .map_or("demonstrator", |p| p.name)
                .to_owned()
        })))
    }

    /// Which optional stages a group started from this profile runs: the
    /// recorder when enabled, the assist when a model is named (the
    /// launcher starts it then), the emulator and the console when enabled.
    pub fn group_options(&self) -> GroupOptions {
        GroupOptions {
            robot_emulator: self.emulator.enabled,
            recorder: self.recorder.enabled,
            assist: self.agent.model.is_some(),
            console: self.console.enabled,
        }
    }

    /// The roles of the group that another program plays, outside the
    /// group's processes (the operator with `operator.source =
    /// "external"`): the graph still waits for them.
    pub fn roles_played_outside(&self) -> Vec<shared_types::graph::Role> {
        if self.operator.source == teleop_operator::OperatorInputSource::External {
            vec![shared_types::graph::Role::Operator]
        } else {
            Vec::new()
        }
    }

    /// The roles of the group that play on the other host of a linked
    /// group (`[link]`), as this host sees it; empty on one host.
    pub fn roles_elsewhere(&self) -> Vec<shared_types::graph::Role> {
        self.group_options()
            .roles()
            .into_iter()
            .filter(|&r| !self.link.plays_here(r))
            .collect()
    }

    /// Every role `link.remote` names is one the group runs.
    fn validate_link_roles(&self) -> Result<(), ProfileError> {
        let roles = self.group_options().roles();
        for role in self.link.remote_roles() {
            if !roles.contains(&role) {
                return Err(invalid(
                    "link.remote",
                    format!("names {role}, which this profile's group does not run"),
                ));
            }
        }
        Ok(())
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
    use teleop_operator::OperatorSkill;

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
                "[agent]\nconfidence-samples = 1\n",
                "agent.confidence-samples",
            ),
            ("[agent]\nconfidence-low = -1\n", "agent.confidence-low"),
            ("[agent]\nconfidence-high = 1.0\n", "agent.confidence-high"),
            (
                "[agent]\nconfidence-low = 4\nconfidence-high = 3\n",
                "agent.confidence-high",
            ),
            (
                "[agent]\nconfidence-release-s = 61\n",
                "agent.confidence-release-s",
            ),
            (
                "[driver]\nepisode-timeout-s = -1\n",
                "driver.episode-timeout-s",
            ),
            ("task = \"juggling\"\n", "task"),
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
    fn the_orientation_mapping_is_relative_unless_set_and_checked() {
        use teleop_ik_blend::OrientationMapping;
        let p = Profile::from_toml_str("").expect("parses");
        assert_eq!(p.ik_blend.orientation, OrientationMapping::Relative);
        let p = Profile::from_toml_str("[ik-blend]\norientation = \"absolute\"\n").expect("parses");
        assert_eq!(p.ik_blend.orientation, OrientationMapping::Absolute);
        let e = Profile::from_toml_str("[ik-blend]\norientation = \"sideways\"\n")
            .expect_err("not a mapping");
        let e = format!("{e:#}");
        assert!(e.contains("sideways") && e.contains("relative"), "{e}");
    }

    #[test]
    fn hardware_and_emulator_fields_are_checked_and_named() {
        let p = Profile::from_toml_str(
            "[driver]\nkind = \"hardware\"\n[hardware]\ncontroller = \"127.0.0.1:50000\"\n[emulator]\nport = 50000\nloss = 0.1\n",
        )
        .expect("parses");
        assert_eq!(p.driver.kind, DriverSetting::Hardware);
        assert_eq!(p.hardware.controller.port(), 50000);
        assert_eq!(p.hardware.bind, HardwareSettings::default().bind);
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
        // Off loopback needs the permission and a key.
        let remote = "[hardware]\ncontroller = \"10.0.0.2:49200\"\nbind = \"0.0.0.0:0\"\nallow-non-loopback = true\n";
        let e = Profile::from_toml_str(remote).expect_err("no key");
        assert!(e.to_string().contains("hardware.key-file"), "{e}");
        let dir = tempfile::tempdir().expect("temporary directory");
        let key = dir.path().join("link.key");
        std::fs::write(&key, "ab".repeat(32)).expect("write the key");
        use std::os::unix::fs::PermissionsExt;
        let mode = |m| std::fs::set_permissions(&key, std::fs::Permissions::from_mode(m));
        mode(0o600).expect("chmod");
        let with_key = format!("{remote}key-file = {:?}\n", key.to_str().expect("utf-8"));
        let remote = Profile::from_toml_str(&with_key).expect("allowed off loopback with a key");
        assert_eq!(
            Profile::from_toml_str(&remote.to_toml_string()).expect("round trip"),
            remote
        );
        mode(0o644).expect("chmod");
        let e = Profile::from_toml_str(&with_key).expect_err("readable by others");
        assert!(
            e.to_string().contains("`hardware.key-file`") && e.to_string().contains("644"),
            "{e}"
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

/// The task as its catalog name in TOML.
mod task_name {
    use serde::{Deserialize, Deserializer, Serializer};
    use shared_types::TaskId;

    pub fn serialize<S: Serializer>(task: &TaskId, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(task.spec().name)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<TaskId, D::Error> {
        let name = String::deserialize(d)?;
        TaskId::parse(&name).map_err(|e| serde::de::Error::custom(format!("`task`: {e}")))
    }
}
