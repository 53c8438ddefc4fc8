//! The process group's per-tick logic in one process, for offline
//! collection, evaluation and experiments.
//!
//! [`InProcessGroup`] drives the stages the processes drive, in the
//! graph's order, with the same messages: the [`DriverStage`] checks the
//! previous command, applies it and observes, the [`OperatorStage`]
//! answers the observation, the [`IkBlendStage`] turns the answer into the
//! human action and (when the agent has a say) an assist request, the
//! [`AssistStage`] replies, ik-blend blends the reply into the command,
//! and the recorder's [`EpisodeAssembler`] builds the episodes — the steps
//! of the graph's [`tick_order`], one after the other. Nothing
//! per-tick lives here, so a lockstep run of the process group and an
//! in-process run of the same profile give the same episodes, bit for bit.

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
use shared_types::graph::{Step, tick_order};
use shared_types::{
    AssistReply, Command, EpisodeEvent, EpisodeEventKind, Observation, OperatorInput,
};
use teleop_agent::{Agent, Policy};
use teleop_assist::{AssistMode, AssistStage};
use teleop_driver::DriverStage;
use teleop_ik_blend::{HumanStep, IkBlendStage};
use teleop_operator::OperatorStage;
use teleop_profile::{Profile, stages};
use teleop_recorder::{EpisodeAssembler, EpisodeRecord};
use teleop_sim::SimRobot;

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
    assembler: Option<EpisodeAssembler>,
}

impl InProcessGroup {
    /// Builds the group for `profile` (its task, seed, episodes, rate,
    /// operator, gamma). With `record`, finished episodes are assembled
    /// like the recorder's.
    pub fn new(profile: &Profile, record: bool) -> Result<Self> {
        let robot = stages::sim_robot(profile).context("building the simulation")?;
        let assembler = if record {
            Some(assembler_for(profile)?)
        } else {
            None
        };
        Ok(Self {
            profile: profile.clone(),
            driver: stages::driver(profile, robot, &Default::default()),
            operator: stages::operator(profile)?,
            ik_blend: stages::ik_blend(profile)?,
            assist: None,
            assembler,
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
                if self.assembler.is_some() {
                    self.assembler = Some(assembler_for(&self.profile)?);
                }
                AssistMode::Autonomous
            }
        };
        self.assist = Some(stages::assist_with(&self.profile, policy, mode)?);
        Ok(self)
    }

    /// Runs until the profile's episode budget is used up (it must be > 0),
    /// calling `on_episode` after each; returns every summary and, when
    /// recording, every assembled episode. Each tick runs the graph's steps
    /// in [`tick_order`].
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
        let mut command: Option<Command> = None;
        let mut metrics = MetricsAccumulator::default();
        let mut tick = 0;
        loop {
            let mut m = TickMessages::default();
            for step in tick_order() {
                match step {
                    // The loop counter is the clock.
                    Step::Tick => {}
                    Step::Observe => {
                        // The command of the previous tick arrives (its period
                        // is stepped at once, as in the driver process), then
                        // the tick.
                        if let Some(c) = &command {
                            self.driver.on_command(c);
                            self.driver.advance();
                        }
                        let out = self.driver.on_tick(tick);
                        m.events = out.events;
                        m.observation = out.observation;
                    }
                    Step::Operate => {
                        m.input = m
                            .observation
                            .as_ref()
                            .map(|o| self.operator.on_observation(o))
                    }
                    Step::HumanAction => {
                        if let (Some(obs), Some(input)) = (&m.observation, &m.input) {
                            m.human =
                                Some(self.ik_blend.on_input(obs, input, self.assist.is_some()));
                        }
                    }
                    Step::Assist => {
                        // No deadline in process: the reply is always in time.
                        let request = m.human.as_ref().and_then(|h| h.request.as_ref());
                        if let (Some(assist), Some(request)) = (&mut self.assist, request) {
                            m.reply = assist.reply(request, 0);
                        }
                    }
                    Step::Blend => {
                        m.command = m
                            .human
                            .is_some()
                            .then(|| self.ik_blend.on_reply(m.reply.as_ref()));
                    }
                    Step::Record => {
                        // As the recorder: every part of a tick before the
                        // episode events.
                        if let (Some(a), Some(obs), Some(input), Some(human), Some(cmd)) = (
                            &mut self.assembler,
                            &m.observation,
                            &m.input,
                            &m.human,
                            &m.command,
                        ) {
                            a.on_observation(obs);
                            a.on_operator_input(input);
                            a.on_human_action(&human.human);
                            if let Some(reply) = &m.reply {
                                a.on_assist_reply(reply);
                            }
                            a.on_command(cmd);
                        }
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
                            if let Some(a) = &mut self.assembler
                                && let Some(result) = a.on_episode_event(event)
                            {
                                records.push(result.map_err(|d| {
                                    anyhow::anyhow!(
                                        "episode {} incomplete: {}",
                                        d.episode,
                                        d.reason
                                    )
                                })?);
                            }
                        }
                        if let (Some(input), Some(human), Some(cmd)) =
                            (&m.input, &m.human, &m.command)
                        {
                            metrics.on_tick(
                                input,
                                &human.human,
                                cmd,
                                self.operator.operator().phase(),
                            );
                        }
                    }
                }
            }
            // No observation: the episode budget is used up, the loop rests.
            if m.observation.is_none() {
                break;
            }
            command = m.command;
            tick += 1;
        }
        Ok((summaries, records))
    }
}

/// The recorder's assembler for an in-process run of `profile`.
fn assembler_for(profile: &Profile) -> Result<EpisodeAssembler> {
    let run_id = format!("inproc-s{}", profile.seed);
    Ok(stages::assembler(profile, "in-process", run_id)?)
}

/// The messages of one tick, as the steps fill them in.
#[derive(Default)]
struct TickMessages {
    events: Vec<EpisodeEvent>,
    observation: Option<Observation>,
    input: Option<OperatorInput>,
    human: Option<HumanStep>,
    reply: Option<AssistReply>,
    command: Option<Command>,
}
