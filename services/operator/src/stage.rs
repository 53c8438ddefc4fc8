//! The operator stage: one entry point per observation, for the process
//! loop and the in-process runner alike.

use shared_types::{Observation, OperatorInput, OperatorSource, TaskId};

use crate::surrogate::{SurrogateError, SurrogateOperator};
use crate::{OperatorParams, OperatorSettings, SceneView, operator_seed};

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

    /// The stage of `[operator]` `settings` for `task`, ticks of `period` s.
    pub fn from_settings(
        task: TaskId,
        settings: &OperatorSettings,
        period: f64,
    ) -> Result<Self, SurrogateError> {
        Self::new(task, OperatorParams::for_skill(settings.profile), period)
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
