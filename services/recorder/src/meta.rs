//! The metadata of a run's episodes, from its profile.

use teleop_dataset::EpisodeMeta;
use teleop_runtime::profile::Profile;

/// The metadata every episode of a run of `profile` shares (episode, seed
/// and outcome are filled per episode), for a run whose clock is
/// `clock_mode` (`fixed-rate`, `lockstep`, `in-process`).
pub fn episode_meta(profile: &Profile, clock_mode: &str, run_id: String) -> EpisodeMeta {
    EpisodeMeta {
        task: profile.task.clone(),
        episode: 0,
        seed: 0,
        outcome: String::new(),
        operator_profile: profile.operator.profile.name().to_owned(),
        gamma: profile.agent.gamma,
        rate_hz: profile.clock.rate_hz,
        clock_mode: clock_mode.to_owned(),
        driver: "sim".to_owned(),
        run_id,
        profile: profile.to_toml_string(),
    }
}
