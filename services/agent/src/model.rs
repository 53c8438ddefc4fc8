//! The noise-prediction network `eps_theta(a_k, k, s)`.
//!
//! A 4-layer MLP (3 hidden layers of `hidden` units, default 128, Softplus)
//! with input `[a_k, s]` (`action_dim + state_dim` values) and output
//! `action_dim` values.
//!
//! **Step conditioning.** Each hidden layer is modulated by the diffusion step
//! through learned per-step tables, FiLM style:
//! `h_l = softplus((W_l x + b_l) * g_l[k] + c_l[k])`, with `g_l` (scale,
//! initialised to 1) and `c_l` (shift, initialised to 0) of shape
//! `(K, hidden)`. The scale is the prior work's "per-step embedding multiplied
//! into each hidden layer"; the shift lets a step also move a unit's operating
//! point. At initialisation the network is a plain MLP.
//!
//! Here live [`Weights`] (plain f32 parameters, the common currency of
//! training, files and inference) and two implementations of the same
//! function: `CandleNet` (candle tensors, used for training and as the
//! reference; in the `teleop-train` crate) and [`FastNet`] (plain Rust f32, used by the sampler: weights
//! transposed at load time, the state's first-layer contribution computed once
//! per sample, no allocation and no candle in the per-step path, AVX2+FMA code
//! generation selected at run time where the CPU has it).

use rand::Rng;
use rand_distr::Uniform;

use crate::AgentError;

/// Default hidden width.
pub const DEFAULT_HIDDEN: usize = 128;
/// Number of linear layers.
pub const LAYERS: usize = 4;
/// Number of step-modulated hidden layers.
pub const HIDDEN_LAYERS: usize = 3;

/// The network's parameters as plain f32 vectors, in candle / PyTorch layout
/// (`weights[l]` is `(out, in)` row-major).
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    /// Action dimensions (network output, first part of the input).
    pub action_dim: usize,
    /// State dimensions (second part of the input).
    pub state_dim: usize,
    /// Hidden width.
    pub hidden: usize,
    /// Number of diffusion steps `K` (rows of the step tables).
    pub steps: usize,
    /// Linear weights, `(out, in)` row-major, one per layer.
    pub weights: [Vec<f32>; LAYERS],
    /// Linear biases, one per layer.
    pub biases: [Vec<f32>; LAYERS],
    /// Per-step scale tables `(K, hidden)`, one per hidden layer.
    pub step_scale: [Vec<f32>; HIDDEN_LAYERS],
    /// Per-step shift tables `(K, hidden)`, one per hidden layer.
    pub step_shift: [Vec<f32>; HIDDEN_LAYERS],
}

impl Weights {
    /// `(out, in)` of linear layer `l`.
    pub fn layer_shape(&self, l: usize) -> (usize, usize) {
        let i = self.action_dim + self.state_dim;
        match l {
            0 => (self.hidden, i),
            1 | 2 => (self.hidden, self.hidden),
            _ => (self.action_dim, self.hidden),
        }
    }

    /// Fresh parameters: linear layers uniform in `+-1/sqrt(fan_in)` (the
    /// PyTorch default), step scales 1, step shifts 0. Deterministic in `rng`.
    pub fn init<R: Rng + ?Sized>(
        action_dim: usize,
        state_dim: usize,
        hidden: usize,
        steps: usize,
        rng: &mut R,
    ) -> Self {
        let mut w = Self {
            action_dim,
            state_dim,
            hidden,
            steps,
            weights: Default::default(),
            biases: Default::default(),
            step_scale: std::array::from_fn(|_| vec![1.0; steps * hidden]),
            step_shift: std::array::from_fn(|_| vec![0.0; steps * hidden]),
        };
        for l in 0..LAYERS {
            let (o, i) = w.layer_shape(l);
            let bound = 1.0 / (i.max(1) as f32).sqrt();
            let dist = Uniform::new_inclusive(-bound, bound).unwrap_or_else(|_| {
                // Unreachable for a finite positive bound; keep a valid range.
                Uniform::new_inclusive(-1.0, 1.0).expect("constant range")
            });
            w.weights[l] = (0..o * i).map(|_| rng.sample(dist)).collect();
            w.biases[l] = (0..o).map(|_| rng.sample(dist)).collect();
        }
        w
    }

