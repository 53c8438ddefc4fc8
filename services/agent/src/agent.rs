//! The trained agent and its samplers: shared control (diffuse the human
//! action forward to step `k(gamma)`, then denoise back to 0 conditioned on the
//! state) and autonomous sampling (denoise from pure noise).
//!
//! Reverse step (DDPM, epsilon prediction):
//! `a_{k-1} = (a_k - beta_k / sqrt(1 - alpha_bar_k) eps_theta) / sqrt(1 - beta_k) + sigma_k z`
//! with `sigma_k^2` the posterior variance (diffusers' "fixed small"), and no
//! noise at the last step. For `k > 0` the normalised human action is first
//! clamped to `[-3, 3]` ([`HUMAN_CLIP`], three times the normalisation
//! bounds, [`Agent::set_human_clip`] to change it): clamping it to the
//! bounds themselves, where the network's training data lie, shrank a weak
//! operator's large moves and cost the unskilled surrogate most of its
//! successes at gamma 0.25 (12% against 47% at 3, on tuning seeds; issue
//! 32). The result is denormalised but not clipped, and at `k = 0` (`gamma
//! < 1 / (K - 1)`, e.g. 0) nothing is clamped: the shared action stays the
//! human's, even outside the training range. All sampling runs on [`FastNet`] (plain f32, one thread,
//! no allocation per denoising step; the `_into` variants allocate nothing at
//! all).
//!
//! The reverse process is DDPM unless [`Agent::set_sampler`] picks the
//! few-step deterministic DDIM pass ([`crate::sampler`]).
//!
//! Two options look beyond one tick ([`AgentMeta`]): conditioning on the
//! previous command (`previous_action`: the state is `[s, a_prev]`, built
//! with [`crate::Condition`], which also adds the relative positions the
//! agent reads), and action chunking
//! (`horizon`: the network denoises the next `horizon` actions, the human
//! action held across the chunk, and the first is returned).

use rand::Rng;
use rand_distr::StandardNormal;

use crate::AgentError;
use crate::model::{FastNet, FastScratch, Weights};
use crate::normalize::Normalizer;
use crate::sampler::{Sampler, ddim_step};
use crate::schedule::NoiseSchedule;

/// Bound (normalised units) the human action is clamped to before forward
/// diffusion when `k > 0`, unless [`Agent::set_human_clip`] says otherwise.
pub const HUMAN_CLIP: f32 = 3.0;

/// What the training data was.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrainingSummary {
    /// Episodes the pairs came from.
    pub episodes: usize,
    /// (state, action) pairs trained on.
    pub pairs: usize,
    /// Fraction of those episodes that succeeded.
    pub success_rate: f32,
    /// Epochs trained.
    pub epochs: usize,
    /// Mean loss of the last epoch.
    pub final_loss: f32,
    /// Control rate of the training episodes (Hz); `None` for data without
    /// one (synthetic pairs, models from before it was recorded).
    #[serde(default)]
    pub rate_hz: Option<f64>,
    /// The seeds of the episodes trained on, so an evaluation can refuse
    /// to measure on them (empty for synthetic data and older models).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub episode_seeds: Vec<u64>,
    /// How the training pairs fit the trained model ([`crate::fit`]);
    /// `None` in models from before it (adaptive gamma refuses them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<crate::fit::FitCalibration>,
    /// Which action each pair taught, for pairs from recordings:
    /// `command` (the executed one) or `human-action` (the operator's,
    /// `teleop train --label`); `None` for synthetic pairs and older models.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
}

