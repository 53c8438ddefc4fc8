//! The operator stage: one entry point per observation, which its
//! [`teleop_stage_kit::Stage`] impl calls for both runners.

use shared_types::{Observation, OperatorInput, OperatorSource, TaskId};
use teleop_stage_kit::{Throttle, warn_throttled};

use crate::persona::{PersonaChoice, operator_of};
use crate::pilot::{Pilot, PilotSpec};
use crate::surrogate::{SurrogateError, SurrogateOperator};
use crate::{OperatorParams, OperatorSettings, OperatorSkill, SceneView, operator_seed};

/// Why the operator stage of a profile could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OperatorSetupError {
    /// No plan for the task.
    #[error(transparent)]
    Surrogate(#[from] SurrogateError),
    /// A setting of `[operator]` is wrong.
    #[error(transparent)]
    Setting(#[from] teleop_stage_kit::InvalidSetting),
}

/// The surrogate operator with its episode policy: it starts each episode
/// afresh (seeded from the episode's seed, as the episode's persona) on the
/// episode's first observation, or on the first it sees of an episode (a
/// restarted operator), and answers an unusable observation with an
/// invalid input. Its pilot, if any, corrupts the input it sends.
///
/// Time budget: [`OperatorStage::on_observation`] is a few microseconds
/// (the hand is integrated in 5 ms steps of the tick).
#[derive(Debug)]
pub struct OperatorStage {
    task: TaskId,
    operator: SurrogateOperator,
    skill: OperatorSkill,
    persona: PersonaChoice,
    perception_noise: f64,
    pilot: Pilot,
    period: f64,
    episode: Option<u64>,
    unusable_warning: Throttle,
}

impl OperatorStage {
    /// The stage for `task` with the surrogate `params` (the demonstrator,
    /// no pilot), ticks of `period` s.
    pub fn new(task: TaskId, params: OperatorParams, period: f64) -> Result<Self, SurrogateError> {
        Ok(Self {
            task,
            operator: SurrogateOperator::new(task, params, period)?,
            skill: OperatorSkill::Skilled,
            persona: PersonaChoice::Demonstrator,
            perception_noise: 0.0,
            pilot: Pilot::new(PilotSpec::NONE, params.max_speed, period),
            period,
            episode: None,
            unusable_warning: Throttle::per_second(),
        })
    }

    /// The stage of `[operator]` `settings` for `task`, ticks of `period` s.
    pub fn from_settings(
        task: TaskId,
        settings: &OperatorSettings,
        period: f64,
    ) -> Result<Self, OperatorSetupError> {
        let params = OperatorParams::for_skill(settings.profile);
        let mut stage = Self::new(task, params, period)?;
        stage.skill = settings.profile;
        stage.persona = settings.persona_choice()?;
        stage.perception_noise = settings.perception_noise_m;
        stage.pilot = Pilot::new(settings.pilot_spec(), params.max_speed, period);
        Ok(stage)
    }

    /// Whether the surrogate steers the gripper's orientation by what it
    /// sees (ik-blend's relative mapping, the default) or holds its hand
    /// at the orientation it wants (the absolute mapping).
    pub fn set_orientation_feedback(&mut self, on: bool) {
        self.operator.set_orientation_feedback(on);
    }

    /// Starts the episode of `episode_seed` as its persona, from `view`.
    fn start_episode(&mut self, episode_seed: u64, view: &SceneView) {
        let persona = self.persona.for_episode(episode_seed);
        let (params, style) = operator_of(self.skill, persona);
        self.operator
            .set_operator(params, style, self.perception_noise);
        self.pilot = Pilot::new(self.pilot.spec(), params.max_speed, self.period);
        let seed = operator_seed(episode_seed);
        self.pilot.reset(seed ^ 0x7069_6c6f_7421);
        self.operator.reset(seed, view);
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
                    if self.episode != Some(obs.episode) {
                        tracing::info!(
                            tick = obs.tick,
                            episode = obs.episode,
                            "operator starts episode"
                        );
                    }
                    self.start_episode(obs.episode_seed, &view);
                    self.episode = Some(obs.episode);
                }
                let mut input = self.operator.act(&view);
                self.pilot.corrupt(&mut input);
                input
            }
            None => {
                warn_throttled!(
                    self.unusable_warning,
                    tick = obs.tick,
                    len = obs.len,
                    "observation unusable (size or NaN): no input"
                );
                OperatorInput {
                    source: OperatorSource::Surrogate as u32,
                    ..OperatorInput::default()
                }
            }
        };
        input.tick = obs.tick;
        input.episode = obs.episode;
        input.stamps = obs.stamps;
        input
    }
}
