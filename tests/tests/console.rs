//! The console, in a real headless Chromium (Debian's `chromium`, driven
//! by playwright-core from `tests/browser`; `.ci/run` installs both)
//! against the real group started by the deploy script: the page loads
//! without errors, the 3D view renders and moves, the figures update, the
//! gamma slider sets the gamma of the commands, the buttons pause, resume,
//! skip and reset, hostile messages are dropped and counted, another site's page is refused, and killing the
//! console leaves the loop running; with a login over TLS, the page is a
//! secure context, nothing is served before the run's secret, and the
//! keys and a headset's pose stream still move the robot.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use teleop_integration_tests::{
    Run, Spawned, assert_no_stall, max_gap_periods, service_pid, workspace_root,
};

const CHROMIUM: &str = "/usr/bin/chromium";
/// The group's rate: software WebGL beside it leaves the loop its periods.
const RATE_HZ: f64 = 20.0;

/// One browser test at a time: two Chromiums drawing WebGL in software on
/// a 2-core machine take the CPU a loop's deadlines need. The tests report
/// the misses and fail on a stall; `teleop bench pipeline --console
/// off,page` measures what the page costs the loop.
static ONE_BROWSER: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A port free right now on loopback.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// One HTTP/1.1 request's status line.
fn http_status(port: u16, request: &str) -> Option<String> {
    let mut s = TcpStream::connect(("127.0.0.1", port)).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(2))).ok()?;
    s.write_all(request.as_bytes()).ok()?;
    let mut buf = [0u8; 256];
    let n = s.read(&mut buf).ok()?;
    String::from_utf8_lossy(&buf[..n])
        .lines()
        .next()
        .map(str::to_owned)
}

