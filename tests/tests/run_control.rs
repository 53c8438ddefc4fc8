//! Pausing, resuming, resetting and skipping a running group with
//! `teleop control`, in lockstep (where a pause must not read as a stage
//! that stopped answering): the clock stops and starts again with no
//! deadline missed, a reset runs the episode again from its seed, a skip
//! starts the next one, and neither is recorded or counted.

use std::process::{Command, Output};
use std::time::Duration;

use teleop_integration_tests::{
    GENEROUS_LOCKSTEP_TIMEOUT_MS, Run, assert_commands_accounted, workspace_root,
};

fn control(prefix: &str, action: &str) -> Output {
    Command::new(workspace_root().join("target/release/teleop"))
        .args(["control", "--prefix", prefix, action])
        .output()
        .expect("teleop control")
}

/// What `teleop control` said, once it succeeded.
fn said(out: &Output) -> String {
    let text = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{text}");
    text
}

#[test]
fn a_person_pauses_resets_and_skips_the_running_group() {
    let scratch = tempfile::tempdir().expect("temporary directory");
    let profile = scratch.path().join("control.toml");
    std::fs::write(
        &profile,
        format!(
            "task = \"gripper-pick-place\"\nseed = 11\n[clock]\nmode = \"lockstep\"\nrate-hz = 20\n\
             lockstep-timeout-ms = {GENEROUS_LOCKSTEP_TIMEOUT_MS}\n"
        ),
    )
    .expect("profile");
    let run = Run::new("run_control");
    let group = run.spawn(
        profile.to_str().expect("utf-8 path"),
        &["--episodes", "0", "--duration-s", "9"],
    );
    std::thread::sleep(Duration::from_secs(2));

    let paused = said(&control(&run.prefix, "pause"));
    assert!(paused.contains("paused under"), "{paused}");
    // A reset while paused is taken, and done at the first tick after.
    let waiting = said(&control(&run.prefix, "reset"));
    assert!(waiting.contains("no tick is coming"), "{waiting}");
    std::thread::sleep(Duration::from_millis(500));
    let resumed = said(&control(&run.prefix, "resume"));
    assert!(resumed.contains("ticking again"), "{resumed}");
    std::thread::sleep(Duration::from_millis(500));
    let skipped = said(&control(&run.prefix, "skip"));
    assert!(skipped.contains("ended on request"), "{skipped}");

    let bad = control(&run.prefix, "stop");
    assert!(!bad.status.success());
    let bad_text = String::from_utf8_lossy(&bad.stderr);
    assert!(bad_text.contains("unknown action"), "{bad_text}");

    let out = group.wait(Duration::from_secs(90));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = run.summary();
    assert_eq!(summary["deadline_misses"], 0, "{summary}");
    assert_eq!(summary["pauses"], 1, "{summary}");
    let paused_s = summary["paused_s"].as_f64().unwrap_or(0.0);
    assert!(paused_s > 1.0, "paused {paused_s} s: {summary}");
    // A pause is no gap: the largest gap between commands is shorter than
    // the pause (a lockstep loop's gaps are its slowest ticks).
    let gap_s = summary["max_command_gap_ms"].as_f64().expect("gap") / 1e3;
    assert!(
        gap_s < paused_s,
        "a pause is not a gap: {gap_s} s against {paused_s} s paused: {summary}"
    );
    assert_commands_accounted(&summary, 1);
    assert_eq!(summary["episodes_on_request"], 2, "{summary}");

    // The reset episode's successor runs its seed again; the skipped one's
    // runs its own.
    let episodes = summary["episodes"].as_array().expect("episodes");
    let ended: Vec<_> = episodes
        .iter()
        .filter(|e| e["on_request"] == true)
        .collect();
    assert_eq!(ended.len(), 2, "{summary}");
    let next_of = |e: &serde_json::Value| {
        let n = e["episode"].as_u64().expect("number") + 1;
        episodes.iter().find(|o| o["episode"] == n).cloned()
    };
    if let Some(after_reset) = next_of(ended[0]) {
        assert_eq!(after_reset["seed"], ended[0]["seed"], "{summary}");
    }
    if let Some(after_skip) = next_of(ended[1]) {
        assert_ne!(after_skip["seed"], ended[1]["seed"], "{summary}");
    }
    for e in &ended {
        assert_eq!(e["outcome"], "aborted", "{summary}");
    }
    // Neither is recorded: the recorder says why.
    assert!(
        run.log_lines("recorder", "aborted on request").len() >= 2,
        "the recorder's reason"
    );
    run.assert_clean(&summary);

    // With the group gone, control says so instead of pretending.
    let late = control(&run.prefix, "pause");
    assert!(!late.status.success());
    assert!(String::from_utf8_lossy(&late.stderr).contains("no group is running"));
}
