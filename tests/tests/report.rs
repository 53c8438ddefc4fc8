//! `teleop report` in its tiny form, the real binary on the three gripper
//! profiles: interrupted (Ctrl-C) once its first model is written, then run
//! again to the end; it goes on from where it stopped and writes every
//! table and figure. A third run with other sizes on the same directory is
//! refused and changes nothing.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use teleop_integration_tests::{Spawned, build_binaries, workspace_root};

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
        .current_dir(workspace_root());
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
    let mut child = Spawned::start(&mut report_command(&out, "2"));
    let model = out.join("gripper-pick-place/models/bc-skilled.json");
    let start = Instant::now();
    while !model.is_file() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no model was ever trained"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    child.signal(libc::SIGINT);
    let first = child.wait(Duration::from_secs(120));
    let first_err = String::from_utf8_lossy(&first.stderr);
    assert!(!first.status.success(), "{first_err}");
    assert!(first_err.contains("interrupted"), "{first_err}");
    assert!(!out.join("report.md").exists());
    let model_bytes = std::fs::read(out.join("gripper-pick-place/models/bc-skilled.safetensors"))
        .expect("the interrupted run's model");

    // Second run: goes on to the end.
    let second = Spawned::start(&mut report_command(&out, "2")).wait(Duration::from_secs(600));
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

    // Table I's values are its evaluated cells', each recomputed here from
    // the cell's successes and episodes.
    for task in [
        "gripper-pick-place",
        "gripper-articulated",
        "gripper-cube-push",
    ] {
        let row = table_row(&md, "## Table I", task);
        let mut expected = Vec::new();
        for kind in ["bc", "bc-rnn", "dp"] {
            for data in ["skilled", "unskilled"] {
                let cell = out.join(format!("{task}/cells/alone-{kind}-{data}.json"));
                expected.push(match std::fs::read_to_string(&cell) {
                    // A model with no successful episode to learn from is
                    // left untrained: no cell.
                    Err(_) => "-".to_owned(),
                    Ok(text) => success_text(
                        &serde_json::from_str(&text).expect("the cell's JSON"),
                        &cell,
                    ),
                });
            }
        }
        assert_eq!(row, expected, "Table I, {task}:\n{md}");
    }

    // Other sizes on the same directory: refused, nothing changed.
    let before = std::fs::read(out.join("report.md")).expect("report.md");
    let third = Spawned::start(&mut report_command(&out, "3")).wait(Duration::from_secs(60));
    let err = String::from_utf8_lossy(&third.stderr);
    assert!(!third.status.success());
    assert!(err.contains("other arguments"), "{err}");
    assert_eq!(
        std::fs::read(out.join("report.md")).expect("report.md"),
        before
    );
}

/// The cells of `task`'s row in the table under `heading` of `md`.
fn table_row(md: &str, heading: &str, task: &str) -> Vec<String> {
    let section = md
        .split("\n## ")
        .find(|s| s.starts_with(&format!("{}:", heading.trim_start_matches("## "))))
        .unwrap_or_else(|| panic!("{heading} missing:\n{md}"));
    let line = section
        .lines()
        .find(|l| l.starts_with(&format!("| {task} |")))
        .unwrap_or_else(|| panic!("no {task} row under {heading}:\n{section}"));
    line.split('|')
        .map(str::trim)
        .filter(|c| !c.is_empty())
        .skip(1)
        .map(str::to_owned)
        .collect()
}

/// What a table shows for an evaluated cell: its rate and Wilson 95%
/// interval in %, and its episodes, computed from its counts.
fn success_text(cell: &serde_json::Value, path: &Path) -> String {
    let n = cell["episodes"].as_u64().expect("episodes");
    let k = cell["successes"].as_u64().expect("successes");
    assert!(n > 0 && k <= n, "{}: {cell}", path.display());
    let p = k as f64 / n as f64;
    assert_eq!(cell["success_rate"].as_f64(), Some(p), "{}", path.display());
    let (z, nf) = (1.959_963_984_540_054_f64, n as f64);
    let denom = 1.0 + z * z / nf;
    let centre = (p + z * z / (2.0 * nf)) / denom;
    let half = z * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt() / denom;
    let lo = if k == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if k == n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    format!(
        "{:.0}% ({:.0}-{:.0}) n={n}",
        100.0 * p,
        100.0 * lo,
        100.0 * hi
    )
}
