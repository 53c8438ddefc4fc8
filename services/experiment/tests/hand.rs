//! The hand tasks through the in-process runner (the same stage code as
//! the process group): the hand surrogate's tracker output goes through
//! ik-blend's hand retargeting into the simulated hand, episodes are
//! recorded with the task's states (24 for pick-and-place, 32 for the
//! door and the hammer) and 28-value actions, and the same seed gives the same episodes.
//!
//! The success rates are measured through the process group
//! (`tests/tests/tasks.rs`); these tests print the rate of their two
//! episodes.

use std::path::Path;

use teleop_experiment::{InProcessGroup, success_stats};
use teleop_profile::{OperatorSkill, Profile};

fn profile(file: &str, skill: OperatorSkill, seed: u64, episodes: u64) -> Profile {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut p = Profile::load(&root.join("deploy/profiles").join(file)).expect("profile");
    p.seed = seed;
    p.episodes = episodes;
    p.operator.profile = skill;
    p
}

/// Runs two skilled episodes of `file`'s task twice, checks what every
/// hand episode must hold, and returns the phases each went through (the
/// catalog's names, in order).
fn two_episodes_twice(file: &str, task: &str, observation_dim: usize) -> Vec<Vec<&'static str>> {
    let run = || {
        InProcessGroup::new(&profile(file, OperatorSkill::Skilled, 5, 2), true)
            .expect("group")
            .run(|_| {})
            .expect("run")
    };
    let (summaries, a) = run();
    let (_, b) = run();
    let (rate, ticks) = success_stats(&summaries);
    eprintln!("{task}: skilled success {rate} ({ticks} ticks)");
    assert_eq!(a.len(), 2);
    let mut phases = Vec::new();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.meta.task, task);
        assert_eq!((x.observation_dim, x.action_dim), (observation_dim, 28));
        assert!(x.ticks.len() > 20, "{} ticks", x.ticks.len());
        assert!(
            x.observations
                .iter()
                .chain(&x.commands)
                .all(|v| v.is_finite())
        );
        // The recorded robot state is the whole hand: 22 joints, the wrist
        // pose (the observation's wrist position), the fingers moving.
        assert_eq!(x.robot_state_dim, 29);
        let last = x.len() - 1;
        assert_eq!(&x.robot_state(last)[22..25], &x.observation(last)[15..18]);
        assert!(x.robot_state(last)[..22].iter().any(|q| q.abs() > 0.1));
        // The operator's fingers and wrist move the robot hand.
        let moved = x.commands.iter().filter(|v| v.abs() > 1e-4).count();
        assert!(moved > x.ticks.len(), "commands nearly all zero");
        assert_eq!(
            (&x.observations, &x.commands, &x.phases),
            (&y.observations, &y.commands, &y.phases)
        );
        // Every tick carries the operator's phase, one of the catalog's.
        let spec = shared_types::TaskId::from_name(task).expect("task").spec();
        let mut seen: Vec<&'static str> = Vec::new();
        for &code in &x.phases {
            let name = spec.phase_name(code).expect("a catalogued phase");
            if seen.last() != Some(&name) {
                seen.push(name);
            }
        }
        phases.push(seen);
    }
    phases
}

#[test]
fn hand_episodes_run_record_and_repeat_for_a_seed() {
    for phases in two_episodes_twice("lockstep-hand.toml", "hand-pick-place", 24) {
        assert_eq!(phases[0], "reach-behind", "{phases:?}");
    }
}

#[test]
fn door_episodes_run_record_and_repeat_for_a_seed() {
    for phases in two_episodes_twice("lockstep-hand-door.toml", "hand-articulated", 32) {
        // The seed's three phases of the door, in order: reach, twist, pull.
        let at = |p: &str| phases.iter().position(|q| *q == p);
        assert!(
            at("reach") < at("turn") && at("turn") < at("pull"),
            "{phases:?}"
        );
        assert!(at("reach").is_some(), "{phases:?}");
    }
}

#[test]
fn hammer_episodes_run_record_and_repeat_for_a_seed() {
    for phases in two_episodes_twice("lockstep-hand-hammer.toml", "hand-tool-use", 32) {
        // Grasp, lift, carry, then blows: raise and strike in turn.
        let at = |p: &str| phases.iter().position(|q| *q == p);
        assert!(at("close").is_some(), "{phases:?}");
        assert!(
            at("close") < at("lift") && at("lift") < at("carry") && at("carry") < at("strike"),
            "{phases:?}"
        );
        let strikes = phases.iter().filter(|p| **p == "strike").count();
        assert!(strikes >= 2, "{strikes} blows: {phases:?}");
    }
}
