//! Training the noise predictor: epsilon prediction with uniformly sampled
//! steps, Gaussian noise on the normalised state (ratio `r`), AdamW, and an
//! exponential moving average of the weights kept for inference.
//!
//! Reproducibility: parameter initialisation, shuffling, step and noise
//! sampling all come from one ChaCha RNG seeded by [`TrainConfig::seed`]
//! (candle's own CPU RNG is never used), so the same data, configuration and
//! seed give bit-identical weights on the same machine.

use std::time::{Duration, Instant};

use candle_core::{Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use shared_types::TaskId;
use teleop_dataset::{Dataset, EpisodeRecord};

use crate::TrainError;
use crate::candle_net::CandleNet;
use teleop_agent::NoiseSchedule;
use teleop_agent::Weights;
use teleop_agent::model::DEFAULT_HIDDEN;
use teleop_agent::schedule::{PAPER_BETA_MAX, PAPER_BETA_MIN, PAPER_STEPS};
use teleop_agent::{
    Agent, AgentMeta, RelativePosition, TrainingSummary, append_relative_positions,
};
use teleop_agent::{NormalizationKind, Normalizer};

/// Training hyper-parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// Passes over the data (at least; see `min_steps`).
    pub epochs: usize,
    /// At least this many optimiser steps: a small dataset gets more
    /// epochs ([`TrainConfig::epochs_for`]). 200 epochs of 10 episodes are
    /// only ~4.8k steps, far from trained (the loss still falls); 0 runs
    /// exactly `epochs`.
    pub min_steps: usize,
    /// Pairs per optimiser step (default 64: diffusion training needs many
    /// optimiser steps, and small batches give more per epoch; 200 epochs of
    /// 100 skilled episodes are about 48k steps).
    pub batch_size: usize,
    /// AdamW learning rate (paper: 1e-3).
    pub lr: f64,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// State noise ratio `r = u / v` (paper default 0.1): the normalised
    /// state gets `r * N(0, I)` added, the action's diffusion noise has `v = 1`.
    pub noise_ratio: f32,
    /// EMA decay of the inference weights (with the usual warm-up
    /// `min(decay, (1 + t) / (10 + t))` at optimiser step `t`).
    pub ema_decay: f32,
    /// Seed of every random choice in training.
    pub seed: u64,
    /// How the action normalisation bounds are fitted (default: 2nd..98th
    /// percentile; min-max puts typical joint deltas near 0.25, below the
    /// diffusion noise, because of rare extreme actions).
    pub action_normalization: NormalizationKind,
    /// Hidden width.
    pub hidden: usize,
    /// Diffusion steps `K`.
    pub steps: usize,
    /// Schedule `beta_min`.
    pub beta_min: f64,
    /// Schedule `beta_max`.
    pub beta_max: f64,
    /// Actions predicted per state (action chunking, as the paper's
    /// real-robot policy with T = 8): the target of pair `t` is the
    /// actions `t .. t + horizon` of its run, the last one repeated past
    /// the run's end. 1 predicts only the next action.
    pub horizon: usize,
    /// Condition the network on the previous command of the run (zeros
    /// at its start) as well as the observation: the operator's motion so
    /// far, which the observation alone does not show.
    pub previous_action: bool,
    /// With `previous_action`, the fraction of training states whose
    /// previous command is hidden (set to a run's start, zeros), so the
    /// network still reads the observation (default 0.5; without it the
    /// agent alone tends to repeat its last command: 5% against 50% at
    /// 10 Hz pick-and-place).
    pub previous_action_dropout: f32,
    /// Let the network read the task catalog's relative positions
    /// (`TaskSpec::relative_positions`: differences of two absolute
    /// positions of the observation) after the observation. A no-op for a
    /// task that declares none (and for pairs of no catalog task).
    pub relative_positions: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            epochs: DEFAULT_EPOCHS,
            min_steps: DEFAULT_MIN_STEPS,
            batch_size: 64,
            lr: 1e-3,
            weight_decay: 0.01,
            noise_ratio: 0.1,
            ema_decay: 0.995,
            seed: 0,
            action_normalization: NormalizationKind::Percentile(2.0),
            hidden: DEFAULT_HIDDEN,
            steps: PAPER_STEPS,
            beta_min: PAPER_BETA_MIN,
            beta_max: PAPER_BETA_MAX,
            horizon: 1,
            previous_action: false,
            previous_action_dropout: 0.5,
            relative_positions: true,
        }
    }
}

