//! Every binary's command line, as a new user meets it: `--help` and
//! `--version` print and exit 0, a user error is one clear line and a
//! non-zero exit, with no backtrace even under `RUST_BACKTRACE=1`.

use std::process::{Command, Output};

use teleop_integration_tests::workspace_root;

/// Every binary the workspace builds.
const BINARIES: [&str; 17] = [
    "teleop",
    "teleop-clock",
    "teleop-driver-sim",
    "teleop-driver-hw",
    "teleop-operator",
    "teleop-ik-blend",
    "teleop-assist",
    "teleop-recorder",
    "teleop-console",
    "teleop-robot-emulator",
    "teleop-train",
    "teleop-experiment",
    "teleop-bench-pipeline",
    "teleop-bench-ipc",
    "teleop-chaos",
    "teleop-dataset",
    "teleop-py-mirrors",
];

fn run(binary: &str, args: &[&str]) -> Output {
    Command::new(workspace_root().join("target/release").join(binary))
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap_or_else(|e| panic!("{binary}: {e} (cargo build --release --bins)"))
}

#[test]
fn help_and_version_work_everywhere() {
    for binary in BINARIES {
        let help = run(binary, &["--help"]);
        let text = String::from_utf8_lossy(&help.stdout);
        assert!(help.status.success(), "{binary} --help: {help:?}");
        assert!(text.contains("Usage:"), "{binary} --help: {text}");
        let version = run(binary, &["--version"]);
        assert!(version.status.success(), "{binary} --version");
        assert_eq!(
            String::from_utf8_lossy(&version.stdout).trim(),
            format!("{binary} {}", env!("CARGO_PKG_VERSION")),
            "{binary} --version"
        );
    }
    // Each job is a subcommand of the front door.
    let help = String::from_utf8_lossy(&run("teleop", &["--help"]).stdout).to_string();
    for job in [
        "run",
        "check",
        "set-gamma",
        "swap-driver",
        "control",
        "train",
        "eval",
        "learn",
        "report",
        "experiment",
        "bench",
        "dataset",
    ] {
        assert!(help.contains(&format!("  {job} ")), "teleop {job}: {help}");
    }
}

#[test]
fn user_errors_are_one_clear_line_without_a_backtrace() {
    let missing = workspace_root().join("no-such-profile.toml");
    let missing = missing.to_str().expect("utf-8 path");
    for (binary, args, says) in [
        (
            "teleop",
            &["run", "--profile", missing][..],
            "cannot read profile",
        ),
        (
            "teleop",
            &["check", "--profile", missing],
            "cannot read profile",
        ),
        (
            "teleop",
            &["set-gamma", "--prefix", "p", "1.5"],
            "outside [0, 1]",
        ),
        ("teleop", &["fly"], "unrecognized subcommand"),
        (
            "teleop-clock",
            &["--profile", missing],
            "cannot read profile",
        ),
        ("teleop-clock", &["--bogus"], "--bogus"),
        (
            "teleop-train",
            &["--dataset", "/nonexistent", "--out", "/tmp/x"],
            "/nonexistent",
        ),
        (
            "teleop-experiment",
            &["--profile", missing],
            "cannot read profile",
        ),
        ("teleop-bench-pipeline", &["--console", "maybe"], "maybe"),
        (
            "teleop",
            &["dataset", "export", "--dataset", "/nonexistent", "/tmp/x"],
            "/nonexistent",
        ),
        (
            "teleop-dataset",
            &["import", "--dataset", "/tmp/x", "/nonexistent"],
            "/nonexistent/meta/info.json",
        ),
    ] {
        let out = run(binary, args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{binary} {args:?} succeeded");
        assert!(err.contains(says), "{binary} {args:?}: {err}");
        assert!(err.starts_with("error: "), "{binary} {args:?}: {err}");
        assert!(
            !err.contains("backtrace") && !err.contains("panicked"),
            "{binary} {args:?}: {err}"
        );
        // A failure of the job itself is one line; a usage error adds
        // clap's hint (the usage, or where the help is).
        if !err.contains("Usage:") && !err.contains("try '--help'") {
            assert_eq!(
                err.trim_end().lines().count(),
                1,
                "{binary} {args:?}: {err}"
            );
        }
    }
}

#[test]
fn the_front_door_collects_and_trains_with_a_learning_curve() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let dataset = dir.path().join("demos");
    let model = dir.path().join("agent.safetensors");
    let collect = run(
        "teleop",
        &[
            "experiment",
            "--profile",
            workspace_root()
                .join("deploy/profiles/lockstep.toml")
                .to_str()
                .expect("utf-8 path"),
            "--episodes",
            "3",
            "--dataset",
            dataset.to_str().expect("utf-8 path"),
        ],
    );
    assert!(collect.status.success(), "{collect:?}");
    let train = run(
        "teleop",
        &[
            "train",
            "--dataset",
            dataset.to_str().expect("utf-8 path"),
            "--out",
            model.to_str().expect("utf-8 path"),
            "--epochs",
            "4",
        ],
    );
    let said = String::from_utf8_lossy(&train.stderr);
    assert!(train.status.success(), "{said}");
    assert!(model.is_file(), "the model");
    // Not a terminal: plain progress lines, then the curve beside the model.
    assert!(said.contains("training 4/4 epochs"), "{said}");
    let curve = dir.path().join("agent.loss.png");
    let png = std::fs::read(&curve).expect("the learning curve");
    assert_eq!(&png[1..4], b"PNG");
}