/// Everything about an agent besides its weights.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentMeta {
    /// Task name (kebab-case, as `shared_types::TaskSpec::name`), or a free
    /// label for synthetic data.
    pub task: String,
    /// State (observation) dimensions.
    pub state_dim: usize,
    /// Action dimensions.
    pub action_dim: usize,
    /// Hidden width of the network.
    pub hidden: usize,
    /// Diffusion steps `K`.
    pub steps: usize,
    /// Schedule `beta_min`.
    pub beta_min: f64,
    /// Schedule `beta_max`.
    pub beta_max: f64,
    /// State noise ratio `r = u / v` used in training.
    pub noise_ratio: f32,
    /// Training data summary.
    pub training: TrainingSummary,
    /// Actions predicted per sample (action chunking): the network denoises
    /// `horizon` consecutive actions, `horizon * action_dim` values, and
    /// the samplers return the first (receding horizon). 1 in files from
    /// before chunking.
    #[serde(default = "one_action")]
    pub horizon: usize,
    /// Whether the network is conditioned on the previous command as well
    /// as the observation: its input state is `[s, a_prev]`
    /// ([`AgentMeta::condition_dim`] values; `a_prev` is the command
    /// executed a tick before, zeros at an episode's start, built with
    /// [`crate::Condition`]). False in files from before it.
    #[serde(default)]
    pub previous_action: bool,
    /// Relative positions the network reads after the observation
    /// ([`crate::condition`]): 3 values each. Empty in files from before
    /// them, and for tasks whose observation is relative already.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub relative_positions: Vec<crate::RelativePosition>,
}

fn one_action() -> usize {
    1
}

impl AgentMeta {
    /// Values the network denoises: `horizon * action_dim`.
    pub fn chunk_dim(&self) -> usize {
        self.horizon.saturating_mul(self.action_dim)
    }

    /// Values of the state the samplers take: the observation, its
    /// [`AgentMeta::relative_positions`], then the previous command when
    /// [`AgentMeta::previous_action`].
    pub fn condition_dim(&self) -> usize {
        self.state_dim
            .saturating_add(self.relative_positions.len().saturating_mul(3))
            .saturating_add(if self.previous_action {
                self.action_dim
            } else {
                0
            })
    }
}

/// A noise-prediction agent ready to sample: EMA weights, normalisers,
/// schedule and metadata.
#[derive(Debug, Clone)]
pub struct Agent {
    meta: AgentMeta,
    weights: Weights,
    schedule: NoiseSchedule,
    state_norm: Normalizer,
    action_norm: Normalizer,
    fast: FastNet,
    /// `1 / sqrt(alpha_k)`.
    c_mean: Vec<f32>,
    /// `beta_k / sqrt(1 - alpha_bar_k)`.
    c_eps: Vec<f32>,
    /// `sqrt(posterior variance_k)`.
    sigma: Vec<f32>,
    /// `sqrt(alpha_bar_k)`.
    sqrt_ab: Vec<f32>,
    /// `sqrt(1 - alpha_bar_k)`.
    sqrt_one_minus_ab: Vec<f32>,
    sampler: Sampler,
    human_clip: f32,
}

/// Working memory for [`Agent::shared_into`] / [`Agent::autonomous_into`].
#[derive(Debug, Clone)]
pub struct Scratch {
    net: FastScratch,
    s: Vec<f32>,
    x: Vec<f32>,
    eps: Vec<f32>,
}

