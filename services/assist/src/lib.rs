//! The assist stage: for each [`AssistRequest`] from ik-blend it runs the
//! agent's shared control on the request's state and human action and
//! answers with an [`AssistReply`] for the same tick: the diffusion agent's
//! partial diffusion, or BC blending with a BC policy (the profile's
//! `agent.mode`).
//!
//! The per-request work is [`AssistStage::reply`], free of IPC so it runs
//! in-process too; its [`teleop_stage_kit::Stage`] is what both runners
//! drive (the process one is `teleop_processes::runner`).

#![warn(missing_docs)]

use anyhow::{Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use shared_types::{AssistReply, AssistRequest, Stage, TaskId};
use teleop_agent::{
    Agent, BcPolicy, BcRnnMemory, BcRnnPolicy, BcRnnScratch, BcScratch, Condition, ReleaseHold,
    Scratch, adaptive_gamma, blend_into, ramp_gamma, sampling_seed,
};

mod graph_stage;
mod settings;

pub use settings::{AgentSettings, GammaMode, SamplerSetting, SharedControl};
pub use teleop_agent::Policy;

/// [`AssistReply::status`]: `values` holds a valid shared action.
pub const STATUS_OK: u32 = 0;
/// [`AssistReply::status`]: the agent could not produce a finite action
/// (wrong dimensions or non-finite input or output); no values.
pub const STATUS_REJECTED: u32 = 1;

/// Running totals of the assist stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AssistCounters {
    /// Requests answered with a shared action.
    pub answered: u64,
    /// Requests answered with [`STATUS_REJECTED`].
    pub rejected: u64,
    /// Requests dropped because their deadline had passed on arrival.
    pub expired: u64,
}

/// How the stage answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AssistMode {
    /// Shared control at the request's gamma (the process group's mode):
    /// the diffusion agent forward-diffuses the human action to
    /// `k(gamma)` and denoises it; a BC policy blends,
    /// `(1 - gamma) a_h + gamma a_r`.
    Shared,
    /// The policy alone (the diffusion agent from pure noise, the DP
    /// policy; a BC policy's own action); the human action is ignored. For
    /// evaluation runs.
    Autonomous,
}

/// The policy and its working memory.
#[derive(Debug)]
enum Engine {
    Diffusion {
        agent: Box<Agent>,
        scratch: Scratch,
        previous: Condition,
    },
    Bc {
        policy: Box<BcPolicy>,
        scratch: BcScratch,
        action: Vec<f32>,
    },
    BcRnn {
        policy: Box<BcRnnPolicy>,
        memory: BcRnnMemory,
        scratch: BcRnnScratch,
        action: Vec<f32>,
    },
}

/// The policy and its working memory: turns requests into replies without
/// allocating.
///
/// Time budget: [`AssistStage::reply`] at gamma 1 is about 0.13 ms on
/// these machines for the diffusion agent (50 denoising steps), within the
/// 0.5 ms budget; a BC policy is one forward pass.
#[derive(Debug)]
pub struct AssistStage {
    engine: Engine,
    out: Vec<f32>,
    run_seed: u64,
    mode: AssistMode,
    counters: AssistCounters,
    adaptive: Option<Adaptive>,
    confidence: Option<Confidence>,
    /// The agent's own samples of a tick (confidence gamma), normalised.
    samples: Vec<f32>,
    expired_warning: teleop_stage_kit::Throttle,
}

/// Confidence gamma's thresholds ([`teleop_agent::confidence`]) and how
/// many samples of the agent alone it draws a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Confidence {
    /// The agent's samples a tick (`samples` holds them).
    samples: usize,
    /// The score below which the operator is left alone.
    low: f32,
    /// The score at which the agent assists at the ceiling.
    high: f32,
    /// The level of the last ticks, released slowly.
    hold: ReleaseHold,
}

/// Adaptive gamma's thresholds for the stage's agent ([`teleop_agent::fit`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Adaptive {
    /// The diffusion step the fit is measured at.
    k: usize,
    /// The fit distance below which the operator is left alone.
    low: f32,
    /// The multiple of `low` at which the agent assists at the ceiling.
    span: f32,
    /// The level of the last ticks, released slowly.
    hold: ReleaseHold,
}

