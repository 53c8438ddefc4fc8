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
