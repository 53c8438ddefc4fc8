//! The live driver swap through the deploy script: the group runs on the
//! hardware driver against the robot emulator over UDP, is swapped to the
//! simulated driver (by two `teleop swap-driver` calls at once) and back
//! while the operator keeps going. Only the driver is replaced; the gap
//! between commands stays a few ticks; every episode recorded is complete,
//! and says which driver ran it.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use teleop_integration_tests::{
    Run, STALL_PERIODS, Spawned, assert_success, hardware_profile, max_gap_periods, workspace_root,
};
use teleop_recorder::Dataset;

/// The group's rate.
const RATE_HZ: f64 = 20.0;
/// A swap stops one driver and starts another (a process start, its ports,
/// the emulator's handshake): a stall is five times a loop's.
const SWAP_STALL_PERIODS: f64 = 5.0 * STALL_PERIODS;

/// Episodes written so far, with the driver each ran on.
fn drivers_written(dataset: &Path) -> Vec<String> {
    Dataset::open(dataset)
        .and_then(|d| d.load_all())
        .map(|r| r.into_iter().map(|e| e.meta.driver).collect())
        .unwrap_or_default()
}

/// Waits until an episode on `driver` is written after the first `after`.
fn wait_for_episode_on(dataset: &Path, driver: &str, after: usize) -> usize {
    let start = Instant::now();
    loop {
        let written = drivers_written(dataset);
        if written.iter().skip(after).any(|d| d == driver) {
            return written.len();
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no {driver} episode written after the first {after}: {written:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn swap_command(prefix: &str, to: &str) -> Command {
    let mut c = Command::new(workspace_root().join("target/release/teleop"));
    c.args(["swap-driver", "--prefix", prefix, to]);
    c
}

fn swap(prefix: &str, to: &str) {
    let out = swap_command(prefix, to)
        .output()
        .expect("teleop swap-driver");
    assert_success(&out);
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(text.contains(&format!("{to} driver running")), "{text}");
}

/// Two `teleop swap-driver` calls at once: each is either served, refused
/// at once because the other is in progress (before the served one has
/// finished), or, asked after the other's swap, refused as already
/// running; at least one is served, and the group swaps once.
fn swap_twice_at_once(prefix: &str, to: &str) {
    let calls: Vec<_> = (0..2)
        .map(|_| {
            let started = Instant::now();
            let child = Spawned::start(&mut swap_command(prefix, to));
            (started, child)
        })
        .collect();
    let mut served = Vec::new();
    let mut refused = Vec::new();
    for (started, child) in calls {
        let out = child.wait(Duration::from_secs(60));
        let took = started.elapsed();
        let text = String::from_utf8_lossy(&out.stderr);
        eprintln!("swap-driver after {took:?}: {}", text.trim());
        if out.status.success() {
            assert!(text.contains(&format!("{to} driver running")), "{text}");
            served.push(took);
        } else if text.contains("already running") {
            // Asked after the other call's swap was done.
        } else {
            assert!(text.contains("is swapping the driver"), "{text}");
            refused.push(took);
        }
    }
    assert!(!served.is_empty(), "neither call was served");
    // Refused at once: it did not wait for the swap it was refused for.
    for took in refused {
        assert!(
            took < served[0],
            "refused after {took:?}, served in {served:?}"
        );
    }
}

#[test]
fn the_driver_is_swapped_to_sim_and_back_while_the_rest_keeps_running() {
    let run = Run::new("swap");
    let profile = hardware_profile(run.dir.path());
    let rate = RATE_HZ.to_string();
    let mut child = run.spawn(&profile, &["--rate-hz", &rate, "--episodes", "0"]);
    let dataset = run.dataset();

    let n = wait_for_episode_on(&dataset, "hardware", 0);
    swap_twice_at_once(&run.prefix, "sim");
    let n = wait_for_episode_on(&dataset, "sim", n);
    swap(&run.prefix, "hardware");
    wait_for_episode_on(&dataset, "hardware", n);
    // A swap to the running kind is refused, not "confirmed" by the old
    // driver's observations.
    let same = swap_command(&run.prefix, "hardware")
        .output()
        .expect("teleop swap-driver");
    let text = String::from_utf8_lossy(&same.stderr);
    assert!(
        !same.status.success() && text.contains("hardware driver is already running"),
        "{text}"
    );
    child.signal(libc::SIGINT);
    let out = child.wait(Duration::from_secs(30));
    assert_success(&out);
    let summary = run.summary();
    eprintln!("summary: {summary}");
    assert_eq!(summary["ended"], "interrupted", "{summary}");

    // Two swaps, each with a measured gap short of a stall (the gap's
    // figures are the pipeline bench's).
    let swaps = summary["swaps"].as_array().expect("swaps");
    assert_eq!(swaps.len(), 2, "{summary}");
    assert_eq!(
        (&swaps[0]["to"], &swaps[1]["to"]),
        (&"sim".into(), &"hardware".into())
    );
    for s in swaps {
        let gap = s["gap_ms"].as_f64().expect("a command came after the swap");
        let periods = gap * RATE_HZ / 1e3;
        eprintln!(
            "swap {} -> {}: gap {periods:.1} periods",
            s["from"], s["to"]
        );
        assert!(
            gap > 0.0 && periods < SWAP_STALL_PERIODS,
            "swap gap {periods:.1} periods"
        );
    }
    assert!(
        max_gap_periods(&summary, RATE_HZ) < SWAP_STALL_PERIODS,
        "{summary}"
    );

    // No service restarted; only the driver slot had new processes (the
    // two swaps), every other service kept its one process.
    for s in summary["services"].as_array().expect("services") {
        assert_eq!(s["restarts"], 0, "{s}");
    }
    let services = summary["services"].as_array().map_or(0, Vec::len);
    let pids = summary["service_pids"].as_array().map_or(0, Vec::len);
    assert_eq!(pids, services + 2, "{summary}");

    // Every episode on disk is complete and says which driver ran it; an
    // episode a swap cut short was aborted, not written.
    let records = Dataset::open(&dataset)
        .expect("dataset")
        .load_all()
        .expect("every episode file reads back");
    let episodes = summary["episodes"].as_array().expect("episodes");
    for r in &records {
        let e = episodes
            .iter()
            .find(|e| e["episode"] == r.meta.episode)
            .expect("written episode in the summary");
        assert_ne!(e["outcome"], "aborted");
        assert_eq!(e["steps"], r.len() as u64);
        assert!(r.ticks.windows(2).all(|w| w[1] == w[0] + 1));
    }
    let drivers: Vec<&str> = records.iter().map(|r| r.meta.driver.as_str()).collect();
    assert!(
        drivers.contains(&"sim") && drivers.contains(&"hardware"),
        "{drivers:?}"
    );
    run.assert_clean(&summary);
}
