//! Stopping the group: SIGTERM to the launcher in the middle of a
//! fixed-rate run stops every process and leaves nothing behind; a broken
//! profile is refused before anything starts, with the field named.

use std::time::{Duration, Instant};

use teleop_integration_tests::Run;

#[test]
fn sigterm_stops_every_process_and_cleans_shared_memory() {
    let run = Run::new("sigterm");
    let mut child = run.spawn(
        "deploy/profiles/default.toml",
        &["--rate-hz", "100", "--episodes", "0", "--no-agent"],
    );
    // Let it tick for a while: the summary must show a live loop.
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(50));
    }
    child.signal(libc::SIGTERM);
    let out = child.wait(Duration::from_secs(20));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = run.summary();
    assert_eq!(summary["ended"], "interrupted", "{summary}");
    let ticks = summary["ticks"].as_u64().expect("ticks");
    assert!(ticks > 100, "a 100 Hz loop ran for ~3 s: {ticks} ticks");
    run.assert_clean(&summary);
}

#[test]
fn a_broken_profile_is_refused_with_the_field_named() {
    let run = Run::new("broken");
    let profile = run.dir.path().join("broken.toml");
    for (text, field) in [
        ("[clock]\nrate-hz = 0\n", "clock.rate-hz"),
        ("[operatr]\nprofile = \"skilled\"\n", "operatr"),
        ("[agent]\ngamma = \"high\"\n", "gamma"),
        ("seed = 1\nseed = 2\n", "seed"),
    ] {
        std::fs::write(&profile, text).expect("write profile");
        let out = run.run(
            profile.to_str().expect("utf-8 path"),
            &[],
            Duration::from_secs(30),
        );
        assert!(!out.status.success(), "{text} must be refused");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains(field),
            "{text}: error does not name {field}: {stderr}"
        );
        assert!(
            !run.runs_dir().exists(),
            "nothing may start for a broken profile"
        );
    }
}

#[test]
fn a_pipeline_that_never_connects_ends_the_run_saying_what_is_missing() {
    // An external operator that never comes: the clock gives up after
    // clock.ready-timeout-s, and the run fails with nothing left behind.
    let run = Run::new("noready");
    let profile = run.dir.path().join("external.toml");
    std::fs::write(
        &profile,
        "task = \"gripper-pick-place\"\nseed = 5\n\
         [clock]\nmode = \"lockstep\"\nrate-hz = 20\nready-timeout-s = 2\n\
         [recorder]\nenabled = false\n[operator]\nsource = \"external\"\n",
    )
    .expect("profile");
    let out = run.run(
        profile.to_str().expect("utf-8 path"),
        &[],
        Duration::from_secs(60),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("not connected within 2 s")
            && stderr.contains("the operator is a program outside the group"),
        "{stderr}"
    );
    let summary = run.summary();
    let ended = summary["ended"].as_str().unwrap_or_default();
    assert!(ended.starts_with("failed: clock"), "{summary}");
    assert_eq!(summary["ticks"], 0, "{summary}");
    run.assert_clean(&summary);
}
