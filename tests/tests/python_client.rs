//! The Python client (`clients/python`) on real groups: it finds a running
//! run from its runs directory, reads the observations as the recorder
//! records them and drives the robot through the device bridge; it plays
//! the operator of a group whose operator is external; and its own tests pass. Each
//! group has its own iceoryx2 prefix, and nothing of it is left after.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use teleop_integration_tests::{Run, Spawned, assert_success, test_python, workspace_root};

fn client_dir() -> PathBuf {
    workspace_root().join("clients/python")
}

/// The test Python `python` running `script` (under clients/python) with
/// `args`, the client importable.
fn python(python: &Path, script: &str, args: &[&str]) -> Spawned {
    Spawned::start(
        Command::new(python)
            .arg(client_dir().join(script))
            .args(args)
            .env("PYTHONPATH", client_dir())
            .current_dir(workspace_root()),
    )
}

fn utf8(path: &Path) -> &str {
    path.to_str().expect("utf-8 path")
}

#[test]
fn python_reads_the_observations_the_run_records_and_drives_through_the_bridge() {
    // Before any group is started: a missing venv fails here.
    let interpreter = test_python();
    let run = Run::new("pyread");
    let profile = run.dir.path().join("device.toml");
    std::fs::write(
        &profile,
        "task = \"gripper-pick-place\"\nseed = 11\nepisodes = 3\n\
         [clock]\nmode = \"fixed-rate\"\nrate-hz = 50\n\
         [driver]\nepisode-timeout-s = 3.0\n\
         [operator]\nsource = \"device\"\ndevice-udp = \"\"\n",
    )
    .expect("profile");
    let group = run.spawn(utf8(&profile), &[]);
    let seen_path = run.dir.path().join("seen.json");
    let script = python(
        &interpreter,
        "tests/watch_and_drive.py",
        &[
            "--runs-dir",
            utf8(&run.runs_dir()),
            "--prefix",
            &run.prefix,
            "--out",
            utf8(&seen_path),
            "--rate-hz",
            "50",
        ],
    );
    let script = script.wait(Duration::from_secs(40));
    let group = group.wait(Duration::from_secs(60));
    assert_success(&script);
    assert_success(&group);
    eprintln!("{}", String::from_utf8_lossy(&script.stdout).trim());
    let summary = run.summary();
    run.assert_clean(&summary);

    // What Python decoded is what the recorder wrote, value for value.
    let seen: Value =
        serde_json::from_str(&std::fs::read_to_string(&seen_path).expect("seen.json"))
            .expect("JSON");
    let records = teleop_recorder::Dataset::open(&run.dataset())
        .and_then(|d| d.load_all())
        .expect("the run's episodes");
    let observations = seen["observations"].as_array().expect("observations");
    assert!(
        observations.len() >= 60,
        "{} observations",
        observations.len()
    );
    for obs in observations {
        let (tick, episode) = (obs["tick"].as_u64(), obs["episode"].as_u64());
        let record = records
            .iter()
            .find(|r| Some(r.meta.episode) == episode)
            .unwrap_or_else(|| panic!("episode {episode:?} was recorded"));
        let row = record
            .ticks
            .iter()
            .position(|t| Some(*t) == tick)
            .unwrap_or_else(|| panic!("tick {tick:?} was recorded"));
        let dim = record.observation_dim;
        let recorded = &record.observations[row * dim..(row + 1) * dim];
        let values: Vec<f32> = obs["values"]
            .as_array()
            .expect("values")
            .iter()
            .map(|v| v.as_f64().expect("a number") as f32)
            .collect();
        assert_eq!(values, recorded, "tick {tick:?}");
    }
    assert!(
        summary["ticks"].as_u64() > observations.last().and_then(|o| o["tick"].as_u64()),
        "{summary}"
    );
}

#[test]
fn a_python_operator_drives_a_group_with_an_external_operator() {
    let interpreter = test_python();
    let run = Run::new("pyop");
    let profile = run.dir.path().join("external.toml");
    std::fs::write(
        &profile,
        "task = \"gripper-pick-place\"\nseed = 5\nepisodes = 1\n\
         [clock]\nmode = \"lockstep\"\nrate-hz = 20\n\
         [recorder]\nenabled = false\n\
         [operator]\nsource = \"external\"\n",
    )
    .expect("profile");
    // `teleop run` starts no operator; the clock waits for Python's.
    let group = run.spawn(utf8(&profile), &[]);
    let script = python(
        &interpreter,
        "tests/operate.py",
        &["--runs-dir", utf8(&run.runs_dir())],
    )
    .wait(Duration::from_secs(40));
    let out = group.stop(Duration::from_secs(20));
    assert_success(&script);
    eprintln!("{}", String::from_utf8_lossy(&script.stdout).trim());
    let summary = run.summary();
    let services = summary["services"].as_array().cloned().unwrap_or_default();
    let names: Vec<&str> = services.iter().filter_map(|s| s["name"].as_str()).collect();
    assert!(
        names.contains(&"ik-blend") && !names.contains(&"operator"),
        "the group's services {names:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(services.iter().all(|s| s["restarts"] == 0), "{summary}");
    run.assert_clean(&summary);
}

#[test]
fn the_python_clients_own_tests_pass() {
    // A prefix of its own for the services the tests create; Run removes
    // what is left.
    let run = Run::new("pyunit");
    let out = Command::new(test_python())
        .args(["-m", "unittest", "discover", "-v", "-s"])
        .arg(client_dir().join("tests"))
        .env("PYTHONPATH", client_dir())
        .env(teleop_runtime::ipc::PREFIX_ENV, &run.prefix)
        .current_dir(workspace_root())
        .output()
        .expect("the test Python");
    assert_success(&out);
    // unittest's summary line: "Ran 10 tests in 0.3s".
    let report = String::from_utf8_lossy(&out.stderr);
    let ran = report.lines().find_map(|l| {
        l.strip_prefix("Ran ")?
            .split(' ')
            .next()?
            .parse::<usize>()
            .ok()
    });
    assert!(ran.is_some_and(|n| n >= 10), "{report}");
    assert_eq!(
        teleop_runtime::ipc::count_nodes(&run.prefix).ok(),
        Some(0),
        "the client closed its nodes"
    );
}
