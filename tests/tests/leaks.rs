//! Nothing a test starts outlives it: a test that fails right after it
//! started a group, and a test binary killed outright with its group
//! running, leave no process, shared-memory file or discovery directory
//! of the group behind.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use teleop_integration_tests::{Run, processes_of_run, service_pid};

const GROUP: [&str; 5] = ["--no-agent", "--rate-hz", "20", "--episodes", "0"];

/// Waits until the group of `prefix` ticks (its clock runs), while
/// `exited` says its starter still runs.
fn wait_for_group(prefix: &str, mut exited: impl FnMut() -> Option<String>) {
    let start = Instant::now();
    while service_pid(prefix, "teleop-clock").is_none() {
        if let Some(status) = exited() {
            panic!("the group's starter exited ({status})");
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the group did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits until nothing of the group of `prefix` is left, or panics naming
/// what is, with the tail of every launcher log under `dir` (why its
/// cleanup did not happen).
fn assert_nothing_left(prefix: &str, dir: &Path) {
    let start = Instant::now();
    loop {
        let processes = processes_of_run(prefix);
        let files = teleop_runtime::ipc::shared_memory_files(prefix);
        let discovery = Path::new("/tmp/iceoryx2").join(prefix).exists();
        if processes.is_empty() && files.is_empty() && !discovery {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "left behind: processes {processes:?}, shared memory {files:?}, discovery directory {discovery}\n{}",
            launcher_logs(dir)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The last lines of every launcher log under `dir`.
fn launcher_logs(dir: &Path) -> String {
    let mut out = String::new();
    let Ok(walk) = std::fs::read_dir(dir) else {
        return out;
    };
    for entry in walk.filter_map(Result::ok) {
        let path = entry.path();
        if path.is_dir() {
            out += &launcher_logs(&path);
        } else if path.file_name().is_some_and(|n| n == "launcher.log") {
            let text = std::fs::read_to_string(&path).unwrap_or_default();
            let lines: Vec<&str> = text.lines().collect();
            let tail = lines[lines.len().saturating_sub(30)..].join("\n");
            out += &format!("{}:\n{tail}\n", path.display());
        }
    }
    out
}

#[test]
fn a_test_that_fails_right_after_starting_a_group_leaves_nothing_behind() {
    let run = Run::new("leakpanic");
    let prefix = run.prefix.clone();
    let dir = run.dir.path().to_owned();
    let failed = std::thread::spawn(move || {
        let mut group = run.spawn("deploy/profiles/default.toml", &GROUP);
        wait_for_group(&run.prefix, || group.try_wait().map(|s| s.to_string()));
        panic!("made to fail right after it started a group");
    })
    .join();
    assert!(failed.is_err(), "the test thread was made to fail");
    assert_nothing_left(&prefix, &dir);
}

/// Not a test of its own: the body of the killed test binary below.
#[test]
#[ignore = "run by a_test_binary_killed_with_its_group_running_leaves_nothing_behind"]
fn start_a_group_and_wait_to_be_killed() {
    let prefix = std::env::var("TELEOP_LEAK_PREFIX").expect("TELEOP_LEAK_PREFIX");
    let dir = std::env::var("TELEOP_LEAK_DIR").expect("TELEOP_LEAK_DIR");
    let run = Run::within(&prefix, Path::new(&dir));
    let mut group = run.spawn("deploy/profiles/default.toml", &GROUP);
    wait_for_group(&prefix, || group.try_wait().map(|s| s.to_string()));
    println!("group running");
    std::thread::sleep(Duration::from_secs(600));
}

#[test]
fn a_test_binary_killed_with_its_group_running_leaves_nothing_behind() {
    // This binary again, running the ignored test above, SIGKILLed once its
    // group ticks: no destructor runs, only the parent-death signal.
    let parent = Run::new("leakkill");
    let prefix = parent.prefix.clone();
    let mut child = Command::new(std::env::current_exe().expect("this test binary"))
        .args([
            "--exact",
            "start_a_group_and_wait_to_be_killed",
            "--ignored",
            "--nocapture",
        ])
        .env("TELEOP_LEAK_PREFIX", &prefix)
        .env("TELEOP_LEAK_DIR", parent.dir.path())
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("the test binary");
    wait_for_group(&prefix, || {
        child.try_wait().ok().flatten().map(|s| s.to_string())
    });
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    assert_nothing_left(&prefix, parent.dir.path());
}
