//! Any trained policy a run can load: the diffusion agent or the BC
//! baseline, told apart by the model file's `format`.

use std::path::Path;

use shared_types::TaskId;

use crate::bc::BcPolicy;
use crate::bc_file::{BC_FORMAT_NAME, BC_RNN_FORMAT_NAME, load_bc_for_rate, load_bc_rnn_for_rate};
use crate::bc_rnn::BcRnnPolicy;
use crate::file::{FORMAT_NAME, header_info, load_for_rate, malformed, read_file};
use crate::{Agent, AgentError};

/// A loaded policy.
#[derive(Debug, Clone)]
pub enum Policy {
    /// The diffusion agent (shared control by partial diffusion; alone,
    /// sampling from pure noise).
    Diffusion(Box<Agent>),
    /// The BC baseline (shared control by blending; alone, its output).
    Bc(Box<BcPolicy>),
    /// The BC-RNN baseline (as BC, its hidden state carried per episode).
    BcRnn(Box<BcRnnPolicy>),
}

impl Policy {
    /// What kind of model it is, for messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Diffusion(_) => "diffusion agent",
            Self::Bc(_) => "BC policy",
            Self::BcRnn(_) => "BC-RNN policy",
        }
    }

    /// Action dimensions.
    pub fn action_dim(&self) -> usize {
        match self {
            Self::Diffusion(a) => a.meta().action_dim,
            Self::Bc(p) => p.meta().action_dim,
            Self::BcRnn(p) => p.meta().action_dim,
        }
    }

    /// The summary of its training data.
    pub fn training(&self) -> &crate::TrainingSummary {
        match self {
            Self::Diffusion(a) => &a.meta().training,
            Self::Bc(p) => &p.meta().training,
            Self::BcRnn(p) => &p.meta().training,
        }
    }
}

/// Reads the model file `path`, whichever kind it is, for a run of `task`
/// at `rate_hz` (the checks of [`load_for_rate`] and [`load_bc_for_rate`]).
pub fn load_policy_for_rate(path: &Path, task: TaskId, rate_hz: f64) -> Result<Policy, AgentError> {
    let buffer = read_file(path)?;
    let info = header_info(path, &buffer)?;
    match info.get("format").map(String::as_str) {
        Some(FORMAT_NAME) => {
            load_for_rate(path, task, rate_hz).map(|a| Policy::Diffusion(Box::new(a)))
        }
        Some(BC_FORMAT_NAME) => {
            load_bc_for_rate(path, task, rate_hz).map(|p| Policy::Bc(Box::new(p)))
        }
        Some(BC_RNN_FORMAT_NAME) => {
            load_bc_rnn_for_rate(path, task, rate_hz).map(|p| Policy::BcRnn(Box::new(p)))
        }
        other => Err(malformed(
            path,
            format!(
                "format is {other:?}, expected '{FORMAT_NAME}', '{BC_FORMAT_NAME}' or '{BC_RNN_FORMAT_NAME}'"
            ),
        )),
    }
}
