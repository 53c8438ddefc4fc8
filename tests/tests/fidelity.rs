//! `teleop fidelity` as a user runs it: the assist applied offline to
//! held-out episodes of a persona that trained nothing keeps the
//! operator's actions closer at a lower gamma, moves corrupted actions
//! back toward them, and refuses the episodes the model was trained on.

use std::process::Command;

use teleop_integration_tests::{build_binaries, workspace_root};

const MODEL: &str = "tests/models/gripper-pick-place-20hz.safetensors";

fn teleop(args: &[&str]) -> std::process::Output {
    build_binaries();
    Command::new(workspace_root().join("target/release/teleop"))
        .args(args)
        .current_dir(workspace_root())
        .output()
        .expect("teleop")
}

fn path(p: &std::path::Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[test]
fn fidelity_falls_with_gamma_corrupted_actions_are_moved_back_and_training_data_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Held-out episodes: a held-out persona on a tuning seed.
    let profile = dir.path().join("tuning.toml");
    let text = std::fs::read_to_string(workspace_root().join("deploy/profiles/lockstep.toml"))
        .expect("profile")
        .replace("seed = 1\n", "seed = 1000107\n");
    std::fs::write(&profile, text).expect("profile");
    let held_out = dir.path().join("held-out");
    let out = teleop(&[
        "experiment",
        "--profile",
        path(&profile),
        "--operator",
        "held-out",
        "--episodes",
        "3",
        "--dataset",
        path(&held_out),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let results = dir.path().join("fidelity");
    let out = teleop(&[
        "fidelity",
        "--dataset",
        path(&held_out),
        "--model",
        MODEL,
        "--gammas",
        "0.1,0.5,0.75",
        "--out",
        path(&results),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    eprintln!("{}", String::from_utf8_lossy(&out.stdout));
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(results.join("fidelity.json")).expect("fidelity.json"),
    )
    .expect("JSON");
    let rows = json["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 3);
    let f = |r: &serde_json::Value, k: &str| r[k].as_f64().expect(k);
    for r in rows {
        assert!(r["rows"].as_u64() > Some(100), "{r}");
        assert!((-1.0..=1.0).contains(&f(r, "cosine")), "{r}");
        assert!(f(r, "relative_change") >= 0.0, "{r}");
        assert!(r["corrupted_rows"].as_u64() > Some(50), "{r}");
    }
    // Closer to the operator at a lower gamma; and at a high one, random
    // actions are pulled toward the demonstration.
    assert!(f(&rows[0], "cosine") > f(&rows[2], "cosine"), "{rows:?}");
    assert!(
        f(&rows[2], "repaired_cosine") > f(&rows[2], "corrupted_cosine"),
        "{rows:?}"
    );
    assert!(results.join("fidelity.md").is_file());

    // The model's own training episodes are refused, naming the episode.
    let training = dir.path().join("training");
    let out = teleop(&[
        "experiment",
        "--profile",
        "deploy/profiles/lockstep.toml",
        "--episodes",
        "1",
        "--dataset",
        path(&training),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = teleop(&["fidelity", "--dataset", path(&training), "--model", MODEL]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("trained the model"), "{stderr}");
}