    /// Checks every vector's length against the dimensions.
    pub fn validate(&self) -> Result<(), String> {
        for l in 0..LAYERS {
            let (o, i) = self.layer_shape(l);
            if self.weights[l].len() != o * i {
                return Err(format!(
                    "layer {l} weight has {} values, expected {o}x{i}",
                    self.weights[l].len()
                ));
            }
            if self.biases[l].len() != o {
                return Err(format!(
                    "layer {l} bias has {} values, expected {o}",
                    self.biases[l].len()
                ));
            }
        }
        for l in 0..HIDDEN_LAYERS {
            for (name, t) in [
                ("scale", &self.step_scale[l]),
                ("shift", &self.step_shift[l]),
            ] {
                if t.len() != self.steps * self.hidden {
                    return Err(format!(
                        "layer {l} step {name} has {} values, expected {}x{}",
                        t.len(),
                        self.steps,
                        self.hidden
                    ));
                }
            }
        }
        if let Some(bad) = self.all().find(|v| !v.is_finite()) {
            return Err(format!("non-finite parameter {bad}"));
        }
        Ok(())
    }

    fn all(&self) -> impl Iterator<Item = f32> + '_ {
        self.weights
            .iter()
            .chain(&self.biases)
            .chain(&self.step_scale)
            .chain(&self.step_shift)
            .flat_map(|v| v.iter().copied())
    }

    /// The tensors as `(name, shape, values)` in a fixed order (the model file
    /// layout).
    pub fn named(&self) -> Vec<(String, Vec<usize>, &[f32])> {
        let mut out = Vec::new();
        for l in 0..LAYERS {
            let (o, i) = self.layer_shape(l);
            out.push((
                format!("l{l}.weight"),
                vec![o, i],
                self.weights[l].as_slice(),
            ));
            out.push((format!("l{l}.bias"), vec![o], self.biases[l].as_slice()));
        }
        for l in 0..HIDDEN_LAYERS {
            let shape = vec![self.steps, self.hidden];
            out.push((
                format!("l{l}.step_scale"),
                shape.clone(),
                self.step_scale[l].as_slice(),
            ));
            out.push((
                format!("l{l}.step_shift"),
                shape,
                self.step_shift[l].as_slice(),
            ));
        }
        out
    }
}

