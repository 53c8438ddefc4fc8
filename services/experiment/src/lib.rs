//! The process group's per-tick logic in one process, for offline
//! collection, evaluation and experiments.
//!
//! [`InProcessGroup`] calls the same library code as the processes, in the
//! same order: the driver's [`EpisodeRunner`] applies the previous command
//! and observes, the operator answers the observation, ik-blend turns the
//! answer into the command. The messages it builds are the ones the
//! processes exchange, and episodes are assembled by the recorder's own
//! [`EpisodeAssembler`], so a lockstep run of the process group and an
//! in-process run of the same profile give the same episodes.

#![warn(missing_docs)]

use anyhow::{Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use shared_types::{
    Command, EpisodeEventKind, HumanAction, Observation, OperatorInput, OperatorSource, TaskId,
};
use teleop_agent::{Agent, sampling_seed};
use teleop_driver::{EpisodeRunner, SimRobot};
use teleop_ik_blend::{IkBlend, Retargeting, SafetyLimits, service::measured_arm};
use teleop_operator::{OperatorParams, SceneView, SurrogateOperator, operator_seed};
use teleop_recorder::{EpisodeAssembler, EpisodeMeta, EpisodeRecord};
use teleop_runtime::profile::Profile;

/// How one episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeSummary {
    /// Episode index.
    pub episode: u64,
    /// Its seed.
    pub seed: u64,
    /// How it ended.
    pub outcome: EpisodeEventKind,
    /// Ticks it lasted.
    pub steps: u64,
}

/// Success rate and mean length of successful episodes.
pub fn success_stats(summaries: &[EpisodeSummary]) -> (f64, f64) {
    let ok: Vec<_> = summaries
        .iter()
        .filter(|s| s.outcome == EpisodeEventKind::Succeeded)
        .collect();
    let rate = if summaries.is_empty() {
        0.0
    } else {
        ok.len() as f64 / summaries.len() as f64
    };
    let mean = if ok.is_empty() {
        0.0
    } else {
        ok.iter().map(|s| s.steps as f64).sum::<f64>() / ok.len() as f64
    };
    (rate, mean)
}

/// The whole group's logic for one profile, in this process.
pub struct InProcessGroup {
    profile: Profile,
    runner: EpisodeRunner<SimRobot>,
    operator: SurrogateOperator,
    ik_blend: IkBlend,
    assembler: Option<EpisodeAssembler>,
    agent: Option<(Agent, AgentMode)>,
}

/// How the agent takes part in an in-process run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentMode {
    /// Shared control at the profile's gamma, as the assist process does.
    Shared,
    /// The agent alone, sampling from pure noise (the DP policy); the
    /// operator still runs but its action is ignored.
    Autonomous,
}

impl InProcessGroup {
    /// Builds the group for `profile` (its seed, episodes, rate, operator).
    /// With `record`, finished episodes are assembled like the recorder's.
    pub fn new(profile: &Profile, record: bool) -> Result<Self> {
        let period = profile.tick_period_s();
        let robot = SimRobot::new(period, profile.driver.episode_timeout_s)
            .context("building the simulation")?;
        let limits = SafetyLimits::for_period(
            period,
            profile.ik_blend.max_velocity_fraction,
            profile.ik_blend.gripper_speed,
        );
        let assembler = record.then(|| {
            let meta = EpisodeMeta {
                operator_profile: profile.operator.profile.name().to_owned(),
                gamma: profile.agent.gamma,
                rate_hz: profile.clock.rate_hz,
                clock_mode: "in-process".to_owned(),
                run_id: format!("inproc-s{}", profile.seed),
                profile: profile.to_toml_string(),
                ..EpisodeMeta::example()
            };
            EpisodeAssembler::new(TaskId::GripperPickPlace, meta)
        });
        Ok(Self {
            profile: profile.clone(),
            runner: EpisodeRunner::new(robot, profile.seed, profile.episodes),
            operator: SurrogateOperator::new(
                OperatorParams::for_skill(profile.operator.profile),
                period,
            ),
            ik_blend: IkBlend::new(Retargeting::default(), limits),
            assembler,
            agent: None,
        })
    }

