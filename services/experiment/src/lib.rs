//! The process group's per-tick logic in one process, for offline
//! collection, evaluation and experiments.
//!
//! [`InProcessGroup`] drives the stages the processes drive, with the same
//! messages routed by the same graph ([`in_process::deliver`]): each tick
//! goes to the [`DriverStage`], which applies the command it last got and
//! observes; the observation to the [`OperatorStage`], which answers it;
//! the answer to the [`IkBlendStage`], which makes the human action and
//! (when the agent has a say) an assist request; the request to the
//! [`AssistStage`], whose reply ik-blend blends into the command; and every
//! part to the [`RecorderStage`], which assembles the episodes. The runner
//! keeps only what the launcher would (episode ends, the operator's
//! effort), so a lockstep run of the process group and an in-process run
//! of the same profile give the same episodes, bit for bit.

#![warn(missing_docs)]

pub mod agents;
pub mod eval;
pub mod eval_cli;
pub mod eval_files;
pub mod experiment_cli;
pub mod fidelity;
pub mod fidelity_cli;
pub mod held_out;
pub mod metrics;

use anyhow::{Context, Result};
use shared_types::graph::Message;
use shared_types::{Command, EpisodeEvent, EpisodeEventKind, HumanAction, OperatorInput, Tick};
use teleop_agent::{Agent, Policy};
use teleop_assist::{AssistMode, AssistStage};
use teleop_driver::DriverStage;
use teleop_ik_blend::IkBlendStage;
use teleop_operator::OperatorStage;
use teleop_profile::{Profile, stages};
use teleop_recorder::{EpisodeRecord, RecorderStage};
use teleop_sim::SimRobot;
use teleop_stage_kit::{Stage, in_process};

pub use metrics::EpisodeMetrics;
use metrics::MetricsAccumulator;

/// How one episode ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeSummary {
    /// Episode index.
    pub episode: u64,
    /// Its seed.
    pub seed: u64,
    /// How it ended.
    pub outcome: EpisodeEventKind,
    /// Ticks it lasted.
    pub steps: u64,
    /// The operator's effort and the agent's alignment with them.
    pub metrics: EpisodeMetrics,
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

/// How the agent takes part in an in-process run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentMode {
    /// Shared control at the profile's gamma, as the assist process does.
    Shared,
    /// The agent alone, sampling from pure noise (the DP policy); the
    /// operator still runs but its action is ignored.
    Autonomous,
}

/// The whole group's logic for one profile, in this process.
pub struct InProcessGroup {
    profile: Profile,
    driver: DriverStage<SimRobot>,
    operator: OperatorStage,
    ik_blend: IkBlendStage,
    assist: Option<AssistStage>,
    recorder: Option<RecorderStage>,
}

impl InProcessGroup {
    /// Builds the group for `profile` (its task, seed, episodes, rate,
    /// operator, gamma). With `record`, finished episodes are assembled
    /// like the recorder's.
    pub fn new(profile: &Profile, record: bool) -> Result<Self> {
        let robot = stages::sim_robot(profile).context("building the simulation")?;
        let recorder = if record {
            Some(recorder_for(profile)?)
        } else {
            None
        };
        Ok(Self {
            profile: profile.clone(),
            driver: stages::driver(profile, robot, &Default::default()),
            operator: stages::operator(profile)?,
            ik_blend: stages::ik_blend(profile)?,
            assist: None,
            recorder,
        })
    }

    /// Lets `agent` share control (or act alone) as the assist process
    /// would, with the same per-tick noise seeds. Autonomous runs at gamma 1.
    pub fn with_agent(self, agent: Agent, mode: AgentMode) -> Result<Self> {
        self.with_policy(Policy::Diffusion(Box::new(agent)), mode)
    }

