//! The README's main command on a machine with no model: the default
//! profile bootstraps the agent (human-only collection, training, model
//! file) and then runs assisted; a second run reuses the model.

use std::time::Duration;

use shared_types::CommandSource;
use teleop_integration_tests::{Run, assert_success};
use teleop_recorder::Dataset;

#[test]
fn the_default_profile_bootstraps_its_agent_then_reuses_it() {
    let models = tempfile::tempdir().expect("temporary directory");
    let model = models.path().join("nested/agent.safetensors");
    let model_arg = model.to_str().expect("utf-8 path");
    let options = [
        "--model",
        model_arg,
        "--bootstrap-episodes",
        "6",
        "--episodes",
        "2",
        "--rate-hz",
        "20",
        // A model from 6 episodes may time out its episodes: at sim rate
        // that costs a second, not 30.
        "--mode",
        "lockstep",
    ];

    let run = Run::new("bootstrap");
    let out = run.run(
        "deploy/profiles/default.toml",
        &options,
        Duration::from_secs(240),
    );
    assert_success(&out);
    let log = String::from_utf8_lossy(&out.stderr);
    for step in ["bootstrap 1/3", "bootstrap 2/3", "bootstrap 3/3"] {
        assert!(log.contains(step), "{step} not reported:\n{log}");
    }
    assert!(model.is_file(), "no model written");
    let agent = teleop_agent::load(&model, shared_types::TaskId::GripperPickPlace)
        .expect("the bootstrapped model loads for the task");
    assert!(agent.meta().training.episodes > 0, "{:?}", agent.meta());

    // The human-only episodes went to their own dataset, beside the
    // profile's; the assisted run's episodes carry shared commands.
    let human = Dataset::open(&run.dir.path().join("dataset-bootstrap-human")).expect("human");
    assert_eq!(human.len(), 6);
    let assisted = Dataset::open(&run.dataset())
        .expect("assisted")
        .load_all()
        .expect("episodes");
    assert_eq!(assisted.len(), 2);
    assert!(
        assisted
            .iter()
            .flat_map(|r| &r.command_sources)
            .any(|s| *s == CommandSource::Shared as u32),
        "no shared command in the assisted run"
    );

    // Later runs find the model and skip the bootstrap.
    let again = Run::new("boot_again");
    let out = again.run(
        "deploy/profiles/default.toml",
        &options,
        Duration::from_secs(120),
    );
    assert_success(&out);
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(!log.contains("bootstrap 1/3"), "bootstrapped again:\n{log}");
    let summary = again.summary();
    assert_eq!(summary["ended"], "completed", "{summary}");
    assert!(
        summary["command_sources"]["shared"].as_u64() > Some(0),
        "{summary}"
    );
    again.assert_clean(&summary);
}