    /// Lets `agent` share control (or act alone) as the assist process
    /// would, with the same per-tick noise seeds.
    pub fn with_agent(mut self, agent: Agent, mode: AgentMode) -> Self {
        self.agent = Some((agent, mode));
        self
    }

    /// Runs until the profile's episode budget is used up (it must be > 0),
    /// calling `on_episode` after each; returns every summary and, when
    /// recording, every assembled episode.
    pub fn run(
        mut self,
        mut on_episode: impl FnMut(&EpisodeSummary),
    ) -> Result<(Vec<EpisodeSummary>, Vec<EpisodeRecord>)> {
        anyhow::ensure!(
            self.profile.episodes > 0,
            "an in-process run needs `episodes` > 0"
        );
        let gamma = match self.agent {
            Some((_, AgentMode::Autonomous)) => 1.0,
            _ => self.profile.agent.gamma,
        };
        let mut summaries = Vec::new();
        let mut records = Vec::new();
        let mut command: Option<Command> = None;
        let mut operator_episode = None;
        for tick in 0.. {
            let outcome = self
                .runner
                .on_tick(tick, command.as_ref().map(|c| c.action()));
            for event in &outcome.events {
                let kind = EpisodeEventKind::try_from(event.kind)?;
                if kind.is_end() {
                    let s = EpisodeSummary {
                        episode: event.episode,
                        seed: event.seed,
                        outcome: kind,
                        steps: event.steps,
                    };
                    on_episode(&s);
                    summaries.push(s);
                }
                if let Some(a) = &mut self.assembler
                    && let Some(result) = a.on_episode_event(event)
                {
                    records.push(result.map_err(|d| {
                        anyhow::anyhow!("episode {} incomplete: {}", d.episode, d.reason)
                    })?);
                }
            }
            let Some(obs) = outcome.observation else {
                break;
            };
            command = Some(self.answer(&obs, gamma, &mut operator_episode));
        }
        Ok((summaries, records))
    }

    /// What the operator and ik-blend processes answer to `obs`.
    fn answer(
        &mut self,
        obs: &Observation,
        gamma: f32,
        operator_episode: &mut Option<u64>,
    ) -> Command {
        let mut input = match SceneView::from_observation(obs) {
            Some(view) => {
                if *operator_episode != Some(obs.episode) || obs.episode_step == 0 {
                    self.operator.reset(operator_seed(obs.episode_seed), &view);
                    *operator_episode = Some(obs.episode);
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
        let arm = measured_arm(obs);
        let human = self.ik_blend.human_action(&arm, &input);
        // What ik-blend asks the assist process for, and what it answers.
        let shared = match &self.agent {
            Some((agent, mode)) if gamma > 0.0 && human.valid => {
                let mut rng = ChaCha8Rng::seed_from_u64(sampling_seed(
                    self.profile.seed,
                    obs.episode,
                    obs.tick,
                ));
                match mode {
                    AgentMode::Shared => agent.shared(obs.values(), &human.action, gamma, &mut rng),
                    AgentMode::Autonomous => agent.autonomous(obs.values(), &mut rng),
                }
            }
            _ => None,
        };
        let out = self
            .ik_blend
            .command(&arm, &human, gamma, shared.as_deref());
        let mut human = HumanAction {
            tick: obs.tick,
            episode: obs.episode,
            ..HumanAction::default()
        };
        human.ik_converged = u32::from(out.ik_converged);
        human.set_action(&out.human_action);
        let mut command = Command {
            tick: obs.tick,
            episode: obs.episode,
            source: out.source as u32,
            gamma,
            flags: out.flags,
            ..Command::default()
        };
        command.set_action(&out.command);
        if let Some(a) = &mut self.assembler {
            a.on_observation(obs);
            a.on_operator_input(&input);
            a.on_human_action(&human);
            a.on_command(&command);
        }
        command
    }
}
