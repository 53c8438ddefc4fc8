//! The observations of the last few ticks, by tick: an operator input that
//! comes late is paired with its own observation, not the newest one.

use std::collections::VecDeque;

use shared_types::Observation;

/// How many past observations are kept to pair late inputs.
pub const RECENT_OBSERVATIONS: usize = 8;

/// The last [`RECENT_OBSERVATIONS`] observations.
#[derive(Debug, Clone)]
pub struct RecentObservations {
    observations: VecDeque<Observation>,
}

impl Default for RecentObservations {
    /// Empty, its room taken at once: the loop never allocates for it.
    fn default() -> Self {
        Self {
            observations: VecDeque::with_capacity(RECENT_OBSERVATIONS),
        }
    }
}

impl RecentObservations {
    /// Keeps `obs`, forgetting the oldest when full.
    pub fn push(&mut self, obs: Observation) {
        if self.observations.len() == RECENT_OBSERVATIONS {
            self.observations.pop_front();
        }
        self.observations.push_back(obs);
    }

    /// The tick of the newest observation kept, if any.
    pub fn newest_tick(&self) -> Option<u64> {
        self.observations.back().map(|o| o.tick)
    }

    /// The observation of `tick`, if it is still kept.
    pub fn of_tick(&self, tick: u64) -> Option<&Observation> {
        self.observations.iter().rev().find(|o| o.tick == tick)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(tick: u64) -> Observation {
        Observation {
            tick,
            ..Observation::default()
        }
    }

    #[test]
    fn a_late_input_finds_its_own_tick_until_it_is_forgotten() {
        let mut recent = RecentObservations::default();
        for t in 0..RECENT_OBSERVATIONS as u64 + 2 {
            recent.push(obs(t));
        }
        assert_eq!(recent.of_tick(5).map(|o| o.tick), Some(5));
        assert!(recent.of_tick(1).is_none(), "older than the window");
        assert_eq!(recent.of_tick(9).map(|o| o.tick), Some(9));
    }
}
