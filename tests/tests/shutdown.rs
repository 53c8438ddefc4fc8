//! Stopping the group: SIGTERM to the launcher in the middle of a
//! fixed-rate run stops every process and leaves nothing behind; a broken
//! profile is refused before anything starts, with the field named.

use std::process::Stdio;
use std::time::{Duration, Instant};

use teleop_integration_tests::{Run, wait_bounded};

#[test]
fn sigterm_stops_every_process_and_cleans_shared_memory() {
    let run = Run::new("sigterm");
    let child = run
        .command(
            "deploy/profiles/default.toml",
            &["--rate-hz", "100", "--episodes", "0", "--no-agent"],
        )
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("deploy/run.sh");
    // Let it tick for a while: the summary must show a live loop.
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(50));
    }
    // SAFETY: signalling our own child (the launcher: run.sh execs it).
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let out = wait_bounded(child, Duration::from_secs(20));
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
