//! Same seed, same episode: a lockstep run of the process group with the
//! assist sharing control at gamma 0.5 records bit-identical observations,
//! inputs, human actions and commands to the in-process runner that drives
//! the same stages, for each gripper task and the hand's pick-and-place
//! (the diffusion agent), with adaptive gamma and with confidence gamma
//! held by a release on pick-and-place, and with BC blending on
//! pick-and-place.

use std::path::Path;
use std::time::Duration;

use teleop_experiment::{AgentMode, InProcessGroup};
use teleop_integration_tests::{
    Run, assert_success, trained_bc_for, trained_bc_rnn_for, trained_model_for, workspace_root,
};
use teleop_profile::Profile;
use teleop_recorder::Dataset;

const SEED: u64 = 77;
const EPISODES: u64 = 2;

/// `mode`: the profile's `agent.mode`, which `model` must fit;
/// `gamma_mode`: its `agent.gamma-mode` (gamma 0.5 is the ceiling unless
/// fixed); `release_s`: its `agent.confidence-release-s`.
fn compare(deploy_profile: &str, model: &Path, mode: &str, gamma_mode: &str, release_s: f64) {
    let run = Run::new("determinism");
    // The deploy profile as it is: in lockstep ik-blend waits for the
    // assist's reply (as the in-process runner does) however loaded the
    // test machine is.
    let text = std::fs::read_to_string(workspace_root().join(deploy_profile)).expect("profile");
    let profile_file = run.dir.path().join("determinism.toml");
    std::fs::write(
        &profile_file,
        format!(
            "{text}\n[agent]\nmode = \"{mode}\"\ngamma-mode = \"{gamma_mode}\"\n\
             confidence-release-s = {release_s}\n"
        ),
    )
    .expect("writing the profile");
    let profile_path = profile_file.to_str().expect("utf-8 path");
    let model_arg = model.to_str().expect("utf-8 path");
    let seed = SEED.to_string();
    let episodes = EPISODES.to_string();
    let out = run.run(
        profile_path,
        &[
            "--seed",
            &seed,
            "--episodes",
            &episodes,
            "--operator",
            "unskilled",
            "--gamma",
            "0.5",
            "--model",
            model_arg,
        ],
        Duration::from_secs(120),
    );
    assert_success(&out);
    let summary = run.summary();
    assert_eq!(
        summary["command_sources"]["fallback_human"]
            .as_u64()
            .unwrap_or(0),
        0,
        "every reply in time (lockstep): {summary}"
    );
    let recorded = Dataset::open(&run.dataset())
        .expect("dataset")
        .load_all()
        .expect("episodes");
    assert_eq!(recorded.len(), EPISODES as usize, "{deploy_profile}");

    let mut profile = Profile::load(&profile_file).expect("profile");
    profile.seed = SEED;
    profile.episodes = EPISODES;
    profile.operator.profile = teleop_profile::OperatorSkill::Unskilled;
    profile.agent.gamma = 0.5;
    profile.agent.model = Some(model.to_path_buf());
    let policy = teleop_profile::stages::policy(&profile).expect("model");
    let (_, in_process) = InProcessGroup::new(&profile, true)
        .expect("group")
        .with_policy(policy, AgentMode::Shared)
        .expect("agent")
        .run(|_| {})
        .expect("run");
    assert_eq!(in_process.len(), EPISODES as usize);

    for (a, b) in recorded.iter().zip(&in_process) {
        let what = format!("{deploy_profile}, episode {}", a.meta.episode);
        assert_eq!(a.meta.task, b.meta.task, "{what}");
        assert_eq!(a.meta.seed, b.meta.seed, "{what}");
        assert_eq!(a.meta.outcome, b.meta.outcome, "{what}");
        assert_eq!(a.ticks, b.ticks, "{what}");
        assert_eq!(a.observations, b.observations, "observations: {what}");
        assert_eq!(a.robot_states, b.robot_states, "robot states: {what}");
        assert_eq!(a.operator_inputs, b.operator_inputs, "inputs: {what}");
        assert_eq!(a.human_actions, b.human_actions, "human actions: {what}");
        assert_eq!(a.commands, b.commands, "commands: {what}");
        assert_eq!(a.command_sources, b.command_sources, "sources: {what}");
        assert_eq!(a.phases, b.phases, "operator phases: {what}");
        // The provenance: the agent's proposals, k, gamma, the persona.
        assert_eq!(a.agent_actions, b.agent_actions, "proposals: {what}");
        assert_eq!(a.proposals, b.proposals, "proposal kinds: {what}");
        assert_eq!(a.denoise_steps, b.denoise_steps, "k: {what}");
        assert_eq!(a.gammas, b.gammas, "gammas: {what}");
        assert_eq!(a.command_flags, b.command_flags, "flags: {what}");
        assert_eq!(a.meta.persona, b.meta.persona, "{what}");
        assert_eq!(a.meta.persona, "demonstrator", "{what}");
        assert_eq!(a.meta.assist_seed, profile.seed, "{what}");
        let proposed = (0..a.len())
            .filter(|&t| a.agent_action(t).is_some())
            .count();
        if gamma_mode != "fixed" {
            // The agent's choice per tick, up to the ceiling, and not
            // always the ceiling.
            assert!(a.gammas.iter().all(|&g| (0.0..=0.5).contains(&g)), "{what}");
            assert!(a.gammas.iter().any(|&g| g < 0.5), "gamma adapted: {what}");
        } else {
            assert!(
                proposed > a.len() / 2,
                "the agent proposed at {proposed} of {} ticks: {what}",
                a.len()
            );
            assert!(a.gammas.iter().all(|&g| g == 0.5), "{what}");
        }
        assert!(
            a.phases.iter().all(|&p| p != 0),
            "every tick's phase: {what}"
        );
        assert!(
            a.command_sources
                .contains(&(shared_types::CommandSource::Shared as u32)),
            "the agent shared control: {what}"
        );
    }
}

