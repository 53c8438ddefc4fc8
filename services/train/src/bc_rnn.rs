//! Training the BC-RNN baseline ([`teleop_agent::BcRnnPolicy`]): windows
//! of `T` consecutive (state, action) pairs of one episode (split where the
//! driver held, since no command was applied there), the LSTM run over
//! each window from a zero state, a mean-squared error over all `T`
//! predicted actions, AdamW at the seed's lr 2e-3 for its 60 epochs.
//! Seeded like the other trainers.

use std::time::{Duration, Instant};

use candle_core::{Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use shared_types::TaskId;
use teleop_agent::bc_rnn::{BC_RNN_DEFAULT_HIDDEN, BC_RNN_DEFAULT_SEQ_LEN};
use teleop_agent::{BcRnnMeta, BcRnnPolicy, BcRnnWeights, NormalizationKind};
use teleop_dataset::EpisodeRecord;

use crate::TrainError;
use crate::train::{Normalized, TrainingPairs, epoch_mean, var_values};

/// BC-RNN training hyper-parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct BcRnnConfig {
    /// Passes over the windows (seed: 60).
    pub epochs: usize,
    /// Windows per optimiser step.
    pub batch_size: usize,
    /// Window length `T`.
    pub seq_len: usize,
    /// AdamW learning rate (seed: 2e-3).
    pub lr: f64,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// LSTM hidden width.
    pub hidden: usize,
    /// How the action bounds are fitted.
    pub action_normalization: NormalizationKind,
    /// Seed of the initialisation and the shuffles.
    pub seed: u64,
}

impl Default for BcRnnConfig {
    fn default() -> Self {
        Self {
            epochs: 60,
            batch_size: 64,
            seq_len: BC_RNN_DEFAULT_SEQ_LEN,
            lr: 2e-3,
            weight_decay: 0.01,
            hidden: BC_RNN_DEFAULT_HIDDEN,
            action_normalization: NormalizationKind::Percentile(2.0),
            seed: 0,
        }
    }
}

/// Runs of consecutive pairs: each a stretch of one episode without a
/// held period. `pairs` holds them all, one after the other.
#[derive(Debug, Clone, PartialEq)]
pub struct SequencePairs {
    /// Every pair, run after run.
    pub pairs: TrainingPairs,
    /// `(first pair, length)` of each run.
    pub runs: Vec<(usize, usize)>,
}

impl SequencePairs {
    /// The runs of every record (all for `task`, as
    /// [`TrainingPairs::from_records`] checks); a row the driver held in,
    /// or one with a non-finite value, ends a run.
    pub fn from_records(records: &[EpisodeRecord], task: TaskId) -> Result<Self, TrainError> {
        // The checks and counts of the flat pairs, then the runs.
        let checked = TrainingPairs::from_records(records, task)?;
        let spec = task.spec();
        let mut pairs = TrainingPairs::new(spec.name, spec.observation_dim, spec.action_dim);
        pairs.episodes = checked.episodes;
        pairs.successes = checked.successes;
        pairs.held_rows = checked.held_rows;
        pairs.rate_hz = checked.rate_hz;
        pairs.episode_seeds = checked.episode_seeds;
        pairs.label = checked.label;
        let mut runs = Vec::new();
        for r in records {
            let mut start = pairs.len();
            for t in 0..r.len() {
                let held = !r.command_applied(t);
                let before = pairs.len();
                if !held {
                    pairs.push(r.observation(t), r.command(t))?;
                }
                if held || pairs.len() == before {
                    if pairs.len() > start {
                        runs.push((start, pairs.len() - start));
                    }
                    start = pairs.len();
                }
            }
            if pairs.len() > start {
                runs.push((start, pairs.len() - start));
            }
        }
        pairs.skipped_rows = checked.skipped_rows;
        Ok(Self { pairs, runs })
    }

    /// The start of every window of `len` pairs inside one run.
    pub fn windows(&self, len: usize) -> Vec<usize> {
        self.runs
            .iter()
            .filter(|(_, n)| *n >= len)
            .flat_map(|&(s, n)| s..=s + n - len)
            .collect()
    }
}

/// The result of [`train_bc_rnn`].
#[derive(Debug, Clone)]
pub struct TrainedBcRnn {
    /// The policy.
    pub policy: BcRnnPolicy,
    /// Mean loss of each epoch.
    pub epoch_losses: Vec<f32>,
    /// Wall time.
    pub elapsed: Duration,
}

