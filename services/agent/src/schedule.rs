//! The diffusion noise schedule (sigmoid betas, as in the prior work and
//! diffusers' `DDPMScheduler(beta_schedule = "sigmoid")`), and the mapping
//! from the control ratio `gamma` to the diffusion step.

/// Number of diffusion steps used by the paper and the prior work.
pub const PAPER_STEPS: usize = 50;
/// Smallest beta of the paper's schedule.
pub const PAPER_BETA_MIN: f64 = 1e-4;
/// Largest beta of the paper's schedule.
pub const PAPER_BETA_MAX: f64 = 0.1;

/// A DDPM noise schedule over `K` steps, indexed 0-based (`k = 0..K`).
///
/// All values are float64; the sampler converts the coefficients it needs to
/// f32 once, at load time.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseSchedule {
    /// `beta_k`.
    pub betas: Vec<f64>,
    /// `alpha_k = 1 - beta_k`.
    pub alphas: Vec<f64>,
    /// `alpha_bar_k = prod_{i <= k} alpha_i`.
    pub alpha_bars: Vec<f64>,
    /// Posterior variance `beta_k (1 - alpha_bar_{k-1}) / (1 - alpha_bar_k)`,
    /// 0 at `k = 0`; used as `sigma_k^2` of the reverse step.
    pub posterior_variance: Vec<f64>,
    /// The `beta_min` the schedule was built with.
    pub beta_min: f64,
    /// The `beta_max` the schedule was built with.
    pub beta_max: f64,
}

impl NoiseSchedule {
    /// The sigmoid schedule
    /// `beta_i = sigmoid(linspace(-6, 6, k))_i * (beta_max - beta_min) + beta_min`.
    ///
    /// `k` must be at least 1 (a zero is treated as 1).
    pub fn sigmoid(k: usize, beta_min: f64, beta_max: f64) -> Self {
        let k = k.max(1);
        let betas: Vec<f64> = (0..k)
            .map(|i| {
                let x = if k == 1 {
                    -6.0
                } else {
                    -6.0 + 12.0 * i as f64 / (k - 1) as f64
                };
                let s = 1.0 / (1.0 + (-x).exp());
                s * (beta_max - beta_min) + beta_min
            })
            .collect();
        let alphas: Vec<f64> = betas.iter().map(|b| 1.0 - b).collect();
        let mut alpha_bars = Vec::with_capacity(k);
        let mut acc = 1.0;
        for a in &alphas {
            acc *= a;
            alpha_bars.push(acc);
        }
        let posterior_variance = (0..k)
            .map(|i| {
                let prev = if i == 0 { 1.0 } else { alpha_bars[i - 1] };
                betas[i] * (1.0 - prev) / (1.0 - alpha_bars[i])
            })
            .collect();
        Self {
            betas,
            alphas,
            alpha_bars,
            posterior_variance,
            beta_min,
            beta_max,
        }
    }

    /// The paper's schedule: `K = 50`, `beta_min = 1e-4`, `beta_max = 0.1`.
    pub fn paper() -> Self {
        Self::sigmoid(PAPER_STEPS, PAPER_BETA_MIN, PAPER_BETA_MAX)
    }

    /// Number of steps `K`.
    pub fn steps(&self) -> usize {
        self.betas.len()
    }

    /// The step a human action is diffused to for control ratio `gamma`:
    /// `floor((K - 1) * gamma)`, with `gamma` clamped to `[0, 1]` (NaN counts
    /// as 0, pure human control).
    pub fn step_for_gamma(&self, gamma: f32) -> usize {
        let g = if gamma.is_nan() {
            0.0
        } else {
            f64::from(gamma).clamp(0.0, 1.0)
        };
        let k = ((self.steps() - 1) as f64 * g).floor() as usize;
        k.min(self.steps() - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-12)
    }

    #[test]
    fn matches_reference_table() {
        let s = NoiseSchedule::paper();
        assert_eq!(s.steps(), 50);
        let table = [
            (0, 3.470151e-4, 0.9996530, 0.0),
            (1, 4.153431e-4, 0.9992378, 1.890943e-4),
            (24, 4.699565e-2, 0.7496476, 4.005619e-2),
            (49, 9.975298e-2, 0.07324168, 9.887945e-2),
        ];
        for (k, beta, ab, pv) in table {
            assert!(close(s.betas[k], beta, 2e-6), "beta {k}: {}", s.betas[k]);
            assert!(
                close(s.alpha_bars[k], ab, 2e-6),
                "ab {k}: {}",
                s.alpha_bars[k]
            );
            if pv == 0.0 {
                assert_eq!(s.posterior_variance[k], 0.0);
            } else {
                assert!(
                    close(s.posterior_variance[k], pv, 2e-6),
                    "pv {k}: {}",
                    s.posterior_variance[k]
                );
            }
        }
    }

    #[test]
    fn gamma_to_step() {
        let s = NoiseSchedule::paper();
        assert_eq!(s.step_for_gamma(0.0), 0);
        assert_eq!(s.step_for_gamma(0.25), 12);
        assert_eq!(s.step_for_gamma(0.5), 24);
        assert_eq!(s.step_for_gamma(0.75), 36);
        assert_eq!(s.step_for_gamma(1.0), 49);
        assert_eq!(s.step_for_gamma(7.0), 49);
        assert_eq!(s.step_for_gamma(-1.0), 0);
        assert_eq!(s.step_for_gamma(f32::NAN), 0);
    }
}
