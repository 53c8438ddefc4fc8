//! `teleop run`'s overrides of a profile's fields on the command line
//! (clap), and the value parsers the research jobs share; the `teleop`
//! command line itself is `teleop-cli`'s.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use teleop_profile::{ClockModeSetting, OperatorSpec, Profile};

/// Profile fields the command line can override.
#[derive(Debug, Clone, Default, PartialEq, Args)]
pub struct Overrides {
    /// Stop after N episodes (0: until Ctrl-C).
    #[arg(long, value_name = "N")]
    pub episodes: Option<u64>,
    /// The run seed.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// The surrogate operator: skilled, unskilled, a persona (ada .. eli)
    /// or held-out, noisy[-RATE], laggy[-RATE].
    #[arg(long, value_name = "NAME", value_parser = OperatorSpec::parse)]
    pub operator: Option<OperatorSpec>,
    /// The clock: fixed-rate or lockstep.
    #[arg(long, value_name = "NAME", value_parser = parse_mode)]
    pub mode: Option<ClockModeSetting>,
    /// The tick rate.
    #[arg(long, value_name = "HZ")]
    pub rate_hz: Option<f64>,
    /// The dataset directory.
    #[arg(long, value_name = "DIR")]
    pub dataset: Option<PathBuf>,
    /// The parent of the run directory.
    #[arg(long, value_name = "DIR")]
    pub runs_dir: Option<PathBuf>,
    /// The control ratio, in [0, 1].
    #[arg(long, value_name = "G")]
    pub gamma: Option<f32>,
    /// The agent's model file.
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,
    /// Human-only episodes to collect and train on when the model file is
    /// missing (0: the model must exist).
    #[arg(long, value_name = "N")]
    pub bootstrap_episodes: Option<u64>,
    /// Human-only: no model, no assist, gamma 0 (applied after the agent
    /// options).
    #[arg(long)]
    pub no_agent: bool,
    /// This is the other host of a group over two hosts: play the roles
    /// the profile's `[link] remote` names (its tunnel connects to
    /// `link.endpoint`).
    #[arg(long)]
    pub remote: bool,
}

fn parse_mode(text: &str) -> Result<ClockModeSetting, String> {
    match text {
        "fixed-rate" => Ok(ClockModeSetting::FixedRate),
        "lockstep" => Ok(ClockModeSetting::Lockstep),
        other => Err(format!("unknown mode {other:?} (fixed-rate, lockstep)")),
    }
}

/// A gamma in [0, 1] (`--gamma`, `teleop set-gamma`).
pub fn parse_gamma(text: &str) -> Result<f32, String> {
    let gamma: f32 = text
        .parse()
        .map_err(|_| format!("{text:?} is not a number"))?;
    if shared_types::is_valid_gamma(gamma) {
        Ok(gamma)
    } else {
        Err(format!("gamma {gamma} is outside [0, 1]"))
    }
}

/// A count of at least 1 (`--epochs`, `--jobs`).
pub fn at_least_one(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if n > 0 => Ok(n),
        Ok(_) => Err("must be at least 1".to_owned()),
        Err(_) => Err(format!("{text:?} is not a count")),
    }
}

impl Overrides {
    /// Applies the overrides and re-validates.
    pub fn apply(&self, profile: &mut Profile) -> Result<()> {
        if let Some(v) = self.episodes {
            profile.episodes = v;
        }
        if let Some(v) = self.seed {
            profile.seed = v;
        }
        if let Some(v) = self.operator {
            v.apply(&mut profile.operator);
        }
        if let Some(v) = self.mode {
            profile.clock.mode = v;
        }
        if let Some(v) = self.rate_hz {
            profile.clock.rate_hz = v;
        }
        if let Some(v) = &self.dataset {
            profile.recorder.dataset = v.clone();
        }
        if let Some(v) = &self.runs_dir {
            profile.logging.runs_dir = v.clone();
        }
        if let Some(v) = self.gamma {
            profile.agent.gamma = v;
        }
        if let Some(v) = &self.model {
            profile.agent.model = Some(v.clone());
        }
        if let Some(v) = self.bootstrap_episodes {
            profile.agent.bootstrap_episodes = v;
        }
        if self.no_agent {
            profile.agent.model = None;
            profile.agent.bootstrap_episodes = 0;
            profile.agent.gamma = 0.0;
        }
        if self.remote {
            profile.link.side = teleop_profile::LinkSide::Remote;
        }
        profile
            .validate()
            .context("after applying the command-line overrides")?;
        Ok(())
    }
}