/// Trains a BC-RNN policy on the windows of `data`;
/// `progress(epoch, mean_loss, elapsed)` after each epoch.
pub fn train_bc_rnn(
    data: &SequencePairs,
    config: &BcRnnConfig,
    mut progress: impl FnMut(usize, f32, Duration),
) -> Result<TrainedBcRnn, TrainError> {
    let pairs = &data.pairs;
    let (sd, ad, h, t_len) = (
        pairs.state_dim,
        pairs.action_dim,
        config.hidden,
        config.seq_len,
    );
    if config.batch_size == 0 || config.epochs == 0 || h == 0 || t_len == 0 {
        return Err(TrainError::Data(
            "epochs, batch size, hidden width and sequence length must be positive".into(),
        ));
    }
    let windows = data.windows(t_len);
    if windows.is_empty() {
        return Err(TrainError::Data(format!(
            "no run of {t_len} consecutive pairs to train on"
        )));
    }
    crate::process::keep_freed_memory();
    let start = Instant::now();
    let dev = Device::Cpu;
    let Normalized {
        state_norm,
        action_norm,
        states: s_n,
        actions: a_n,
    } = pairs.normalized(config.action_normalization)?;

    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let init = BcRnnWeights::init(sd, ad, h, &mut rng);
    let vars = LstmVars::new(&init, &dev)?;
    let mut opt = AdamW::new(
        vars.all(),
        ParamsAdamW {
            lr: config.lr,
            weight_decay: config.weight_decay,
            ..Default::default()
        },
    )?;

    let mut order = windows;
    let bs = config.batch_size.min(order.len());
    let mut epoch_losses = Vec::with_capacity(config.epochs);
    let mut xs = Vec::with_capacity(bs * t_len * sd);
    let mut ys = Vec::with_capacity(bs * t_len * ad);
    for epoch in 0..config.epochs {
        order.shuffle(&mut rng);
        let mut sum = 0.0f64;
        let mut batches = 0usize;
        for chunk in order.chunks(bs) {
            xs.clear();
            ys.clear();
            // Time-major: step t of every window, then step t + 1.
            for t in 0..t_len {
                for &w in chunk {
                    let i = w + t;
                    xs.extend_from_slice(&s_n[i * sd..(i + 1) * sd]);
                    ys.extend_from_slice(&a_n[i * ad..(i + 1) * ad]);
                }
            }
            let b = chunk.len();
            // One input per step: taking steps out of one tensor would
            // cost a full-size gradient per step.
            let x: Vec<Tensor> = (0..t_len)
                .map(|t| Tensor::from_slice(&xs[t * b * sd..(t + 1) * b * sd], (b, sd), &dev))
                .collect::<candle_core::Result<_>>()?;
            let y = Tensor::from_slice(&ys, (t_len, b, ad), &dev)?;
            let loss = candle_nn::loss::mse(&vars.forward(&x)?, &y)?;
            opt.backward_step(&loss)?;
            sum += f64::from(loss.to_scalar::<f32>()?);
            batches += 1;
        }
        let mean = epoch_mean("BC-RNN training", epoch, sum, batches)?;
        epoch_losses.push(mean);
        progress(epoch, mean, start.elapsed());
    }

    let weights = BcRnnWeights {
        state_dim: sd,
        action_dim: ad,
        hidden: h,
        w_ih: gate_rows(&vars.w_ih)?,
        w_hh: gate_rows(&vars.w_hh)?,
        bias: gate_rows(&vars.bias)?,
        w_out: var_values(&vars.w_out)?,
        b_out: var_values(&vars.b_out)?,
    };
    let meta = BcRnnMeta {
        task: pairs.task.clone(),
        state_dim: sd,
        action_dim: ad,
        hidden: h,
        seq_len: t_len,
        training: pairs.summary(config.epochs, &epoch_losses),
    };
    let policy = BcRnnPolicy::new(meta, weights, state_norm, action_norm)?;
    Ok(TrainedBcRnn {
        policy,
        epoch_losses,
        elapsed: start.elapsed(),
    })
}

/// The LSTM's variables, one set per gate (input, forget, cell, output:
/// the row blocks of the policy's fused matrices, in that order), so that
/// no step takes a view of a tensor that carries a gradient: on candle's
/// CPU backend strided views and their gradients cost more than the
/// products.
struct LstmVars {
    w_ih: [Var; 4],
    w_hh: [Var; 4],
    bias: [Var; 4],
    w_out: Var,
    b_out: Var,
}

impl LstmVars {
    fn new(init: &BcRnnWeights, dev: &Device) -> Result<Self, TrainError> {
        let (sd, h) = (init.state_dim, init.hidden);
        // `cols` None: a vector per gate.
        let gates = |values: &[f32], cols: Option<usize>| -> candle_core::Result<[Var; 4]> {
            let block = h * cols.unwrap_or(1);
            let var = |g: usize| {
                let rows = &values[g * block..(g + 1) * block];
                match cols {
                    Some(cols) => Var::from_slice(rows, (h, cols), dev),
                    None => Var::from_slice(rows, h, dev),
                }
            };
            Ok([var(0)?, var(1)?, var(2)?, var(3)?])
        };
        Ok(Self {
            w_ih: gates(&init.w_ih, Some(sd))?,
            w_hh: gates(&init.w_hh, Some(h))?,
            bias: gates(&init.bias, None)?,
            w_out: Var::from_slice(&init.w_out, (init.action_dim, h), dev)?,
            b_out: Var::from_slice(&init.b_out, init.action_dim, dev)?,
        })
    }

    fn all(&self) -> Vec<Var> {
        let mut vars: Vec<Var> = Vec::with_capacity(14);
        for g in 0..4 {
            vars.extend([
                self.w_ih[g].clone(),
                self.w_hh[g].clone(),
                self.bias[g].clone(),
            ]);
        }
        vars.extend([self.w_out.clone(), self.b_out.clone()]);
        vars
    }