impl Agent {
    /// Assembles an agent; checks that all parts agree on the dimensions.
    pub fn new(
        meta: AgentMeta,
        weights: Weights,
        state_norm: Normalizer,
        action_norm: Normalizer,
    ) -> Result<Self, AgentError> {
        let bad = |what: String| Err(AgentError::Data(what));
        if meta.horizon == 0 {
            return bad("an agent predicts at least one action (horizon 0)".into());
        }
        if weights.action_dim != meta.chunk_dim()
            || weights.state_dim != meta.condition_dim()
            || weights.hidden != meta.hidden
            || weights.steps != meta.steps
        {
            return bad(format!(
                "weights are {}x{} (hidden {}, K {}), metadata says {}x{} (hidden {}, K {})",
                weights.state_dim,
                weights.action_dim,
                weights.hidden,
                weights.steps,
                meta.condition_dim(),
                meta.chunk_dim(),
                meta.hidden,
                meta.steps
            ));
        }
        if state_norm.dim() != meta.condition_dim() || action_norm.dim() != meta.action_dim {
            return bad(format!(
                "normalisers are {}/{}-dimensional, metadata says {}/{}",
                state_norm.dim(),
                action_norm.dim(),
                meta.condition_dim(),
                meta.action_dim
            ));
        }
        if let Some(f) = meta
            .relative_positions
            .iter()
            .find(|f| !f.fits(meta.state_dim))
        {
            return bad(format!(
                "a relative position reads offsets {} and {} of a {}-value observation",
                f.to, f.from, meta.state_dim
            ));
        }
        if meta.steps == 0 || meta.action_dim == 0 {
            return bad("an agent needs at least one step and one action dimension".into());
        }
        if let Some(fit) = &meta.training.fit {
            fit.validate().map_err(AgentError::Data)?;
        }
        let schedule = NoiseSchedule::sigmoid(meta.steps, meta.beta_min, meta.beta_max);
        if schedule.alpha_bars.iter().any(|&a| !(a > 0.0 && a < 1.0)) {
            return bad(format!(
                "schedule beta range [{}, {}] is invalid",
                meta.beta_min, meta.beta_max
            ));
        }
        let fast = FastNet::new(&weights)?;
        let f = |v: f64| v as f32;
        let c_mean = schedule.alphas.iter().map(|a| f(1.0 / a.sqrt())).collect();
        let c_eps = schedule
            .betas
            .iter()
            .zip(&schedule.alpha_bars)
            .map(|(b, ab)| f(b / (1.0 - ab).sqrt()))
            .collect();
        let sigma = schedule
            .posterior_variance
            .iter()
            .map(|v| f(v.sqrt()))
            .collect();
        let sqrt_ab = schedule.alpha_bars.iter().map(|a| f(a.sqrt())).collect();
        let sqrt_one_minus_ab = schedule
            .alpha_bars
            .iter()
            .map(|a| f((1.0 - a).sqrt()))
            .collect();
        Ok(Self {
            meta,
            weights,
            schedule,
            state_norm,
            action_norm,
            fast,
            c_mean,
            c_eps,
            sigma,
            sqrt_ab,
            sqrt_one_minus_ab,
            sampler: Sampler::Ddpm,
            human_clip: HUMAN_CLIP,
        })
    }

    /// The bound (normalised units, > 0) the human action is clamped to
    /// before forward diffusion; [`HUMAN_CLIP`] unless set.
    pub fn human_clip(&self) -> f32 {
        self.human_clip
    }

    /// Clamps the human action to `bound` (normalised units) before forward
    /// diffusion; a non-finite or non-positive bound leaves it as it is.
    pub fn set_human_clip(&mut self, bound: f32) {
        if bound.is_finite() && bound > 0.0 {
            self.human_clip = bound;
        }
    }

    /// The reverse process the samplers run (DDPM unless set).
    pub fn sampler(&self) -> Sampler {
        self.sampler
    }

    /// Runs `sampler` from now on (the model file does not record it: the
    /// same network serves both).
    pub fn set_sampler(&mut self, sampler: Sampler) {
        self.sampler = sampler;
    }

    /// The diffusion step of the fit measure ([`crate::fit::FIT_GAMMA`]).
    pub fn fit_step(&self) -> usize {
        self.schedule.step_for_gamma(crate::fit::FIT_GAMMA)
    }

    /// Records `calibration` as the model's fit of its training pairs.
    pub fn set_fit_calibration(&mut self, calibration: crate::fit::FitCalibration) {
        self.meta.training.fit = Some(calibration);
    }

    /// The fit distance of `human_action` at `state` ([`crate::fit`]) at
    /// diffusion step `k`; None for inputs of the wrong length or not
    /// finite. Allocates nothing.
    pub fn fit_distance_into(
        &self,
        state: &[f32],
        human_action: &[f32],
        k: usize,
        scratch: &mut Scratch,
    ) -> Option<f32> {
        let ad = self.meta.action_dim;
        if human_action.len() != ad
            || !human_action.iter().all(|v| v.is_finite())
            || !self.prepare_state(state, scratch)
        {
            return None;
        }
        let k = k.min(self.meta.steps - 1);
        let outside = self.load_human(human_action, true, &mut scratch.x);
        // x_k = sqrt(ab_k) x exactly, so x_0 - x = -sqrt(1 - ab_k) eps / sqrt(ab_k).
        let (a, b) = (self.sqrt_ab[k], self.sqrt_one_minus_ab[k]);
        let Scratch { net, s, x, eps } = scratch;
        for v in x.iter_mut() {
            *v *= a;
        }
        self.fast.set_state(s, net);
        self.fast.eval(x, k, net, eps);
        let moved = (b / a).powi(2) * eps[..ad].iter().map(|e| e * e).sum::<f32>();
        let d = ((moved + outside) / ad as f32).sqrt();
        d.is_finite().then_some(d)
    }

