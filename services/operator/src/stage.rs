//! The operator stage: one entry point per observation, for the process
//! loop and the in-process runner alike.

use shared_types::{Observation, OperatorInput, OperatorSource, TaskId};
use teleop_runtime::profile::Profile;

use crate::surrogate::{SurrogateError, SurrogateOperator};
use crate::{OperatorParams, SceneView, operator_seed};

/// Why the stage of a profile could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum OperatorSetupError {
    /// The profile's task is unknown.
    #[error(transparent)]
    Profile(#[from] teleop_runtime::profile::ProfileError),
    /// No surrogate plan for the task.
    #[error(transparent)]
    Plan(#[from] SurrogateError),
}

/// The surrogate operator with its episode policy: it starts each episode
/// afresh (seeded from the episode's seed) on the episode's first
/// observation, or on the first it sees of an episode (a restarted
/// operator), and answers an unusable observation with an invalid input.
///
/// Time budget: [`OperatorStage::on_observation`] is a few microseconds
/// (the hand is integrated in 5 ms steps of the tick).
#[derive(Debug)]
pub struct OperatorStage {
    task: TaskId,
    operator: SurrogateOperator,
    episode: Option<u64>,
}

impl OperatorStage {
    /// The stage for `task` with the surrogate `params`, ticks of `period` s.
    pub fn new(task: TaskId, params: OperatorParams, period: f64) -> Result<Self, SurrogateError> {
        Ok(Self {
            task,
            operator: SurrogateOperator::new(task, params, period)?,
            episode: None,
        })
    }

    /// The stage a run of `profile` uses: its task, its operator profile,
    /// its tick period.
    pub fn for_profile(profile: &Profile) -> Result<Self, OperatorSetupError> {
        let params = OperatorParams::for_skill(profile.operator.profile);
        Ok(Self::new(
            profile.task_id()?,
            params,
            profile.tick_period_s(),
        )?)
    }

    /// The surrogate (its phase, for tools and tests).
    pub fn operator(&self) -> &SurrogateOperator {
        &self.operator
    }

    /// The operator's input for `obs`: same tick, episode and stamps. An
    /// observation of the wrong size or with a non-finite value gets an
    /// input with `valid = 0` (ik-blend holds the robot still).
    pub fn on_observation(&mut self, obs: &Observation) -> OperatorInput {
        let mut input = match SceneView::from_observation(self.task, obs) {
            Some(view) => {
                if self.episode != Some(obs.episode) || obs.episode_step == 0 {
                    self.operator.reset(operator_seed(obs.episode_seed), &view);
                    self.episode = Some(obs.episode);
                }
                self.operator.act(&view)
            }
            None => OperatorInput {
                source: OperatorSource::Surrogate as u32,
                ..OperatorInput::default()
            },
        };
        input.tick = obs.tick;
        input.episode = obs.episode;
        input.stamps = obs.stamps;
        input
    }
}
