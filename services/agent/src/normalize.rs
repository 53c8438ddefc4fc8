//! Per-dimension min-max normalisation to `[-1, 1]` (the Diffusion Policy /
//! robomimic convention).

use crate::AgentError;

/// Ranges smaller than this are treated as constant dimensions.
pub const MIN_RANGE: f32 = 1e-6;

/// Maps each dimension's fitted `[min, max]` to `[-1, 1]`.
///
/// A dimension whose range is (near) zero normalises to 0 and denormalises to
/// its midpoint, so a constant feature never divides by zero.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalizer {
    min: Vec<f32>,
    max: Vec<f32>,
    /// `2 / (max - min)`, 0 for constant dimensions.
    scale: Vec<f32>,
    /// `(max - min) / 2`, 0 for constant dimensions.
    half_range: Vec<f32>,
    /// `(max + min) / 2`.
    mid: Vec<f32>,
}

impl Normalizer {
    /// A normaliser from explicit per-dimension bounds.
    ///
    /// Fails if the lengths differ, a bound is not finite, or `min > max`.
    pub fn from_bounds(min: Vec<f32>, max: Vec<f32>) -> Result<Self, AgentError> {
        if min.len() != max.len() {
            return Err(AgentError::Data(format!(
                "normaliser bounds have {} minima but {} maxima",
                min.len(),
                max.len()
            )));
        }
        for (i, (lo, hi)) in min.iter().zip(&max).enumerate() {
            if !lo.is_finite() || !hi.is_finite() || lo > hi {
                return Err(AgentError::Data(format!(
                    "normaliser bound {i} is invalid: [{lo}, {hi}]"
                )));
            }
        }
        let mut scale = Vec::with_capacity(min.len());
        let mut half_range = Vec::with_capacity(min.len());
        let mut mid = Vec::with_capacity(min.len());
        for (lo, hi) in min.iter().zip(&max) {
            let range = hi - lo;
            if range > MIN_RANGE {
                scale.push(2.0 / range);
                half_range.push(range / 2.0);
            } else {
                scale.push(0.0);
                half_range.push(0.0);
            }
            mid.push(0.5 * (hi + lo));
        }
        Ok(Self {
            min,
            max,
            scale,
            half_range,
            mid,
        })
    }

    /// Fits the bounds to `rows` (each of length `dim`).
    ///
    /// Fails if there are no rows, a row has the wrong length, or a value is
    /// not finite.
    pub fn fit<'a>(
        rows: impl IntoIterator<Item = &'a [f32]>,
        dim: usize,
    ) -> Result<Self, AgentError> {
        let mut min = vec![f32::INFINITY; dim];
        let mut max = vec![f32::NEG_INFINITY; dim];
        let mut n = 0usize;
        for row in rows {
            if row.len() != dim {
                return Err(AgentError::Data(format!(
                    "row {n} has {} values, expected {dim}",
                    row.len()
                )));
            }
            for (i, &v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return Err(AgentError::Data(format!(
                        "row {n} value {i} is not finite ({v})"
                    )));
                }
                min[i] = min[i].min(v);
                max[i] = max[i].max(v);
            }
            n += 1;
        }
        if n == 0 {
            return Err(AgentError::Data(
                "cannot fit a normaliser to no rows".into(),
            ));
        }
        Self::from_bounds(min, max)
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.min.len()
    }

    /// Fitted minima.
    pub fn min(&self) -> &[f32] {
        &self.min
    }

    /// Fitted maxima.
    pub fn max(&self) -> &[f32] {
        &self.max
    }

    /// Normalises `x` into `out` (both of length [`Self::dim`]).
    #[inline]
    pub fn normalize_into(&self, x: &[f32], out: &mut [f32]) {
        for (((o, &v), &m), &s) in out.iter_mut().zip(x).zip(&self.mid).zip(&self.scale) {
            *o = (v - m) * s;
        }
    }

    /// Denormalises `y` into `out` (both of length [`Self::dim`]).
    #[inline]
    pub fn denormalize_into(&self, y: &[f32], out: &mut [f32]) {
        for (((o, &v), &m), &h) in out.iter_mut().zip(y).zip(&self.mid).zip(&self.half_range) {
            *o = v * h + m;
        }
    }

    /// Normalised copy of `x`.
    pub fn normalize(&self, x: &[f32]) -> Vec<f32> {
        let mut out = vec![0.0; self.dim()];
        self.normalize_into(x, &mut out);
        out
    }

    /// Denormalised copy of `y`.
    pub fn denormalize(&self, y: &[f32]) -> Vec<f32> {
        let mut out = vec![0.0; self.dim()];
        self.denormalize_into(y, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_range() {
        let rows: Vec<Vec<f32>> = vec![
            vec![0.0, 5.0, 3.0],
            vec![2.0, -5.0, 3.0],
            vec![1.0, 0.0, 3.0],
        ];
        let n = Normalizer::fit(rows.iter().map(|r| r.as_slice()), 3).unwrap();
        assert_eq!(n.normalize(&[0.0, -5.0, 3.0]), vec![-1.0, -1.0, 0.0]);
        assert_eq!(n.normalize(&[2.0, 5.0, 3.0]), vec![1.0, 1.0, 0.0]);
        let x = [0.5, 1.25, 3.0];
        let back = n.denormalize(&n.normalize(&x));
        for (a, b) in back.iter().zip(&x) {
            assert!((a - b).abs() < 1e-6);
        }
        // The constant dimension maps back to its value.
        assert_eq!(n.denormalize(&[0.3, 0.3, 0.7])[2], 3.0);
    }

    #[test]
    fn rejects_bad_data() {
        assert!(Normalizer::fit(std::iter::empty(), 2).is_err());
        let bad = [f32::NAN, 1.0];
        assert!(Normalizer::fit([&bad[..]], 2).is_err());
        let short = [1.0];
        assert!(Normalizer::fit([&short[..]], 2).is_err());
        assert!(Normalizer::from_bounds(vec![1.0], vec![0.0]).is_err());
    }
}