    /// The score of `human_action` at `state` against the agent's own
    /// spread there ([`crate::confidence`]): `samples.len() / action_dim`
    /// samples (at least 2) of the agent alone, drawn with `rng` by the
    /// agent's sampler, written into `samples` (normalised). None for
    /// inputs of the wrong length or not finite. Allocates nothing.
    pub fn spread_score_into<R: Rng + ?Sized>(
        &self,
        state: &[f32],
        human_action: &[f32],
        rng: &mut R,
        scratch: &mut Scratch,
        samples: &mut [f32],
    ) -> Option<f32> {
        let ad = self.meta.action_dim;
        if human_action.len() != ad
            || !human_action.iter().all(|v| v.is_finite())
            || samples.len() < 2 * ad
            || !samples.len().is_multiple_of(ad)
            || !self.prepare_state(state, scratch)
        {
            return None;
        }
        for sample in samples.chunks_exact_mut(ad) {
            if !self.draw_alone(rng, scratch) {
                return None;
            }
            sample.copy_from_slice(&scratch.x[..ad]);
        }
        let beyond = self.load_human(human_action, true, &mut scratch.x);
        crate::confidence::spread_score(&scratch.x[..ad], samples, beyond)
    }

    /// Metadata.
    pub fn meta(&self) -> &AgentMeta {
        &self.meta
    }

    /// The (EMA) weights sampled with.
    pub fn weights(&self) -> &Weights {
        &self.weights
    }

    /// The noise schedule.
    pub fn schedule(&self) -> &NoiseSchedule {
        &self.schedule
    }

    /// The state normaliser.
    pub fn state_normalizer(&self) -> &Normalizer {
        &self.state_norm
    }

    /// The action normaliser.
    pub fn action_normalizer(&self) -> &Normalizer {
        &self.action_norm
    }

    /// The fast inference network.
    pub fn fast_net(&self) -> &FastNet {
        &self.fast
    }

    /// Fresh working memory for the `_into` samplers.
    pub fn scratch(&self) -> Scratch {
        Scratch {
            net: self.fast.scratch(),
            s: vec![0.0; self.meta.condition_dim()],
            x: vec![0.0; self.meta.chunk_dim()],
            eps: vec![0.0; self.meta.chunk_dim()],
        }
    }

    /// Shared-control action for `state` and the human's `human_action` at
    /// control ratio `gamma` (0 human, 1 nearly autonomous). `state` is
    /// [`AgentMeta::condition_dim`] values: the observation, then the
    /// previous command if the agent is conditioned on it.
    ///
    /// Returns `None` if an input has the wrong length or is not finite, or if
    /// the result is not finite: the caller falls back to the human action.
    pub fn shared<R: Rng + ?Sized>(
        &self,
        state: &[f32],
        human_action: &[f32],
        gamma: f32,
        rng: &mut R,
    ) -> Option<Vec<f32>> {
        let mut scratch = self.scratch();
        let mut out = vec![0.0; self.meta.action_dim];
        self.shared_into(state, human_action, gamma, rng, &mut scratch, &mut out)
            .then_some(out)
    }

    /// Autonomous action for `state`: the sampler's reverse process from
    /// pure noise at `k = K - 1`. `None` as for [`Self::shared`].
    pub fn autonomous<R: Rng + ?Sized>(&self, state: &[f32], rng: &mut R) -> Option<Vec<f32>> {
        let mut scratch = self.scratch();
        let mut out = vec![0.0; self.meta.action_dim];
        self.autonomous_into(state, rng, &mut scratch, &mut out)
            .then_some(out)
    }

