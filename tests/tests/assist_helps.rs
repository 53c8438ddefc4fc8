//! A regression floor for the assist: on gripper pick-and-place at 20 Hz,
//! the unskilled surrogate operator (the demonstrator's plan with the
//! unskilled errors) assisted by the diffusion
//! agent at gamma 0.5 succeeds more often than alone, on a fixed set of
//! seeds the agent's training never saw. It runs in this process through
//! the in-process runner (the stages of the process group, held
//! bit-identical to it by `determinism.rs`), deterministic for its seeds,
//! in seconds: the agent is `tests/models/gripper-pick-place-20hz.safetensors`,
//! made by the recipe in `tests/models/README.md` (the deploy script's
//! bootstrap recipe: 100 skilled lockstep episodes of profile seed 1, the
//! `teleop train` defaults).
//!
//! The evaluation runs on the test seed set's default run seed
//! ([`shared_types::seeds`]), which chose nothing: gamma 0.5 and the
//! episode count were chosen on tuning seed 1000003 (`teleop eval
//! --seed-set tuning`, 20 episodes a cell: alone 30%, 55% at gamma 0.5,
//! 65% at 0.75). This is a floor for regressions, not a figure: the
//! README's come from `deploy/measure.sh` (three agents, operators who
//! trained nothing), and `services/experiment/tests/readme_results.rs`
//! holds the README to them.

use teleop_experiment::{AgentMode, InProcessGroup, success_stats};
use teleop_integration_tests::workspace_root;
use teleop_profile::{OperatorSkill, Profile};

/// The evaluation's run seed, a test seed (its episodes' seeds are checked
/// against the model's training seeds below).
const HELD_OUT_SEED: u64 = shared_types::seeds::DEFAULT_TEST_SEED;
const EPISODES: u64 = 20;
const GAMMA: f32 = 0.5;
const MODEL: &str = "tests/models/gripper-pick-place-20hz.safetensors";

fn unskilled(gamma: f32) -> Profile {
    let mut p = Profile::load(&workspace_root().join("deploy/profiles/lockstep.toml"))
        .expect("the lockstep profile");
    p.seed = HELD_OUT_SEED;
    p.episodes = EPISODES;
    p.operator.profile = OperatorSkill::Unskilled;
    p.agent.gamma = gamma;
    p
}

#[test]
fn the_assisted_unskilled_operator_succeeds_more_often_than_alone_on_held_out_seeds() {
    let alone_profile = unskilled(0.0);
    let task = alone_profile.task;
    let agent = teleop_agent::load(&workspace_root().join(MODEL), task).expect("the test's model");
    let trained_on = agent.meta().training.episode_seeds.clone();
    assert!(!trained_on.is_empty(), "{MODEL} records its training seeds");

    let alone = InProcessGroup::new(&alone_profile, false)
        .expect("group")
        .run(|_| {})
        .expect("the operator alone")
        .0;
    let assisted = InProcessGroup::new(&unskilled(GAMMA), false)
        .expect("group")
        .with_agent(agent, AgentMode::Shared)
        .expect("agent")
        .run(|_| {})
        .expect("the operator assisted")
        .0;

    // Held out: the same seeds in both arms, none of them trained on.
    let seeds: Vec<u64> = alone.iter().map(|e| e.seed).collect();
    assert_eq!(seeds, assisted.iter().map(|e| e.seed).collect::<Vec<_>>());
    assert!(
        seeds.iter().all(|s| !trained_on.contains(s)),
        "an evaluation seed trained the agent"
    );
    let (alone_rate, _) = success_stats(&alone);
    let (assisted_rate, _) = success_stats(&assisted);
    eprintln!(
        "unskilled operator, {EPISODES} episodes of test run seed {HELD_OUT_SEED}: alone {:.0}%, \
         assisted at gamma {GAMMA} {:.0}%",
        100.0 * alone_rate,
        100.0 * assisted_rate,
    );
    assert!(
        assisted_rate > alone_rate,
        "assisted {assisted_rate} is not above alone {alone_rate}"
    );
}
