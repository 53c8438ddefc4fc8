//! Which reverse process runs from step `k` (`agent.sampler`).
//!
//! - [`Sampler::Ddpm`]: the paper's ancestral sampler, `k + 1` network
//!   evaluations with fresh noise at every step but the last
//!   ([`crate::agent`] has the update).
//! - [`Sampler::Ddim`]: the deterministic DDIM pass (Song et al. 2021,
//!   eta = 0) from `k` to 0 in at most `steps` evaluations: at each step of
//!   an evenly spaced subsequence `k = t_0 > t_1 > ... > t_{n-1}` the
//!   network's noise estimate gives `x_0 = (x_t - sqrt(1 - ab_t) eps) /
//!   sqrt(ab_t)`, and the next `x_{t'} = sqrt(ab_t') x_0 + sqrt(1 - ab_t')
//!   eps`; the last step returns `x_0`. The same trained network serves
//!   both: DDIM needs no retraining, and the only randomness left is the
//!   forward diffusion of the human action.

use serde::{Deserialize, Serialize};

/// The reverse process (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sampler {
    /// Ancestral DDPM, `k + 1` evaluations.
    #[default]
    Ddpm,
    /// Deterministic DDIM in at most `steps` evaluations (at least 1).
    Ddim {
        /// Network evaluations (clamped to `1..=k + 1`).
        steps: usize,
    },
}

impl Sampler {
    /// The profile's spelling (`ddpm`, `ddim-4`).
    pub fn label(self) -> String {
        match self {
            Self::Ddpm => "ddpm".into(),
            Self::Ddim { steps } => format!("ddim-{steps}"),
        }
    }

    /// Network evaluations from step `k`.
    pub fn evaluations(self, k: usize) -> usize {
        match self {
            Self::Ddpm => k + 1,
            Self::Ddim { steps } => steps.clamp(1, k + 1),
        }
    }
}

/// The `i`-th step (of `n`) of the DDIM subsequence from `k`: `t_0 = k`,
/// evenly spaced, strictly decreasing, `t_{n-1} >= 0`.
pub(crate) fn ddim_step(k: usize, n: usize, i: usize) -> usize {
    k * (n - i) / n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ddim_subsequence_starts_at_k_and_strictly_decreases() {
        for k in [0usize, 1, 5, 24, 49] {
            for steps in [1usize, 2, 3, 4, 8, 60] {
                let n = Sampler::Ddim { steps }.evaluations(k);
                let ts: Vec<usize> = (0..n).map(|i| ddim_step(k, n, i)).collect();
                assert_eq!(ts[0], k);
                assert!(
                    ts.windows(2).all(|w| w[0] > w[1]),
                    "k {k} steps {steps}: {ts:?}"
                );
            }
        }
        assert_eq!(Sampler::Ddpm.evaluations(24), 25);
        assert_eq!(Sampler::Ddim { steps: 0 }.evaluations(24), 1);
    }
}