    /// [`Self::shared`] without allocation: writes into `out`
    /// (`action_dim` values) and returns whether it succeeded (on `false`,
    /// `out` is unspecified).
    pub fn shared_into<R: Rng + ?Sized>(
        &self,
        state: &[f32],
        human_action: &[f32],
        gamma: f32,
        rng: &mut R,
        scratch: &mut Scratch,
        out: &mut [f32],
    ) -> bool {
        if human_action.len() != self.meta.action_dim
            || !human_action.iter().all(|v| v.is_finite())
            || !self.prepare(state, scratch, out)
        {
            return false;
        }
        let k = self.schedule.step_for_gamma(gamma);
        self.load_human(human_action, k > 0, &mut scratch.x);
        self.forward_diffuse(&mut scratch.x, k, rng);
        self.finish(k, rng, scratch, out)
    }

    /// Writes the normalised `human_action` into the chunk `x`, clamped to
    /// [`Self::human_clip`] when `clamp` (far beyond the normalisation
    /// bounds the network's `eps_theta` is an extrapolation), and held
    /// across the chunk's later actions (the operator's intent as far as
    /// this tick shows it). Returns the squared distance the clamp removed.
    fn load_human(&self, human_action: &[f32], clamp: bool, x: &mut [f32]) -> f32 {
        let ad = self.meta.action_dim;
        let (first, rest) = x.split_at_mut(ad);
        self.action_norm.normalize_into(human_action, first);
        let mut removed = 0.0f32;
        if clamp {
            let c = self.human_clip;
            for v in first.iter_mut() {
                let clamped = v.clamp(-c, c);
                removed += (*v - clamped) * (*v - clamped);
                *v = clamped;
            }
        }
        for slot in rest.chunks_exact_mut(ad) {
            slot.copy_from_slice(first);
        }
        removed
    }

    /// Forward diffusion in place on a normalised action:
    /// `a_k = sqrt(alpha_bar_k) a + sqrt(1 - alpha_bar_k) eps`,
    /// `eps ~ N(0, I)` (`k` is clamped to `K - 1`).
    pub fn forward_diffuse<R: Rng + ?Sized>(&self, a: &mut [f32], k: usize, rng: &mut R) {
        let k = k.min(self.meta.steps - 1);
        let (c0, c1) = (self.sqrt_ab[k], self.sqrt_one_minus_ab[k]);
        for v in a.iter_mut() {
            let z: f32 = rng.sample(StandardNormal);
            *v = c0 * *v + c1 * z;
        }
    }

    /// [`Self::autonomous`] without allocation (see [`Self::shared_into`]).
    pub fn autonomous_into<R: Rng + ?Sized>(
        &self,
        state: &[f32],
        rng: &mut R,
        scratch: &mut Scratch,
        out: &mut [f32],
    ) -> bool {
        self.prepare(state, scratch, out)
            && self.draw_alone(rng, scratch)
            && self.write_first(scratch, out)
    }

    /// One draw of the agent alone into `scratch.x` (normalised, its state
    /// prepared): the reverse process from pure noise at `k = K - 1`;
    /// whether the first action came out finite.
    fn draw_alone<R: Rng + ?Sized>(&self, rng: &mut R, scratch: &mut Scratch) -> bool {
        for v in scratch.x.iter_mut() {
            *v = rng.sample(StandardNormal);
        }
        self.denoise_normalised(self.meta.steps - 1, rng, scratch)
    }

    fn prepare(&self, state: &[f32], scratch: &mut Scratch, out: &[f32]) -> bool {
        out.len() == self.meta.action_dim && self.prepare_state(state, scratch)
    }

    /// Checks `state` and the scratch sizes, and normalises `state` into
    /// the scratch; false (nothing written) when something does not fit.
    fn prepare_state(&self, state: &[f32], scratch: &mut Scratch) -> bool {
        if state.len() != self.meta.condition_dim()
            || scratch.x.len() != self.meta.chunk_dim()
            || scratch.s.len() != self.meta.condition_dim()
            || !state.iter().all(|v| v.is_finite())
        {
            return false;
        }
        self.state_norm.normalize_into(state, &mut scratch.s);
        true
    }

