//! `[agent]`: the shared-control agent, its control ratio and its model.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use teleop_runtime::InvalidSetting;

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
}

impl Default for AgentSettings {
    fn default() -> Self {
        Self {
            gamma: 0.0,
            mode: SharedControl::Diffusion,
            assist_deadline_ms: 2.0,
            model: None,
            bootstrap_episodes: 0,
        }
    }
}

impl AgentSettings {
    /// How long ik-blend waits for a reply.
    pub fn assist_deadline(&self) -> std::time::Duration {
        std::time::Duration::from_secs_f64(self.assist_deadline_ms / 1000.0)
    }

    /// Checks gamma, the deadline, and that a named model exists or the
    /// bootstrap will make it.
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