/// The default passes over the data. Twice the 100 epochs the project
/// started with took the agent alone from 78% to 97% on gripper
/// pick-and-place tuning seeds and lifted every operator at gamma 0.5-0.75
/// (docs/results.md, "Training recipes").
pub const DEFAULT_EPOCHS: usize = 200;

/// The diffusion agent's default epochs on `task`: the catalog's
/// `diffusion_epochs` where a task was measured to need more, else
/// [`DEFAULT_EPOCHS`].
pub fn task_epochs(task: TaskId) -> usize {
    task.spec().diffusion_epochs.unwrap_or(DEFAULT_EPOCHS)
}

/// The default least number of optimiser steps: about what 200 epochs of
/// 100 skilled pick-and-place episodes take.
pub const DEFAULT_MIN_STEPS: usize = 40_000;

/// Control rates below this (Hz) condition the agent on the previous
/// command by default ([`TrainConfig::for_rate`]). Measured at 10 and
/// 20 Hz on pick-and-place (30 skilled demonstrations, 20 episodes per
/// cell on a tuning seed): at 10 Hz it takes the agent alone from 0% to
/// 50% and the skilled operator at gamma 0.75 from 0% to 50%; at 20 Hz it
/// did no better than without (50-80% against 55-80%).
pub const PREVIOUS_ACTION_BELOW_HZ: f64 = 15.0;

impl TrainConfig {
    /// The defaults for episodes recorded at `rate_hz`: conditioned on the
    /// previous command below [`PREVIOUS_ACTION_BELOW_HZ`], where one
    /// tick's observation no longer tells the operator's motion well
    /// enough.
    pub fn for_rate(rate_hz: f64) -> Self {
        Self {
            previous_action: rate_hz < PREVIOUS_ACTION_BELOW_HZ,
            ..Self::default()
        }
    }

    /// The defaults for `task`'s episodes recorded at `rate_hz`: those of
    /// [`Self::for_rate`] with the task's epochs ([`task_epochs`]).
    pub fn for_task(task: TaskId, rate_hz: f64) -> Self {
        Self {
            epochs: task_epochs(task),
            ..Self::for_rate(rate_hz)
        }
    }

    /// The epochs a training on `pairs` pairs runs: `epochs`, or more so
    /// that it takes at least `min_steps` optimiser steps.
    pub fn epochs_for(&self, pairs: usize) -> usize {
        let batch = self.batch_size.min(pairs).max(1);
        let per_epoch = pairs.div_ceil(batch).max(1);
        self.epochs.max(self.min_steps.div_ceil(per_epoch))
    }
}

/// (state, action) training pairs, row-major, plus where they came from.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingPairs {
    /// Task name (or a free label for synthetic data).
    pub task: String,
    /// State dimensions.
    pub state_dim: usize,
    /// Action dimensions.
    pub action_dim: usize,
    /// `len * state_dim` states.
    pub states: Vec<f32>,
    /// `len * action_dim` actions.
    pub actions: Vec<f32>,
    /// Episodes the pairs came from.
    pub episodes: usize,
    /// Of those, how many succeeded.
    pub successes: usize,
    /// Rows left out because a value was not finite.
    pub skipped_rows: usize,
    /// Rows left out because the driver held its setpoints in them
    /// ([`shared_types::CommandSource::Held`]: no command was applied, so no
    /// demonstration), or the recorder never received their command.
    pub held_rows: usize,
    /// Control rate of the episodes (Hz), when they came from recordings:
    /// all must share it, since actions are per-tick deltas.
    pub rate_hz: Option<f64>,
    /// The seeds of the source episodes (recordings only).
    pub episode_seeds: Vec<u64>,
    /// Which action each pair teaches, for pairs from recordings: the
    /// executed command unless relabelled ([`crate::TrainingData::labelled`]).
    pub label: Option<crate::ActionLabel>,
}

impl TrainingPairs {
    /// No pairs yet.
    pub fn new(task: impl Into<String>, state_dim: usize, action_dim: usize) -> Self {
        Self {
            task: task.into(),
            state_dim,
            action_dim,
            states: Vec::new(),
            actions: Vec::new(),
            episodes: 0,
            successes: 0,
            skipped_rows: 0,
            held_rows: 0,
            rate_hz: None,
            episode_seeds: Vec::new(),
            label: None,
        }
    }

