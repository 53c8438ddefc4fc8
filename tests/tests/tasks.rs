//! The drawer, cube-push and the three hand tasks through the deploy
//! script: the skilled surrogate succeeds in at least 80% of 20 seeded
//! lockstep episodes of each, every episode is recorded with the task's
//! dimensions, and nothing is left behind. The gripper runs go in
//! parallel, each in its own prefix.

use std::time::Duration;

use teleop_integration_tests::{GENEROUS_LOCKSTEP_TIMEOUT_MS, Run, assert_success, profile_with};
use teleop_recorder::Dataset;

const EPISODES: usize = 20;

fn run_task(tag: &str, profile: &'static str) -> (Run, serde_json::Value) {
    // The tag names the run's iceoryx2 prefix: one per parallel run.
    let run = Run::new(tag);
    // A miss is then a stage that stopped answering, not a busy machine.
    let profile = profile_with(run.dir.path(), profile, |p| {
        p.clock.lockstep_timeout_ms = GENEROUS_LOCKSTEP_TIMEOUT_MS;
    });
    let out = run.run(
        &profile,
        &[
            "--operator",
            "skilled",
            "--episodes",
            &EPISODES.to_string(),
            "--seed",
            "31",
        ],
        Duration::from_secs(300),
    );
    assert_success(&out);
    let summary = run.summary();
    (run, summary)
}

#[test]
fn the_skilled_surrogate_solves_the_drawer_and_the_cube_push_through_the_process_group() {
    let push =
        std::thread::spawn(|| run_task("cube_push", "deploy/profiles/lockstep-cube-push.toml"));
    let drawer = run_task("drawer", "deploy/profiles/lockstep-drawer.toml");
    let push = push.join().expect("cube-push run");
    check(
        &[drawer, push],
        &[
            ("gripper-articulated", (16, 7)),
            ("gripper-cube-push", (22, 7)),
        ],
    );
}

/// The dexterous hand's pick-and-place: the hand surrogate's wrist and
/// fingertips through ik-blend's hand retargeting into the simulated hand.
/// Seed 31 was used by no tuning of the hand surrogate (5, 11 and 21 were).
#[test]
fn the_skilled_hand_surrogate_solves_pick_and_place_through_the_process_group() {
    let hand = run_task("hand", "deploy/profiles/lockstep-hand.toml");
    check(&[hand], &[("hand-pick-place", (24, 28))]);
}

/// The dexterous hand's door: hook the lever, turn it, pull the door open.
/// Seed 31 was used by no tuning of the door surrogate (5 and 11 were).
#[test]
fn the_skilled_hand_surrogate_opens_the_door_through_the_process_group() {
    let door = run_task("door", "deploy/profiles/lockstep-hand-door.toml");
    check(&[door], &[("hand-articulated", (32, 28))]);
}

/// The hammer: lift it out of its holder, drive the nail with blows.
/// Seed 31 was used by no tuning of the hammer surrogate (5 and 11 were).
#[test]
fn the_skilled_hand_surrogate_drives_the_nail_through_the_process_group() {
    let hammer = run_task("hammer", "deploy/profiles/lockstep-hand-hammer.toml");
    check(&[hammer], &[("hand-tool-use", (32, 28))]);
}

fn check(runs: &[(Run, serde_json::Value)], tasks: &[(&str, (usize, usize))]) {
    for ((run, summary), &(task, dims)) in runs.iter().zip(tasks) {
        assert_eq!(summary["ended"], "completed", "{summary}");
        assert_eq!(summary["deadline_misses"], 0, "{summary}");
        assert_eq!(summary["rejected_commands"], 0, "{summary}");
        assert_eq!(summary["episodes_written"], EPISODES as u64, "{summary}");
        run.assert_clean(summary);
        let rate = summary["success_rate"].as_f64().expect("rate");
        eprintln!("{task}: skilled success {rate}");
        assert!(rate >= 0.8, "{task}: skilled success {rate}");
        let records = Dataset::open(&run.dataset())
            .expect("dataset")
            .load_all()
            .expect("episodes read back");
        assert_eq!(records.len(), EPISODES);
        for record in &records {
            assert_eq!(record.meta.task, task);
            assert_eq!((record.observation_dim, record.action_dim), dims);
            assert!(
                record
                    .observations
                    .iter()
                    .chain(&record.commands)
                    .all(|v| v.is_finite())
            );
        }
    }
}
