//! The short chaos run through the deploy script, under both of the
//! issue's profiles: each service SIGKILLed once and stalled once
//! (SIGSTOP for 0.5-2 s, then SIGCONT) at seeded moments. Every service
//! must come back, no file may be corrupt, every episode the driver
//! completed must be written (a driver kill aborts its episode: that one
//! is not completed), and no recorded command may be non-finite or outside
//! the limits. Episodes time out after 8 s
//! ([`chaos::EPISODE_TIMEOUT_S`]). The soak (`teleop-chaos`) runs the same code 20 kills per service long.
//! Two more runs kill in a rotation (issue 30's pattern, with and without
//! the assist): 20 kills 2.5 s apart, the recorder every other one, and
//! every completed episode must be on disk, counted once.

use std::process::Stdio;
use std::sync::Mutex;
use std::time::Duration;

use teleop_integration_tests::chaos::{self, CASES, Case, Plan, Soak};
use teleop_integration_tests::{Run, trained_model};
use teleop_profile::Profile;

/// One test's groups at a time: more would share the 2 cores CI has.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// The run (its directory lives as long as it), what the chaos did and
/// found, and the run's summary.
fn chaos_run(case: &Case, tag: &str, plan: &Plan) -> (Run, chaos::Outcome, serde_json::Value) {
    let run = Run::new(tag);
    let model = case
        .assist
        .then(|| trained_model(run.dir.path(), case.rate_hz));
    let profile_path = case.write_profile(run.dir.path()).expect("profile");
    let args = case.args(model.as_deref());
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut group = run.command(profile_path.to_str().expect("utf-8 path"), &args);
    group.stdout(Stdio::null()).stderr(Stdio::null());
    let runs_dir = run.runs_dir();
    let dataset = run.dataset();
    let soak = Soak {
        prefix: &run.prefix,
        runs_dir: &runs_dir,
        dataset: &dataset,
        plan,
        episode_within: Duration::from_secs(90),
    };
    let outcome = chaos::run(group, &soak, |i, e| eprintln!("{i}: {e:?}"))
        .unwrap_or_else(|e| panic!("{}: {e}", case.name));
    let report = &outcome.report;
    eprintln!("{}: {:?}\n{report}", case.name, outcome.injected);
    assert_eq!(report.violations(), Vec::<String>::new(), "{report}");
    let summary = run.summary();
    run.assert_clean(&summary);
    // What the summary says is what is on disk: no episode counted twice
    // (a restarted recorder skips what an earlier one wrote) or lost.
    assert_eq!(summary["episodes_written"], report.written, "{summary}");
    assert_eq!(summary["episodes_discarded"], 0, "{summary}");
    (run, outcome, summary)
}

/// Every service killed and stalled once.
fn shuffled(case: &Case, tag: &str, seed: u64) {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (_run, outcome, _) = chaos_run(case, tag, &Plan::short(seed));
    let report = &outcome.report;
    // The run did what the plan said and the checks saw real data.
    let services =
        chaos::victims(&Profile::load(&outcome.run_dir.join("profile.toml")).expect("profile"));
    assert_eq!(outcome.injected.kills.len(), services.len());
    assert_eq!(outcome.injected.stalls.len(), services.len());
    assert!(report.completed >= 2 && report.rows > 100, "{report}");
    // The operator's and ik-blend's outages were held, not lost.
    assert!(report.held_rows > 0, "{report}");
}

/// Issue 30's pattern: 20 kills 2.5 s apart, the recorder every other one.
fn rotation(case: &Case, tag: &str) {
    let (_run, outcome, _) = chaos_run(case, tag, &Plan::rotation());
    let report = &outcome.report;
    assert_eq!(outcome.injected.kills.values().sum::<u64>(), 20);
    assert_eq!(outcome.injected.kills.get("recorder"), Some(&10));
    assert!(report.completed >= 3, "{report}");
    assert_eq!(report.completed, report.written, "{report}");
}

#[test]
fn chaos_at_100hz_loses_no_completed_episode() {
    shuffled(&CASES[0], "ch100", 0xc4a05);
}

#[test]
fn chaos_at_20hz_with_the_assist_loses_no_completed_episode() {
    shuffled(&CASES[1], "ch20", 0xc4a06);
}

/// Both rotations at once: two 20 Hz groups take a fraction of the 2
/// cores, and the minute each lasts is spent once.
#[test]
fn the_recorder_killed_every_five_seconds_loses_no_completed_episode_with_or_without_the_assist() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let assisted = std::thread::spawn(|| rotation(&CASES[1], "chrota"));
    rotation(&CASES[2], "chrot");
    assisted.join().expect("the rotation with the assist");
}
