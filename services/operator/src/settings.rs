//! `[operator]`: which surrogate operator drives the robot.

use serde::{Deserialize, Serialize};
use teleop_stage_kit::InvalidSetting;

use crate::persona::PersonaChoice;
use crate::pilot::{PilotKind, PilotSpec};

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

/// An operator to measure with: a skill, who (a persona), and through
/// which pilot. Named on command lines and in tables as `skilled`,
/// `unskilled` (the demonstrator's plan with either skill), a persona or
/// a set (`dee`, `held-out`: skilled), or a pilot over the held-out
/// personas (`noisy`, `noisy-0.8`, `laggy`, `laggy-0.4`; the rate 0.4 by
/// default, the prior work's table's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorSpec {
    /// Skilled or unskilled.
    pub skill: OperatorSkill,
    /// Who.
    pub persona: PersonaChoice,
    /// Through which pilot.
    pub pilot: PilotSpec,
}

impl From<OperatorSkill> for OperatorSpec {
    fn from(skill: OperatorSkill) -> Self {
        Self {
            skill,
            persona: PersonaChoice::Demonstrator,
            pilot: PilotSpec::NONE,
        }
    }
}

impl OperatorSpec {
    /// The operator named `name` (see the type's docs).
    pub fn parse(name: &str) -> Result<Self, String> {
        if let Ok(skill) = OperatorSkill::parse(name) {
            return Ok(skill.into());
        }
        let (kind, rate) = match name.split_once('-') {
            Some((k, r)) if PilotKind::parse(k).is_ok() => (
                k,
                Some(
                    r.parse::<f64>()
                        .ok()
                        .filter(|r| (0.0..=1.0).contains(r))
                        .ok_or_else(|| format!("{name:?}: the pilot's rate must be in [0, 1]"))?,
                ),
            ),
            _ => (name, None),
        };
        if let Ok(kind) = PilotKind::parse(kind)
            && kind != PilotKind::None
        {
            return Ok(Self {
                skill: OperatorSkill::Skilled,
                persona: PersonaChoice::HeldOut,
                pilot: PilotSpec {
                    kind,
                    rate: rate.unwrap_or(0.4),
                },
            });
        }
        let persona = PersonaChoice::parse(name).map_err(|_| {
            format!(
                "unknown operator {name:?} (skilled, unskilled, a persona or held-out, noisy[-RATE], laggy[-RATE])"
            )
        })?;
        Ok(Self {
            skill: OperatorSkill::Skilled,
            persona,
            pilot: PilotSpec::NONE,
        })
    }

    /// Its name, as [`Self::parse`] takes it.
    pub fn name(&self) -> String {
        match (self.pilot.kind, self.persona) {
            (PilotKind::None, PersonaChoice::Demonstrator) => self.skill.name().to_owned(),
            (PilotKind::None, persona) => persona.name().to_owned(),
            (_, _) => self.pilot.label(),
        }
    }

    /// The operator `settings` describe.
    pub fn of_settings(settings: &OperatorSettings) -> Result<Self, InvalidSetting> {
        Ok(Self {
            skill: settings.profile,
            persona: settings.persona_choice()?,
            pilot: settings.pilot_spec(),
        })
    }

    /// `settings` with this operator in place of theirs.
    pub fn apply(&self, settings: &mut OperatorSettings) {
        settings.profile = self.skill;
        settings.persona = self.persona.name().to_owned();
        settings.pilot = self.pilot.kind;
        settings.pilot_rate = self.pilot.rate;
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
    /// Who the surrogate is: `demonstrator` (the task plan as written),
    /// a persona's name, or `training` / `held-out` (one of that set per
    /// episode): see [`crate::persona`].
    pub persona: String,
    /// The interface's corruption of the operator's actions: `none`,
    /// `noisy` or `laggy` (see [`crate::pilot`]).
    pub pilot: PilotKind,
    /// The pilot's corruption probability per tick, in [0, 1].
    pub pilot_rate: f64,
    /// How far off a position the surrogate sees is (m, std): a bias per
    /// episode and half of it again per tick.
    pub perception_noise_m: f64,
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
            persona: PersonaChoice::Demonstrator.name().to_owned(),
            pilot: PilotKind::None,
            pilot_rate: 0.4,
            perception_noise_m: 0.0,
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

    /// Who the surrogate is.
    pub fn persona_choice(&self) -> Result<PersonaChoice, InvalidSetting> {
        PersonaChoice::parse(&self.persona).map_err(|e| InvalidSetting::new("operator.persona", e))
    }

    /// The pilot between the surrogate and the robot.
    pub fn pilot_spec(&self) -> PilotSpec {
        PilotSpec {
            kind: self.pilot,
            rate: self.pilot_rate,
        }
    }

    /// What the surrogate is, in tables and episode metadata: its skill,
    /// then its persona and pilot where they are not the defaults
    /// (`skilled`, `skilled/dee`, `skilled/held-out+noisy-0.4`).
    pub fn label(&self) -> String {
        let mut label = self.profile.name().to_owned();
        if self.persona != PersonaChoice::Demonstrator.name() {
            label.push('/');
            label.push_str(&self.persona);
        }
        if self.pilot != PilotKind::None {
            label.push('+');
            label.push_str(&self.pilot_spec().label());
        }
        if self.perception_noise_m > 0.0 {
            label.push_str(&format!("~{:.0}mm", 1000.0 * self.perception_noise_m));
        }
        label
    }

    /// The UDP address parses, the persona is known, the rates are in
    /// range.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        self.device_udp_address()?;
        self.persona_choice()?;
        if !(self.pilot_rate.is_finite() && (0.0..=1.0).contains(&self.pilot_rate)) {
            return Err(InvalidSetting::new(
                "operator.pilot-rate",
                format!("{} is outside [0, 1]", self.pilot_rate),
            ));
        }
        let noise = self.perception_noise_m;
        if !(noise.is_finite() && (0.0..=0.1).contains(&noise)) {
            return Err(InvalidSetting::new(
                "operator.perception-noise-m",
                format!("{noise} is outside 0..=0.1 m"),
            ));
        }
        Ok(())
    }
}