#[test]
fn the_process_group_and_the_in_process_runner_agree_bit_for_bit_on_every_gripper_task() {
    let models = tempfile::tempdir().expect("temporary directory");
    for profile in [
        "deploy/profiles/lockstep.toml",
        "deploy/profiles/lockstep-drawer.toml",
        "deploy/profiles/lockstep-cube-push.toml",
    ] {
        let model = trained_model_for(models.path(), profile, 20);
        compare(profile, &model, "diffusion", "fixed", 0.0);
        if profile == "deploy/profiles/lockstep.toml" {
            compare(profile, &model, "diffusion", "adaptive", 0.0);
            // The release carries each episode's level from request to
            // request in the assist, as the in-process runner does.
            compare(profile, &model, "diffusion", "confidence", 0.5);
        }
    }
}

/// The dexterous hand (24-value states, 28-value actions) through the
/// same stages: the hand surrogate's tracker output, ik-blend's hand
/// retargeting, the assist, the simulated hand.
#[test]
fn the_hand_task_through_the_process_group_is_the_in_process_runner_bit_for_bit() {
    let models = tempfile::tempdir().expect("temporary directory");
    let profile = "deploy/profiles/lockstep-hand.toml";
    let model = trained_model_for(models.path(), profile, 20);
    compare(profile, &model, "diffusion", "fixed", 0.0);
}

#[test]
fn bc_and_bc_rnn_blending_through_the_process_group_is_the_in_process_runner_bit_for_bit() {
    let models = tempfile::tempdir().expect("temporary directory");
    let profile = "deploy/profiles/lockstep.toml";
    let model = trained_bc_for(models.path(), profile, 20);
    compare(profile, &model, "bc-blend", "fixed", 0.0);
    // BC-RNN: the hidden state the assist carries from request to request
    // is the one the in-process runner carries.
    let model = trained_bc_rnn_for(models.path(), profile, 20);
    compare(profile, &model, "bc-blend", "fixed", 0.0);
}