    /// The LSTM and head over the steps `x` (each `(B, state_dim)`) from a
    /// zero state: `(T, B, action_dim)`.
    fn forward(&self, x: &[Tensor]) -> candle_core::Result<Tensor> {
        let first = x
            .first()
            .ok_or_else(|| candle_core::Error::Msg("no step".into()))?;
        let (b, _) = first.dims2()?;
        let hidden = self.w_hh[0].dim(0)?;
        let w_ih_t: Vec<Tensor> = self.w_ih.iter().map(|w| w.t()).collect::<Result<_, _>>()?;
        let w_hh_t: Vec<Tensor> = self.w_hh.iter().map(|w| w.t()).collect::<Result<_, _>>()?;
        let mut h = Tensor::zeros((b, hidden), first.dtype(), first.device())?;
        let mut c = h.clone();
        let mut states = Vec::with_capacity(x.len());
        for x_t in x {
            let pre = |g: usize| -> candle_core::Result<Tensor> {
                (x_t.matmul(&w_ih_t[g])? + h.matmul(&w_hh_t[g])?)?.broadcast_add(&self.bias[g])
            };
            let i = candle_nn::ops::sigmoid(&pre(0)?)?;
            let f = candle_nn::ops::sigmoid(&pre(1)?)?;
            let g = pre(2)?.tanh()?;
            let o = candle_nn::ops::sigmoid(&pre(3)?)?;
            c = ((f * &c)? + (i * g)?)?;
            h = (o * c.tanh()?)?;
            states.push(h.clone());
        }
        let t_len = states.len();
        Tensor::stack(&states, 0)?
            .reshape((t_len * b, hidden))?
            .matmul(&self.w_out.t()?)?
            .broadcast_add(&self.b_out)?
            .reshape((t_len, b, ()))
    }
}

/// The four gates' trained values, concatenated in gate order.
fn gate_rows(vars: &[Var; 4]) -> Result<Vec<f32>, TrainError> {
    let mut out = Vec::new();
    for v in vars {
        out.extend(var_values(v)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// A target that needs memory: the action is the state two steps ago
    /// (a delay line), which no per-state policy can fit.
    fn delayed(runs: usize, len: usize, seed: u64) -> SequencePairs {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut pairs = TrainingPairs::new("synthetic", 1, 1);
        let mut spans = Vec::new();
        for _ in 0..runs {
            let start = pairs.len();
            let xs: Vec<f32> = (0..len).map(|_| rng.random_range(-1.0..1.0)).collect();
            for t in 0..len {
                let a = if t >= 2 { xs[t - 2] } else { 0.0 };
                pairs.push(&[xs[t]], &[a]).expect("pair");
            }
            spans.push((start, len));
        }
        pairs.episodes = runs;
        SequencePairs { pairs, runs: spans }
    }

    #[test]
    fn bc_rnn_learns_a_delay_line_and_carries_it_at_inference() {
        let data = delayed(40, 30, 1);
        let config = BcRnnConfig {
            epochs: 20,
            hidden: 24,
            seq_len: 8,
            batch_size: 32,
            action_normalization: NormalizationKind::MinMax,
            seed: 2,
            ..BcRnnConfig::default()
        };
        let trained = train_bc_rnn(&data, &config, |_, _, _| {}).expect("train");
        let l = &trained.epoch_losses;
        // The first two steps of a window cannot be known (their delayed
        // state is before it): about 2/8 of 1/3 is the floor.
        assert!(
            l.last().expect("loss") * 3.0 < l[0],
            "the loss falls: {l:?}"
        );
        assert!(*l.last().expect("loss") < 0.1, "near the floor: {l:?}");
        // Held-out sequence, stepped one state at a time as the assist does.
        let test = delayed(1, 8, 77);
        let p = &trained.policy;
        let (mut memory, mut scratch) = (p.memory(), p.scratch());
        let mut err = 0.0f32;
        for t in 0..8 {
            let mut out = [0.0f32];
            assert!(p.act_into(test.pairs.state(t), 0, &mut memory, &mut scratch, &mut out));
            if t >= 2 {
                err += (out[0] - test.pairs.action(t)[0]).abs() / 6.0;
            }
        }
        // A memoryless guess (0) is off by about 0.5 on average.
        assert!(err < 0.25, "mean error {err}");
        let again = train_bc_rnn(&data, &config, |_, _, _| {}).expect("train");
        assert_eq!(again.policy.weights(), trained.policy.weights());
    }

    #[test]
    fn windows_stay_inside_runs_and_short_runs_are_refused() {
        let data = delayed(2, 5, 3);
        assert_eq!(data.windows(5), vec![0, 5]);
        assert_eq!(data.windows(4), vec![0, 1, 5, 6]);
        let config = BcRnnConfig {
            seq_len: 6,
            ..BcRnnConfig::default()
        };
        assert!(train_bc_rnn(&data, &config, |_, _, _| {}).is_err());
    }
}