impl AssistStage {
    /// A stage sampling with `agent` in shared control, its noise seeded
    /// from `run_seed` (the profile's `seed`).
    pub fn new(agent: Agent, run_seed: u64) -> Self {
        Self::with_mode(agent, run_seed, AssistMode::Shared)
    }

    /// Like [`Self::new`], answering in `mode`.
    pub fn with_mode(agent: Agent, run_seed: u64, mode: AssistMode) -> Self {
        Self::for_policy(Policy::Diffusion(Box::new(agent)), run_seed, mode)
    }

    /// A stage answering with `policy` in `mode`.
    pub fn for_policy(policy: Policy, run_seed: u64, mode: AssistMode) -> Self {
        let out = vec![0.0; policy.action_dim()];
        let engine = match policy {
            Policy::Diffusion(agent) => Engine::Diffusion {
                scratch: agent.scratch(),
                previous: Condition::for_agent(agent.meta()),
                agent,
            },
            Policy::Bc(policy) => Engine::Bc {
                scratch: policy.scratch(),
                action: vec![0.0; policy.meta().action_dim],
                policy,
            },
            Policy::BcRnn(policy) => Engine::BcRnn {
                memory: policy.memory(),
                scratch: policy.scratch(),
                action: vec![0.0; policy.meta().action_dim],
                policy,
            },
        };
        Self {
            engine,
            out,
            run_seed,
            mode,
            counters: AssistCounters::default(),
            adaptive: None,
            confidence: None,
            samples: Vec::new(),
            expired_warning: teleop_stage_kit::Throttle::per_second(),
        }
    }

    /// Applies `[agent]`'s sampler and gamma mode to the stage's policy,
    /// for a loop ticking at `rate_hz` (adaptive and confidence gamma's
    /// releases are in seconds). Adaptive gamma needs a diffusion agent whose file records
    /// how its training pairs fit it.
    pub fn configure(&mut self, settings: &AgentSettings, rate_hz: f64) -> Result<()> {
        self.adaptive = None;
        self.confidence = None;
        self.samples.clear();
        let Engine::Diffusion { agent, .. } = &mut self.engine else {
            if settings.gamma_mode != GammaMode::Fixed {
                anyhow::bail!(
                    "adaptive and confidence gamma need the diffusion agent, not a BC policy"
                );
            }
            return Ok(());
        };
        agent.set_sampler(settings.sampler());
        agent.set_human_clip(settings.human_clip);
        if settings.gamma_mode == GammaMode::Confidence {
            self.samples = vec![0.0; settings.confidence_samples * agent.meta().action_dim];
            self.confidence = Some(Confidence {
                samples: settings.confidence_samples,
                low: settings.confidence_low,
                high: settings.confidence_high,
                hold: ReleaseHold::new(settings.confidence_release_s * rate_hz),
            });
            tracing::info!(
                samples = settings.confidence_samples,
                low = settings.confidence_low,
                high = settings.confidence_high,
                release_s = settings.confidence_release_s,
                "confidence gamma"
            );
        }
        if settings.gamma_mode == GammaMode::Adaptive {
            let fit = agent.meta().training.fit.as_ref().context(
                "adaptive gamma needs a model that records how its training pairs fit it; this one predates it: retrain it (teleop train)",
            )?;
            let low = fit.percentile(settings.adaptive_percentile);
            self.adaptive = Some(Adaptive {
                k: fit.k,
                low,
                span: settings.adaptive_span,
                hold: ReleaseHold::new(settings.adaptive_release_s * rate_hz),
            });
            tracing::info!(
                k = fit.k,
                low,
                span = settings.adaptive_span,
                percentile = settings.adaptive_percentile,
                release_s = settings.adaptive_release_s,
                "adaptive gamma"
            );
        }
        Ok(())
    }