    /// Adds one pair; a pair with a wrong length is an error, one with a
    /// non-finite value is skipped (counted in `skipped_rows`).
    pub fn push(&mut self, state: &[f32], action: &[f32]) -> Result<(), TrainError> {
        if state.len() != self.state_dim || action.len() != self.action_dim {
            return Err(TrainError::Data(format!(
                "pair has {} state / {} action values, expected {} / {}",
                state.len(),
                action.len(),
                self.state_dim,
                self.action_dim
            )));
        }
        if state.iter().chain(action).all(|v| v.is_finite()) {
            self.states.extend_from_slice(state);
            self.actions.extend_from_slice(action);
        } else {
            self.skipped_rows += 1;
        }
        Ok(())
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.actions.len() / self.action_dim.max(1)
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Pair `i`'s state.
    pub fn state(&self, i: usize) -> &[f32] {
        &self.states[i * self.state_dim..(i + 1) * self.state_dim]
    }

    /// Pair `i`'s action.
    pub fn action(&self, i: usize) -> &[f32] {
        &self.actions[i * self.action_dim..(i + 1) * self.action_dim]
    }

    /// Fraction of source episodes that succeeded (0 with no episodes).
    pub fn success_rate(&self) -> f32 {
        if self.episodes == 0 {
            0.0
        } else {
            self.successes as f32 / self.episodes as f32
        }
    }

    /// What a model trained on these pairs for `epochs` with per-epoch
    /// `losses` records about its data.
    pub fn summary(&self, epochs: usize, losses: &[f32]) -> TrainingSummary {
        TrainingSummary {
            episodes: self.episodes,
            pairs: self.len(),
            success_rate: self.success_rate(),
            epochs,
            final_loss: losses.last().copied().unwrap_or(f32::NAN),
            rate_hz: self.rate_hz,
            episode_seeds: self.episode_seeds.clone(),
            fit: None,
            label: self.label.map(|l| l.name().to_owned()),
        }
    }

    /// The normalisers fitted to the pairs (states min-max, actions by
    /// `actions`) and every pair normalised with them, as each trainer
    /// needs them.
    pub fn normalized(&self, actions: NormalizationKind) -> Result<Normalized, TrainError> {
        let (n, sd, ad) = (self.len(), self.state_dim, self.action_dim);
        let state_norm = Normalizer::fit((0..n).map(|i| self.state(i)), sd)?;
        let action_norm = Normalizer::fit_kind((0..n).map(|i| self.action(i)), ad, actions)?;
        let mut states = vec![0.0f32; n * sd];
        let mut normalized_actions = vec![0.0f32; n * ad];
        for i in 0..n {
            state_norm.normalize_into(self.state(i), &mut states[i * sd..(i + 1) * sd]);
            action_norm.normalize_into(
                self.action(i),
                &mut normalized_actions[i * ad..(i + 1) * ad],
            );
        }
        Ok(Normalized {
            state_norm,
            action_norm,
            states,
            actions: normalized_actions,
        })
    }

    /// The same pairs with each state followed by its `features`
    /// ([`teleop_agent::append_relative_positions`], as the samplers build
    /// them).
    pub fn with_relative_positions(&self, features: &[RelativePosition]) -> Self {
        let sd = self.state_dim;
        let mut out = Self {
            state_dim: sd + 3 * features.len(),
            states: Vec::with_capacity(self.len() * (sd + 3 * features.len())),
            ..self.clone()
        };
        for i in 0..self.len() {
            let state = self.state(i);
            out.states.extend_from_slice(state);
            append_relative_positions(state, features, &mut out.states);
        }
        out
    }

    /// The relative positions an agent trained on these pairs reads with
    /// `config`: the catalog's for their task.
    fn relative_positions(&self, config: &TrainConfig) -> Vec<RelativePosition> {
        match TaskId::from_name(&self.task) {
            Some(task) if config.relative_positions => task
                .spec()
                .relative_position_offsets()
                .into_iter()
                .map(|(to, from)| RelativePosition { to, from })
                .filter(|f| f.fits(self.state_dim))
                .collect(),
            _ => Vec::new(),
        }
    }

    /// The same pairs with each state followed by the previous pair's
    /// action in its run (zeros for a run's first pair): what an agent
    /// conditioned on the previous command learns from. `runs` as
    /// [`train_runs`] takes them.
    pub fn with_previous_actions(&self, runs: &[(usize, usize)]) -> Self {
        let (sd, ad) = (self.state_dim, self.action_dim);
        let mut out = Self {
            state_dim: sd + ad,
            states: Vec::with_capacity(self.len() * (sd + ad)),
            ..self.clone()
        };
        let zeros = vec![0.0; ad];
        for &(start, len) in runs {
            for i in start..start + len {
                out.states.extend_from_slice(self.state(i));
                let previous = if i > start {
                    self.action(i - 1)
                } else {
                    &zeros
                };
                out.states.extend_from_slice(previous);
            }
        }
        out
    }

    /// Pairs `(observation(t), command(t))` for every row of every record
    /// but those the driver held in (counted in `held_rows`). Every record
    /// must be for `task` and have its dimensions.
    pub fn from_records(records: &[EpisodeRecord], task: TaskId) -> Result<Self, TrainError> {
        let spec = task.spec();
        let mut pairs = Self::new(spec.name, spec.observation_dim, spec.action_dim);
        for r in records {
            if r.meta.task != spec.name {
                return Err(TrainError::Data(format!(
                    "episode {} is for task '{}', expected '{}'",
                    r.meta.episode, r.meta.task, spec.name
                )));
            }
            if r.observation_dim != spec.observation_dim || r.action_dim != spec.action_dim {
                return Err(TrainError::Data(format!(
                    "episode {} has {} observation / {} action dims, task '{}' has {} / {}",
                    r.meta.episode,
                    r.observation_dim,
                    r.action_dim,
                    spec.name,
                    spec.observation_dim,
                    spec.action_dim
                )));
            }
            match pairs.rate_hz {
                Some(rate) if (rate - r.meta.rate_hz).abs() > 1e-6 * rate.max(1.0) => {
                    return Err(TrainError::Data(format!(
                        "episode {} was recorded at {} Hz, earlier ones at {rate} Hz: a model is for one control rate (actions are per-tick deltas)",
                        r.meta.episode, r.meta.rate_hz
                    )));
                }
                _ => pairs.rate_hz = Some(r.meta.rate_hz),
            }
            let rows = r.len();
            if r.observations.len() < rows * r.observation_dim
                || r.commands.len() < rows * r.action_dim
            {
                return Err(TrainError::Data(format!(
                    "episode {} is truncated",
                    r.meta.episode
                )));
            }
            for t in 0..rows {
                if !r.command_applied(t) {
                    pairs.held_rows += 1;
                    continue;
                }
                pairs.push(r.observation(t), r.command(t))?;
            }
            pairs.episodes += 1;
            pairs.episode_seeds.push(r.meta.seed);
            if r.meta.success() {
                pairs.successes += 1;
            }
        }
        pairs.label = Some(crate::ActionLabel::Command);
        Ok(pairs)
    }

    /// [`Self::from_records`] over every episode of a dataset directory.
    pub fn from_dataset(dataset: &Dataset, task: TaskId) -> Result<Self, TrainError> {
        Self::from_records(&dataset.load_all()?, task)
    }
}

/// The mean of an epoch's `batches` losses summing to `sum`; an error
/// naming `what` when it is not finite (the training diverged).
pub(crate) fn epoch_mean(
    what: &str,
    epoch: usize,
    sum: f64,
    batches: usize,
) -> Result<f32, TrainError> {
    let mean = (sum / batches.max(1) as f64) as f32;
    if !mean.is_finite() {
        return Err(TrainError::Data(format!(
            "{what} diverged at epoch {epoch} (loss {mean})"
        )));
    }
    Ok(mean)
}

/// A trained variable's values, row-major.
pub(crate) fn var_values(v: &Var) -> Result<Vec<f32>, TrainError> {
    Ok(v.as_tensor().flatten_all()?.to_vec1::<f32>()?)
}

/// [`TrainingPairs::normalized`]: the normalisers and the pairs in their
/// units, row-major.
#[derive(Debug, Clone)]
pub struct Normalized {
    /// Fitted to the states (min-max).
    pub state_norm: Normalizer,
    /// Fitted to the actions.
    pub action_norm: Normalizer,
    /// `len * state_dim` normalised states.
    pub states: Vec<f32>,
    /// `len * action_dim` normalised actions.
    pub actions: Vec<f32>,
}

/// The result of [`train`].
#[derive(Debug, Clone)]
pub struct TrainedAgent {
    /// The agent, sampling with the EMA weights.
    pub agent: Agent,
    /// Mean loss of each epoch (raw, not EMA, weights).
    pub epoch_losses: Vec<f32>,
    /// Wall time of the training loop.
    pub elapsed: Duration,
}

/// Trains a noise predictor on `pairs`, all of them one run (a chunk
/// of `config.horizon > 1` actions may then reach into the next
/// episode: use [`train_runs`] for recorded episodes; an agent
/// conditioned on the previous command is refused here).
///
/// `progress(epoch, mean_loss, elapsed)` is called after each epoch
/// (0-based).
pub fn train(
    pairs: &TrainingPairs,
    config: &TrainConfig,
    progress: impl FnMut(usize, f32, Duration),
) -> Result<TrainedAgent, TrainError> {
    if config.previous_action {
        return Err(TrainError::Data(
            "an agent conditioned on the previous command needs the episodes' runs (train_runs)"
                .into(),
        ));
    }
    train_runs(pairs, &[(0, pairs.len())], config, progress)
}

/// Trains a noise predictor on `pairs`, made of the consecutive `runs`
/// (`(first pair, length)`, covering every pair in order): an action
/// chunk never crosses from one run into the next.
pub fn train_runs(
    pairs: &TrainingPairs,
    runs: &[(usize, usize)],
    config: &TrainConfig,
    mut progress: impl FnMut(usize, f32, Duration),
) -> Result<TrainedAgent, TrainError> {
    let n = pairs.len();
    let (sd, ad) = (pairs.state_dim, pairs.action_dim);
    if n == 0 || ad == 0 {
        return Err(TrainError::Data("no training pairs".into()));
    }
    if config.batch_size == 0
        || config.epochs == 0
        || config.steps == 0
        || config.hidden == 0
        || config.horizon == 0
    {
        return Err(TrainError::Data(
            "epochs, batch size, steps, hidden width and horizon must be positive".into(),
        ));
    }
    let run_end = run_ends(runs, n)?;
    let horizon = config.horizon;
    let cd = ad * horizon;
    let observation_dim = sd;
    let relative = pairs.relative_positions(config);
    let with_relative;
    let pairs = if relative.is_empty() {
        pairs
    } else {
        with_relative = pairs.with_relative_positions(&relative);
        &with_relative
    };
    // Where the previous command starts in the network's state.
    let previous_at = pairs.state_dim;
    let with_previous;
    let (pairs, sd) = if config.previous_action {
        with_previous = pairs.with_previous_actions(runs);
        (&with_previous, with_previous.state_dim)
    } else {
        (pairs, pairs.state_dim)
    };
    if !(0.0..=1.0).contains(&config.previous_action_dropout) {
        return Err(TrainError::Data(format!(
            "previous-command dropout {} is not in [0, 1]",
            config.previous_action_dropout
        )));
    }
    if !(config.noise_ratio.is_finite() && config.noise_ratio >= 0.0) {
        return Err(TrainError::Data(format!(
            "noise ratio {} is invalid",
            config.noise_ratio
        )));
    }
    crate::process::keep_freed_memory();
    let start = Instant::now();
    let dev = Device::Cpu;
    let schedule = NoiseSchedule::sigmoid(config.steps, config.beta_min, config.beta_max);
    let sqrt_ab: Vec<f32> = schedule
        .alpha_bars
        .iter()
        .map(|a| a.sqrt() as f32)
        .collect();
    let sqrt_1mab: Vec<f32> = schedule
        .alpha_bars
        .iter()
        .map(|a| (1.0 - a).sqrt() as f32)
        .collect();

    let Normalized {
        state_norm,
        action_norm,
        states: s_n,
        actions: a_n,
    } = pairs.normalized(config.action_normalization)?;

    let dropout = if config.previous_action {
        config.previous_action_dropout
    } else {
        0.0
    };
    // A run's first previous command, zeros, in normalised units.
    let no_previous: Vec<f32> = state_norm.normalize(&vec![0.0; sd])[previous_at..].to_vec();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let init = Weights::init(cd, sd, config.hidden, config.steps, &mut rng);
    let init_net = CandleNet::from_weights(&init, &dev)?;
    let vars: Vec<Var> = init_net
        .tensors()
        .into_iter()
        .map(Var::from_tensor)
        .collect::<Result<_, _>>()?;
    let net = net_from(&vars);
    let mut ema: Vec<Tensor> = vars.iter().map(|v| v.as_tensor().detach()).collect();
    let mut opt = AdamW::new(
        vars.clone(),
        ParamsAdamW {
            lr: config.lr,
            weight_decay: config.weight_decay,
            ..Default::default()
        },
    )?;

    let bs = config.batch_size.min(n);
    let mut order: Vec<usize> = (0..n).collect();
    let mut xs = Vec::with_capacity(bs * (cd + sd));
    let mut ks: Vec<u32> = Vec::with_capacity(bs);
    let mut targets = Vec::with_capacity(bs * cd);
    let epochs = config.epochs_for(n);
    let mut epoch_losses = Vec::with_capacity(epochs);
    let mut step = 0u64;
    let r = config.noise_ratio;
    for epoch in 0..epochs {
        order.shuffle(&mut rng);
        let mut sum = 0.0f64;
        let mut batches = 0usize;
        for chunk in order.chunks(bs) {
            xs.clear();
            ks.clear();
            targets.clear();
            for &i in chunk {
                let k = rng.random_range(0..config.steps);
                ks.push(k as u32);
                for h in 0..horizon {
                    let row = (i + h).min(run_end[i] - 1);
                    for &a in &a_n[row * ad..(row + 1) * ad] {
                        let e: f32 = rng.sample(StandardNormal);
                        targets.push(e);
                        xs.push(sqrt_ab[k] * a + sqrt_1mab[k] * e);
                    }
                }
                // The previous command hidden now and then, as at a run's
                // start, so the network cannot lean on it alone.
                let hide = dropout > 0.0 && rng.random::<f32>() < dropout;
                for j in 0..sd {
                    let z: f32 = rng.sample(StandardNormal);
                    let v = if hide && j >= previous_at {
                        no_previous[j - previous_at]
                    } else {
                        s_n[i * sd + j]
                    };
                    xs.push(v + r * z);
                }
            }
            let b = chunk.len();
            let x = Tensor::from_slice(&xs, (b, cd + sd), &dev)?;
            let k = Tensor::from_slice(&ks, b, &dev)?;
            let target = Tensor::from_slice(&targets, (b, cd), &dev)?;
            let pred = net.forward(&x, &k)?;
            let loss = candle_nn::loss::mse(&pred, &target)?;
            opt.backward_step(&loss)?;
            let l = loss.to_scalar::<f32>()?;
            sum += f64::from(l);
            batches += 1;
            let d = f64::from(config.ema_decay).min((1.0 + step as f64) / (10.0 + step as f64));
            for (e, v) in ema.iter_mut().zip(&vars) {
                *e = (e.affine(d, 0.0)? + v.as_tensor().affine(1.0 - d, 0.0)?)?.detach();
            }
            step += 1;
        }
        let mean = epoch_mean("training", epoch, sum, batches)?;
        epoch_losses.push(mean);
        progress(epoch, mean, start.elapsed());
    }

    let ema_net = CandleNet {
        weights: ema[0..8].iter().step_by(2).cloned().collect(),
        biases: ema[1..8].iter().step_by(2).cloned().collect(),
        step_scale: ema[8..].iter().step_by(2).cloned().collect(),
        step_shift: ema[9..].iter().step_by(2).cloned().collect(),
    };
    let weights = ema_net.to_weights(cd, sd, config.hidden, config.steps)?;
    let meta = AgentMeta {
        task: pairs.task.clone(),
        state_dim: observation_dim,
        action_dim: ad,
        hidden: config.hidden,
        steps: config.steps,
        beta_min: config.beta_min,
        beta_max: config.beta_max,
        noise_ratio: r,
        training: pairs.summary(epochs, &epoch_losses),
        horizon,
        previous_action: config.previous_action,
        relative_positions: relative,
    };
    let mut agent = Agent::new(meta, weights, state_norm, action_norm)?;
    if let Some(fit) = fit_calibration(&agent, pairs) {
        agent.set_fit_calibration(fit);
    }
    Ok(TrainedAgent {
        agent,
        epoch_losses,
        elapsed: start.elapsed(),
    })
}

/// The pairs measured for the fit calibration at most: evenly spaced
/// through the data, a second or so on these machines.
const FIT_PAIRS: usize = 20_000;

/// How `pairs` (raw, as trained on) fit the trained `agent`
/// ([`teleop_agent::fit`]), over at most [`FIT_PAIRS`] of them.
fn fit_calibration(agent: &Agent, pairs: &TrainingPairs) -> Option<teleop_agent::FitCalibration> {
    let (n, sd, ad) = (pairs.len(), pairs.state_dim, pairs.action_dim);
    let stride = n.div_ceil(FIT_PAIRS).max(1);
    let k = agent.fit_step();
    let mut scratch = agent.scratch();
    let distances: Vec<f32> = (0..n)
        .step_by(stride)
        .filter_map(|i| {
            let state = &pairs.states[i * sd..(i + 1) * sd];
            let action = &pairs.actions[i * ad..(i + 1) * ad];
            agent.fit_distance_into(state, action, k, &mut scratch)
        })
        .collect();
    teleop_agent::FitCalibration::from_distances(k, &distances)
}

/// For each of `n` pairs, the end (exclusive) of the run it is in; an
/// error unless `runs` cover `0..n` in order.
fn run_ends(runs: &[(usize, usize)], n: usize) -> Result<Vec<usize>, TrainError> {
    let mut ends = Vec::with_capacity(n);
    for &(start, len) in runs {
        if start != ends.len() {
            return Err(TrainError::Data(format!(
                "run at pair {start} does not follow the previous one (at {})",
                ends.len()
            )));
        }
        ends.resize(start + len, start + len);
    }
    if ends.len() != n {
        return Err(TrainError::Data(format!(
            "the runs cover {} of {n} pairs",
            ends.len()
        )));
    }
    Ok(ends)
}

/// A [`CandleNet`] view of the trainable variables (in [`Weights::named`]
/// order: weight/bias per layer, then scale/shift per hidden layer).
fn net_from(vars: &[Var]) -> CandleNet {
    let t: Vec<Tensor> = vars.iter().map(|v| v.as_tensor().clone()).collect();
    CandleNet {
        weights: t[0..8].iter().step_by(2).cloned().collect(),
        biases: t[1..8].iter().step_by(2).cloned().collect(),
        step_scale: t[8..].iter().step_by(2).cloned().collect(),
        step_shift: t[9..].iter().step_by(2).cloned().collect(),
    }
}

#[cfg(test)]
mod min_steps_tests {
    use super::*;

