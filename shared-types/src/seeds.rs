//! The three kinds of run seeds, named in one place.
//!
//! A run seed (a profile's `seed`, `teleop eval --seed`) derives every
//! episode's seed of the run. Which kind a run seed is decides what its
//! episodes may be used for:
//!
//! | set | run seeds | for |
//! |---|---|---|
//! | training | everything below 1,000,000 and from 3,000,000 | collecting demonstrations and training (every profile's own seed) |
//! | tuning | 1,000,000 ..= 1,999,999 | choosing a recipe, a surrogate's parameters, a threshold |
//! | test | 2,000,000 ..= 2,999,999 | the figures that are reported, and nothing else |
//!
//! Every tool that evaluates a model refuses the model's own training
//! episodes, warns when it evaluates on tuning seeds, and says which set
//! its figures come from.
//!
//! ```
//! use shared_types::seeds::{SeedSet, DEFAULT_TUNING_SEED, DEFAULT_TEST_SEED};
//!
//! assert_eq!(SeedSet::of(1), SeedSet::Training);
//! assert_eq!(SeedSet::of(DEFAULT_TUNING_SEED), SeedSet::Tuning);
//! assert_eq!(SeedSet::of(DEFAULT_TEST_SEED), SeedSet::Test);
//! assert_eq!(SeedSet::Test.default_seed(), DEFAULT_TEST_SEED);
//! ```

use core::ops::RangeInclusive;

/// Run seeds for choosing (recipes, surrogate parameters, thresholds).
pub const TUNING: RangeInclusive<u64> = 1_000_000..=1_999_999;
/// Run seeds for reported figures only.
pub const TEST: RangeInclusive<u64> = 2_000_000..=2_999_999;
/// The run seed an evaluation uses unless told otherwise: a tuning seed.
pub const DEFAULT_TUNING_SEED: u64 = 1_000_003;
/// The run seed of reported figures unless told otherwise.
pub const DEFAULT_TEST_SEED: u64 = 2_000_003;

/// What a run seed is for (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SeedSet {
    /// Collection and training.
    Training,
    /// Choosing a recipe, parameters or a threshold.
    Tuning,
    /// Reported figures only.
    Test,
}

impl SeedSet {
    /// Every set, in the order above.
    pub const ALL: [SeedSet; 3] = [SeedSet::Training, SeedSet::Tuning, SeedSet::Test];

    /// The set run seed `seed` belongs to.
    pub fn of(seed: u64) -> Self {
        if TUNING.contains(&seed) {
            SeedSet::Tuning
        } else if TEST.contains(&seed) {
            SeedSet::Test
        } else {
            SeedSet::Training
        }
    }

    /// Its name in tables, files and command lines.
    pub const fn name(self) -> &'static str {
        match self {
            SeedSet::Training => "training",
            SeedSet::Tuning => "tuning",
            SeedSet::Test => "test",
        }
    }

    /// The set named `name`, or an error listing the names.
    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| format!("unknown seed set {name:?} (training, tuning, test)"))
    }

    /// The run seed of an evaluation on this set unless told otherwise
    /// (the training set's: 1, every lockstep profile's own).
    pub const fn default_seed(self) -> u64 {
        match self {
            SeedSet::Training => 1,
            SeedSet::Tuning => DEFAULT_TUNING_SEED,
            SeedSet::Test => DEFAULT_TEST_SEED,
        }
    }
}

impl core::fmt::Display for SeedSet {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_run_seed_is_in_exactly_one_set_and_the_defaults_in_theirs() {
        for (seed, set) in [
            (0, SeedSet::Training),
            (999_999, SeedSet::Training),
            (1_000_000, SeedSet::Tuning),
            (1_999_999, SeedSet::Tuning),
            (2_000_000, SeedSet::Test),
            (2_999_999, SeedSet::Test),
            (3_000_000, SeedSet::Training),
            (u64::MAX, SeedSet::Training),
        ] {
            assert_eq!(SeedSet::of(seed), set, "{seed}");
        }
        for set in SeedSet::ALL {
            assert_eq!(SeedSet::of(set.default_seed()), set);
            assert_eq!(SeedSet::parse(set.name()), Ok(set));
        }
        assert!(SeedSet::parse("held-out").is_err());
    }
}
