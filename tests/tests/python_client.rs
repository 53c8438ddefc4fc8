//! The Python client (`clients/python`) on real groups: it finds a running
//! run from its runs directory, reads the observations as the recorder
//! records them and drives the robot through the device bridge; it plays
//! the operator of a group that runs none; and its own tests pass. Each
//! group has its own iceoryx2 prefix, and nothing of it is left after.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use shared_types::graph::{GroupOptions, Process, Role};
use teleop_integration_tests::{Run, assert_success, test_python, wait_bounded, workspace_root};

fn client_dir() -> PathBuf {
    workspace_root().join("clients/python")
}

/// The test Python running `script` (under clients/python) with `args`,
/// the client importable.
fn python(script: &str, args: &[&str]) -> Child {
    Command::new(test_python())
        .arg(client_dir().join(script))
        .args(args)
        .env("PYTHONPATH", client_dir())
        .current_dir(workspace_root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting the test Python")
}

fn utf8(path: &Path) -> &str {
    path.to_str().expect("utf-8 path")
}

#[test]
fn python_reads_the_observations_the_run_records_and_drives_through_the_bridge() {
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
    let group = run
        .command(utf8(&profile), &[])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("deploy/run.sh");
    let seen_path = run.dir.path().join("seen.json");
    let script = python(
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
    let script = wait_bounded(script, Duration::from_secs(40));
    let group = wait_bounded(group, Duration::from_secs(60));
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

/// The stages of a group started by hand, stopped in the graph's order.
struct Stages {
    running: Vec<(Process, Child)>,
}

impl Stages {
    /// Starts `processes` in order, as the launcher would.
    fn start(processes: &[Process], profile: &Path, run_dir: &Path, prefix: &str) -> Self {
        let bin = workspace_root().join("target/release");
        let running = processes
            .iter()
            .map(|&p| {
                let child = Command::new(bin.join(p.binary()))
                    .arg("--profile")
                    .arg(profile)
                    .arg("--run-dir")
                    .arg(run_dir)
                    .env(teleop_runtime::ipc::PREFIX_ENV, prefix)
                    .stdin(Stdio::null())
                    .spawn()
                    .unwrap_or_else(|e| panic!("starting {p}: {e}"));
                (p, child)
            })
            .collect();
        Self { running }
    }

    /// SIGTERM to each, the last started first; their exit statuses.
    fn stop(&mut self) -> Vec<(Process, Option<ExitStatus>)> {
        let mut statuses = Vec::new();
        while let Some((p, mut child)) = self.running.pop() {
            // SAFETY: signalling our own child, not yet reaped.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
            let deadline = Instant::now() + Duration::from_secs(5);
            let status = loop {
                match child.try_wait() {
                    Ok(Some(status)) => break Some(status),
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(10))
                    }
                    _ => {
                        let _ = child.kill();
                        let _ = child.wait();
                        break None;
                    }
                }
            };
            statuses.push((p, status));
        }
        statuses
    }
}

impl Drop for Stages {
    fn drop(&mut self) {
        // A failed test's group goes too.
        self.stop();
    }
}

#[test]
fn a_python_operator_drives_a_group_that_runs_none() {
    let run = Run::new("pyop");
    let run_dir = run.dir.path().join("run");
    std::fs::create_dir_all(run_dir.join("logs")).expect("run dir");
    let profile = run_dir.join("profile.toml");
    std::fs::write(
        &profile,
        "task = \"gripper-pick-place\"\nseed = 5\n\
         [clock]\nmode = \"lockstep\"\nrate-hz = 20\n\
         [recorder]\nenabled = false\n",
    )
    .expect("profile");
    teleop_runtime::ipc::write_run_config(&run.prefix, &run_dir).expect("the run's config");
    // The graph's start order of the group, less its operator: Python
    // plays it, and the clock waits for it to connect.
    let processes: Vec<Process> = GroupOptions::default()
        .start_order()
        .into_iter()
        .filter(|r| *r != Role::Operator)
        .filter_map(|r| match r {
            Role::Driver => Some(Process::DriverSim),
            other => other.processes().first().copied(),
        })
        .collect();
    assert_eq!(
        processes,
        [Process::IkBlend, Process::DriverSim, Process::Clock]
    );
    let mut stages = Stages::start(&processes, &profile, &run_dir, &run.prefix);
    let script = python("tests/operate.py", &["--run-dir", utf8(&run_dir)]);
    let script = wait_bounded(script, Duration::from_secs(40));
    let statuses = stages.stop();
    assert_success(&script);
    eprintln!("{}", String::from_utf8_lossy(&script.stdout).trim());
    for (p, status) in statuses {
        assert!(
            status.is_some_and(|s| s.success()),
            "{p} did not stop cleanly on SIGTERM ({status:?}); see {}",
            run_dir.join("logs").display()
        );
    }
    assert_eq!(
        teleop_runtime::ipc::count_nodes(&run.prefix).ok(),
        Some(0),
        "every node closed, the client's too"
    );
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
