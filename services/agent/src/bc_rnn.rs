//! The BC-RNN baseline (seed section I.B, after robomimic): an LSTM over
//! the normalised states (one layer, 128 hidden, PyTorch's gate order
//! i, f, g, o) and a linear head to the normalised action, trained on
//! state-action sequences of length `T` from a zero state
//! (`teleop-train`'s `train_bc_rnn`). At inference the hidden state is
//! carried from tick to tick, `a_t, h_{t+1} = pi(s_t, h_t)`, and reset to
//! zero at each episode's start and every `T` steps, as robomimic's
//! rollouts do, so the policy only ever runs from the states it was
//! trained from.

use rand::Rng;
use rand_distr::Uniform;

use crate::AgentError;
use crate::agent::TrainingSummary;
use crate::normalize::Normalizer;

/// The default hidden width.
pub const BC_RNN_DEFAULT_HIDDEN: usize = 128;
/// The default training sequence length (robomimic's `rnn_horizon`).
pub const BC_RNN_DEFAULT_SEQ_LEN: usize = 10;

/// Everything about a BC-RNN policy besides its weights.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BcRnnMeta {
    /// Task name.
    pub task: String,
    /// State dimensions.
    pub state_dim: usize,
    /// Action dimensions.
    pub action_dim: usize,
    /// LSTM hidden width.
    pub hidden: usize,
    /// Training sequence length `T`; the hidden state is reset every `T`
    /// steps at inference.
    pub seq_len: usize,
    /// Training data summary.
    pub training: TrainingSummary,
}

/// The LSTM and head weights, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct BcRnnWeights {
    /// State dimensions.
    pub state_dim: usize,
    /// Action dimensions.
    pub action_dim: usize,
    /// Hidden width `H`.
    pub hidden: usize,
    /// Input weights `(4H, state_dim)`, gates i, f, g, o.
    pub w_ih: Vec<f32>,
    /// Recurrent weights `(4H, H)`.
    pub w_hh: Vec<f32>,
    /// Gate bias `(4H)` (PyTorch's `b_ih + b_hh`).
    pub bias: Vec<f32>,
    /// Head weights `(action_dim, H)`.
    pub w_out: Vec<f32>,
    /// Head bias `(action_dim)`.
    pub b_out: Vec<f32>,
}

impl BcRnnWeights {
    /// PyTorch's defaults: uniform in `+-1/sqrt(H)` for the LSTM, in
    /// `+-1/sqrt(in)` for the head.
    pub fn init<R: Rng + ?Sized>(
        state_dim: usize,
        action_dim: usize,
        hidden: usize,
        rng: &mut R,
    ) -> Self {
        let mut draw = |n: usize, fan: usize| -> Vec<f32> {
            let b = 1.0 / (fan.max(1) as f32).sqrt();
            let d = Uniform::new_inclusive(-b, b)
                .unwrap_or_else(|_| Uniform::new_inclusive(-1.0, 1.0).expect("constant range"));
            (0..n).map(|_| rng.sample(d)).collect()
        };
        let h4 = 4 * hidden;
        Self {
            state_dim,
            action_dim,
            hidden,
            w_ih: draw(h4 * state_dim, hidden),
            w_hh: draw(h4 * hidden, hidden),
            bias: draw(h4, hidden),
            w_out: draw(action_dim * hidden, hidden),
            b_out: draw(action_dim, hidden),
        }
    }

    /// Tensors by name with shapes.
    pub fn named(&self) -> Vec<(String, Vec<usize>, &[f32])> {
        let (s, a, h) = (self.state_dim, self.action_dim, self.hidden);
        vec![
            ("lstm.w_ih".into(), vec![4 * h, s], &self.w_ih[..]),
            ("lstm.w_hh".into(), vec![4 * h, h], &self.w_hh[..]),
            ("lstm.bias".into(), vec![4 * h], &self.bias[..]),
            ("head.weight".into(), vec![a, h], &self.w_out[..]),
            ("head.bias".into(), vec![a], &self.b_out[..]),
        ]
    }

