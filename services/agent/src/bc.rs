//! The behaviour-cloning baseline (seed section I.B): a 3-layer MLP, 128
//! hidden units, ReLU, from the normalised state to the normalised action,
//! trained by regression (`teleop-train`'s `train_bc`). It drives the robot
//! alone (the BC policy) or shares control by blending,
//! `a_s = (1 - gamma) a_h + gamma a_r` ([`blend_into`]), the paper's
//! ablation of the diffusion assist. Inference is plain f32 with no
//! allocation ([`BcPolicy::act_into`]), like the diffusion sampler's.

use rand::Rng;
use rand_distr::Uniform;

use crate::AgentError;
use crate::agent::TrainingSummary;
use crate::normalize::Normalizer;

/// Linear layers: input -> hidden -> hidden -> output.
pub const BC_LAYERS: usize = 3;
/// The seed's hidden width.
pub const BC_DEFAULT_HIDDEN: usize = 128;

/// Everything about a BC policy besides its weights.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BcMeta {
    /// Task name (kebab-case, as `shared_types::TaskSpec::name`).
    pub task: String,
    /// State dimensions.
    pub state_dim: usize,
    /// Action dimensions.
    pub action_dim: usize,
    /// Hidden width.
    pub hidden: usize,
    /// Training data summary (its `rate_hz` is the policy's rate).
    pub training: TrainingSummary,
}

/// The MLP's weights: `weights[l]` is `(out, in)` row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct BcWeights {
    /// State dimensions (input).
    pub state_dim: usize,
    /// Action dimensions (output).
    pub action_dim: usize,
    /// Hidden width.
    pub hidden: usize,
    /// Linear weights per layer, `(out, in)` row-major.
    pub weights: [Vec<f32>; BC_LAYERS],
    /// Biases per layer.
    pub biases: [Vec<f32>; BC_LAYERS],
}

impl BcWeights {
    /// `(out, in)` of layer `l`.
    pub fn layer_shape(&self, l: usize) -> (usize, usize) {
        match l {
            0 => (self.hidden, self.state_dim),
            l if l + 1 == BC_LAYERS => (self.action_dim, self.hidden),
            _ => (self.hidden, self.hidden),
        }
    }

    /// PyTorch's default `nn.Linear` initialisation (uniform in
    /// `+-1/sqrt(in)`), from `rng`.
    pub fn init<R: Rng + ?Sized>(
        state_dim: usize,
        action_dim: usize,
        hidden: usize,
        rng: &mut R,
    ) -> Self {
        let mut w = Self {
            state_dim,
            action_dim,
            hidden,
            weights: Default::default(),
            biases: Default::default(),
        };
        for l in 0..BC_LAYERS {
            let (o, i) = w.layer_shape(l);
            let bound = 1.0 / (i.max(1) as f32).sqrt();
            let dist = Uniform::new_inclusive(-bound, bound)
                .unwrap_or_else(|_| Uniform::new_inclusive(-1.0, 1.0).expect("constant range"));
            w.weights[l] = (0..o * i).map(|_| rng.sample(dist)).collect();
            w.biases[l] = (0..o).map(|_| rng.sample(dist)).collect();
        }
        w
    }

    /// Checks every vector's length against the dimensions and that all
    /// values are finite.
    pub fn validate(&self) -> Result<(), String> {
        if self.state_dim == 0 || self.action_dim == 0 || self.hidden == 0 {
            return Err("zero dimension".into());
        }
        for l in 0..BC_LAYERS {
            let (o, i) = self.layer_shape(l);
            if self.weights[l].len() != o * i || self.biases[l].len() != o {
                return Err(format!("layer {l} is not {o} x {i}"));
            }
            if !self.weights[l]
                .iter()
                .chain(&self.biases[l])
                .all(|v| v.is_finite())
            {
                return Err(format!("layer {l} has a non-finite value"));
            }
        }
        Ok(())
    }

    /// Tensors by name with shapes: `l{i}.weight`, `l{i}.bias`.
    pub fn named(&self) -> Vec<(String, Vec<usize>, &[f32])> {
        let mut out = Vec::new();
        for l in 0..BC_LAYERS {
            let (o, i) = self.layer_shape(l);
            out.push((format!("l{l}.weight"), vec![o, i], &self.weights[l][..]));
            out.push((format!("l{l}.bias"), vec![o], &self.biases[l][..]));
        }
        out
    }
}

/// Working memory of [`BcPolicy::act_into`].
#[derive(Debug, Clone)]
pub struct BcScratch {
    input: Vec<f32>,
    a: Vec<f32>,
    b: Vec<f32>,
    output: Vec<f32>,
}

/// A trained BC policy: weights, normalisers and metadata.
#[derive(Debug, Clone)]
pub struct BcPolicy {
    meta: BcMeta,
    weights: BcWeights,
    state_norm: Normalizer,
    action_norm: Normalizer,
}

