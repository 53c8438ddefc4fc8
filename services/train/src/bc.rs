//! Training the BC baseline ([`teleop_agent::BcPolicy`]): regression of
//! the normalised action on the normalised state with a mean-squared
//! error, AdamW at the seed's learning rate (2e-3), minibatches drawn by
//! one seeded ChaCha RNG (so the same data and seed give the same weights).

use std::time::{Duration, Instant};

use candle_core::{Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use teleop_agent::bc::{BC_DEFAULT_HIDDEN, BC_LAYERS};
use teleop_agent::{BcMeta, BcPolicy, BcWeights, NormalizationKind};

use crate::TrainError;
use crate::train::{Normalized, TrainingPairs, epoch_mean, var_values};

/// BC training hyper-parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct BcConfig {
    /// Passes over the data. The seed trains 60 / 100 / 100 epochs on its
    /// three hand tasks; the default, 100, is what the gripper tasks use
    /// here (the loss has flattened by then on 100 pick-and-place episodes).
    pub epochs: usize,
    /// Pairs per optimiser step.
    pub batch_size: usize,
    /// AdamW learning rate (seed: 2e-3).
    pub lr: f64,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// Hidden width (seed: 128).
    pub hidden: usize,
    /// How the action bounds are fitted (as the diffusion agent's).
    pub action_normalization: NormalizationKind,
    /// Seed of the initialisation and the shuffles.
    pub seed: u64,
}

impl Default for BcConfig {
    fn default() -> Self {
        Self {
            epochs: 100,
            batch_size: 64,
            lr: 2e-3,
            weight_decay: 0.01,
            hidden: BC_DEFAULT_HIDDEN,
            action_normalization: NormalizationKind::Percentile(2.0),
            seed: 0,
        }
    }
}

/// The result of [`train_bc`].
#[derive(Debug, Clone)]
pub struct TrainedBc {
    /// The policy.
    pub policy: BcPolicy,
    /// Mean loss of each epoch.
    pub epoch_losses: Vec<f32>,
    /// Wall time of the training loop.
    pub elapsed: Duration,
}