/// Waits for the console's port to take connections (over TLS the page
/// is not plain HTTP; the handshake waits for the server).
fn wait_for_port(port: u16) {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(30) {
        if TcpStream::connect(("127.0.0.1", port)).is_ok() {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("the console did not listen on port {port} within 30 s");
}

fn wait_for_page(port: u16) {
    let start = Instant::now();
    let get = format!("GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n");
    while start.elapsed() < Duration::from_secs(30) {
        if http_status(port, &get).is_some_and(|l| l.contains(" 200 ")) {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("the console did not serve its page on port {port} within 30 s");
}

/// The group of a run, started by the deploy script on a profile of
/// `sections` (TOML after the task and clock lines) with the console on a
/// free port, for `duration_s`; returns once the page is served.
struct ConsoleGroup {
    run: Run,
    group: Spawned,
    port: u16,
    /// The run's console secret, when the console has a login.
    secret: Option<String>,
    /// Whether the console serves TLS.
    tls: bool,
    _scratch: tempfile::TempDir,
}

/// How the console of a test's group is reached.
#[derive(Clone, Copy, PartialEq)]
enum Access {
    /// Loopback, plain HTTP, no login (the default).
    Open,
    /// The run's secret and TLS with the self-signed certificate the
    /// console makes (kept in the test's own data directory).
    LoginOverTls,
}

impl ConsoleGroup {
    fn start(
        tag: &str,
        access: Access,
        sections: &str,
        duration_s: u32,
        _one_browser: &std::sync::MutexGuard<'_, ()>,
    ) -> Self {
        assert!(
            Path::new(CHROMIUM).exists()
                && browser_dir().join("node_modules/playwright-core").exists(),
            "the browser tests need Debian's chromium ({CHROMIUM}) and playwright-core \
             (npm ci --prefix tests/browser); .ci/run installs both"
        );
        let port = free_port();
        let scratch = tempfile::tempdir().expect("temporary directory");
        let profile = scratch.path().join(format!("{tag}.toml"));
        std::fs::write(
            &profile,
            format!(
                "task = \"gripper-pick-place\"\nseed = 4\n[clock]\nmode = \"fixed-rate\"\nrate-hz = {RATE_HZ}\n\
                 [recorder]\nenabled = false\n[console]\nenabled = true\nbind = \"127.0.0.1:{port}\"\n{}{sections}",
                if access == Access::LoginOverTls { "login = true\ntls = true\n" } else { "" }
            ),
        )
        .expect("profile");
        let run = Run::new(tag);
        let group = Spawned::start(
            run.command(
                profile.to_str().expect("utf-8 path"),
                &["--episodes", "0", "--duration-s", &duration_s.to_string()],
            )
            .env("XDG_DATA_HOME", scratch.path().join("data")),
        );
        let (secret, tls) = match access {
            Access::Open => {
                wait_for_page(port);
                (None, false)
            }
            Access::LoginOverTls => {
                wait_for_port(port);
                (Some(run_secret(&run)), true)
            }
        };
        Self {
            run,
            group,
            port,
            secret,
            tls,
            _scratch: scratch,
        }
    }

    /// Runs browser check `script` (in tests/browser) on the page with
    /// `extra` arguments; its JSON line, once it passed.
    fn check_page(&self, script: &str, extra: &[&std::ffi::OsStr]) -> serde_json::Value {
        let scheme = if self.tls { "https" } else { "http" };
        let mut node = Command::new("node");
        node.arg(browser_dir().join(script))
            .args(["--url", &format!("{scheme}://127.0.0.1:{}/", self.port)])
            .args(extra)
            .env("CHROMIUM", CHROMIUM);
        if let Some(secret) = &self.secret {
            node.args(["--secret", secret]);
        }
        let page = Spawned::start(&mut node).wait(Duration::from_secs(120));
        let said = String::from_utf8_lossy(&page.stdout).to_string();
        assert!(
            page.status.success(),
            "{script}'s checks failed:\n{said}\n{}",
            String::from_utf8_lossy(&page.stderr)
        );
        eprintln!("{script}: {}", said.trim());
        serde_json::from_str(said.trim()).expect("the page's JSON")
    }

    /// Waits for the run to end by itself; its summary.
    fn finish(self) -> (Run, serde_json::Value) {
        let out = self.group.wait(Duration::from_secs(120));
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary = self.run.summary();
        (self.run, summary)
    }
}

/// The secret the launcher made for `run`'s console (owner-only, in the
/// run directory), once it is there.
fn run_secret(run: &Run) -> String {
    use std::os::unix::fs::PermissionsExt;
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(30) {
        let found = std::fs::read_dir(run.runs_dir())
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .map(|e| e.path().join("console-secret"))
            .find(|p| p.exists());
        if let Some(path) = found {
            let mode = std::fs::metadata(&path)
                .expect("secret")
                .permissions()
                .mode();
            assert_eq!(mode & 0o077, 0, "the secret is its owner's only: {mode:o}");
            return std::fs::read_to_string(&path)
                .expect("secret")
                .trim()
                .to_owned();
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("no console-secret in the run directory within 30 s");
}

fn browser_dir() -> std::path::PathBuf {
    workspace_root().join("tests/browser")
}

#[test]
fn a_person_sees_the_robot_and_sets_gamma_and_the_loop_outlives_the_console() {
    let one_browser = ONE_BROWSER.lock().unwrap_or_else(|e| e.into_inner());
    let group = ConsoleGroup::start("console", Access::Open, "", 45, &one_browser);
    let port = group.port;

    // Another site's page in the operator's browser cannot open the socket.
    let upgrade = |origin: &str| {
        http_status(
            port,
            &format!(
                "GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nOrigin: {origin}\r\nConnection: Upgrade\r\n\
                 Upgrade: websocket\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"
            ),
        )
        .unwrap_or_default()
    };
    assert!(
        upgrade("http://evil.example").contains(" 403 "),
        "cross-origin socket refused"
    );
    assert!(
        upgrade(&format!("http://127.0.0.1:{port}")).contains(" 101 "),
        "the page's own origin is let in"
    );

    let shots = tempfile::tempdir().expect("shots dir");
    let result = group.check_page("console.mjs", &["--out".as_ref(), shots.path().as_os_str()]);
    assert_eq!(result["task"], "gripper-pick-place");
    assert!(result["bodies"].as_u64().unwrap_or(0) > 5, "{result}");
    assert_eq!(result["command_gamma"], 0.5);
    assert!(result["dropped"].as_u64().unwrap_or(0) >= 5, "{result}");
    assert_eq!(
        result["paused_ticks"][0], result["paused_ticks"][1],
        "{result}"
    );

    // Killing the console leaves the loop running.
    let pid = service_pid(&group.run.prefix, "teleop-console").expect("the console's pid");
    // SAFETY: kill(2) on a pid of this test's own run.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let (run, summary) = group.finish();
    assert_eq!(summary["ended"], "completed (duration)", "{summary}");
    // The pause asked for is no gap: the loop never went longer without a
    // command than a stall (which is shorter than the pause).
    assert_no_stall(&summary, RATE_HZ);
    assert_eq!(summary["pauses"], 1, "{summary}");
    let paused_periods = summary["paused_s"].as_f64().unwrap_or(0.0) * RATE_HZ;
    assert!(paused_periods > 1.5 * RATE_HZ, "{summary}");
    assert!(
        max_gap_periods(&summary, RATE_HZ) < paused_periods,
        "{summary}"
    );
    assert_eq!(
        summary["episodes_on_request"], 2,
        "skip and reset: {summary}"
    );
    let console = summary["services"]
        .as_array()
        .and_then(|s| s.iter().find(|s| s["name"] == "console"))
        .expect("the console's record");
    assert!(console["restarts"].as_u64().unwrap_or(0) >= 1, "{summary}");
    run.assert_clean(&summary);
}

/// A free UDP port on loopback.
fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free UDP port")
}

/// The numbers of field `name` in the operator's last log line `line`
/// (`name=[1, 2]` or `name=3`).
fn log_numbers(line: &str, name: &str) -> Vec<u64> {
    let Some(at) = line.find(&format!("{name}=")) else {
        return Vec::new();
    };
    let rest = &line[at + name.len() + 1..];
    let end = if rest.starts_with('[') {
        rest.find(']').unwrap_or(rest.len())
    } else {
        rest.find(' ').unwrap_or(rest.len())
    };
    rest[..end]
        .trim_start_matches('[')
        .split(',')
        .filter_map(|v| {
            let digits: String = v.chars().filter(char::is_ascii_digit).collect();
            digits.parse().ok()
        })
        .collect()
}

#[test]
fn a_person_drives_the_robot_with_keys_a_headset_and_a_tracker_and_hostile_input_moves_nothing() {
    let one_browser = ONE_BROWSER.lock().unwrap_or_else(|e| e.into_inner());
    let udp = free_udp_port();
    let group = ConsoleGroup::start(
        "device",
        Access::LoginOverTls,
        &format!("[operator]\nsource = \"device\"\ndevice-udp = \"127.0.0.1:{udp}\"\n"),
        40,
        &one_browser,
    );
    // Keys and a headset's pose stream, through the page, over TLS once
    // the run's secret opened a session: the page is a secure context (the
    // one a headset's browser starts WebXR in), and before the login the
    // page and its socket were refused.
    let page = group.check_page("device.mjs", &[]);
    assert_eq!(page["secure_context"], true, "{page}");
    assert_eq!(page["status_without_session"], 401, "{page}");
    assert_eq!(page["socket_without_session"], "refused", "{page}");
    assert!(
        page["wrong_secret_shows"]
            .as_str()
            .is_some_and(|s| s.contains("not this run's secret")),
        "{page}"
    );

    // Hostile datagrams: unreadable, too long, out of range.
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").expect("udp");
    let hostile: [&[u8]; 5] = [
        b"garbage",
        &[0xff, 0xfe, 0x00],
        &[b'x'; 5000],
        br#"{"type":"device","device":"external","clutch":true,"position":[1e9,0,0]}"#,
        br#"{"type":"device","device":"keyboard","clutch":true,"linear":[5,0,0]}"#,
    ];
    for datagram in hostile {
        socket.send_to(datagram, ("127.0.0.1", udp)).expect("send");
        std::thread::sleep(Duration::from_millis(50));
    }
    // The repository's Python tracker example, once the page's device has
    // been silent long enough to hand over.
    std::thread::sleep(Duration::from_millis(1200));
    let tracker = Spawned::start(
        Command::new("python3")
            .arg(workspace_root().join("clients/device_udp.py"))
            .args(["--address", &format!("127.0.0.1:{udp}"), "--seconds", "2"]),
    )
    .wait(Duration::from_secs(30));
    assert!(
        tracker.status.success(),
        "{}",
        String::from_utf8_lossy(&tracker.stderr)
    );

    let (run, summary) = group.finish();
    assert_no_stall(&summary, RATE_HZ);
    assert!(
        summary["command_sources"]["hold"].as_u64().unwrap_or(0) > 50,
        "no device, no motion: the robot held: {summary}"
    );
    let stopped = run.log_lines("operator", "device bridge) stopped");
    let line = stopped.last().expect("the bridge's last line");
    let dropped = log_numbers(line, "dropped");
    let accepted = log_numbers(line, "accepted");
    eprintln!("bridge: {line}");
    assert_eq!(dropped.len(), 5, "{line}");
    // Malformed: the unreadable and the too long; out of range: two.
    assert!(dropped[0] >= 3 && dropped[1] >= 2, "{line}");
    // The page's samples (up to 30/s; fewer where software rendering
    // holds the page's thread) and the tracker's 30/s for 2 s.
    assert!(accepted.first().copied().unwrap_or(0) > 80, "{line}");
    assert!(
        !run.log_lines("operator", "tracker datagram dropped")
            .is_empty(),
        "the drops are said"
    );
    // The login counted what it refused: the page and the socket without a
    // session, and the wrong secret.
    let refused = run.log_lines("console", "console login refused");
    let line = refused.last().expect("the console's count of refusals");
    assert_eq!(log_numbers(line, "wrong_secret"), [1], "{line}");
    assert!(
        log_numbers(line, "no_session")
            .first()
            .copied()
            .unwrap_or(0)
            >= 2,
        "{line}"
    );
    run.assert_clean(&summary);
}