impl BcPolicy {
    /// Checks that the parts agree with each other.
    pub fn new(
        meta: BcMeta,
        weights: BcWeights,
        state_norm: Normalizer,
        action_norm: Normalizer,
    ) -> Result<Self, AgentError> {
        weights.validate().map_err(AgentError::Data)?;
        if (weights.state_dim, weights.action_dim, weights.hidden)
            != (meta.state_dim, meta.action_dim, meta.hidden)
        {
            return Err(AgentError::Data(
                "BC weights do not match their metadata".into(),
            ));
        }
        if state_norm.dim() != meta.state_dim || action_norm.dim() != meta.action_dim {
            return Err(AgentError::Data(
                "BC normalisers do not match the dimensions".into(),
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
    pub fn meta(&self) -> &BcMeta {
        &self.meta
    }

    /// Weights.
    pub fn weights(&self) -> &BcWeights {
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

    /// Working memory for [`Self::act_into`].
    pub fn scratch(&self) -> BcScratch {
        let m = &self.meta;
        BcScratch {
            input: vec![0.0; m.state_dim],
            a: vec![0.0; m.hidden],
            b: vec![0.0; m.hidden],
            output: vec![0.0; m.action_dim],
        }
    }

    /// The policy's action for `state` into `out`; false (out untouched)
    /// on a wrong length or a non-finite input or output.
    pub fn act_into(&self, state: &[f32], scratch: &mut BcScratch, out: &mut [f32]) -> bool {
        let m = &self.meta;
        if state.len() != m.state_dim
            || out.len() != m.action_dim
            || !state.iter().all(|v| v.is_finite())
        {
            return false;
        }
        self.state_norm.normalize_into(state, &mut scratch.input);
        let w = &self.weights;
        linear(&w.weights[0], &w.biases[0], &scratch.input, &mut scratch.a);
        relu(&mut scratch.a);
        linear(&w.weights[1], &w.biases[1], &scratch.a, &mut scratch.b);
        relu(&mut scratch.b);
        linear(&w.weights[2], &w.biases[2], &scratch.b, &mut scratch.output);
        if !scratch.output.iter().all(|v| v.is_finite()) {
            return false;
        }
        self.action_norm.denormalize_into(&scratch.output, out);
        out.iter().all(|v| v.is_finite())
    }

    /// [`Self::act_into`], allocating.
    pub fn act(&self, state: &[f32]) -> Option<Vec<f32>> {
        let mut out = vec![0.0; self.meta.action_dim];
        let mut scratch = self.scratch();
        self.act_into(state, &mut scratch, &mut out).then_some(out)
    }
}

/// `out = (1 - gamma) human + gamma policy` (BC blending, the paper's
/// ablation); gamma is clamped to [0, 1], so gamma 0 is the human action
/// and gamma 1 the policy's, exactly.
pub fn blend_into(human: &[f32], policy: &[f32], gamma: f32, out: &mut [f32]) {
    let g = gamma.clamp(0.0, 1.0);
    for ((o, h), r) in out.iter_mut().zip(human).zip(policy) {
        *o = if g == 0.0 {
            *h
        } else if g == 1.0 {
            *r
        } else {
            (1.0 - g) * h + g * r
        };
    }
}

/// `out = W x + b` for `W` `(out.len(), x.len())` row-major.
fn linear(w: &[f32], b: &[f32], x: &[f32], out: &mut [f32]) {
    let n = x.len();
    for (o, (row, bias)) in out.iter_mut().zip(w.chunks_exact(n).zip(b)) {
        *o = bias + row.iter().zip(x).map(|(a, b)| a * b).sum::<f32>();
    }
}

fn relu(x: &mut [f32]) {
    for v in x {
        *v = v.max(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn policy() -> BcPolicy {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let w = BcWeights::init(3, 2, 8, &mut rng);
        let meta = BcMeta {
            task: "synthetic".into(),
            state_dim: 3,
            action_dim: 2,
            hidden: 8,
            training: TrainingSummary::default(),
        };
        let s = Normalizer::from_bounds(vec![-1.0; 3], vec![1.0; 3]).expect("norm");
        let a = Normalizer::from_bounds(vec![-2.0; 2], vec![2.0; 2]).expect("norm");
        BcPolicy::new(meta, w, s, a).expect("policy")
    }

    #[test]
    fn the_fast_path_is_the_mlp_written_out() {
        let p = policy();
        let state = [0.3, -0.5, 0.9];
        let got = p.act(&state).expect("act");
        // The same network, one layer at a time with allocating helpers.
        let w = p.weights();
        let mut h = p.state_normalizer().normalize(&state);
        for l in 0..BC_LAYERS {
            let (o, i) = w.layer_shape(l);
            let mut next = vec![0.0; o];
            for (r, n) in next.iter_mut().enumerate() {
                *n = w.biases[l][r] + (0..i).map(|c| w.weights[l][r * i + c] * h[c]).sum::<f32>();
                if l + 1 < BC_LAYERS {
                    *n = n.max(0.0);
                }
            }
            h = next;
        }
        let want = p.action_normalizer().denormalize(&h);
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() < 1e-6, "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn bad_input_is_refused_and_out_left_alone() {
        let p = policy();
        let mut s = p.scratch();
        let mut out = [7.0; 2];
        assert!(!p.act_into(&[0.0, f32::NAN, 0.0], &mut s, &mut out));
        assert!(!p.act_into(&[0.0; 2], &mut s, &mut out));
        assert_eq!(out, [7.0; 2]);
    }

    #[test]
    fn blending_is_the_human_at_zero_and_the_policy_at_one() {
        let human = [0.1f32, -0.3, 0.7];
        let policy = [0.5f32, 0.2, -0.4];
        let mut out = [0.0; 3];
        blend_into(&human, &policy, 0.0, &mut out);
        assert_eq!(out, human);
        blend_into(&human, &policy, 1.0, &mut out);
        assert_eq!(out, policy);
        blend_into(&human, &policy, 0.25, &mut out);
        for i in 0..3 {
            assert!((out[i] - (0.75 * human[i] + 0.25 * policy[i])).abs() < 1e-7);
        }
    }
}
