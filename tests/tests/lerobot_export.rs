//! `teleop dataset export --format lerobot` read by pyarrow as LeRobot
//! reads it: schema, lengths and every value against the source episodes
//! (tests/python/check_lerobot_export.py, in the test venv), the robot's
//! state as `observation.state` and the scene's fields as
//! `observation.environment_state`; then a dataset of LeRobot's columns
//! only is refused (no task observation), and one whose state is the task
//! observation, as another tool writes it, imported back with `--task`.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::{Value, json};
use teleop_dataset::Dataset;
use teleop_integration_tests::{build_binaries, test_python, workspace_root};

fn teleop(args: &[&str]) -> Output {
    Command::new(workspace_root().join("target/release/teleop"))
        .args(args)
        .output()
        .expect("running teleop (cargo build --release --bins)")
}

fn path(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// `teleop dataset import ARGS` fails saying `reason` and writes nothing
/// at `out`.
fn refused_import(args: &[&str], reason: &str, out: &Path) {
    let refused = teleop(&[&["dataset", "import"], args].concat());
    let said = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success(), "{said}");
    assert!(said.contains(reason), "{said}");
    assert!(!out.exists(), "a refused import wrote {}", out.display());
}

/// What the Python check compares the export against, from our files.
fn expected(dataset: &Path) -> Value {
    let episodes = Dataset::open(dataset)
        .and_then(|d| d.load_all())
        .expect("reading the source episodes");
    let rows = |flat: &[f32], width: usize| -> Vec<Vec<f64>> {
        flat.chunks(width)
            .map(|r| r.iter().map(|&x| f64::from(x)).collect())
            .collect()
    };
    let first = &episodes[0];
    json!({
        "fps": first.meta.rate_hz,
        "observation_dim": first.observation_dim,
        "action_dim": first.action_dim,
        "robot_state_dim": first.robot_state_dim,
        "instruction": "Pick up the cube and place it in the container.",
        "episodes": episodes.iter().map(|e| json!({
            "length": e.len(),
            "seed": e.meta.seed,
            "outcome": e.meta.outcome,
            "gamma": f64::from(e.meta.gamma),
            "ticks": e.ticks,
            "observations": rows(&e.observations, e.observation_dim),
            "robot_states": rows(&e.robot_states, e.robot_state_dim),
            "commands": rows(&e.commands, e.action_dim),
            "human_actions": rows(&e.human_actions, e.action_dim),
            "command_sources": e.command_sources,
            "gaps": e.gaps,
            "stamps": e.stamps.chunks(8).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

#[test]
fn pyarrow_reads_the_export_as_lerobot_and_a_foreign_dataset_imports() {
    // Before anything runs: a missing venv fails here, in one line.
    let python = test_python();
    build_binaries();
    let dir = tempfile::tempdir().expect("temporary directory");
    let demos = dir.path().join("demos");
    let collect = teleop(&[
        "experiment",
        "--profile",
        path(&workspace_root().join("deploy/profiles/lockstep.toml")),
        "--episodes",
        "3",
        "--dataset",
        path(&demos),
    ]);
    assert!(collect.status.success(), "{collect:?}");

    let out = dir.path().join("lerobot");
    let export = teleop(&[
        "dataset",
        "export",
        "--format",
        "lerobot",
        "--dataset",
        path(&demos),
        path(&out),
    ]);
    let said = String::from_utf8_lossy(&export.stderr);
    assert!(export.status.success(), "{said}");
    assert!(
        said.contains("LeRobot v3.0 dataset of 3 episodes"),
        "{said}"
    );

    let want = dir.path().join("expected.json");
    std::fs::write(&want, expected(&demos).to_string()).expect("writing expected.json");
    let foreign = dir.path().join("foreign");
    let check = Command::new(&python)
        .arg(workspace_root().join("tests/python/check_lerobot_export.py"))
        .args([path(&out), path(&want), path(&foreign)])
        .output()
        .expect("running the Python check");
    assert!(
        check.status.success(),
        "{}{}",
        String::from_utf8_lossy(&check.stdout),
        String::from_utf8_lossy(&check.stderr)
    );

    // LeRobot's columns only: its robot state and scene fields are not the
    // task observation our agents read, and the import says so.
    let lerobot_only = dir.path().join("foreign-lerobot-only");
    let back = dir.path().join("back");
    refused_import(
        &[
            "--task",
            "gripper-pick-place",
            "--dataset",
            path(&back),
            path(&lerobot_only),
        ],
        "observation.state has 8 values per frame, not the 27",
        &back,
    );

    // Another tool's dataset whose state is our task observation, its task
    // in words we do not know: refused without --task, imported with it.
    refused_import(
        &["--dataset", path(&back), path(&foreign)],
        "\"stack the blocks\" is none of ours",
        &back,
    );
    let imported = teleop(&[
        "dataset",
        "import",
        "--task",
        "gripper-pick-place",
        "--dataset",
        path(&back),
        path(&foreign),
    ]);
    let said = String::from_utf8_lossy(&imported.stderr);
    assert!(imported.status.success(), "{said}");
    assert!(said.contains("filled with defaults"), "{said}");
    let source = Dataset::open(&demos)
        .and_then(|d| d.load_all())
        .expect("source");
    let got = Dataset::open(&back)
        .and_then(|d| d.load_all())
        .expect("imported");
    assert_eq!(got.len(), source.len());
    for (g, s) in got.iter().zip(&source) {
        assert_eq!(g.observations, s.observations);
        assert_eq!(g.commands, s.commands);
        // No human action in the foreign file: it is the action.
        assert_eq!(g.human_actions, s.commands);
        assert_eq!(g.meta.task, "gripper-pick-place");
        assert_eq!(g.meta.rate_hz, s.meta.rate_hz);
    }
}
