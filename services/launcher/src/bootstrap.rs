//! Human-agent joint learning from nothing: when the profile names an agent
//! model that does not exist yet and `agent.bootstrap-episodes` is set, the
//! launcher first runs the group human-only to collect demonstrations,
//! trains the agent on the successful ones (the same `teleop_train::train`
//! as `teleop-train`), writes the model, and only then starts the profile's
//! assisted run. A later run finds the model and goes straight to it.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use teleop_profile::{ClockModeSetting, Profile};
use teleop_recorder::Dataset;

use crate::session::launch_profile;
use crate::training::{TrainingData, model_kind, recipe_for_mode, train_and_save};

/// Where the bootstrap's human-only episodes are recorded: beside the
/// profile's own dataset, so they are not mixed with assisted episodes.
pub fn human_dataset(profile: &Profile) -> PathBuf {
    let d = &profile.recorder.dataset;
    let name = d
        .file_name()
        .map_or_else(|| "dataset".into(), |n| n.to_string_lossy().into_owned());
    d.with_file_name(format!("{name}-bootstrap-human"))
}

/// The model to bootstrap, if `profile` asks for one that is missing.
pub fn pending_model(profile: &Profile) -> Option<&Path> {
    let model = profile.agent.model.as_deref()?;
    (profile.agent.bootstrap_episodes > 0 && !model.exists()).then_some(model)
}

/// Checks the profile's model before anything starts: the right task, its
/// dimensions, the control rate it was trained at, and what `[agent]`
/// asks of it (adaptive gamma needs its fit calibration): a clear error
/// here rather than an assist process that dies at start.
pub fn check_model(profile: &Profile) -> Result<()> {
    if let Some(model) = &profile.agent.model {
        teleop_profile::stages::assist(profile).with_context(|| {
            format!(
                "checking the agent model (`agent.model`) {}",
                model.display()
            )
        })?;
    }
    Ok(())
}

/// The human-only collection run: the profile without the agent, in
/// lockstep at the profile's control rate (the surrogate operator needs no
/// wall-clock pacing, and the same rate gives the same per-tick actions).
fn collection_profile(profile: &Profile) -> Profile {
    let mut p = profile.clone();
    p.agent.model = None;
    p.agent.gamma = 0.0;
    p.agent.bootstrap_episodes = 0;
    p.episodes = profile.agent.bootstrap_episodes;
    p.clock.mode = ClockModeSetting::Lockstep;
    p.recorder.enabled = true;
    p.recorder.dataset = human_dataset(profile);
    p
}

/// Makes the model `profile` names if it is missing and the profile asks
/// for a bootstrap: collects, trains, writes. Prints what it does.
pub fn bootstrap(profile: &Profile, prefix: Option<String>, quiet: bool) -> Result<()> {
    let Some(model) = pending_model(profile) else {
        return Ok(());
    };
    let started = Instant::now();
    let collection = collection_profile(profile);
    eprintln!(
        "teleop: bootstrap 1/3: no agent model at {}; collecting {} human-only episodes ({} operator, lockstep at {} Hz) into {}",
        model.display(),
        collection.episodes,
        collection.operator.profile.name(),
        collection.clock.rate_hz,
        collection.recorder.dataset.display()
    );
    let summary = launch_profile(&collection, prefix, true, None)
        .context("bootstrap: the human-only collection run")?;
    if !summary.ended.starts_with("completed") {
        // Interrupted or failed: no model from a partial collection (a
        // later run would reuse it).
        bail!(
            "bootstrap: the human-only collection run {}; no model written",
            summary.ended
        );
    }
    // This run's episodes only: the directory may hold those of an earlier,
    // interrupted bootstrap.
    let run_id = summary
        .run_dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    eprintln!(
        "teleop: bootstrap 1/3 done: {} episodes, success {:.0}%, {} written",
        summary.episodes.len(),
        summary.success_rate * 100.0,
        summary.episodes_written
    );

    let task = profile.task;
    let dataset = Dataset::open(&collection.recorder.dataset)
        .context("bootstrap: opening the collected episodes")?;
    let successful: Vec<_> = dataset
        .load_all()
        .context("bootstrap: reading the collected episodes")?
        .into_iter()
        .filter(|r| r.meta.run_id == run_id && r.meta.success())
        .collect();
    if successful.is_empty() {
        bail!(
            "bootstrap: none of the {} collected episodes succeeded: nothing to learn from (a more skilled operator, or more episodes)",
            dataset.len()
        );
    }
    let recipe = recipe_for_mode(
        profile.agent.mode,
        task,
        profile.clock.rate_hz,
        profile.seed,
        None,
    );
    let data =
        TrainingData::new(&recipe, &successful, task).context("bootstrap: the training data")?;
    let pairs = data.pairs();
    eprintln!(
        "teleop: bootstrap 2/3: training {} on {} successful episodes ({} pairs)",
        model_kind(profile.agent.mode),
        successful.len(),
        pairs.len(),
    );
    let trained = train_and_save(&recipe, &data, model, quiet).context("bootstrap")?;
    eprintln!(
        "teleop: bootstrap 2/3 done: model written to {} (trained in {:.1} s, final loss {:.4})",
        model.display(),
        trained.elapsed.as_secs_f64(),
        trained.final_loss
    );
    eprintln!(
        "teleop: bootstrap 3/3: assisted collection at gamma {} (bootstrap took {:.0} s; later runs reuse the model)",
        profile.agent.gamma,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_missing_model_with_a_bootstrap_budget_is_bootstrapped() {
        let mut p = Profile::default();
        assert!(pending_model(&p).is_none(), "no model named");
        p.agent.model = Some(PathBuf::from("/nonexistent/agent.safetensors"));
        assert!(pending_model(&p).is_none(), "no bootstrap asked");
        p.agent.bootstrap_episodes = 20;
        assert_eq!(
            pending_model(&p),
            Some(Path::new("/nonexistent/agent.safetensors"))
        );
        let existing = tempfile::NamedTempFile::new().expect("temp file");
        p.agent.model = Some(existing.path().to_owned());
        assert!(pending_model(&p).is_none(), "the model exists: reuse it");
    }

    #[test]
    fn the_collection_run_is_human_only_lockstep_into_its_own_dataset() {
        let mut p = Profile::default();
        p.agent.model = Some(PathBuf::from("models/agent.safetensors"));
        p.agent.gamma = 0.5;
        p.agent.bootstrap_episodes = 20;
        p.recorder.dataset = PathBuf::from("datasets/default");
        let c = collection_profile(&p);
        assert_eq!((c.agent.model.as_deref(), c.agent.gamma), (None, 0.0));
        assert_eq!(c.episodes, 20);
        assert_eq!(c.clock.mode, ClockModeSetting::Lockstep);
        assert_eq!(c.clock.rate_hz, p.clock.rate_hz);
        assert_eq!(
            c.recorder.dataset,
            PathBuf::from("datasets/default-bootstrap-human")
        );
        c.validate().expect("a valid profile");
    }
}
