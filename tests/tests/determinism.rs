//! Same seed, same episode: a lockstep run of the process group records
//! bit-identical observations and commands to the in-process runner that
//! calls the same libraries (and so to any other run with that seed).

use std::time::Duration;

use teleop_experiment::InProcessGroup;
use teleop_integration_tests::{Run, assert_success, workspace_root};
use teleop_recorder::Dataset;
use teleop_runtime::Profile;

#[test]
fn the_process_group_and_the_in_process_runner_agree_bit_for_bit() {
    let run = Run::new("determinism");
    let out = run.run(
        "deploy/profiles/lockstep.toml",
        &["--seed", "77", "--episodes", "2", "--operator", "unskilled"],
        Duration::from_secs(120),
    );
    assert_success(&out);
    let recorded = Dataset::open(&run.dataset())
        .expect("dataset")
        .load_all()
        .expect("episodes");
    assert_eq!(recorded.len(), 2);

    let mut profile =
        Profile::load(&workspace_root().join("deploy/profiles/lockstep.toml")).expect("profile");
    profile.seed = 77;
    profile.episodes = 2;
    profile.operator.profile = teleop_runtime::profile::OperatorSkill::Unskilled;
    let (_, in_process) = InProcessGroup::new(&profile, true)
        .expect("group")
        .run(|_| {})
        .expect("run");
    assert_eq!(in_process.len(), 2);

    for (a, b) in recorded.iter().zip(&in_process) {
        assert_eq!(a.meta.seed, b.meta.seed);
        assert_eq!(a.meta.outcome, b.meta.outcome);
        assert_eq!(a.ticks, b.ticks);
        assert_eq!(
            a.observations, b.observations,
            "observations differ in episode {}",
            a.meta.episode
        );
        assert_eq!(a.operator_inputs, b.operator_inputs);
        assert_eq!(a.human_actions, b.human_actions);
        assert_eq!(a.commands, b.commands);
    }
}