    /// Checks lengths and finiteness.
    pub fn validate(&self) -> Result<(), String> {
        if self.state_dim == 0 || self.action_dim == 0 || self.hidden == 0 {
            return Err("zero dimension".into());
        }
        for (name, shape, values) in self.named() {
            if values.len() != shape.iter().product::<usize>() {
                return Err(format!("{name} is not {shape:?}"));
            }
            if !values.iter().all(|v| v.is_finite()) {
                return Err(format!("{name} has a non-finite value"));
            }
        }
        Ok(())
    }
}

/// The recurrent state carried between ticks, and when to reset it.
#[derive(Debug, Clone, PartialEq)]
pub struct BcRnnMemory {
    h: Vec<f32>,
    c: Vec<f32>,
    episode: Option<u64>,
    steps: usize,
}

impl BcRnnMemory {
    /// Forgets everything: the next step starts from the zero state.
    pub fn reset(&mut self) {
        self.h.fill(0.0);
        self.c.fill(0.0);
        self.episode = None;
        self.steps = 0;
    }
}

/// Working memory of [`BcRnnPolicy::act_into`].
#[derive(Debug, Clone)]
pub struct BcRnnScratch {
    input: Vec<f32>,
    gates: Vec<f32>,
    output: Vec<f32>,
}

/// A trained BC-RNN policy.
#[derive(Debug, Clone)]
pub struct BcRnnPolicy {
    meta: BcRnnMeta,
    weights: BcRnnWeights,
    state_norm: Normalizer,
    action_norm: Normalizer,
}

impl BcRnnPolicy {
    /// Checks that the parts agree.
    pub fn new(
        meta: BcRnnMeta,
        weights: BcRnnWeights,
        state_norm: Normalizer,
        action_norm: Normalizer,
    ) -> Result<Self, AgentError> {
        weights.validate().map_err(AgentError::Data)?;
        if (weights.state_dim, weights.action_dim, weights.hidden)
            != (meta.state_dim, meta.action_dim, meta.hidden)
            || meta.seq_len == 0
        {
            return Err(AgentError::Data(
                "BC-RNN weights do not match their metadata".into(),
            ));
        }
        if state_norm.dim() != meta.state_dim || action_norm.dim() != meta.action_dim {
            return Err(AgentError::Data(
                "BC-RNN normalisers do not match the dimensions".into(),
            ));
        }
        Ok(Self {
            meta,
            weights,
            state_norm,
            action_norm,
        })
    }

    /// Metadata.
    pub fn meta(&self) -> &BcRnnMeta {
        &self.meta
    }

    /// Weights.
    pub fn weights(&self) -> &BcRnnWeights {
        &self.weights
    }

    /// The state normaliser.
    pub fn state_normalizer(&self) -> &Normalizer {
        &self.state_norm
    }

    /// The action normaliser.
    pub fn action_normalizer(&self) -> &Normalizer {
        &self.action_norm
    }

    /// A zero recurrent state.
    pub fn memory(&self) -> BcRnnMemory {
        BcRnnMemory {
            h: vec![0.0; self.meta.hidden],
            c: vec![0.0; self.meta.hidden],
            episode: None,
            steps: 0,
        }
    }

    /// Working memory for [`Self::act_into`].
    pub fn scratch(&self) -> BcRnnScratch {
        BcRnnScratch {
            input: vec![0.0; self.meta.state_dim],
            gates: vec![0.0; 4 * self.meta.hidden],
            output: vec![0.0; self.meta.action_dim],
        }
    }

