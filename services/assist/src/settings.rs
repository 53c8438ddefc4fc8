//! `[agent]`: the shared-control agent, its control ratio and its model.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use teleop_stage_kit::InvalidSetting;

/// How the agent shares control (`agent.mode`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SharedControl {
    /// The diffusion agent: the human action diffused forward to
    /// `k(gamma)` and denoised back (the paper's method).
    #[default]
    Diffusion,
    /// BC blending, the paper's ablation: `(1 - gamma) a_h + gamma a_r`
    /// with a BC (or BC-RNN) policy's `a_r`.
    BcBlend,
}

impl SharedControl {
    /// The profile's spelling.
    pub fn name(self) -> &'static str {
        match self {
            Self::Diffusion => "diffusion",
            Self::BcBlend => "bc-blend",
        }
    }
}

/// The diffusion agent's reverse process (`agent.sampler`; see
/// [`teleop_agent::sampler`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SamplerSetting {
    /// Ancestral DDPM from `k`: `k + 1` network evaluations (the paper's).
    #[default]
    Ddpm,
    /// Deterministic DDIM from `k` in `agent.sampler-steps` evaluations.
    Ddim,
}

/// How the agent's gamma is set (`agent.gamma-mode`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GammaMode {
    /// Every shared action at `agent.gamma` (the slider): the paper's.
    #[default]
    Fixed,
    /// Per tick, up to the slider: the further the operator's action lies
    /// from what the demonstrations did in this state, the more the agent
    /// assists ([`teleop_agent::fit`]); an operator acting like the
    /// demonstrations is left alone. Diffusion agents only.
    Adaptive,
    /// Per tick, up to the slider: the further the operator's action lies
    /// from the agent's own samples for this state, in units of their
    /// spread, the more the agent assists ([`teleop_agent::confidence`]);
    /// where the agent is unsure it leaves the operator alone. Diffusion
    /// agents only; `agent.confidence-samples` extra reverse passes a tick.
    Confidence,
}

/// `[agent]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
#[non_exhaustive]
pub struct AgentSettings {
    /// Control ratio gamma in [0, 1]; 0 is pure human control.
    pub gamma: f32,
    /// How the agent shares control; the model file must be of the kind
    /// the mode needs (a diffusion agent, or a BC policy for `bc-blend`).
    pub mode: SharedControl,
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
    /// The diffusion agent's reverse process.
    pub sampler: SamplerSetting,
    /// DDIM's network evaluations per shared action, 1..=1000 (fewer if
    /// `k` is smaller).
    pub sampler_steps: usize,
    /// The bound (normalised units) the operator's action is clamped to
    /// before forward diffusion, (0, 1000]: 1 is the normalisation range
    /// the network was trained on; the default, 3, was chosen on tuning
    /// seeds ([`teleop_agent::HUMAN_CLIP`]).
    pub human_clip: f32,
    /// Fixed gamma, or adaptive up to `gamma`.
    pub gamma_mode: GammaMode,
    /// Adaptive gamma: the percentile (0..100) of the demonstrations' own
    /// fit distances below which the agent leaves the operator alone.
    pub adaptive_percentile: f64,
    /// Adaptive gamma: the fit distance, as a multiple (> 1) of that
    /// percentile's, at which the agent assists at the full ceiling.
    pub adaptive_span: f32,
    /// Adaptive gamma: how slowly the assistance falls once the
    /// operator's actions fit again (s; the time constant of
    /// [`teleop_agent::ReleaseHold`]), [0, 60]; 0, the default: each tick
    /// its own.
    pub adaptive_release_s: f64,
    /// Confidence gamma: the agent's own samples a tick, 2..=64.
    pub confidence_samples: usize,
    /// Confidence gamma: the score (the operator's distance from the
    /// samples' mean in units of their spread) below which the operator
    /// is left alone; about 1 for an action the agent could have drawn.
    pub confidence_low: f32,
    /// Confidence gamma: the score (> `confidence-low`) at which the agent
    /// assists at the full ceiling.
    pub confidence_high: f32,
    /// Confidence gamma: how slowly the assistance falls once the
    /// operator's actions look like the agent's again (s; the time
    /// constant of [`teleop_agent::ReleaseHold`]), [0, 60]; 0, the
    /// default: each tick its own.
    pub confidence_release_s: f64,
}

impl Default for AgentSettings {
    fn default() -> Self {
        Self {
            gamma: 0.0,
            mode: SharedControl::Diffusion,
            assist_deadline_ms: 2.0,
            model: None,
            bootstrap_episodes: 0,
            sampler: SamplerSetting::Ddpm,
            sampler_steps: 4,
            human_clip: teleop_agent::HUMAN_CLIP,
            gamma_mode: GammaMode::Fixed,
            adaptive_percentile: 75.0,
            adaptive_span: 2.0,
            adaptive_release_s: 0.0,
            confidence_samples: 8,
            confidence_low: 1.5,
            confidence_high: 3.0,
            confidence_release_s: 0.0,
        }
    }
}