    #[test]
    fn a_small_dataset_gets_epochs_enough_for_the_least_steps() {
        let config = TrainConfig::default();
        // 100 episodes' 15k pairs: 240 steps an epoch, 200 epochs are enough.
        assert_eq!(config.epochs_for(15_309), DEFAULT_EPOCHS);
        // 10 episodes' 1.5k pairs: 24 steps an epoch, 1,667 epochs for 40k.
        assert_eq!(config.epochs_for(1_500), 1_667);
        // Fewer pairs than a batch: one step an epoch.
        assert_eq!(config.epochs_for(10), DEFAULT_MIN_STEPS);
        let exact = TrainConfig {
            min_steps: 0,
            epochs: 7,
            ..config
        };
        assert_eq!(exact.epochs_for(1_500), 7);
    }
}

#[cfg(test)]
mod task_epochs_tests {
    use super::*;

    #[test]
    fn the_hammer_trains_longer_and_the_rest_at_the_default() {
        assert_eq!(task_epochs(TaskId::HandToolUse), 800);
        let hammer = TrainConfig::for_task(TaskId::HandToolUse, 10.0);
        assert_eq!(hammer.epochs, 800);
        // The rate's defaults are kept.
        assert!(hammer.previous_action);
        for task in [TaskId::HandArticulated, TaskId::GripperPickPlace] {
            assert_eq!(TrainConfig::for_task(task, 20.0).epochs, DEFAULT_EPOCHS);
        }
    }
}
