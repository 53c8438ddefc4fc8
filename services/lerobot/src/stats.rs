//! The statistics LeRobot normalises with: per value of a feature, the
//! min, max, mean, standard deviation and quantiles over frames, and the
//! frame count (`meta/stats.json` for the whole export, the `stats/...`
//! columns of `meta/episodes` per episode).

use serde_json::{Map, Value, json};

/// The quantiles LeRobot writes, by their key.
pub const QUANTILES: [(&str, f64); 5] = [
    ("q01", 0.01),
    ("q10", 0.10),
    ("q50", 0.50),
    ("q90", 0.90),
    ("q99", 0.99),
];

/// Statistics of one feature: one entry per value of a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureStats {
    /// Frames counted.
    pub count: usize,
    /// Named statistics (`min`, `max`, `mean`, `std`, then the quantiles),
    /// each one value per feature value.
    pub values: Vec<(&'static str, Vec<f64>)>,
}

impl FeatureStats {
    /// The statistics of `data`: `frames` rows of `width` values, row-major.
    pub fn of(data: &[f64], width: usize) -> Self {
        let frames = data.len().checked_div(width).unwrap_or(0);
        let mut stats: Vec<(&'static str, Vec<f64>)> = ["min", "max", "mean", "std"]
            .into_iter()
            .chain(QUANTILES.iter().map(|(k, _)| *k))
            .map(|k| (k, Vec::with_capacity(width)))
            .collect();
        let mut column = Vec::with_capacity(frames);
        for j in 0..width {
            column.clear();
            column.extend((0..frames).map(|t| data[t * width + j]));
            column.sort_by(f64::total_cmp);
            let n = column.len().max(1) as f64;
            let mean = column.iter().sum::<f64>() / n;
            // Population std, as numpy's default (ddof 0) that LeRobot uses.
            let var = column.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
            let row = [
                column.first().copied().unwrap_or(0.0),
                column.last().copied().unwrap_or(0.0),
                mean,
                var.sqrt(),
            ]
            .into_iter()
            .chain(QUANTILES.iter().map(|(_, q)| quantile(&column, *q)));
            for ((_, dst), v) in stats.iter_mut().zip(row) {
                dst.push(v);
            }
        }
        Self {
            count: frames,
            values: stats,
        }
    }

    /// The feature's object in `meta/stats.json`.
    pub fn to_json(&self) -> Value {
        let mut m = Map::new();
        for (k, v) in &self.values {
            m.insert((*k).to_owned(), json!(v));
        }
        m.insert("count".to_owned(), json!([self.count]));
        Value::Object(m)
    }
}

/// The statistics of several episodes' frames together, as LeRobot's
/// `aggregate_stats` makes them from each episode's: min of the mins, max
/// of the maxes, the count-weighted mean, the pooled variance, and the
/// count-weighted mean of each quantile (an approximation LeRobot makes
/// too: the exact quantile would need every frame at once).
pub fn aggregate(parts: &[FeatureStats]) -> FeatureStats {
    let Some(first) = parts.first() else {
        return FeatureStats {
            count: 0,
            values: Vec::new(),
        };
    };
    let count: usize = parts.iter().map(|p| p.count).sum();
    let total = count.max(1) as f64;
    let width = first.values.first().map_or(0, |(_, v)| v.len());
    let get = |p: &FeatureStats, key: &str, j: usize| {
        p.values
            .iter()
            .find(|(k, _)| *k == key)
            .and_then(|(_, v)| v.get(j).copied())
            .unwrap_or(0.0)
    };
    let values = first
        .values
        .iter()
        .map(|(key, _)| {
            let per_value = (0..width).map(|j| {
                let weighted = |f: &dyn Fn(&FeatureStats) -> f64| {
                    parts.iter().map(|p| p.count as f64 * f(p)).sum::<f64>() / total
                };
                match *key {
                    "min" => parts
                        .iter()
                        .map(|p| get(p, "min", j))
                        .fold(f64::INFINITY, f64::min),
                    "max" => parts
                        .iter()
                        .map(|p| get(p, "max", j))
                        .fold(f64::NEG_INFINITY, f64::max),
                    "std" => {
                        let mean = weighted(&|p| get(p, "mean", j));
                        weighted(&|p| get(p, "std", j).powi(2) + (get(p, "mean", j) - mean).powi(2))
                            .sqrt()
                    }
                    other => weighted(&|p| get(p, other, j)),
                }
            });
            (*key, per_value.collect())
        })
        .collect();
    FeatureStats { count, values }
}

/// The `q` quantile of sorted `column`, linearly interpolated (numpy's
/// default method).
fn quantile(column: &[f64], q: f64) -> f64 {
    match column.len() {
        0 => 0.0,
        n => {
            let pos = q * (n - 1) as f64;
            let lo = pos.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            column[lo] + (column[hi] - column[lo]) * (pos - lo as f64)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_numpy_on_a_small_column() {
        // Two values per frame, four frames.
        let data = [1.0, 10.0, 2.0, 20.0, 3.0, 30.0, 4.0, 40.0];
        let s = FeatureStats::of(&data, 2);
        assert_eq!(s.count, 4);
        let get = |k: &str| {
            s.values
                .iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.clone())
        };
        assert_eq!(get("min"), Some(vec![1.0, 10.0]));
        assert_eq!(get("max"), Some(vec![4.0, 40.0]));
        assert_eq!(get("mean"), Some(vec![2.5, 25.0]));
        // numpy.std([1, 2, 3, 4]) = 1.118033988749895
        let std = get("std").unwrap_or_default();
        assert!((std[0] - 1.118_033_988_749_895).abs() < 1e-12);
        // numpy.quantile([1, 2, 3, 4], 0.1) = 1.3; 0.5 -> 2.5
        let q10 = get("q10").unwrap_or_default();
        assert!((q10[0] - 1.3).abs() < 1e-12, "{q10:?}");
        assert_eq!(get("q50"), Some(vec![2.5, 25.0]));
        assert_eq!(s.to_json()["count"], json!([4]));
    }

    #[test]
    fn aggregating_halves_gives_the_whole_but_for_the_quantiles() {
        let data = [1.0, 5.0, 2.0, 9.0, 3.0, 4.0];
        let whole = FeatureStats::of(&data, 1);
        let parts = [
            FeatureStats::of(&data[..2], 1),
            FeatureStats::of(&data[2..], 1),
        ];
        let agg = aggregate(&parts);
        assert_eq!(agg.count, 6);
        for key in ["min", "max", "mean", "std"] {
            let a = &agg
                .values
                .iter()
                .find(|(k, _)| *k == key)
                .map(|(_, v)| v[0]);
            let w = &whole
                .values
                .iter()
                .find(|(k, _)| *k == key)
                .map(|(_, v)| v[0]);
            let (Some(a), Some(w)) = (a, w) else {
                panic!("{key} missing")
            };
            assert!((a - w).abs() < 1e-12, "{key}: {a} vs {w}");
        }
    }
}
