//! `teleop report` in its tiny form, the real binary on the three gripper
//! profiles: interrupted (Ctrl-C) once its first model is written, then run
//! again to the end; it goes on from where it stopped and writes every
//! table and figure. A third run with other sizes on the same directory is
//! refused and changes nothing.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use teleop_integration_tests::{build_binaries, wait_bounded, workspace_root};

fn report_command(out: &Path, demos: &str) -> Command {
    let mut c = Command::new(workspace_root().join("target/release/teleop"));
    c.arg("report")
        .arg("--out")
        .arg(out)
        .args([
            "--demos",
            demos,
            "--eval-episodes",
            "2",
            "--base-episodes",
            "2",
            "--extra-episodes",
            "2",
            "--epochs",
            "1",
        ])
        .current_dir(workspace_root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

fn is_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[1..4], b"PNG", "{} is a PNG", path.display());
    assert!(bytes.len() > 5_000, "{} is a drawn figure", path.display());
}

#[test]
fn the_tiny_report_writes_every_table_and_figure_and_resumes() {
    build_binaries();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("report");

    // First run: interrupted once a model exists.
    let child = report_command(&out, "2").spawn().expect("teleop report");
    let model = out.join("gripper-pick-place/models/bc-skilled.json");
    let start = Instant::now();
    while !model.is_file() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no model was ever trained"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // SAFETY: signalling our own child by pid.
    assert_eq!(
        unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) },
        0
    );
    let first = wait_bounded(child, Duration::from_secs(120));
    let first_err = String::from_utf8_lossy(&first.stderr);
    assert!(!first.status.success(), "{first_err}");
    assert!(first_err.contains("interrupted"), "{first_err}");
    assert!(!out.join("report.md").exists());
    let model_bytes = std::fs::read(out.join("gripper-pick-place/models/bc-skilled.safetensors"))
        .expect("the interrupted run's model");

    // Second run: goes on to the end.
    let second = wait_bounded(
        report_command(&out, "2").spawn().expect("teleop report"),
        Duration::from_secs(600),
    );
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(second.status.success(), "{err}");
    assert!(err.contains("done earlier"), "it went on: {err}");
    assert_eq!(
        std::fs::read(out.join("gripper-pick-place/models/bc-skilled.safetensors")).expect("model"),
        model_bytes,
        "a finished model is not trained again"
    );

    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    for section in [
        "## Table I",
        "## Table II",
        "## Table III",
        "## Fig. 1",
        "## Fig. 4",
        "## Assisted against human-only collection",
        "## Data and training",
        "![Fig. 1](fig1.png)",
        "![Fig. 4](fig4.png)",
    ] {
        assert!(md.contains(section), "{section} missing:\n{md}");
    }
    for row in ["| 10H |", "| 10H+30H |", "| 10H+30S |", "| 0.3 |"] {
        assert!(md.contains(row), "{row} missing:\n{md}");
    }
    for task in [
        "gripper-pick-place",
        "gripper-articulated",
        "gripper-cube-push",
    ] {
        assert!(md.contains(&format!("| {task} |")), "{task} missing:\n{md}");
    }
    for png in ["fig1.png", "fig4.png", "collection.png"] {
        is_png(&out.join(png));
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("json"))
            .expect("report.json parses");
    let tasks = json["tasks"].as_array().expect("tasks");
    assert_eq!(tasks.len(), 3);
    for t in tasks {
        let cells = t["cells"].as_object().expect("cells");
        for (name, c) in cells {
            assert_eq!(c["episodes"], 2, "{name}");
        }
        // Every model alone, and the shared cells of Fig. 1 with their
        // alignment over the episode.
        let shared = &cells["unskilled-dp-skilled-g0.5"];
        assert_eq!(
            shared["alignment_by_tenth"].as_array().map(Vec::len),
            Some(10)
        );
        assert!(cells.contains_key("alone-bc-rnn-unskilled"));
    }

    // Other sizes on the same directory: refused, nothing changed.
    let before = std::fs::read(out.join("report.md")).expect("report.md");
    let third = wait_bounded(
        report_command(&out, "3").spawn().expect("teleop report"),
        Duration::from_secs(60),
    );
    let err = String::from_utf8_lossy(&third.stderr);
    assert!(!third.status.success());
    assert!(err.contains("other arguments"), "{err}");
    assert_eq!(
        std::fs::read(out.join("report.md")).expect("report.md"),
        before
    );
}
