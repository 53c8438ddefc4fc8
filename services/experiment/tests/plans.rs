//! Every task's surrogate plan, in process: the skilled operator solves
//! each gripper task, the unskilled one clearly less often, and the same
//! seed gives the same episodes.

use std::path::Path;

use teleop_experiment::{InProcessGroup, success_stats};
use teleop_profile::OperatorSkill;
use teleop_profile::Profile;

fn profile(name: &str, skill: OperatorSkill, seed: u64) -> Profile {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut p = Profile::load(&root.join("deploy/profiles").join(name)).expect("profile");
    p.seed = seed;
    p.episodes = 12;
    p.operator.profile = skill;
    p
}

#[test]
fn each_plan_solves_its_task_and_the_unskilled_one_less_often() {
    for name in [
        "lockstep.toml",
        "lockstep-drawer.toml",
        "lockstep-cube-push.toml",
    ] {
        let run = |skill| {
            let (summaries, _) = InProcessGroup::new(&profile(name, skill, 5), false)
                .expect("group")
                .run(|_| {})
                .expect("run");
            success_stats(&summaries)
        };
        let (skilled, skilled_ticks) = run(OperatorSkill::Skilled);
        let (unskilled, _) = run(OperatorSkill::Unskilled);
        eprintln!("{name}: skilled {skilled} ({skilled_ticks} ticks), unskilled {unskilled}");
        assert!(skilled >= 0.8, "{name}: skilled success {skilled}");
        assert!(
            unskilled < skilled,
            "{name}: unskilled {unskilled} vs {skilled}"
        );
        // A success takes more than a few ticks: the plan did the task.
        assert!(skilled_ticks > 40.0, "{name}: {skilled_ticks}");
    }
}

#[test]
fn the_same_seed_gives_the_same_recorded_episodes() {
    let run = || {
        InProcessGroup::new(
            &profile("lockstep-drawer.toml", OperatorSkill::Unskilled, 9),
            true,
        )
        .expect("group")
        .run(|_| {})
        .expect("run")
        .1
    };
    let (a, b) = (run(), run());
    assert_eq!(a.len(), 12);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(
            (&x.observations, &x.commands, &x.phases),
            (&y.observations, &y.commands, &y.phases)
        );
        // Every tick carries the operator's phase, one of the catalog's.
        assert!(x.phases.iter().all(|&p| p != 0), "{:?}", x.phases);
    }
}

/// Episodes of `name` on tuning seed 1000101 by the operator `spec`: its
/// success rate and mean ticks per success.
fn run_operator(name: &str, spec: &str, episodes: u64) -> (f64, f64) {
    let mut p = profile(name, OperatorSkill::Skilled, 1_000_101);
    p.episodes = episodes;
    teleop_profile::OperatorSpec::parse(spec)
        .expect("operator")
        .apply(&mut p.operator);
    let (summaries, _) = InProcessGroup::new(&p, false)
        .expect("group")
        .run(|_| {})
        .expect("run");
    success_stats(&summaries)
}

#[test]
fn every_persona_solves_every_gripper_task_in_its_own_time() {
    for name in [
        "lockstep.toml",
        "lockstep-drawer.toml",
        "lockstep-cube-push.toml",
    ] {
        let mut times = Vec::new();
        for persona in teleop_operator::PERSONAS {
            let (rate, ticks) = run_operator(name, persona.name, 3);
            eprintln!("{name}: {} {rate} ({ticks} ticks)", persona.name);
            assert!(rate >= 0.66, "{name}: {} succeeded {rate}", persona.name);
            times.push(ticks);
        }
        // Five ways of doing it, not one: their times differ.
        let (lo, hi) = times
            .iter()
            .fold((f64::MAX, 0.0f64), |(lo, hi), t| (lo.min(*t), hi.max(*t)));
        assert!(hi > 1.2 * lo, "{name}: {times:?}");
    }
}

#[test]
fn a_noisy_pilot_costs_the_held_out_operator_its_successes() {
    let (clean, _) = run_operator("lockstep.toml", "held-out", 4);
    let (noisy, _) = run_operator("lockstep.toml", "noisy-0.8", 4);
    let (laggy, _) = run_operator("lockstep.toml", "laggy-0.8", 4);
    eprintln!("held-out {clean}, noisy-0.8 {noisy}, laggy-0.8 {laggy}");
    assert!(clean >= 0.75, "{clean}");
    assert!(noisy < clean, "noisy {noisy} against {clean}");
    assert!(laggy > 0.0, "a laggy pilot still gets there: {laggy}");
}
