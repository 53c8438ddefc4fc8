//! Helpers of the end-to-end tests: run the real deploy script in an
//! isolated iceoryx2 prefix and temporary directories, read its summary,
//! and check that nothing of the run is left behind.

#![warn(missing_docs)]

pub mod chaos;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::Once;
use std::time::{Duration, Instant};

use serde_json::Value;
use shared_types::TaskId;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// Builds the release binaries once per test process (a no-op when
/// `cargo test --release` already built them).
pub fn build_binaries() {
    static BUILD: Once = Once::new();
    BUILD.call_once(|| {
        let status = Command::new(env!("CARGO"))
            .args(["build", "--release", "--bins", "--quiet"])
            .current_dir(workspace_root())
            .status()
            .expect("running cargo build");
        assert!(status.success(), "cargo build --release --bins failed");
    });
}

/// The Python interpreter of the tests that run Python:
/// `$TELEOP_TEST_PYTHON`, else the venv `.ci/run` makes in
/// `target/py-venv` with `tests/python/requirements.txt`. Panics saying how
/// to make it when neither exists.
pub fn test_python() -> PathBuf {
    if let Some(python) = std::env::var_os("TELEOP_TEST_PYTHON") {
        return PathBuf::from(python);
    }
    let venv = workspace_root().join("target/py-venv/bin/python");
    assert!(
        venv.exists(),
        "the Python tests need a venv with tests/python/requirements.txt at {} \
         (python3 -m venv target/py-venv && target/py-venv/bin/pip install -r \
         tests/python/requirements.txt; .ci/run makes it) or $TELEOP_TEST_PYTHON",
        venv.display()
    );
    venv
}

/// Runs made by this test process so far.
static RUNS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

/// One isolated run of the deploy script.
pub struct Run {
    /// iceoryx2 prefix of the run.
    pub prefix: String,
    /// Temporary directory holding the runs dir and the dataset.
    pub dir: tempfile::TempDir,
}

impl Run {
    /// A fresh isolation for test `tag`.
    pub fn new(tag: &str) -> Self {
        build_binaries();
        Self {
            // Unique per run, also between the tests of one binary (one
            // pid), and within iceoryx2's 28 bytes: the pid in hex.
            prefix: format!(
                "tl_{tag}_{:x}_{}_",
                std::process::id(),
                RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
            ),
            dir: tempfile::tempdir().expect("temporary directory"),
        }
    }

    /// The dataset directory of this run.
    pub fn dataset(&self) -> PathBuf {
        self.dir.path().join("dataset")
    }

    /// The runs directory of this run.
    pub fn runs_dir(&self) -> PathBuf {
        self.dir.path().join("runs")
    }

    /// The deploy-script command for `profile` with `extra` options.
    pub fn command(&self, profile: &str, extra: &[&str]) -> Command {
        let mut c = Command::new(workspace_root().join("deploy/run.sh"));
        c.arg(workspace_root().join(profile))
            .arg("--runs-dir")
            .arg(self.runs_dir())
            .arg("--dataset")
            .arg(self.dataset())
            .arg("--prefix")
            .arg(&self.prefix)
            .arg("--quiet")
            .args(extra)
            .env("TELEOP_SKIP_BUILD", "1")
            .current_dir(workspace_root());
        c
    }