    /// Lets `policy` (the diffusion agent, or a BC policy that blends)
    /// share control or act alone, as the assist process would.
    /// Autonomous runs at gamma 1.
    pub fn with_policy(mut self, policy: Policy, mode: AgentMode) -> Result<Self> {
        let mode = match mode {
            AgentMode::Shared => AssistMode::Shared,
            AgentMode::Autonomous => {
                // The agent alone acts at gamma 1, and its episodes say so.
                self.profile.agent.gamma = 1.0;
                self.ik_blend = stages::ik_blend(&self.profile)?;
                if self.recorder.is_some() {
                    self.recorder = Some(recorder_for(&self.profile)?);
                }
                AssistMode::Autonomous
            }
        };
        self.assist = Some(stages::assist_with(&self.profile, policy, mode)?);
        Ok(self)
    }

    /// Runs until the profile's episode budget is used up (it must be > 0),
    /// calling `on_episode` after each; returns every summary and, when
    /// recording, every assembled episode. Each tick is delivered to the
    /// stages as the graph routes it ([`in_process::deliver`]).
    pub fn run(
        mut self,
        mut on_episode: impl FnMut(&EpisodeSummary),
    ) -> Result<(Vec<EpisodeSummary>, Vec<EpisodeRecord>)> {
        anyhow::ensure!(
            self.profile.episodes > 0,
            "an in-process run needs `episodes` > 0"
        );
        let mut summaries = Vec::new();
        let mut records = Vec::new();
        let mut metrics = MetricsAccumulator::default();
        in_process::form_group(&mut self.stages());
        for tick in 0.. {
            // The loop counter is the clock.
            let mut m = TickMessages::default();
            let clock = Tick {
                tick,
                ..Tick::default()
            };
            in_process::deliver(&mut self.stages(), clock.into(), |msg| m.note(msg));
            for event in &m.events {
                let kind = EpisodeEventKind::try_from(event.kind)?;
                if kind.is_end() {
                    // This tick's parts are the next episode's.
                    let s = EpisodeSummary {
                        episode: event.episode,
                        seed: event.seed,
                        outcome: kind,
                        steps: event.steps,
                        metrics: metrics.finish(event.episode),
                    };
                    on_episode(&s);
                    summaries.push(s);
                }
            }
            if let Some(recorder) = &mut self.recorder {
                for (_, ended) in recorder.take_ended() {
                    records.push(ended.map_err(|d| {
                        anyhow::anyhow!("episode {} incomplete: {}", d.episode, d.reason)
                    })?);
                }
            }
            if let (Some(input), Some(human), Some(cmd)) = (&m.input, &m.human, &m.command) {
                metrics.on_tick(input, human, cmd, self.operator.operator().phase());
            }
            // No observation: the episode budget is used up, the loop rests.
            if !m.observed {
                break;
            }
        }
        Ok((summaries, records))
    }

    /// Every stage of the group, in the graph's tick order.
    fn stages(&mut self) -> Vec<&mut dyn Stage> {
        let mut stages: Vec<&mut dyn Stage> =
            vec![&mut self.driver, &mut self.operator, &mut self.ik_blend];
        if let Some(assist) = &mut self.assist {
            stages.push(assist);
        }
        if let Some(recorder) = &mut self.recorder {
            stages.push(recorder);
        }
        stages
    }
}

/// The recorder for an in-process run of `profile`.
fn recorder_for(profile: &Profile) -> Result<RecorderStage> {
    let run_id = format!("inproc-s{}", profile.seed);
    let assembler = stages::assembler(profile, "in-process", run_id)?;
    Ok(RecorderStage::new(assembler))
}

/// What the runner keeps of one tick's messages: the episode events, and
/// the parts its metrics take.
#[derive(Default)]
struct TickMessages {
    events: Vec<EpisodeEvent>,
    observed: bool,
    input: Option<OperatorInput>,
    human: Option<HumanAction>,
    command: Option<Command>,
}

impl TickMessages {
    fn note(&mut self, message: &Message) {
        match message {
            Message::EpisodeEvent(e) => self.events.push(**e),
            Message::Observation(_) => self.observed = true,
            Message::OperatorInput(i) => self.input = Some(**i),
            Message::HumanAction(h) => self.human = Some(**h),
            Message::Command(c) => self.command = Some(**c),
            _ => {}
        }
    }
}
