//! `teleop learn` on a tiny budget, through the real process group: a
//! human-only round and one assisted round, interrupted (Ctrl-C) after the
//! first round and run again: it goes on from round 1, keeps round 0's data
//! and model untouched, and reports every round.

use std::process::Command;
use std::time::{Duration, Instant};

use teleop_integration_tests::{Spawned, build_binaries, workspace_root};
use teleop_recorder::Dataset;

fn learn_command(profile: &std::path::Path, out: &std::path::Path) -> Command {
    let mut c = Command::new(workspace_root().join("target/release/teleop"));
    c.arg("learn")
        .arg("--profile")
        .arg(profile)
        .arg("--out")
        .arg(out)
        .args([
            "--human-episodes",
            "3",
            "--round-episodes",
            "2",
            "--gammas",
            "0.25",
            "--validation-episodes",
            "2",
            "--eval-episodes",
            "2",
            "--epochs",
            "5",
        ])
        .current_dir(workspace_root());
    c
}

#[test]
fn learn_runs_every_round_and_resumes_after_an_interruption() {
    build_binaries();
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(workspace_root().join("deploy/profiles/lockstep.toml"))
        .expect("profile");
    let profile = dir.path().join("learn.toml");
    let runs = dir.path().join("runs");
    std::fs::write(
        &profile,
        format!("{text}\n[logging]\nruns-dir = \"{}\"\n", runs.display()),
    )
    .expect("writing the profile");
    let out = dir.path().join("learn");

    // First run: interrupted once round 0 is done.
    let mut child = Spawned::start(&mut learn_command(&profile, &out));
    let round0 = out.join("round-0/report.json");
    let start = Instant::now();
    while !round0.is_file() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "round 0 never finished"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    child.signal(libc::SIGINT);
    let first = child.wait(Duration::from_secs(120));
    let model0 = out.join("round-0/model.safetensors");
    let model0_bytes = std::fs::read(&model0).expect("round 0's model");
    let first_err = String::from_utf8_lossy(&first.stderr);
    if !out.join("round-1/report.json").is_file() {
        assert!(!first.status.success(), "{first_err}");
    }

    // Second run: goes on after round 0, to the end.
    let second = Spawned::start(&mut learn_command(&profile, &out)).wait(Duration::from_secs(180));
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(second.status.success(), "{err}");
    assert!(err.contains("done earlier"), "{err}");
    assert_eq!(
        std::fs::read(&model0).expect("model"),
        model0_bytes,
        "round 0 kept"
    );
    let table = String::from_utf8_lossy(&second.stdout);
    assert!(
        table.contains("| 0 | 0.00 |") && table.contains("| 1 |"),
        "{table}"
    );

    let reports: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("learn.json")).expect("learn.json"))
            .expect("JSON");
    let rounds = reports.as_array().expect("rounds");
    assert_eq!(rounds.len(), 2);
    assert_eq!(rounds[0]["gamma"], 0.0);
    assert_eq!(rounds[0]["collected"], 3);
    assert_eq!(rounds[1]["collected"], 2);
    // Gamma went to 0.25, or was held at 0 with the reason.
    let g1 = rounds[1]["gamma"].as_f64().expect("gamma");
    assert!(
        (g1 - 0.25).abs() < 1e-6 || (g1 == 0.0 && rounds[1]["held_back"].is_string()),
        "{}",
        rounds[1]
    );
    for (k, r) in rounds.iter().enumerate() {
        let data = Dataset::open(&out.join(format!("round-{k}/data"))).expect("dataset");
        assert_eq!(
            data.len() as u64,
            r["collected"].as_u64().expect("n"),
            "round {k}"
        );
        assert!(out.join(format!("round-{k}/model.safetensors")).is_file());
        assert_eq!(r["assisted"]["episodes"], 2);
        assert_eq!(r["autonomous"]["mode"], "autonomous");
        // What collecting cost per success, from the round's own episodes.
        let cost = &r["collection"]["seconds_per_success"];
        if r["collected_successes"].as_u64() > Some(0) {
            let rate = 1.0 / data.load_all().expect("episodes")[0].meta.rate_hz;
            assert!(cost.as_f64().is_some_and(|s| s > rate), "round {k}: {r}");
        } else {
            assert!(cost.is_null(), "round {k}: {r}");
        }
    }
    // The second round trained on the successes of both.
    assert!(
        rounds[1]["training_episodes"].as_u64() >= rounds[0]["training_episodes"].as_u64(),
        "{reports}"
    );
    assert!(out.join("learn.md").is_file());
    assert!(out.join("learning.png").is_file(), "the learning curve");
}