impl AgentSettings {
    /// How long ik-blend waits for a reply.
    pub fn assist_deadline(&self) -> std::time::Duration {
        std::time::Duration::from_secs_f64(self.assist_deadline_ms / 1000.0)
    }

    /// The reverse process of `agent.sampler` and `agent.sampler-steps`.
    pub fn sampler(&self) -> teleop_agent::Sampler {
        match self.sampler {
            SamplerSetting::Ddpm => teleop_agent::Sampler::Ddpm,
            SamplerSetting::Ddim => teleop_agent::Sampler::Ddim {
                steps: self.sampler_steps,
            },
        }
    }

    /// Checks gamma, the deadline, the sampler's steps, and that a named
    /// model exists or the bootstrap will make it.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let gamma = self.gamma;
        if !shared_types::is_valid_gamma(gamma) {
            return Err(InvalidSetting::new(
                "agent.gamma",
                format!("{gamma} is outside [0, 1]"),
            ));
        }
        let deadline = self.assist_deadline_ms;
        if !(deadline.is_finite() && deadline > 0.0 && deadline <= 10_000.0) {
            return Err(InvalidSetting::new(
                "agent.assist-deadline-ms",
                format!("{deadline} is outside (0, 10000]"),
            ));
        }
        if !(1..=1000).contains(&self.sampler_steps) {
            return Err(InvalidSetting::new(
                "agent.sampler-steps",
                format!("{} is outside [1, 1000]", self.sampler_steps),
            ));
        }
        let clip = self.human_clip;
        if !(clip.is_finite() && clip > 0.0 && clip <= 1000.0) {
            return Err(InvalidSetting::new(
                "agent.human-clip",
                format!("{clip} is outside (0, 1000]"),
            ));
        }
        let p = self.adaptive_percentile;
        if !(p.is_finite() && (0.0..=100.0).contains(&p)) {
            return Err(InvalidSetting::new(
                "agent.adaptive-percentile",
                format!("{p} is outside [0, 100]"),
            ));
        }
        let span = self.adaptive_span;
        if !(span.is_finite() && span > 1.0 && span <= 1000.0) {
            return Err(InvalidSetting::new(
                "agent.adaptive-span",
                format!("{span} is outside (1, 1000]"),
            ));
        }
        if !(2..=64).contains(&self.confidence_samples) {
            return Err(InvalidSetting::new(
                "agent.confidence-samples",
                format!("{} is outside [2, 64]", self.confidence_samples),
            ));
        }
        let (low, high) = (self.confidence_low, self.confidence_high);
        if !(low.is_finite() && (0.0..1000.0).contains(&low)) {
            return Err(InvalidSetting::new(
                "agent.confidence-low",
                format!("{low} is outside [0, 1000)"),
            ));
        }
        if !(high.is_finite() && high > low && high <= 1000.0) {
            return Err(InvalidSetting::new(
                "agent.confidence-high",
                format!("{high}: need confidence-low ({low}) < high <= 1000"),
            ));
        }
        for (key, release) in [
            ("agent.adaptive-release-s", self.adaptive_release_s),
            ("agent.confidence-release-s", self.confidence_release_s),
        ] {
            if !(release.is_finite() && (0.0..=60.0).contains(&release)) {
                return Err(InvalidSetting::new(
                    key,
                    format!("{release} is outside [0, 60]"),
                ));
            }
        }
        if self.gamma_mode != GammaMode::Fixed && self.mode != SharedControl::Diffusion {
            return Err(InvalidSetting::new(
                "agent.gamma-mode",
                "adaptive and confidence gamma need agent.mode = \"diffusion\" (they measure the operator's action with the diffusion agent)",
            ));
        }
        // A named model is loaded by the assist process even at gamma 0,
        // since gamma can be raised while running.
        if let Some(model) = &self.model
            && !model.is_file()
            && self.bootstrap_episodes == 0
        {
            return Err(InvalidSetting::new(
                "agent.model",
                format!(
                    "model file {} does not exist (train one with teleop-train, or set agent.bootstrap-episodes to collect and train it first)",
                    model.display()
                ),
            ));
        }
        if self.bootstrap_episodes > 0 && self.model.is_none() {
            return Err(InvalidSetting::new(
                "agent.bootstrap-episodes",
                "needs agent.model: the file the bootstrap writes",
            ));
        }
        Ok(())
    }
}