/// Scalar reference Softplus: `max(x, 0) + ln(1 + exp(-|x|))`.
#[inline]
pub fn softplus_f32(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// Fast Softplus: same formula as [`softplus_f32`], with branch-free
/// polynomial `exp` and `ln(1 + .)` so loops over it vectorise. Absolute error
/// below 1e-6 for all finite inputs.
#[inline(always)]
pub fn softplus_fast(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    const MAGIC: f32 = 12_582_912.0; // 1.5 * 2^23: round to nearest integer.
    // e = exp(-|x|), in (0, 1]; clamp so 2^n stays a normal number.
    let t = (-x.abs()).max(-87.0);
    let fm = t * LOG2E + MAGIC;
    let n_int = (fm.to_bits() as i32).wrapping_sub(0x4B40_0000);
    let n = fm - MAGIC;
    let r = t - n * LN2_HI - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    let pow2n = f32::from_bits(((n_int + 127) << 23) as u32);
    let e = p * pow2n;
    // ln(1 + e) = 2 atanh(s), s = e / (2 + e) in (0, 1/3].
    let s = e / (2.0 + e);
    let s2 = s * s;
    let series = 1.0
        + s2 * (1.0 / 3.0
            + s2 * (1.0 / 5.0
                + s2 * (1.0 / 7.0 + s2 * (1.0 / 9.0 + s2 * (1.0 / 11.0 + s2 * (1.0 / 13.0))))));
    x.max(0.0) + 2.0 * s * series
}

/// The inference network in plain f32 (see the module docs).
#[derive(Debug, Clone)]
pub struct FastNet {
    action_dim: usize,
    state_dim: usize,
    hidden: usize,
    steps: usize,
    /// Layer 0 weights for the action inputs, transposed: `(action_dim, hidden)`.
    w0_action: Vec<f32>,
    /// Layer 0 weights for the state inputs, transposed: `(state_dim, hidden)`.
    w0_state: Vec<f32>,
    /// Layers 1 and 2, transposed: `(hidden, hidden)`.
    w_mid: [Vec<f32>; 2],
    /// Layer 3 in `(action_dim, hidden)` layout (dot products).
    w_out: Vec<f32>,
    b_out: Vec<f32>,
    /// Per hidden layer: step scale `(K, hidden)`.
    scale: [Vec<f32>; HIDDEN_LAYERS],
    /// Per hidden layer: `bias * scale + shift`, `(K, hidden)`.
    offset: [Vec<f32>; HIDDEN_LAYERS],
    avx2: bool,
}

/// Per-sample working memory of [`FastNet`] (allocate once, reuse).
#[derive(Debug, Clone)]
pub struct FastScratch {
    /// `W0_state s`, computed once per sample.
    pub(crate) state_part: Vec<f32>,
    pub(crate) h1: Vec<f32>,
    pub(crate) h2: Vec<f32>,
}

impl FastNet {
    /// Copies (and rearranges) `w` for inference.
    pub fn new(w: &Weights) -> Result<Self, AgentError> {
        w.validate().map_err(AgentError::Data)?;
        let (h, a, s) = (w.hidden, w.action_dim, w.state_dim);
        let inp = a + s;
        let transpose = |m: &[f32], rows: usize, cols: usize, from_col: usize, ncols: usize| {
            // m is (rows, cols); returns columns from_col..from_col+ncols as (ncols, rows).
            let mut t = vec![0.0; ncols * rows];
            for r in 0..rows {
                for c in 0..ncols {
                    t[c * rows + r] = m[r * cols + from_col + c];
                }
            }
            t
        };
        let offset: [Vec<f32>; HIDDEN_LAYERS] = std::array::from_fn(|l| {
            (0..w.steps * h)
                .map(|i| w.biases[l][i % h] * w.step_scale[l][i] + w.step_shift[l][i])
                .collect()
        });
        Ok(Self {
            action_dim: a,
            state_dim: s,
            hidden: h,
            steps: w.steps,
            w0_action: transpose(&w.weights[0], h, inp, 0, a),
            w0_state: transpose(&w.weights[0], h, inp, a, s),
            w_mid: [
                transpose(&w.weights[1], h, h, 0, h),
                transpose(&w.weights[2], h, h, 0, h),
            ],
            w_out: w.weights[3].clone(),
            b_out: w.biases[3].clone(),
            scale: w.step_scale.clone(),
            offset,
            avx2: detect_avx2(),
        })
    }

    /// Action dimensions.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// State dimensions.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }

    /// Number of steps the tables cover.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Whether the AVX2+FMA code path is used.
    pub fn uses_avx2(&self) -> bool {
        self.avx2
    }

    /// Working memory for [`Self::eps`] and the sampler.
    pub fn scratch(&self) -> FastScratch {
        FastScratch {
            state_part: vec![0.0; self.hidden],
            h1: vec![0.0; self.hidden],
            h2: vec![0.0; self.hidden],
        }
    }

    /// Prepares `scratch` for state `s` (normalised, `state_dim` values):
    /// the state's first-layer contribution, fixed over a sample's steps.
    #[inline(always)]
    pub(crate) fn set_state(&self, s: &[f32], scratch: &mut FastScratch) {
        scratch.state_part.fill(0.0);
        axpy_rows(&mut scratch.state_part, s, &self.w0_state, self.hidden);
    }

    /// One network evaluation after [`Self::set_state`]: writes
    /// `eps_theta(a_k, k, s)` into `eps`. `k` must be below [`Self::steps`].
    #[inline(always)]
    pub(crate) fn eval(&self, a_k: &[f32], k: usize, scratch: &mut FastScratch, eps: &mut [f32]) {
        let h = self.hidden;
        let rows = k * h..(k + 1) * h;
        let FastScratch { state_part, h1, h2 } = scratch;
        // Layer 0.
        h1.copy_from_slice(state_part);
        axpy_rows(h1, a_k, &self.w0_action, h);
        film_softplus(
            h1,
            &self.scale[0][rows.clone()],
            &self.offset[0][rows.clone()],
        );
        // Layer 1.
        h2.fill(0.0);
        axpy_rows(h2, h1, &self.w_mid[0], h);
        film_softplus(
            h2,
            &self.scale[1][rows.clone()],
            &self.offset[1][rows.clone()],
        );
        // Layer 2.
        h1.fill(0.0);
        axpy_rows(h1, h2, &self.w_mid[1], h);
        film_softplus(h1, &self.scale[2][rows.clone()], &self.offset[2][rows]);
        // Layer 3.
        for ((e, row), b) in eps
            .iter_mut()
            .zip(self.w_out.chunks_exact(h))
            .zip(&self.b_out)
        {
            *e = dot(row, h1) + b;
        }
    }

    /// `eps_theta(a_k, k, s)` for one input (convenience; allocates scratch),
    /// through the same code path as the sampler (AVX2+FMA where available).
    /// Returns `None` if a length is wrong or `k` is out of range.
    pub fn eps(&self, a_k: &[f32], k: usize, s: &[f32]) -> Option<Vec<f32>> {
        self.eps_with(a_k, k, s, self.avx2)
    }

    /// [`Self::eps`] through the portable (non-AVX2) code path.
    pub fn eps_portable(&self, a_k: &[f32], k: usize, s: &[f32]) -> Option<Vec<f32>> {
        self.eps_with(a_k, k, s, false)
    }

    fn eps_with(&self, a_k: &[f32], k: usize, s: &[f32], avx2: bool) -> Option<Vec<f32>> {
        if a_k.len() != self.action_dim || s.len() != self.state_dim || k >= self.steps {
            return None;
        }
        let mut scratch = self.scratch();
        let mut out = vec![0.0; self.action_dim];
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: `avx2` is only true when the CPU has AVX2 and FMA.
            unsafe { self.eval_once_avx2(a_k, k, s, &mut scratch, &mut out) };
            return Some(out);
        }
        let _ = avx2;
        self.set_state(s, &mut scratch);
        self.eval(a_k, k, &mut scratch, &mut out);
        Some(out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn eval_once_avx2(
        &self,
        a_k: &[f32],
        k: usize,
        s: &[f32],
        scratch: &mut FastScratch,
        out: &mut [f32],
    ) {
        self.set_state(s, scratch);
        self.eval(a_k, k, scratch, out);
    }
}

fn detect_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Output columns accumulated in registers at a time by [`axpy_rows`].
const BLOCK: usize = 64;

/// `out += sum_i x[i] * m[i, :]` with `m` `(x.len(), cols)` row-major
/// (`out.len() == cols`). Blocks of [`BLOCK`] outputs stay in registers over
/// all rows.
#[inline(always)]
fn axpy_rows(out: &mut [f32], x: &[f32], m: &[f32], cols: usize) {
    let full = cols / BLOCK * BLOCK;
    let mut c0 = 0;
    while c0 < full {
        let mut acc = [0.0f32; BLOCK];
        acc.copy_from_slice(&out[c0..c0 + BLOCK]);
        for (&xi, row) in x.iter().zip(m.chunks_exact(cols)) {
            let w = &row[c0..c0 + BLOCK];
            for j in 0..BLOCK {
                acc[j] += xi * w[j];
            }
        }
        out[c0..c0 + BLOCK].copy_from_slice(&acc);
        c0 += BLOCK;
    }
    if full < cols {
        for (&xi, row) in x.iter().zip(m.chunks_exact(cols)) {
            for (o, &w) in out[full..].iter_mut().zip(&row[full..]) {
                *o += xi * w;
            }
        }
    }
}

/// `h = softplus(h * g + c)` elementwise.
#[inline(always)]
fn film_softplus(h: &mut [f32], g: &[f32], c: &[f32]) {
    for ((v, &gi), &ci) in h.iter_mut().zip(g).zip(c) {
        *v = softplus_fast(*v * gi + ci);
    }
}

/// Dot product with 8 independent accumulators (vectorises).
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for j in 0..8 {
            acc[j] += x[j] * y[j];
        }
    }
    let mut sum = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        sum += x * y;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_softplus_matches_reference() {
        let mut worst = 0.0f32;
        let mut x = -100.0f32;
        while x < 100.0 {
            let err = (softplus_fast(x) - softplus_f32(x)).abs();
            worst = worst.max(err);
            x += 0.001_7;
        }
        assert!(worst < 1e-6, "worst error {worst}");
        assert!(softplus_fast(1e30).is_finite() && softplus_fast(-1e30) >= 0.0);
    }
}