/// Trains a BC policy on `pairs`; `progress(epoch, mean_loss, elapsed)`
/// after each epoch (0-based).
pub fn train_bc(
    pairs: &TrainingPairs,
    config: &BcConfig,
    mut progress: impl FnMut(usize, f32, Duration),
) -> Result<TrainedBc, TrainError> {
    let n = pairs.len();
    let (sd, ad) = (pairs.state_dim, pairs.action_dim);
    if n == 0 || ad == 0 || sd == 0 {
        return Err(TrainError::Data("no training pairs".into()));
    }
    if config.batch_size == 0 || config.epochs == 0 || config.hidden == 0 {
        return Err(TrainError::Data(
            "epochs, batch size and hidden width must be positive".into(),
        ));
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
    let init = BcWeights::init(sd, ad, config.hidden, &mut rng);
    let mut vars = Vec::with_capacity(2 * BC_LAYERS);
    for l in 0..BC_LAYERS {
        let (o, i) = init.layer_shape(l);
        vars.push(Var::from_slice(&init.weights[l], (o, i), &dev)?);
        vars.push(Var::from_slice(&init.biases[l], o, &dev)?);
    }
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
    let mut xs = Vec::with_capacity(bs * sd);
    let mut ys = Vec::with_capacity(bs * ad);
    let mut epoch_losses = Vec::with_capacity(config.epochs);
    for epoch in 0..config.epochs {
        order.shuffle(&mut rng);
        let mut sum = 0.0f64;
        let mut batches = 0usize;
        for chunk in order.chunks(bs) {
            xs.clear();
            ys.clear();
            for &i in chunk {
                xs.extend_from_slice(&s_n[i * sd..(i + 1) * sd]);
                ys.extend_from_slice(&a_n[i * ad..(i + 1) * ad]);
            }
            let b = chunk.len();
            let x = Tensor::from_slice(&xs, (b, sd), &dev)?;
            let y = Tensor::from_slice(&ys, (b, ad), &dev)?;
            let loss = candle_nn::loss::mse(&forward(&vars, &x)?, &y)?;
            opt.backward_step(&loss)?;
            sum += f64::from(loss.to_scalar::<f32>()?);
            batches += 1;
        }
        let mean = epoch_mean("BC training", epoch, sum, batches)?;
        epoch_losses.push(mean);
        progress(epoch, mean, start.elapsed());
    }

    let mut weights = BcWeights {
        state_dim: sd,
        action_dim: ad,
        hidden: config.hidden,
        weights: Default::default(),
        biases: Default::default(),
    };
    for l in 0..BC_LAYERS {
        weights.weights[l] = var_values(&vars[2 * l])?;
        weights.biases[l] = var_values(&vars[2 * l + 1])?;
    }
    let meta = BcMeta {
        task: pairs.task.clone(),
        state_dim: sd,
        action_dim: ad,
        hidden: config.hidden,
        training: pairs.summary(config.epochs, &epoch_losses),
    };
    let policy = BcPolicy::new(meta, weights, state_norm, action_norm)?;
    Ok(TrainedBc {
        policy,
        epoch_losses,
        elapsed: start.elapsed(),
    })
}

/// The MLP on a batch `x` `(B, state_dim)`: linear, ReLU, linear, ReLU,
/// linear.
fn forward(vars: &[Var], x: &Tensor) -> candle_core::Result<Tensor> {
    let mut h = x.clone();
    for l in 0..BC_LAYERS {
        let (w, b) = (vars[2 * l].as_tensor(), vars[2 * l + 1].as_tensor());
        h = h.matmul(&w.t()?)?.broadcast_add(b)?;
        if l + 1 < BC_LAYERS {
            h = h.relu()?;
        }
    }
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// A smooth nonlinear target: a = (sin(2 s0) + s1 s2, s0 - 0.5 s1^2).
    fn synthetic(n: usize, seed: u64) -> TrainingPairs {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut pairs = TrainingPairs::new("synthetic", 3, 2);
        for _ in 0..n {
            let s: [f32; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let a = [(2.0 * s[0]).sin() + s[1] * s[2], s[0] - 0.5 * s[1] * s[1]];
            pairs.push(&s, &a).expect("pair");
        }
        pairs.episodes = 1;
        pairs
    }

    #[test]
    fn bc_learns_a_smooth_function_and_is_reproducible() {
        let pairs = synthetic(2000, 1);
        let config = BcConfig {
            epochs: 40,
            hidden: 64,
            seed: 3,
            ..BcConfig::default()
        };
        let trained = train_bc(&pairs, &config, |_, _, _| {}).expect("train");
        let losses = &trained.epoch_losses;
        assert!(
            losses.last().expect("loss") * 10.0 < losses[0],
            "the loss falls: {losses:?}"
        );
        // Held-out points: close to the target.
        let test = synthetic(200, 99);
        let mut worst = 0.0f32;
        let mut mean = 0.0f32;
        for i in 0..test.len() {
            let got = trained.policy.act(test.state(i)).expect("act");
            for (g, w) in got.iter().zip(test.action(i)) {
                worst = worst.max((g - w).abs());
                mean += (g - w).abs() / (2 * test.len()) as f32;
            }
        }
        assert!(mean < 0.05 && worst < 0.4, "mean {mean}, worst {worst}");
        let again = train_bc(&pairs, &config, |_, _, _| {}).expect("train");
        assert_eq!(again.policy.weights(), trained.policy.weights());
    }

    #[test]
    fn no_pairs_is_an_error() {
        let pairs = TrainingPairs::new("synthetic", 3, 2);
        assert!(train_bc(&pairs, &BcConfig::default(), |_, _, _| {}).is_err());
    }
}