    /// Runs the deploy script to the end (bounded by `limit`).
    pub fn run(&self, profile: &str, extra: &[&str], limit: Duration) -> Output {
        let child = self
            .command(profile, extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("starting deploy/run.sh");
        wait_bounded(child, limit)
    }

    /// The `summary.json` of the (single) run made so far.
    pub fn summary(&self) -> Value {
        let runs: Vec<_> = std::fs::read_dir(self.runs_dir())
            .expect("runs dir")
            .map(|e| e.expect("entry").path())
            .collect();
        assert_eq!(runs.len(), 1, "exactly one run directory: {runs:?}");
        let text = std::fs::read_to_string(runs[0].join("summary.json")).expect("summary.json");
        serde_json::from_str(&text).expect("summary.json is JSON")
    }

    /// The lines of `process`'s log in the (single) run made so far that
    /// contain `needle` (for failure messages: why an episode was dropped).
    pub fn log_lines(&self, process: &str, needle: &str) -> Vec<String> {
        let Ok(entries) = std::fs::read_dir(self.runs_dir()) else {
            return Vec::new();
        };
        entries
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                std::fs::read_to_string(e.path().join("logs").join(format!("{process}.log"))).ok()
            })
            .flat_map(|text| {
                text.lines()
                    .filter(|l| l.contains(needle))
                    .map(str::to_owned)
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// Asserts that the run left no process, node or shared memory behind.
    pub fn assert_clean(&self, summary: &Value) {
        assert_eq!(summary["leftover_shared_memory"], 0, "{summary}");
        assert!(teleop_runtime::ipc::shared_memory_files(&self.prefix).is_empty());
        assert!(
            !Path::new(&format!("/tmp/iceoryx2/{}", self.prefix)).exists(),
            "discovery dir left"
        );
        assert_eq!(
            teleop_runtime::ipc::count_nodes(&self.prefix).unwrap_or(0),
            0
        );
        let pids = summary["service_pids"].as_array().expect("service_pids");
        assert!(!pids.is_empty());
        for pid in pids {
            let pid = pid.as_u64().expect("pid");
            assert!(
                !Path::new(&format!("/proc/{pid}")).exists() || is_zombie_free(pid),
                "process {pid} still runs"
            );
        }
        assert_eq!(
            summary["killed"].as_array().map(Vec::len),
            Some(0),
            "every service stopped on SIGTERM"
        );
    }
}

/// A pid that exists again belongs to another process (reused) only if it
/// is not one of ours; ours were reaped, so /proc/pid/stat of a live one
/// would show our command name.
fn is_zombie_free(pid: u64) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/comm"))
        .map(|c| !c.starts_with("teleop"))
        .unwrap_or(true)
}

impl Drop for Run {
    fn drop(&mut self) {
        // Whatever a failed test left: remove it so later runs start clean.
        let _ = teleop_runtime::ipc::remove_run_resources(&self.prefix);
    }
}

/// Waits for `child` at most `limit`, killing it past that.
pub fn wait_bounded(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(_)) => return child.wait_with_output().expect("output"),
            Ok(None) if start.elapsed() > limit => {
                let _ = child.kill();
                let out = child.wait_with_output().expect("output");
                panic!(
                    "timed out after {limit:?}\nstdout:\n{}\nstderr:\n{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => panic!("waiting for the child: {e}"),
        }
    }
}

/// Records two skilled lockstep episodes at control rate `rate_hz` through
/// the deploy script and trains a small agent on them (for tests of the
/// plumbing, not of skill); returns the model file written into `dir`. A
/// model is for one rate: use it in runs at `rate_hz`.
pub fn trained_model(dir: &Path, rate_hz: u32) -> PathBuf {
    trained_model_for(dir, "deploy/profiles/lockstep.toml", rate_hz)
}

/// [`trained_model`] for the task of the lockstep profile `profile`
/// (relative to the workspace root).
pub fn trained_model_for(dir: &Path, profile: &str, rate_hz: u32) -> PathBuf {
    let (task, pairs) = recorded_pairs(profile, rate_hz);
    let config = teleop_train::TrainConfig {
        epochs: 20,
        min_steps: 0,
        batch_size: 128,
        hidden: 64,
        steps: 20,
        seed: 3,
        ..teleop_train::TrainConfig::default()
    };
    let trained = teleop_train::train(&pairs, &config, |_, _, _| {}).expect("training");
    let path = dir.join(format!("agent-{}.safetensors", task.spec().name));
    teleop_agent::save(&trained.agent, &path).expect("saving the agent");
    path
}

