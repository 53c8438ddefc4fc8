//! The assist process through the deploy script: a small agent trained in
//! the test from a short recorded run drives the shared commands; killing
//! the assist mid-run leaves the run going on human-only control until the
//! launcher has restarted it, noted in the summary, with nothing left
//! behind.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use shared_types::CommandSource;
use teleop_integration_tests::{Run, assert_success, service_pid, trained_model};
use teleop_recorder::Dataset;

const EPISODES: u64 = 3;

fn write_profile(dir: &Path, model: &Path, episodes: u64) -> PathBuf {
    let text = format!(
        "task = \"gripper-pick-place\"\nseed = 4\nepisodes = {episodes}\n\n\
         [clock]\nmode = \"lockstep\"\nrate-hz = 20\n\n\
         [driver]\nepisode-timeout-s = 10\n\n\
         [agent]\ngamma = 0.5\nassist-deadline-ms = 200\nmodel = {:?}\n",
        model.to_str().expect("utf-8 path")
    );
    let path = dir.join("assist.toml");
    std::fs::write(&path, text).expect("writing the profile");
    path
}

fn sources(summary: &serde_json::Value, key: &str) -> u64 {
    summary["command_sources"][key].as_u64().unwrap_or(0)
}

#[test]
fn the_agent_shares_control_and_its_loss_falls_back_to_the_human_until_restarted() {
    let models = tempfile::tempdir().expect("temporary directory");
    let model = trained_model(models.path(), 20);

    // 1. With the assist: commands made from the agent.
    let run = Run::new("assist_on");
    let profile = write_profile(run.dir.path(), &model, EPISODES);
    let out = run.run(
        profile.to_str().expect("utf-8 path"),
        &[],
        Duration::from_secs(60),
    );
    assert_success(&out);
    let summary = run.summary();
    eprintln!("assist on: {summary}");
    assert_eq!(summary["ended"], "completed", "{summary}");
    assert_eq!(summary["assist"], true, "{summary}");
    assert!(summary["assist_lost_at_s"].is_null(), "{summary}");
    assert_eq!(
        summary["episodes"].as_array().map(Vec::len),
        Some(EPISODES as usize),
        "{summary}"
    );
    assert!(sources(&summary, "shared") > 0, "{summary}");
    run.assert_clean(&summary);
    let records = Dataset::open(&run.dataset())
        .expect("dataset")
        .load_all()
        .expect("episodes");
    assert_eq!(records.len() as u64, EPISODES);
    assert!(
        records
            .iter()
            .flat_map(|r| &r.command_sources)
            .any(|s| *s == CommandSource::Shared as u32),
        "no shared command recorded"
    );

    // 2. SIGKILL the assist once the first episode is written.
    let episodes = 8;
    let run = Run::new("assist_kill");
    let profile = write_profile(run.dir.path(), &model, episodes);
    let child = run.spawn(profile.to_str().expect("utf-8 path"), &[]);
    let start = Instant::now();
    let pid = loop {
        let written = Dataset::open(&run.dataset()).map_or(0, |d| d.len());
        if written >= 1
            && let Some(pid) = service_pid(&run.prefix, "teleop-assist")
        {
            break pid;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no assist process or no episode written"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    // SAFETY: signalling the assist process of our own run, by pid.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let out = child.wait(Duration::from_secs(60));
    assert_success(&out);
    let summary = run.summary();
    eprintln!("assist killed: {summary}");
    assert_eq!(summary["ended"], "completed", "{summary}");
    assert_eq!(
        summary["episodes"].as_array().map(Vec::len),
        Some(episodes as usize),
        "{summary}"
    );
    assert!(
        summary["assist_lost_at_s"].as_f64().is_some(),
        "the summary notes the lost assist: {summary}"
    );
    assert!(sources(&summary, "shared") > 0, "{summary}");
    assert!(
        sources(&summary, "human") + sources(&summary, "fallback_human") > 0,
        "{summary}"
    );
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(report.contains("assist lost at"), "{report}");
    run.assert_clean(&summary);
    let records = Dataset::open(&run.dataset())
        .expect("dataset")
        .load_all()
        .expect("episodes");
    assert_eq!(records.len() as u64, episodes);
    let assist = summary["services"]
        .as_array()
        .and_then(|s| s.iter().find(|s| s["name"] == "assist"))
        .expect("the assist's record");
    assert_eq!(assist["restarts"], 1, "{summary}");
    assert_eq!(
        assist["recovery_ms"].as_array().map(Vec::len),
        Some(1),
        "{summary}"
    );
    // Once restarted, the agent shares control again: the episodes after
    // the first two (the kill came once one was written) have shared
    // commands.
    assert!(
        records
            .iter()
            .skip(3)
            .any(|r| r.command_sources.contains(&(CommandSource::Shared as u32))),
        "no shared command after the restart"
    );
}
