//! How well an operator's action fits what the agent learned for a state:
//! the signal of adaptive gamma (`agent.gamma-mode = "adaptive"`).
//!
//! The fit distance of `a_h` at state `s` is how far one denoising step
//! moves it at a small noise level `k`: with `x` the normalised action,
//! `x_k = sqrt(ab_k) x` (its noise-free forward diffusion) and the
//! network's noise estimate `eps = eps_theta(x_k, k, s)`, Tweedie's
//! denoised action is `x_0 = (x_k - sqrt(1 - ab_k) eps) / sqrt(ab_k)` and
//! the distance is the RMS of `x_0 - x` over the action's dimensions, plus
//! how far `x` lay beyond the clamp the assist applies before diffusing it
//! ([`crate::Agent::human_clip`], 3 times the normalisation bounds: the part
//! the assist does not pass to the network either). It is about the gradient of the data's log-density at the
//! action, smoothed at level `k`: small where demonstrations put actions
//! like it (whichever of several ways of doing the task it follows), large
//! off them. One network evaluation, deterministic. Its blind spot: where
//! the smoothed density has a saddle (exactly between two symmetric ways of
//! doing the task) the gradient vanishes too, and such an action reads as
//! fitting.
//!
//! A trained model records the distribution of that distance over its own
//! training pairs ([`FitCalibration`]), so a threshold is a percentile of
//! the demonstrations' own fit rather than a number tuned per task.

/// The diffusion step the fit is measured at, as a gamma (step 9 of the
/// paper's 50): noisy enough to smooth the data's density, clean enough
/// to keep its modes apart.
pub const FIT_GAMMA: f32 = 0.2;

/// The distribution of the fit distance over a model's training pairs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FitCalibration {
    /// The diffusion step it was measured at.
    pub k: usize,
    /// Pairs measured.
    pub pairs: usize,
    /// Percentiles 0, 1, ..., 100 of the distances.
    pub percentiles: Vec<f32>,
}

impl FitCalibration {
    /// The calibration of `distances` (finite ones) at step `k`; None when
    /// none is finite.
    pub fn from_distances(k: usize, distances: &[f32]) -> Option<Self> {
        let mut d: Vec<f32> = distances
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        if d.is_empty() {
            return None;
        }
        d.sort_by(f32::total_cmp);
        let last = (d.len() - 1) as f64;
        let percentiles = (0..=100)
            .map(|p| d[((f64::from(p) / 100.0) * last).round() as usize])
            .collect();
        Some(Self {
            k,
            pairs: d.len(),
            percentiles,
        })
    }

    /// The distance at percentile `p` (0..=100, linearly interpolated;
    /// clamped).
    pub fn percentile(&self, p: f64) -> f32 {
        let n = self.percentiles.len();
        if n == 0 {
            return f32::NAN;
        }
        let x = p.clamp(0.0, 100.0) / 100.0 * (n - 1) as f64;
        let (i, f) = (x.floor() as usize, (x - x.floor()) as f32);
        let a = self.percentiles[i];
        let b = self.percentiles[(i + 1).min(n - 1)];
        a + (b - a) * f
    }

    /// Checks it came from a file intact: 101 finite, non-decreasing
    /// percentiles.
    pub fn validate(&self) -> Result<(), String> {
        let p = &self.percentiles;
        if p.len() != 101 || !p.iter().all(|v| v.is_finite()) || p.windows(2).any(|w| w[0] > w[1]) {
            return Err("the fit calibration needs 101 finite, non-decreasing percentiles".into());
        }
        Ok(())
    }
}

/// The adaptive gamma of one tick: the ceiling `ceiling` (the operator's
/// slider) scaled by how far `distance` lies past the demonstrations'
/// `low` percentile, reaching the ceiling at `span` times it.
pub fn adaptive_gamma(ceiling: f32, distance: f32, low: f32, span: f32) -> f32 {
    ramp_gamma(ceiling, distance, low, low * span.max(1.0 + 1e-3))
}

/// The ceiling `ceiling` (the operator's slider, clamped to [0, 1]) scaled
/// by where `score` lies between `low` (0) and `high` (the full ceiling);
/// a score that is not a number gets the ceiling.
pub fn ramp_gamma(ceiling: f32, score: f32, low: f32, high: f32) -> f32 {
    let ceiling = if ceiling.is_finite() {
        ceiling.clamp(0.0, 1.0)
    } else {
        0.0
    };
    if !score.is_finite() {
        return ceiling;
    }
    let ramp = ((score - low) / (high - low).max(1e-9)).clamp(0.0, 1.0);
    ceiling * ramp
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_uniform_sample() {
        let d: Vec<f32> = (0..1001).map(|i| i as f32 / 1000.0).collect();
        let c = FitCalibration::from_distances(9, &d).expect("finite");
        assert!(c.validate().is_ok());
        assert!((c.percentile(50.0) - 0.5).abs() < 1e-6);
        assert!((c.percentile(90.5) - 0.905).abs() < 1e-3);
        assert_eq!(c.percentile(200.0), 1.0);
        assert!(FitCalibration::from_distances(9, &[f32::NAN]).is_none());
    }

    #[test]
    fn adaptive_gamma_rises_from_zero_to_the_ceiling() {
        assert_eq!(adaptive_gamma(0.5, 0.1, 0.2, 3.0), 0.0);
        assert_eq!(adaptive_gamma(0.5, 0.2, 0.2, 3.0), 0.0);
        assert!((adaptive_gamma(0.5, 0.4, 0.2, 3.0) - 0.25).abs() < 1e-6);
        assert_eq!(adaptive_gamma(0.5, 0.6, 0.2, 3.0), 0.5);
        assert_eq!(adaptive_gamma(0.5, 9.0, 0.2, 3.0), 0.5);
        assert_eq!(adaptive_gamma(0.75, f32::NAN, 0.2, 3.0), 0.75);
        assert_eq!(adaptive_gamma(f32::NAN, 9.0, 0.2, 3.0), 0.0);
    }
}