    /// One step of episode `episode`: the action for `state` into `out`,
    /// the recurrent state advanced (reset first at a new episode and
    /// every `T` steps). False, with `out` and `memory` untouched, on a
    /// wrong length or a non-finite value.
    pub fn act_into(
        &self,
        state: &[f32],
        episode: u64,
        memory: &mut BcRnnMemory,
        scratch: &mut BcRnnScratch,
        out: &mut [f32],
    ) -> bool {
        let m = &self.meta;
        if state.len() != m.state_dim
            || out.len() != m.action_dim
            || !state.iter().all(|v| v.is_finite())
        {
            return false;
        }
        let mut next = memory.clone();
        if next.episode != Some(episode) || next.steps == m.seq_len {
            next.reset();
            next.episode = Some(episode);
        }
        self.state_norm.normalize_into(state, &mut scratch.input);
        let w = &self.weights;
        let (sd, h) = (m.state_dim, m.hidden);
        for (r, g) in scratch.gates.iter_mut().enumerate() {
            let x: f32 = w.w_ih[r * sd..(r + 1) * sd]
                .iter()
                .zip(&scratch.input)
                .map(|(a, b)| a * b)
                .sum();
            let hh: f32 = w.w_hh[r * h..(r + 1) * h]
                .iter()
                .zip(&next.h)
                .map(|(a, b)| a * b)
                .sum();
            *g = w.bias[r] + x + hh;
        }
        for j in 0..h {
            let i = sigmoid(scratch.gates[j]);
            let f = sigmoid(scratch.gates[h + j]);
            let g = scratch.gates[2 * h + j].tanh();
            let o = sigmoid(scratch.gates[3 * h + j]);
            next.c[j] = f * next.c[j] + i * g;
            next.h[j] = o * next.c[j].tanh();
        }
        for (r, o) in scratch.output.iter_mut().enumerate() {
            *o = w.b_out[r]
                + w.w_out[r * h..(r + 1) * h]
                    .iter()
                    .zip(&next.h)
                    .map(|(a, b)| a * b)
                    .sum::<f32>();
        }
        if !scratch.output.iter().all(|v| v.is_finite()) {
            return false;
        }
        self.action_norm.denormalize_into(&scratch.output, out);
        if !out.iter().all(|v| v.is_finite()) {
            return false;
        }
        next.steps += 1;
        *memory = next;
        true
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn policy(seq_len: usize) -> BcRnnPolicy {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let meta = BcRnnMeta {
            task: "synthetic".into(),
            state_dim: 3,
            action_dim: 2,
            hidden: 8,
            seq_len,
            training: TrainingSummary::default(),
        };
        let s = Normalizer::from_bounds(vec![-1.0; 3], vec![1.0; 3]).expect("norm");
        let a = Normalizer::from_bounds(vec![-1.0; 2], vec![1.0; 2]).expect("norm");
        BcRnnPolicy::new(meta, BcRnnWeights::init(3, 2, 8, &mut rng), s, a).expect("policy")
    }

    fn run(p: &BcRnnPolicy, memory: &mut BcRnnMemory, episode: u64, n: usize) -> Vec<Vec<f32>> {
        let mut scratch = p.scratch();
        (0..n)
            .map(|t| {
                let mut out = vec![0.0; 2];
                let s = [0.1 * t as f32, -0.2, 0.3];
                assert!(p.act_into(&s, episode, memory, &mut scratch, &mut out));
                out
            })
            .collect()
    }

    #[test]
    fn the_state_is_carried_reset_every_t_steps_and_at_a_new_episode() {
        let p = policy(4);
        let mut memory = p.memory();
        let first = run(&p, &mut memory, 1, 4);
        // The hidden state matters: the same input twice gives two actions.
        let mut scratch = p.scratch();
        let (mut a, mut b) = (vec![0.0; 2], vec![0.0; 2]);
        let mut m = p.memory();
        p.act_into(&[0.5; 3], 9, &mut m, &mut scratch, &mut a);
        p.act_into(&[0.5; 3], 9, &mut m, &mut scratch, &mut b);
        assert_ne!(a, b);
        // After T steps the sequence starts again from zero ...
        let again = run(&p, &mut memory, 1, 4);
        assert_eq!(first, again);
        // ... and at a new episode.
        let mut memory = p.memory();
        run(&p, &mut memory, 1, 2);
        assert_eq!(run(&p, &mut memory, 2, 4), first);
    }

    #[test]
    fn a_bad_input_leaves_the_memory_alone() {
        let p = policy(10);
        let mut memory = p.memory();
        run(&p, &mut memory, 1, 3);
        let before = memory.clone();
        let mut out = [7.0; 2];
        assert!(!p.act_into(
            &[f32::NAN, 0.0, 0.0],
            1,
            &mut memory,
            &mut p.scratch(),
            &mut out
        ));
        assert_eq!(memory, before);
        assert_eq!(out, [7.0; 2]);
    }
}
