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

    /// A run under `prefix` whose directory is inside `parent` (for a test
    /// process another test starts, and kills: the parent's directory goes
    /// with the parent).
    pub fn within(prefix: &str, parent: &Path) -> Self {
        build_binaries();
        Self {
            prefix: prefix.to_owned(),
            dir: tempfile::tempdir_in(parent).expect("temporary directory"),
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
        die_with_test(&mut c);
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

    /// Starts the deploy script; the group is stopped when the returned
    /// guard is dropped.
    pub fn spawn(&self, profile: &str, extra: &[&str]) -> Spawned {
        Spawned::start(&mut self.command(profile, extra))
    }

    /// Runs the deploy script to the end (bounded by `limit`).
    pub fn run(&self, profile: &str, extra: &[&str], limit: Duration) -> Output {
        self.spawn(profile, extra).wait(limit)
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
        let left = teleop_runtime::ipc::shared_memory_files(&self.prefix);
        assert!(left.is_empty(), "shared memory left: {left:?}");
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

/// How long a process a test started gets to stop after SIGTERM before it
/// is killed: the launcher gives each service 5 s.
pub const STOP_GRACE: Duration = Duration::from_secs(20);

/// Makes the process `command` starts get SIGTERM when the test thread
/// that started it ends, however it ends (a panic, or the test binary
/// killed): a launcher stops its group on SIGTERM, and its services die
/// with it, so nothing a test started outlives the test.
pub fn die_with_test(command: &mut Command) -> &mut Command {
    teleop_benches::guarded::die_with_parent(command)
}

/// A process a test started (a group's launcher, a Python or a browser
/// script): its output is collected while it runs, and dropping it stops
/// it — SIGTERM, [`STOP_GRACE`], then SIGKILL — and reaps it, whatever
/// failed in the test meanwhile. It also dies with the test thread
/// ([`die_with_test`]).
#[derive(Debug)]
pub struct Spawned {
    child: Option<Child>,
    what: String,
    out: Option<std::sync::mpsc::Receiver<(bool, Vec<u8>)>>,
}

impl Spawned {
    /// Starts `command` with its stdout and stderr collected.
    pub fn start(command: &mut Command) -> Self {
        Self::start_with(command.stdout(Stdio::piped()).stderr(Stdio::piped()))
    }

    /// Starts `command` with the stdout and stderr it was given (a log
    /// file, say): what is piped is collected.
    pub fn start_with(command: &mut Command) -> Self {
        let what = format!("{:?}", command.get_program());
        die_with_test(command);
        let mut child = command
            .spawn()
            .unwrap_or_else(|e| panic!("starting {what}: {e}"));
        let (tx, rx) = std::sync::mpsc::channel();
        let pipes: [(bool, Option<Box<dyn std::io::Read + Send>>); 2] = [
            (
                true,
                child
                    .stdout
                    .take()
                    .map(|p| Box::new(p) as Box<dyn std::io::Read + Send>),
            ),
            (
                false,
                child
                    .stderr
                    .take()
                    .map(|p| Box::new(p) as Box<dyn std::io::Read + Send>),
            ),
        ];
        for (is_stdout, pipe) in pipes {
            let tx = tx.clone();
            if let Some(mut pipe) = pipe {
                std::thread::spawn(move || {
                    let mut buf = Vec::new();
                    let _ = pipe.read_to_end(&mut buf);
                    let _ = tx.send((is_stdout, buf));
                });
            }
        }
        Self {
            child: Some(child),
            what,
            out: Some(rx),
        }
    }

    /// Its process id.
    pub fn id(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Sends `signal` to it, while it has not been reaped.
    pub fn signal(&mut self, signal: libc::c_int) {
        if self.try_wait().is_none() {
            // SAFETY: signalling our own child, not yet reaped, by pid.
            unsafe { libc::kill(self.id() as libc::pid_t, signal) };
        }
    }

    /// Its exit status, once it exited (reaps it).
    pub fn try_wait(&mut self) -> Option<std::process::ExitStatus> {
        self.child
            .as_mut()
            .and_then(|c| c.try_wait().ok().flatten())
    }

    /// Waits for it to exit by itself at most `limit`; past that, stops it
    /// and panics with its output.
    pub fn wait(mut self, limit: Duration) -> Output {
        let start = Instant::now();
        while self.try_wait().is_none() {
            if start.elapsed() > limit {
                let out = self.finish(Duration::from_secs(5));
                panic!(
                    "{} timed out after {limit:?} (stopped)\nstdout:\n{}\nstderr:\n{}",
                    self.what,
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.finish(STOP_GRACE)
    }

    /// Asks it to stop (SIGTERM) and waits for it: killed after `grace`.
    pub fn stop(mut self, grace: Duration) -> Output {
        self.finish(grace)
    }

    /// SIGTERM unless it exited, SIGKILL after `grace`, reaped; its output.
    fn finish(&mut self, grace: Duration) -> Output {
        let Some(mut child) = self.child.take() else {
            return Output {
                status: std::process::ExitStatus::default(),
                stdout: Vec::new(),
                stderr: Vec::new(),
            };
        };
        if matches!(child.try_wait(), Ok(None)) {
            // SAFETY: signalling our own child, not yet reaped, by pid.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
            let deadline = Instant::now() + grace;
            while matches!(child.try_wait(), Ok(None)) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = child.kill();
        }
        let status = child.wait().unwrap_or_default();
        let (mut stdout, mut stderr) = (Vec::new(), Vec::new());
        if let Some(rx) = self.out.take() {
            // A grandchild that inherited a pipe may hold it open a little
            // longer (the services die with the launcher): bounded.
            for _ in 0..2 {
                match rx.recv_timeout(Duration::from_secs(10)) {
                    Ok((true, b)) => stdout = b,
                    Ok((false, b)) => stderr = b,
                    Err(_) => break,
                }
            }
        }
        Output {
            status,
            stdout,
            stderr,
        }
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        if self.child.is_some() {
            let out = self.finish(STOP_GRACE);
            if std::thread::panicking() {
                eprintln!(
                    "{} stopped after the test failed; its stderr:\n{}",
                    self.what,
                    String::from_utf8_lossy(&out.stderr)
                );
            }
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
        .task;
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

/// How many control periods without a command a test calls a stall: what
/// a user would call broken (1 s at 20 Hz), well above what a loaded
/// 2-core machine costs a fixed-rate loop (a missed deadline is one
/// period). Timing figures are the pipeline bench's, not the tests'.
pub const STALL_PERIODS: f64 = 20.0;

/// The largest gap between two commands reaching the driver in `summary`
/// (a pause on request is no gap), in control periods at `rate_hz`.
pub fn max_gap_periods(summary: &Value, rate_hz: f64) -> f64 {
    summary["max_command_gap_ms"]
        .as_f64()
        .unwrap_or(f64::INFINITY)
        * rate_hz
        / 1e3
}

/// Asserts that a fixed-rate run at `rate_hz` never stalled
/// ([`STALL_PERIODS`]) and prints its missed deadlines, which the tests
/// report and the pipeline bench measures.
pub fn assert_no_stall(summary: &Value, rate_hz: f64) {
    let periods = max_gap_periods(summary, rate_hz);
    eprintln!(
        "{} deadline misses in {} ticks; largest command gap {periods:.1} periods",
        summary["deadline_misses"], summary["ticks"]
    );
    assert!(
        periods < STALL_PERIODS,
        "the loop stalled {periods:.1} periods: {summary}"
    );
}

/// Asserts that every tick's command is accounted for: each tick of the
/// run reached the driver as a command of one source (human, shared,
/// fallback, hold) or was a period the driver held in, but for the last
/// `in_flight` ticks, whose commands the stop may have cut off.
pub fn assert_commands_accounted(summary: &Value, in_flight: u64) {
    let n = |v: &Value| v.as_u64().unwrap_or(0);
    let sources = &summary["command_sources"];
    let commands: u64 = ["human", "shared", "fallback_human", "hold", "unknown"]
        .iter()
        .map(|k| n(&sources[*k]))
        .sum();
    let held = n(&summary["held_ticks"]);
    let ticks = n(&summary["ticks"]);
    assert_eq!(
        n(&sources["unknown"]),
        0,
        "a command of no known source: {summary}"
    );
    assert!(
        commands + held <= ticks && commands + held + in_flight >= ticks,
        "{ticks} ticks, {commands} commands and {held} held periods: {summary}"
    );
}

/// `profile` (relative to the workspace root) with `edit` applied,
/// written into `dir`; its path.
pub fn profile_with(
    dir: &Path,
    profile: &str,
    edit: impl FnOnce(&mut teleop_profile::Profile),
) -> String {
    let mut p = teleop_profile::Profile::load(&workspace_root().join(profile))
        .unwrap_or_else(|e| panic!("{profile}: {e}"));
    edit(&mut p);
    let name = Path::new(profile)
        .file_name()
        .map_or("profile.toml".into(), |n| n.to_string_lossy().into_owned());
    let path = dir.join(format!("edited-{name}"));
    std::fs::write(&path, p.to_toml_string()).expect("writing the profile");
    path.to_str().expect("utf-8 path").to_owned()
}

/// A lockstep test's receipt timeout: a tick waits this long for its
/// command before it counts as missed, so "no miss" means a stage stopped
/// answering, not that the shared machine was busy.
pub const GENEROUS_LOCKSTEP_TIMEOUT_MS: u64 = 30_000;

/// The pids of every process of the run with iceoryx2 prefix `prefix`:
/// its services (by their environment) and its launcher (by its
/// `--prefix` argument).
pub fn processes_of_run(prefix: &str) -> Vec<i32> {
    processes_with_prefix(prefix, "\0")
}

/// The pids of the processes of every run whose iceoryx2 prefix starts with
/// `stem` (by their environment, or a launcher's `--prefix`).
pub fn processes_under(stem: &str) -> Vec<i32> {
    processes_with_prefix(stem, "")
}

/// The processes whose prefix is `prefix` followed by `end` (`"\0"`: that
/// prefix exactly; `""`: any prefix starting with it).
fn processes_with_prefix(prefix: &str, end: &str) -> Vec<i32> {
    let env = format!("{}={prefix}{end}", teleop_runtime::ipc::PREFIX_ENV);
    let arg = format!("\0--prefix\0{prefix}{end}");
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|e| {
        let e = e.ok()?;
        let pid: i32 = e.file_name().to_str()?.parse().ok()?;
        let has = |file: &str, needle: &str| {
            std::fs::read(e.path().join(file))
                .is_ok_and(|b| b.windows(needle.len()).any(|w| w == needle.as_bytes()))
        };
        (has("environ", &env) || has("cmdline", &arg)).then_some(pid)
    })
    .collect()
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