    /// The diffusion agent, if the stage runs one.
    pub fn agent(&self) -> Option<&Agent> {
        match &self.engine {
            Engine::Diffusion { agent, .. } => Some(agent),
            Engine::Bc { .. } | Engine::BcRnn { .. } => None,
        }
    }

    /// The totals so far.
    pub fn counters(&self) -> AssistCounters {
        self.counters
    }

    /// The reply to `request` at monotonic time `now_ns`, or `None` (counted
    /// as expired) if the request's deadline has already passed: ik-blend no
    /// longer waits for it.
    ///
    /// The diffusion agent's noise is seeded with
    /// `sampling_seed(run_seed, request.episode, request.tick)`, and an
    /// agent conditioned on the previous command reads it from the request
    /// (`AssistRequest::previous_command`), so the same request always gets
    /// the same reply; with a confidence release (and a BC-RNN policy's
    /// memory) the reply also depends on the episode's earlier requests,
    /// the same in every run of the episode in lockstep. The reply carries
    /// the request's tick, episode and stamps plus [`Stage::AssistReply`];
    /// its values are always finite (a failed sample is
    /// [`STATUS_REJECTED`] with no values). `denoise_steps` is 0 for a BC
    /// policy.
    pub fn reply(&mut self, request: &AssistRequest, now_ns: u64) -> Option<AssistReply> {
        if request.deadline_ns != 0 && now_ns >= request.deadline_ns {
            self.counters.expired += 1;
            return None;
        }
        // A gamma that is not a number from the wire means no assistance.
        let gamma = if request.gamma.is_finite() {
            request.gamma.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let mut used_gamma = gamma;
        let (sampled, denoise_steps) = match &mut self.engine {
            Engine::Diffusion {
                agent,
                scratch,
                previous,
            } => {
                let mut rng = ChaCha8Rng::seed_from_u64(sampling_seed(
                    self.run_seed,
                    request.episode,
                    request.tick,
                ));
                let state = previous.input(request.state(), request.previous_command());
                let human = request.human_action();
                let sampler = agent.sampler();
                match (state, self.mode) {
                    (None, _) => (false, 0),
                    (Some(state), AssistMode::Shared) => {
                        // Adaptive: one evaluation to see how well the
                        // operator's action fits, then assist that much.
                        // Confidence: the agent's own samples first, then
                        // assist as far as the action lies off them.
                        let (fit, spent) = if let Some(c) = self.confidence.as_mut() {
                            let fit = agent
                                .spread_score_into(
                                    state,
                                    human,
                                    &mut rng,
                                    scratch,
                                    &mut self.samples,
                                )
                                .map(|z| {
                                    let own = ramp_gamma(1.0, z, c.low, c.high);
                                    gamma * c.hold.level(request.episode, request.tick, own)
                                });
                            let each = sampler.evaluations(agent.meta().steps - 1);
                            (fit, fit.map_or(0, |_| (c.samples * each) as u32))
                        } else {
                            let fit = self.adaptive.as_mut().and_then(|a| {
                                agent
                                    .fit_distance_into(state, human, a.k, scratch)
                                    .map(|d| {
                                        let own = adaptive_gamma(1.0, d, a.low, a.span);
                                        gamma * a.hold.level(request.episode, request.tick, own)
                                    })
                            });
                            (fit, u32::from(fit.is_some()))
                        };
                        used_gamma = fit.unwrap_or(gamma);
                        if used_gamma <= 0.0 && fit.is_some() {
                            // Left alone: the operator's action as it is.
                            self.out.copy_from_slice(human);
                            (true, spent)
                        } else {
                            let k = agent.schedule().step_for_gamma(used_gamma);
                            let ok = agent.shared_into(
                                state,
                                human,
                                used_gamma,
                                &mut rng,
                                scratch,
                                &mut self.out,
                            );
                            (ok, sampler.evaluations(k) as u32 + spent)
                        }
                    }
                    (Some(state), AssistMode::Autonomous) => {
                        let ok = agent.autonomous_into(state, &mut rng, scratch, &mut self.out);
                        (ok, sampler.evaluations(agent.meta().steps - 1) as u32)
                    }
                }
            }
            Engine::Bc {
                policy,
                scratch,
                action,
            } => {
                let ok = policy.act_into(request.state(), scratch, action);
                let ok = ok
                    && combine(
                        self.mode,
                        request.human_action(),
                        action,
                        gamma,
                        &mut self.out,
                    );
                (ok, 0)
            }
            Engine::BcRnn {
                policy,
                memory,
                scratch,
                action,
            } => {
                // One LSTM step per request: the episode's requests in
                // order (every tick in lockstep and at gamma > 0).
                let ok = policy.act_into(request.state(), request.episode, memory, scratch, action);
                let ok = ok
                    && combine(
                        self.mode,
                        request.human_action(),
                        action,
                        gamma,
                        &mut self.out,
                    );
                (ok, 0)
            }
        };
        let ok = sampled && self.out.iter().all(|v| v.is_finite());
        let mut reply = AssistReply {
            tick: request.tick,
            episode: request.episode,
            denoise_steps,
            gamma: used_gamma,
            stamps: request.stamps,
            ..AssistReply::default()
        };
        if ok {
            reply.set_action(&self.out);
            reply.status = STATUS_OK;
            self.counters.answered += 1;
        } else {
            reply.status = STATUS_REJECTED;
            reply.denoise_steps = 0;
            self.counters.rejected += 1;
        }
        reply.stamps.mark_now(Stage::AssistReply);
        Some(reply)
    }
}

/// A BC policy's `action` as the reply in `mode`: alone, itself; shared,
/// blended with `human`. False when the lengths differ.
fn combine(mode: AssistMode, human: &[f32], action: &[f32], gamma: f32, out: &mut [f32]) -> bool {
    match mode {
        AssistMode::Autonomous => {
            out.copy_from_slice(action);
            true
        }
        AssistMode::Shared if human.len() == action.len() => {
            blend_into(human, action, gamma, out);
            true
        }
        AssistMode::Shared => false,
    }
}

/// Loads `agent.model` of `settings` for a run of `task` at `rate_hz`,
/// its noise seeded from the run's `seed`; refuses a model of another kind
/// than `agent.mode` needs.
pub fn load_stage(
    settings: &AgentSettings,
    task: TaskId,
    rate_hz: f64,
    seed: u64,
) -> Result<AssistStage> {
    let policy = load_policy(settings, task, rate_hz)?;
    configured_stage(policy, AssistMode::Shared, settings, rate_hz, seed)
}

/// A stage answering with `policy` in `mode`, configured by `settings` for
/// a run at `rate_hz` and seeded from the run's `seed`: what the assist
/// process runs ([`load_stage`]) and the in-process runner alike.
pub fn configured_stage(
    policy: Policy,
    mode: AssistMode,
    settings: &AgentSettings,
    rate_hz: f64,
    seed: u64,
) -> Result<AssistStage> {
    let mut stage = AssistStage::for_policy(policy, seed, mode);
    stage.configure(settings, rate_hz)?;
    Ok(stage)
}

/// Loads `agent.model` of `settings` (either kind) for a run of `task` at
/// `rate_hz`, checked against `agent.mode`.
pub fn load_policy(settings: &AgentSettings, task: TaskId, rate_hz: f64) -> Result<Policy> {
    let path = settings
        .model
        .as_deref()
        .context("the profile has no `agent.model`: the assist process has nothing to run")?;
    let policy = teleop_agent::load_policy_for_rate(path, task, rate_hz).with_context(|| {
        format!(
            "loading the agent model {} (`agent.model`) for task {}",
            path.display(),
            task.spec().name
        )
    })?;
    let fits = matches!(
        (settings.mode, &policy),
        (SharedControl::Diffusion, Policy::Diffusion(_))
            | (SharedControl::BcBlend, Policy::Bc(_) | Policy::BcRnn(_))
    );
    if !fits {
        anyhow::bail!(
            "{}: agent.mode is {} but the model is a {}",
            path.display(),
            settings.mode.name(),
            policy.kind()
        );
    }
    tracing::info!(
        model = %path.display(),
        kind = policy.kind(),
        mode = settings.mode.name(),
        sampler = %settings.sampler().label(),
        action_dim = policy.action_dim(),
        "agent loaded"
    );
    Ok(policy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;
    use rand_distr::StandardNormal;
    use shared_types::TaskId;
    use teleop_train::{BcConfig, TrainConfig, TrainingPairs, train, train_bc, train_runs};

    fn tiny_agent() -> Agent {
        let spec = TaskId::GripperPickPlace.spec();
        agent_for(spec.name, spec.observation_dim, spec.action_dim)
    }

    /// 128 pairs of normal states and uniform actions in [-0.5, 0.5).
    fn random_pairs(task: &str, sd: usize, ad: usize, seed: u64) -> TrainingPairs {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut pairs = TrainingPairs::new(task, sd, ad);
        for _ in 0..128 {
            let s: Vec<f32> = (0..sd).map(|_| rng.sample(StandardNormal)).collect();
            let a: Vec<f32> = (0..ad).map(|_| rng.random_range(-0.5..0.5)).collect();
            pairs.push(&s, &a).expect("pair");
        }
        pairs
    }

    fn agent_for(task: &str, sd: usize, ad: usize) -> Agent {
        let mut pairs = random_pairs(task, sd, ad, 3);
        pairs.episodes = 1;
        pairs.successes = 1;
        let config = TrainConfig {
            epochs: 2,
            min_steps: 0,
            batch_size: 64,
            hidden: 32,
            steps: 10,
            seed: 1,
            ..TrainConfig::default()
        };
        train(&pairs, &config, |_, _, _| {}).expect("train").agent
    }

    #[test]
    fn an_agent_conditioned_on_the_previous_command_reads_it_from_the_request() {
        let spec = TaskId::GripperPickPlace.spec();
        let pairs = random_pairs(spec.name, spec.observation_dim, spec.action_dim, 4);
        let config = TrainConfig {
            epochs: 2,
            min_steps: 0,
            hidden: 32,
            steps: 10,
            previous_action: true,
            ..TrainConfig::default()
        };
        let agent = train_runs(&pairs, &[(0, 64), (64, 64)], &config, |_, _, _| {})
            .expect("train")
            .agent;
        let mut stage = AssistStage::new(agent, 9);
        let mut with = |previous: Option<&[f32]>| {
            let mut r = request(5, 0.75);
            if let Some(p) = previous {
                r.set_previous_command(p);
            }
            stage.reply(&r, 0).expect("in time")
        };
        let a = with(Some(&[0.2; 8]));
        // The same request, the same reply; another previous command, another.
        assert_eq!(with(Some(&[0.2; 8])).values, a.values);
        assert_ne!(with(Some(&[-0.2; 8])).values, a.values);
        assert_eq!(a.status, STATUS_OK);
        // None: zeros, as at an episode's start in training.
        assert_eq!(with(None).values, with(Some(&[0.0; 8])).values);
        // A non-finite previous command is rejected, not sampled.
        let mut bad = [0.0f32; 8];
        bad[3] = f32::NAN;
        assert_eq!(with(Some(&bad)).status, STATUS_REJECTED);
    }

    fn request(tick: u64, gamma: f32) -> AssistRequest {
        let spec = TaskId::GripperPickPlace.spec();
        let mut r = AssistRequest {
            tick,
            episode: 2,
            gamma,
            deadline_ns: u64::MAX,
            ..AssistRequest::default()
        };
        let state: Vec<f32> = (0..spec.observation_dim).map(|i| 0.01 * i as f32).collect();
        let action = vec![0.1; spec.action_dim];
        r.set(&state, &action);
        r.stamps.mark(Stage::Tick, 10);
        r.stamps.mark(Stage::AssistRequest, 20);
        r
    }

    /// Where `agent`'s own samples for `state` centre (256 of them).
    fn own_centre(agent: &Agent, state: &[f32]) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 256;
        let mut centre = vec![0.0f32; agent.meta().action_dim];
        for _ in 0..n {
            let a = agent.autonomous(state, &mut rng).expect("sample");
            for (c, v) in centre.iter_mut().zip(a) {
                *c += v / n as f32;
            }
        }
        centre
    }

    #[test]
    fn confidence_gamma_leaves_an_action_the_agent_would_draw_and_helps_one_far_off() {
        let agent = tiny_agent();
        let r = request(7, 0.5);
        let centre = own_centre(&agent, r.state());
        let mut stage = AssistStage::new(agent, 9);
        let settings = AgentSettings {
            gamma_mode: GammaMode::Confidence,
            confidence_samples: 16,
            ..AgentSettings::default()
        };
        stage.configure(&settings, 20.0).expect("diffusion agent");
        let mut at = |human: &[f32]| {
            let mut q = r;
            q.set(r.state(), human);
            stage.reply(&q, 0).expect("in time")
        };
        let near = at(&centre);
        assert_eq!(
            near.gamma, 0.0,
            "an action the agent would draw is left alone"
        );
        assert_eq!(near.action(), centre.as_slice());
        let far: Vec<f32> = centre.iter().map(|c| c + 50.0).collect();
        let helped = at(&far);
        assert_eq!(helped.gamma, 0.5, "an action far off gets the ceiling");
        assert_eq!(helped.status, STATUS_OK);
        // 16 samples of the agent alone were spent on the score.
        assert!(helped.denoise_steps >= 16 * 10, "{}", helped.denoise_steps);
        // The same request, the same reply.
        assert_eq!(at(&far).values, helped.values);
    }

    /// Two stages of `agent` at 20 Hz, one configured with `settings`
    /// (a release of 1 s: 20 ticks), one with `no_release`.
    fn held_and_plain(
        agent: &Agent,
        settings: &AgentSettings,
        no_release: &AgentSettings,
    ) -> (AssistStage, AssistStage) {
        let (mut held, mut plain) = (
            AssistStage::new(agent.clone(), 9),
            AssistStage::new(agent.clone(), 9),
        );
        held.configure(settings, 20.0).expect("diffusion agent");
        plain.configure(no_release, 20.0).expect("diffusion agent");
        (held, plain)
    }

    /// The gamma `stage` answers `r` with, moved to `episode`, `tick` and
    /// the operator's action `human`.
    fn gamma_at(
        stage: &mut AssistStage,
        r: &AssistRequest,
        episode: u64,
        tick: u64,
        human: &[f32],
    ) -> f32 {
        let mut q = *r;
        (q.episode, q.tick) = (episode, tick);
        q.set(r.state(), human);
        stage.reply(&q, 0).expect("in time").gamma
    }

    #[test]
    fn a_confidence_release_keeps_helping_a_while_after_an_action_far_off() {
        let agent = tiny_agent();
        let r = request(7, 0.5);
        let centre = own_centre(&agent, r.state());
        let far: Vec<f32> = centre.iter().map(|c| c + 50.0).collect();
        let settings = AgentSettings {
            gamma_mode: GammaMode::Confidence,
            confidence_samples: 16,
            confidence_release_s: 1.0,
            ..AgentSettings::default()
        };
        let no_release = AgentSettings {
            confidence_release_s: 0.0,
            ..settings.clone()
        };
        let (mut held, mut plain) = held_and_plain(&agent, &settings, &no_release);
        let at = |stage: &mut AssistStage, episode: u64, tick: u64, human: &[f32]| {
            gamma_at(stage, &r, episode, tick, human)
        };
        assert_eq!(at(&mut held, 2, 7, &far), 0.5);
        // The next tick the action is the agent's own: still helped, by
        // the ceiling decayed over one tick of the release at least.
        let next = at(&mut held, 2, 8, &centre);
        assert!(next >= 0.5 * (-1.0f32 / 20.0).exp() - 1e-6, "{next}");
        // Without the release the same tick is its own level.
        at(&mut plain, 2, 7, &far);
        assert!(at(&mut plain, 2, 8, &centre) < next);
        // Another episode starts from its own level, as without a release.
        assert_eq!(at(&mut held, 3, 0, &centre), at(&mut plain, 3, 0, &centre));
    }

    #[test]
    fn an_adaptive_release_keeps_helping_a_while_after_an_action_that_does_not_fit() {
        let mut agent = tiny_agent();
        let r = request(7, 0.5);
        let centre = own_centre(&agent, r.state());
        let far: Vec<f32> = centre.iter().map(|c| c + 50.0).collect();
        // A calibration that puts the agent's own centre just under the
        // threshold: it is left alone, the far action gets the ceiling.
        let k = agent.fit_step();
        let fits = agent
            .fit_distance_into(r.state(), &centre, k, &mut agent.scratch())
            .expect("finite");
        let calibration =
            teleop_agent::FitCalibration::from_distances(k, &[fits * 1.01]).expect("finite");
        agent.set_fit_calibration(calibration);
        let settings = AgentSettings {
            gamma_mode: GammaMode::Adaptive,
            adaptive_release_s: 1.0,
            ..AgentSettings::default()
        };
        let no_release = AgentSettings {
            adaptive_release_s: 0.0,
            ..settings.clone()
        };
        let (mut held, mut plain) = held_and_plain(&agent, &settings, &no_release);
        let at = |stage: &mut AssistStage, episode: u64, tick: u64, human: &[f32]| {
            gamma_at(stage, &r, episode, tick, human)
        };
        assert_eq!(
            at(&mut plain, 2, 6, &centre),
            0.0,
            "a fitting action is left alone"
        );
        assert_eq!(at(&mut held, 2, 7, &far), 0.5);
        // The next tick the action fits: still helped, by the ceiling
        // decayed over one tick of the release.
        let next = at(&mut held, 2, 8, &centre);
        assert!((next - 0.5 * (-1.0f32 / 20.0).exp()).abs() < 1e-6, "{next}");
        // Without the release the same tick is its own level.
        at(&mut plain, 2, 7, &far);
        assert_eq!(at(&mut plain, 2, 8, &centre), 0.0);
        // Another episode starts from its own level.
        assert_eq!(at(&mut held, 3, 0, &centre), 0.0);
    }

    #[test]
    fn a_request_gets_a_finite_reply_for_its_tick() {
        let mut stage = AssistStage::new(tiny_agent(), 7);
        let req = request(41, 0.5);
        let reply = stage.reply(&req, 100).expect("in time");
        assert_eq!(
            (reply.tick, reply.episode, reply.status),
            (41, 2, STATUS_OK)
        );
        assert_eq!(reply.len as usize, req.human_action().len());
        assert!(reply.action().iter().all(|v| v.is_finite()));
        let k = stage
            .agent()
            .expect("diffusion")
            .schedule()
            .step_for_gamma(0.5);
        assert_eq!(reply.denoise_steps as usize, k + 1);
        assert_eq!(reply.stamps.get(Stage::Tick), Some(10));
        assert_eq!(reply.stamps.get(Stage::AssistRequest), Some(20));
        assert!(reply.stamps.get(Stage::AssistReply).is_some());
        // Same request, same noise: the same reply values.
        let again = stage.reply(&req, 100).expect("in time");
        assert_eq!(again.action(), reply.action());
        // Another tick draws other noise.
        let other = stage.reply(&request(42, 0.5), 100).expect("in time");
        assert_ne!(other.action(), reply.action());
        assert_eq!(stage.counters().answered, 3);
    }

    #[test]
    fn load_stage_reads_the_model_and_names_a_wrong_one() {
        let dir = tempfile::tempdir().expect("temporary directory");
        let good = dir.path().join("good.safetensors");
        teleop_agent::save(&tiny_agent(), &good).expect("save");
        let bad = dir.path().join("bad.safetensors");
        teleop_agent::save(&agent_for("synthetic", 2, 2), &bad).expect("save");
        let mut settings = AgentSettings {
            gamma: 0.5,
            model: Some(good),
            ..AgentSettings::default()
        };
        let task = TaskId::GripperPickPlace;
        let stage = load_stage(&settings, task, 10.0, 0).expect("loads");
        assert_eq!(stage.agent().expect("diffusion").meta().action_dim, 8);
        // The mode must fit the model.
        settings.mode = SharedControl::BcBlend;
        let e = format!(
            "{:#}",
            load_stage(&settings, task, 10.0, 0).expect_err("kind")
        );
        assert!(
            e.contains("bc-blend") && e.contains("diffusion agent"),
            "{e}"
        );
        settings.mode = SharedControl::Diffusion;
        settings.model = Some(bad);
        let e = format!(
            "{:#}",
            load_stage(&settings, task, 10.0, 0).expect_err("wrong task")
        );
        assert!(
            e.contains("agent.model") && e.contains("bad.safetensors"),
            "{e}"
        );
        settings.model = None;
        let e = format!(
            "{:#}",
            load_stage(&settings, task, 10.0, 0).expect_err("no model")
        );
        assert!(e.contains("agent.model"), "{e}");
    }

    fn tiny_bc() -> BcPolicy {
        let spec = TaskId::GripperPickPlace.spec();
        let mut pairs = random_pairs(spec.name, spec.observation_dim, spec.action_dim, 4);
        pairs.episodes = 1;
        let config = BcConfig {
            epochs: 2,
            hidden: 16,
            ..BcConfig::default()
        };
        train_bc(&pairs, &config, |_, _, _| {})
            .expect("train")
            .policy
    }

    #[test]
    fn bc_blending_is_the_human_at_gamma_0_and_the_policy_at_gamma_1() {
        let policy = tiny_bc();
        let req = request(3, 0.0);
        let own = policy.act(req.state()).expect("act");
        let mut shared =
            AssistStage::for_policy(Policy::Bc(Box::new(policy.clone())), 1, AssistMode::Shared);
        let human = req.human_action().to_vec();
        let at = |stage: &mut AssistStage, gamma: f32| {
            let reply = stage.reply(&request(3, gamma), 0).expect("in time");
            assert_eq!(reply.status, STATUS_OK);
            assert_eq!(reply.denoise_steps, 0);
            reply.action().to_vec()
        };
        assert_eq!(at(&mut shared, 0.0), human);
        assert_eq!(at(&mut shared, 1.0), own);
        let half = at(&mut shared, 0.5);
        for i in 0..own.len() {
            assert!((half[i] - 0.5 * (human[i] + own[i])).abs() < 1e-6);
        }
        // Alone, the policy's own action whatever the gamma.
        let mut alone =
            AssistStage::for_policy(Policy::Bc(Box::new(policy)), 1, AssistMode::Autonomous);
        assert_eq!(at(&mut alone, 0.0), own);
        // A non-finite state is refused, not answered.
        let mut bad = request(4, 0.5);
        let mut state = bad.state().to_vec();
        state[0] = f32::NAN;
        let human = bad.human_action().to_vec();
        bad.set(&state, &human);
        let reply = shared.reply(&bad, 0).expect("in time");
        assert_eq!(reply.status, STATUS_REJECTED);
        assert_eq!(shared.counters().rejected, 1);
    }

    #[test]
    fn expired_requests_are_dropped_and_counted() {
        let mut stage = AssistStage::new(tiny_agent(), 7);
        let mut req = request(5, 0.5);
        req.deadline_ns = 1_000;
        assert!(stage.reply(&req, 1_000).is_none());
        assert!(stage.reply(&req, 999).is_some());
        assert_eq!(stage.counters().expired, 1);
    }

    #[test]
    fn bad_inputs_get_a_rejection_without_values() {
        let mut stage = AssistStage::new(tiny_agent(), 7);
        let mut nan = request(1, 0.5);
        nan.human_action[0] = f32::NAN;
        let mut short = request(2, 0.5);
        short.state_len = 3;
        for req in [nan, short] {
            let reply = stage.reply(&req, 0).expect("answered");
            assert_eq!(reply.status, STATUS_REJECTED);
            assert_eq!(reply.len, 0);
            assert!(reply.values.iter().all(|v| *v == 0.0));
        }
        assert_eq!(stage.counters().rejected, 2);
    }
}
