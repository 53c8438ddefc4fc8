//! Which episodes a model may be measured on: never those it was trained
//! on, and with a warning on tuning seeds ([`shared_types::seeds`]). Every
//! tool that evaluates a model (`teleop eval`, `teleop experiment --model`,
//! `teleop learn`, `teleop report`) asks here first.

use std::path::{Path, PathBuf};

use shared_types::seeds::SeedSet;
use teleop_agent::Policy;
use teleop_driver::episode_seed;

/// Why a model may not be evaluated on a run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HeldOutError {
    /// An episode of the run trained the model.
    #[error(
        "{}: the model was trained on episode seed {seed} (episode {episode} of run seed {run_seed}): evaluate on another --seed",
        model.display()
    )]
    TrainedOn {
        /// The model file.
        model: PathBuf,
        /// The episode's seed.
        seed: u64,
        /// Its index in the run.
        episode: u64,
        /// The run seed.
        run_seed: u64,
    },
    /// The model does not say which episodes trained it.
    #[error(
        "{}: the model records no training seeds, so no evaluation can be checked against them: retrain it, or pass --allow-unrecorded-seeds to measure anyway",
        model.display()
    )]
    Unrecorded {
        /// The model file.
        model: PathBuf,
    },
}

/// What an evaluation on run seed `run_seed` measures on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeldOut {
    /// The run seed.
    pub run_seed: u64,
    /// Its seed set: what the figures may be used for.
    pub set: SeedSet,
}

impl HeldOut {
    /// A warning for the user when the figures are not for reporting:
    /// on tuning seeds (for choosing) or training seeds.
    pub fn warning(&self) -> Option<String> {
        match self.set {
            SeedSet::Test => None,
            SeedSet::Tuning => Some(format!(
                "run seed {} is a tuning seed: its figures are for choosing, not for reporting (use a test seed, --seed-set test)",
                self.run_seed
            )),
            SeedSet::Training => Some(format!(
                "run seed {} is in the training set: collections and training use these seeds, so its figures are neither for choosing nor for reporting (--seed-set tuning or test)",
                self.run_seed
            )),
        }
    }
}

/// Checks that `episodes` episodes of run seed `run_seed` did not train
/// `policy` (from `model`), refusing a model that records no training
/// seeds unless `allow_unrecorded`. Returns the run's seed set.
pub fn check(
    policy: &Policy,
    model: &Path,
    run_seed: u64,
    episodes: u64,
    allow_unrecorded: bool,
) -> Result<HeldOut, HeldOutError> {
    let trained = &policy.training().episode_seeds;
    if trained.is_empty() && !allow_unrecorded {
        return Err(HeldOutError::Unrecorded {
            model: model.to_owned(),
        });
    }
    for episode in 0..episodes {
        let seed = episode_seed(run_seed, episode);
        if trained.contains(&seed) {
            return Err(HeldOutError::TrainedOn {
                model: model.to_owned(),
                seed,
                episode,
                run_seed,
            });
        }
    }
    Ok(HeldOut {
        run_seed,
        set: SeedSet::of(run_seed),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::seeds::{DEFAULT_TEST_SEED, DEFAULT_TUNING_SEED};

    #[test]
    fn the_sets_say_what_their_figures_are_for() {
        let on = |run_seed| HeldOut {
            run_seed,
            set: SeedSet::of(run_seed),
        };
        assert_eq!(on(DEFAULT_TEST_SEED).warning(), None);
        assert!(
            on(DEFAULT_TUNING_SEED)
                .warning()
                .is_some_and(|w| w.contains("tuning"))
        );
        assert!(on(1).warning().is_some_and(|w| w.contains("training set")));
    }
}
