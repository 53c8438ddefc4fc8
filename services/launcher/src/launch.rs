//! `teleop run`'s whole flow: load the profile, bootstrap the agent model
//! if it is missing, check the model, run the group.

use std::path::Path;
use std::time::Duration;

use anyhow::Result;
use teleop_profile::Profile;

use crate::args::Overrides;
use crate::session::launch_profile;
use crate::summary::RunSummary;

/// `teleop run`: loads `profile_path` with `overrides`, bootstraps the
/// agent model if the profile asks for a missing one, checks the model,
/// then starts the group and runs it to the end (the episode budget, a
/// signal, or `duration` of ticking). Returns the summary; the caller
/// prints it.
pub fn launch(
    profile_path: &Path,
    overrides: &Overrides,
    prefix: Option<String>,
    quiet: bool,
    duration: Option<Duration>,
) -> Result<RunSummary> {
    let mut profile = Profile::load(profile_path)?;
    overrides.apply(&mut profile)?;
    // The agent's model is needed where the assist plays (the other host
    // of a linked group may run only the driver).
    if profile.link.plays_here(shared_types::graph::Role::Assist) {
        crate::bootstrap::bootstrap(&profile, prefix.clone(), quiet)?;
        crate::bootstrap::check_model(&profile)?;
    }
    launch_profile(&profile, prefix, quiet, duration)
}