    fn finish<R: Rng + ?Sized>(
        &self,
        k: usize,
        rng: &mut R,
        scratch: &mut Scratch,
        out: &mut [f32],
    ) -> bool {
        self.denoise_normalised(k, rng, scratch) && self.write_first(scratch, out)
    }

    /// The chunk's first action, denormalised, into `out`; whether it is
    /// finite.
    fn write_first(&self, scratch: &Scratch, out: &mut [f32]) -> bool {
        self.action_norm
            .denormalize_into(&scratch.x[..self.meta.action_dim], out);
        out.iter().all(|v| v.is_finite())
    }

    /// The reverse process from `k` on `scratch.x` (normalised, its state
    /// prepared); whether the first action came out finite.
    fn denoise_normalised<R: Rng + ?Sized>(
        &self,
        k: usize,
        rng: &mut R,
        scratch: &mut Scratch,
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        if self.fast.uses_avx2() {
            // SAFETY: the CPU supports AVX2 and FMA (checked when the network
            // was built).
            unsafe { self.denoise_avx2(k, rng, scratch) };
        } else {
            self.denoise(k, rng, scratch);
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.denoise(k, rng, scratch);
        scratch.x[..self.meta.action_dim]
            .iter()
            .all(|v| v.is_finite())
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn denoise_avx2<R: Rng + ?Sized>(&self, k: usize, rng: &mut R, scratch: &mut Scratch) {
        self.denoise_body(k, rng, scratch);
    }

    fn denoise<R: Rng + ?Sized>(&self, k: usize, rng: &mut R, scratch: &mut Scratch) {
        self.denoise_body(k, rng, scratch);
    }

    #[inline(always)]
    fn denoise_body<R: Rng + ?Sized>(&self, k: usize, rng: &mut R, scratch: &mut Scratch) {
        match self.sampler {
            Sampler::Ddpm => self.ddpm(k, rng, scratch),
            Sampler::Ddim { .. } => self.ddim(k, scratch),
        }
    }

    /// DDIM (eta = 0) from `k` in [`Sampler::evaluations`] steps on
    /// `scratch.x` (normalised); see [`crate::sampler`].
    #[inline(always)]
    fn ddim(&self, k: usize, scratch: &mut Scratch) {
        let Scratch { net, s, x, eps } = scratch;
        self.fast.set_state(s, net);
        let n = self.sampler.evaluations(k);
        for i in 0..n {
            let t = ddim_step(k, n, i);
            self.fast.eval(x, t, net, eps);
            let (a, b) = (self.sqrt_ab[t], self.sqrt_one_minus_ab[t]);
            let next = (i + 1 < n).then(|| ddim_step(k, n, i + 1));
            for (v, &e) in x.iter_mut().zip(eps.iter()) {
                let x0 = (*v - b * e) / a;
                *v = match next {
                    Some(t2) => self.sqrt_ab[t2] * x0 + self.sqrt_one_minus_ab[t2] * e,
                    None => x0,
                };
            }
        }
    }

    /// DDPM reverse steps `k, k-1, ..., 0` on `scratch.x` (normalised).
    #[inline(always)]
    fn ddpm<R: Rng + ?Sized>(&self, k: usize, rng: &mut R, scratch: &mut Scratch) {
        let Scratch { net, s, x, eps } = scratch;
        self.fast.set_state(s, net);
        for t in (0..=k).rev() {
            self.fast.eval(x, t, net, eps);
            let (cm, ce) = (self.c_mean[t], self.c_eps[t]);
            for (v, &e) in x.iter_mut().zip(eps.iter()) {
                *v = (*v - ce * e) * cm;
            }
            if t > 0 {
                let sg = self.sigma[t];
                for v in x.iter_mut() {
                    let z: f32 = rng.sample(StandardNormal);
                    *v += sg * z;
                }
            }
        }
    }
}
