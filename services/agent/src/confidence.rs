//! An operator's action measured against the agent's own spread at a
//! state: the signal of `agent.gamma-mode = "confidence"`.
//!
//! The agent alone draws `M` samples for the state (its reverse process
//! from pure noise); with `mu` their mean and `s^2` their variance per
//! action dimension (normalised units), the operator's action `h` scores
//! `z = sqrt(mean_j (h_j - mu_j)^2 / mean_j s_j^2)`. An action the agent
//! could have drawn itself scores about 1 (sqrt(1 + 1/M) in expectation);
//! one far from where the agent is sure scores high; where the agent is
//! unsure (its samples spread over many ways of acting) no action scores
//! high, so the operator is left alone exactly where the agent knows
//! least. The fit distance ([`crate::fit`]) asks how far the action lies
//! from the demonstrations; this asks how far in units of the agent's own
//! doubt. As there, the part of the action beyond the clamp the assist
//! applies ([`crate::Agent::human_clip`]) counts to its distance.

/// The score `z` of normalised action `human` against `samples`
/// (`samples.len() / human.len()` of them, at least 2, row after row),
/// with `beyond` (a squared distance the action lay further, summed over
/// its dimensions) added to its distance; None when there are too few
/// samples or the values are not finite.
pub fn spread_score(human: &[f32], samples: &[f32], beyond: f32) -> Option<f32> {
    let ad = human.len();
    if ad == 0 || !samples.len().is_multiple_of(ad) {
        return None;
    }
    let m = samples.len() / ad;
    if m < 2 {
        return None;
    }
    let (mut distance, mut variance) = (f64::from(beyond), 0.0f64);
    for (j, &h) in human.iter().enumerate() {
        let column = samples.iter().skip(j).step_by(ad).map(|&v| f64::from(v));
        let mean = column.clone().sum::<f64>() / m as f64;
        let var = column.map(|v| (v - mean).powi(2)).sum::<f64>() / (m - 1) as f64;
        distance += (f64::from(h) - mean).powi(2);
        variance += var;
    }
    // Samples that all agree exactly: any other action is far off.
    let z = (distance / variance.max(1e-12)).sqrt() as f32;
    z.is_finite().then_some(z)
}

/// Assistance that rises at once and falls slowly: the level of a tick
/// (the fraction of the ceiling, in [0, 1]) is the larger of that tick's
/// own and the last tick's level decayed by `e` every `release_ticks`
/// ticks. A noisy operator whose every other action happens to look like
/// the agent's keeps the help a drifting one gets, while a skilled one,
/// whose actions score low tick after tick, is left alone once the
/// release has passed. Per episode: the first tick of another episode
/// starts from its own level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReleaseHold {
    /// The factor a level falls by each tick; 0: no hold.
    decay_per_tick: f32,
    /// The last tick's episode, tick and level.
    last: Option<(u64, u64, f32)>,
}

impl ReleaseHold {
    /// A hold releasing over `release_ticks` ticks (its time constant);
    /// 0 or less, or not a number: none (every tick its own level).
    pub fn new(release_ticks: f64) -> Self {
        let decay_per_tick = if release_ticks.is_finite() && release_ticks > 0.0 {
            (-1.0 / release_ticks).exp() as f32
        } else {
            0.0
        };
        Self {
            decay_per_tick,
            last: None,
        }
    }

    /// The level of `tick` in `episode`, whose own level is `raw`. A tick
    /// not after the last one (a repeat) is held from nothing.
    pub fn level(&mut self, episode: u64, tick: u64, raw: f32) -> f32 {
        let held = match self.last {
            Some((e, t, level)) if e == episode && t < tick && self.decay_per_tick > 0.0 => {
                let ticks = i32::try_from(tick - t).unwrap_or(i32::MAX);
                level * self.decay_per_tick.powi(ticks)
            }
            _ => 0.0,
        };
        let level = raw.max(held);
        self.last = Some((episode, tick, level));
        level
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_level_rises_at_once_falls_by_e_per_release_and_restarts_each_episode() {
        let mut hold = ReleaseHold::new(10.0);
        assert_eq!(hold.level(1, 0, 0.0), 0.0);
        assert_eq!(hold.level(1, 1, 1.0), 1.0);
        // Ten ticks later, nothing new: 1/e of it.
        let later = hold.level(1, 11, 0.0);
        assert!((later - (-1.0f32).exp()).abs() < 1e-4, "{later}");
        // A higher level of its own wins.
        assert_eq!(hold.level(1, 12, 0.9), 0.9);
        // Another episode starts from its own level.
        assert_eq!(hold.level(2, 0, 0.1), 0.1);
        // No hold: every tick its own level.
        let mut none = ReleaseHold::new(0.0);
        assert_eq!(none.level(1, 0, 1.0), 1.0);
        assert_eq!(none.level(1, 1, 0.2), 0.2);
    }

    #[test]
    fn an_action_scores_its_distance_in_units_of_the_agents_spread() {
        // Two dimensions, samples at +-1 around (0, 0): variance 4/3 each.
        let samples = [1.0, 1.0, -1.0, -1.0, 1.0, -1.0, -1.0, 1.0];
        let var = 4.0f32 / 3.0;
        assert_eq!(spread_score(&[0.0, 0.0], &samples, 0.0), Some(0.0));
        let z = spread_score(&[2.0, 0.0], &samples, 0.0).expect("finite");
        assert!((z - (4.0f32 / 2.0 / var).sqrt()).abs() < 1e-5);
        // The same action against samples twice as spread scores half.
        let wide: Vec<f32> = samples.iter().map(|v| v * 2.0).collect();
        let z_wide = spread_score(&[2.0, 0.0], &wide, 0.0).expect("finite");
        assert!((z_wide - z / 2.0).abs() < 1e-5);
        // What lay beyond the clamp is distance too: 2 more squared units
        // make (2, 0) score as (sqrt 6, 0) does.
        let clamped = spread_score(&[2.0, 0.0], &samples, 2.0).expect("finite");
        let whole = spread_score(&[6.0f32.sqrt(), 0.0], &samples, 0.0).expect("finite");
        assert!((clamped - whole).abs() < 1e-5);
    }

    #[test]
    fn too_few_samples_or_bad_values_give_no_score() {
        assert_eq!(spread_score(&[0.0, 0.0], &[1.0, 1.0], 0.0), None);
        assert_eq!(spread_score(&[0.0, 0.0], &[1.0, 1.0, 2.0], 0.0), None);
        assert_eq!(spread_score(&[f32::NAN], &[1.0, 2.0], 0.0), None);
        // Identical samples: an action off them is far, on them is 0.
        assert!(spread_score(&[1.0], &[0.0, 0.0], 0.0).expect("finite") > 1e5);
        assert_eq!(spread_score(&[0.0], &[0.0, 0.0], 0.0), Some(0.0));
    }
}