/// Like [`trained_model_for`], a small BC policy (for `agent.mode =
/// "bc-blend"`).
pub fn trained_bc_for(dir: &Path, profile: &str, rate_hz: u32) -> PathBuf {
    let (task, pairs) = recorded_pairs(profile, rate_hz);
    let config = teleop_train::BcConfig {
        epochs: 20,
        hidden: 64,
        seed: 3,
        ..teleop_train::BcConfig::default()
    };
    let trained = teleop_train::train_bc(&pairs, &config, |_, _, _| {}).expect("training");
    let path = dir.join(format!("bc-{}.safetensors", task.spec().name));
    teleop_agent::save_bc(&trained.policy, &path).expect("saving the policy");
    path
}

/// Like [`trained_bc_for`], a small BC-RNN policy (also `bc-blend`).
pub fn trained_bc_rnn_for(dir: &Path, profile: &str, rate_hz: u32) -> PathBuf {
    let (task, records) = recorded_episodes(profile, rate_hz);
    let data = teleop_train::SequencePairs::from_records(&records, task).expect("sequences");
    let config = teleop_train::BcRnnConfig {
        epochs: 5,
        hidden: 32,
        seed: 3,
        ..teleop_train::BcRnnConfig::default()
    };
    let trained = teleop_train::train_bc_rnn(&data, &config, |_, _, _| {}).expect("training");
    let path = dir.join(format!("bc-rnn-{}.safetensors", task.spec().name));
    teleop_agent::save_bc_rnn(&trained.policy, &path).expect("saving the policy");
    path
}

/// Two skilled lockstep episodes of `profile` at `rate_hz`, recorded
/// through the deploy script, as training pairs.
fn recorded_pairs(profile: &str, rate_hz: u32) -> (TaskId, teleop_train::TrainingPairs) {
    let (task, records) = recorded_episodes(profile, rate_hz);
    let pairs = teleop_train::TrainingPairs::from_records(&records, task).expect("training pairs");
    assert!(pairs.len() > 50, "{} pairs", pairs.len());
    (task, pairs)
}

/// The episodes of [`recorded_pairs`].
fn recorded_episodes(profile: &str, rate_hz: u32) -> (TaskId, Vec<teleop_recorder::EpisodeRecord>) {
    let task = teleop_profile::Profile::load(&workspace_root().join(profile))
        .expect("profile")
        .task_id()
        .expect("task");
    let data = Run::new("adata");
    let out = data.run(
        profile,
        &["--episodes", "2", "--rate-hz", &rate_hz.to_string()],
        Duration::from_secs(60),
    );
    assert_success(&out);
    let records = teleop_recorder::Dataset::open(&data.dataset())
        .and_then(|d| d.load_all())
        .expect("episodes");
    (task, records)
}

/// Writes the hardware profile into `dir` with the emulator on a free port
/// of its own, so parallel runs cannot talk to each other's robot; returns
/// its path.
pub fn hardware_profile(dir: &Path) -> String {
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free port")
        .port();
    let text = std::fs::read_to_string(workspace_root().join("deploy/profiles/hardware.toml"))
        .expect("hardware profile")
        .replace("49200", &port.to_string());
    let path = dir.join("hardware.toml");
    std::fs::write(&path, text).expect("writing the profile");
    path.to_str().expect("utf-8 path").to_owned()
}

/// The pid of the process running binary `binary` (by the file name of its
/// argv[0]) in the run with iceoryx2 prefix `prefix` (by its environment).
pub fn service_pid(prefix: &str, binary: &str) -> Option<i32> {
    let needle = format!("{}={prefix}\0", teleop_runtime::ipc::PREFIX_ENV);
    std::fs::read_dir("/proc").ok()?.find_map(|e| {
        let e = e.ok()?;
        let pid: i32 = e.file_name().to_str()?.parse().ok()?;
        let cmdline = std::fs::read(e.path().join("cmdline")).ok()?;
        let argv0 = cmdline.split(|b| *b == 0).next()?;
        let name = Path::new(std::str::from_utf8(argv0).ok()?).file_name()?;
        if name != binary {
            return None;
        }
        let environ = std::fs::read(e.path().join("environ")).ok()?;
        environ
            .windows(needle.len())
            .any(|w| w == needle.as_bytes())
            .then_some(pid)
    })
}

/// Panics with the output unless the process succeeded.
pub fn assert_success(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
