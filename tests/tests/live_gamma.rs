//! Changing gamma while the group runs: `teleop set-gamma` reaches ik-blend,
//! which starts asking the agent from its next tick.

use std::process::Command;
use std::time::Duration;

use teleop_integration_tests::{Run, trained_model, workspace_root};

#[test]
fn gamma_raised_while_running_hands_commands_to_the_agent() {
    let scratch = tempfile::tempdir().expect("temporary directory");
    let model = trained_model(scratch.path(), 100);
    let profile = scratch.path().join("live.toml");
    std::fs::write(
        &profile,
        format!(
            "task = \"gripper-pick-place\"\nseed = 5\n[clock]\nmode = \"fixed-rate\"\nrate-hz = 100\n\
             [agent]\ngamma = 0.0\nassist-deadline-ms = 5\nmodel = {:?}\n",
            model.to_str().expect("utf-8 path")
        ),
    )
    .expect("profile");
    let run = Run::new("live_gamma");
    let child = run.spawn(
        profile.to_str().expect("utf-8 path"),
        &["--episodes", "0", "--duration-s", "4"],
    );
    // Human-only for about two seconds, then the agent takes a share.
    std::thread::sleep(Duration::from_secs(2));
    let set = Command::new(workspace_root().join("target/release/teleop"))
        .args(["set-gamma", "--prefix", &run.prefix, "0.5"])
        .output()
        .expect("teleop set-gamma");
    assert!(
        set.status.success(),
        "{}",
        String::from_utf8_lossy(&set.stderr)
    );
    let out = child.wait(Duration::from_secs(60));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let summary = run.summary();
    let count = |key: &str| summary["command_sources"][key].as_u64().unwrap_or(0);
    assert!(
        count("human") > 50,
        "human-only before the change: {summary}"
    );
    assert!(
        count("shared") > 50,
        "shared commands after the change: {summary}"
    );
    run.assert_clean(&summary);

    assert!(
        String::from_utf8_lossy(&set.stderr).contains("in force"),
        "{}",
        String::from_utf8_lossy(&set.stderr)
    );

    // With the group gone, set-gamma says so instead of pretending.
    let late = Command::new(workspace_root().join("target/release/teleop"))
        .args(["set-gamma", "--prefix", &run.prefix, "0.5"])
        .output()
        .expect("teleop set-gamma");
    assert!(!late.status.success());
    assert!(String::from_utf8_lossy(&late.stderr).contains("no group is running"));
}
