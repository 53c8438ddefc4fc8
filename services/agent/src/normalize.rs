//! Per-dimension affine normalisation: each dimension's bounds map to
//! `[-1, 1]`. The bounds are the data's min and max (the Diffusion Policy /
//! robomimic convention) or, robust to rare extreme values, percentiles or
//! `mean -+ c std` ([`NormalizationKind`]). The agent's actions use
//! 2nd..98th percentiles by default (see `TrainConfig`), its states min-max.

use crate::AgentError;

/// How [`Normalizer::fit_kind`] chooses each dimension's bounds (the
/// values that map to -1 and 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NormalizationKind {
    /// The data's minimum and maximum.
    MinMax,
    /// The `p`-th and `(100 - p)`-th percentiles (`p` in percent).
    Percentile(f32),
    /// `mean -+ c * std`.
    ZScore(f32),
}

/// Ranges smaller than this are treated as constant dimensions.
pub const MIN_RANGE: f32 = 1e-6;

/// Maps each dimension's fitted bounds `[min, max]` to `[-1, 1]` (values
/// outside the bounds map outside `[-1, 1]`).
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

    /// Fits the bounds to `rows` by `kind` (see [`NormalizationKind`]);
    /// [`NormalizationKind::MinMax`] is [`Self::fit`].
    pub fn fit_kind<'a>(
        rows: impl IntoIterator<Item = &'a [f32]>,
        dim: usize,
        kind: NormalizationKind,
    ) -> Result<Self, AgentError> {
        let rows: Vec<&[f32]> = rows.into_iter().collect();
        let full = Self::fit(rows.iter().copied(), dim)?;
        let (mut lo, mut hi) = (Vec::with_capacity(dim), Vec::with_capacity(dim));
        match kind {
            NormalizationKind::MinMax => return Ok(full),
            NormalizationKind::Percentile(p) => {
                let p = f64::from(p.clamp(0.0, 50.0)) / 100.0;
                let mut col = Vec::with_capacity(rows.len());
                for i in 0..dim {
                    col.clear();
                    col.extend(rows.iter().map(|r| r[i]));
                    col.sort_by(f32::total_cmp);
                    let at = |q: f64| col[((col.len() - 1) as f64 * q).round() as usize];
                    lo.push(at(p));
                    hi.push(at(1.0 - p));
                }
            }
            NormalizationKind::ZScore(c) => {
                let n = rows.len() as f64;
                for i in 0..dim {
                    let mean = rows.iter().map(|r| f64::from(r[i])).sum::<f64>() / n;
                    let var = rows
                        .iter()
                        .map(|r| (f64::from(r[i]) - mean).powi(2))
                        .sum::<f64>()
                        / n;
                    let half = f64::from(c) * var.sqrt();
                    lo.push((mean - half) as f32);
                    hi.push((mean + half) as f32);
                }
            }
        }
        Self::from_bounds(lo, hi)
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.min.len()
    }

    /// Fitted lower bounds (what maps to -1).
    pub fn min(&self) -> &[f32] {
        &self.min
    }

    /// Fitted upper bounds (what maps to 1).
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
    fn percentile_and_zscore_bounds() {
        // 0..=100 plus one outlier.
        let mut rows: Vec<Vec<f32>> = (0..=100).map(|i| vec![i as f32]).collect();
        rows.push(vec![10_000.0]);
        let it = || rows.iter().map(|r| r.as_slice());
        let mm = Normalizer::fit_kind(it(), 1, NormalizationKind::MinMax).unwrap();
        assert_eq!((mm.min()[0], mm.max()[0]), (0.0, 10_000.0));
        let p = Normalizer::fit_kind(it(), 1, NormalizationKind::Percentile(2.0)).unwrap();
        assert_eq!((p.min()[0], p.max()[0]), (2.0, 99.0));
        let z = Normalizer::fit_kind(it(), 1, NormalizationKind::ZScore(2.0)).unwrap();
        let mean = (5050.0 + 10_000.0) / 102.0;
        assert!((0.5 * (z.min()[0] + z.max()[0]) - mean).abs() < 1e-2);
        // A constant dimension stays constant.
        let c = [[3.0f32], [3.0]];
        let cz = Normalizer::fit_kind(c.iter().map(|r| &r[..]), 1, NormalizationKind::ZScore(2.0));
        assert_eq!(cz.unwrap().normalize(&[3.0]), vec![0.0]);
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
