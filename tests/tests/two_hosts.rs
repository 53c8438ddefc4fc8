//! The group over two hosts: the simulated driver in one network namespace
//! (the robot's PC), every other stage in another (the operator's PC),
//! joined by teleop-link (iceoryx2's tunnel over zenoh, mutual TLS with the
//! certificates `teleop link-certs` makes, and access control by role) over
//! a veth pair, both started with the deploy script on one profile. The lockstep run must complete
//! its episodes exactly as the same profile does on one host (same seed,
//! same episodes, value for value), and the test reports what each hop of
//! the loop costs across the link against one host.
//!
//! The namespaces, the veth pair and the 10.77.x.0/30 addresses are the
//! test's own (`teleop_benches::two_hosts`, which the pipeline bench's
//! two-host case shares); it needs root (CAP_NET_ADMIN) and `teleop-link`
//! (`tests/run.sh` installs it).

use std::process::{Command, Output};
use std::time::Duration;

use serde_json::Value;
use teleop_benches::two_hosts::{self, Hosts};
use teleop_integration_tests::{Run, Spawned, assert_success, processes_under};
use teleop_recorder::Dataset;

const EPISODES: u64 = 3;

/// One two-host group at a time: the tests measure what a crossing costs.
static ONE_PAIR: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A fresh pair of hosts (network namespaces), removed on drop.
fn hosts() -> Hosts {
    Hosts::create().unwrap_or_else(|e| {
        panic!("{e:#} (the two-host test needs root to create network namespaces)")
    })
}

/// `ip ARGS`, which must succeed.
fn ip(args: &[&str]) {
    two_hosts::ip(args).unwrap_or_else(|e| panic!("{e:#}"));
}

/// The link's certificates for a main host at `address`, made by
/// `teleop link-certs` into `dir`.
fn link_certificates(dir: &std::path::Path, address: &str) -> std::path::PathBuf {
    two_hosts::link_certificates(
        &teleop_integration_tests::workspace_root().join("target/release/teleop"),
        dir,
        address,
    )
    .unwrap_or_else(|e| panic!("{e:#}"))
}

/// The installed teleop-link.
fn installed_link_program() -> std::path::PathBuf {
    two_hosts::installed_link_program().unwrap_or_else(|e| panic!("{e:#}"))
}

fn write_profile(dir: &std::path::Path, endpoint: Option<&str>) -> String {
    write_profile_with(
        dir,
        endpoint,
        &format!("episodes = {EPISODES}\n[clock]\nmode = \"lockstep\"\nrate-hz = 20\n"),
    )
}

/// A gripper pick-and-place profile with `run` (the episode budget and the
/// clock), linked to a main host at `endpoint` when given.
fn write_profile_with(dir: &std::path::Path, endpoint: Option<&str>, run: &str) -> String {
    let mut text = format!(
        "task = \"gripper-pick-place\"\nseed = 11\n{run}[operator]\nprofile = \"skilled\"\n"
    );
    if let Some(endpoint) = endpoint {
        // The tunnel: teleop-link, or the one TELEOP_LINK_TUNNEL names
        // (iox2-link-tunnel-zenoh, to measure iceoryx2's own against it).
        let certificates = link_certificates(dir, endpoint);
        let tunnel = two_hosts::tunnel_from_env();
        text.push_str(&two_hosts::link_section(
            endpoint,
            &certificates,
            tunnel.as_deref(),
        ));
    }
    let path = dir.join(if endpoint.is_some() {
        "linked.toml"
    } else {
        "one-host.toml"
    });
    std::fs::write(&path, text).expect("profile written");
    path.to_string_lossy().into_owned()
}

/// Each hop's median (ns) from a summary's stage breakdown.
fn hop_medians(summary: &Value) -> Vec<(String, f64)> {
    summary["stage_breakdown"]
        .as_array()
        .map(|hops| {
            hops.iter()
                .filter_map(|h| Some((h["hop"].as_str()?.to_owned(), h["ns"]["p50"].as_f64()?)))
                .collect()
        })
        .unwrap_or_default()
}

fn stderr_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A zenoh peer that tries to join the link at `endpoint` from inside
/// `ns` as a teleop-link would, with `tls` (the TLS section's fields) for
/// `seconds`, then is stopped.
fn intruder(ns: &str, dir: &std::path::Path, endpoint: &str, tls: &str, seconds: u64) {
    static INTRUDERS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let config = dir.join(format!(
        "intruder-{}.json5",
        INTRUDERS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    std::fs::write(
        &config,
        format!(
            "{{ mode: \"peer\", connect: {{ endpoints: [\"{endpoint}\"] }},\n\
             scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},\n\
             transport: {{ link: {{ tls: {{ {tls} }} }} }} }}\n"
        ),
    )
    .expect("intruder's config");
    let link = installed_link_program();
    let mut c = Command::new(link);
    c.arg("--zenoh-config").arg(&config).current_dir(dir);
    let mut child = Spawned::start(&mut Hosts::inside(ns, &c));
    std::thread::sleep(Duration::from_secs(seconds));
    child.signal(libc::SIGTERM);
    let out = child.wait(Duration::from_secs(10));
    eprintln!(
        "intruder ({tls}): {}",
        String::from_utf8_lossy(&out.stderr).trim()
    );
}

/// The run directory of `run`'s single run, once it exists.
fn run_dir_of(run: &Run) -> std::path::PathBuf {
    let start = std::time::Instant::now();
    while start.elapsed() < Duration::from_secs(60) {
        if let Some(dir) = std::fs::read_dir(run.runs_dir())
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .find(|p| p.join("config/iceoryx2.toml").exists())
        {
            return dir;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("no run directory under {}", run.runs_dir().display());
}

/// A second host on the robot's network that holds the robot host's own
/// certificate and plays the operator (`teleop run --remote` on a profile
/// with `link.remote = ["operator"]`): its operator answers the
/// observations that cross to it with operator input, which only the main
/// host's roles may publish. Runs for `seconds`, then is stopped.
fn rogue_operator(ns: &str, linked_profile: &str, seconds: u64) -> Run {
    let rogue = Run::new("lkx");
    let text = std::fs::read_to_string(linked_profile)
        .expect("the linked profile")
        .replace("remote = [\"driver\"]", "remote = [\"operator\"]");
    let profile = rogue.dir.path().join("rogue.toml");
    std::fs::write(&profile, text).expect("the rogue's profile");
    let mut child = Spawned::start(&mut Hosts::inside(
        ns,
        &rogue.command(profile.to_str().expect("utf-8"), &["--remote"]),
    ));
    std::thread::sleep(Duration::from_secs(seconds));
    child.signal(libc::SIGTERM);
    let _ = child.wait(Duration::from_secs(30));
    rogue
}

/// The number after `name=` in the last line of `run`'s link log that has it.
fn link_count(run: &Run, name: &str) -> u64 {
    run.log_lines("link-tunnel", &format!("{name}="))
        .last()
        .and_then(|l| {
            let at = l.find(&format!("{name}="))? + name.len() + 1;
            l[at..]
                .split(|c: char| !c.is_ascii_digit())
                .next()?
                .parse()
                .ok()
        })
        .unwrap_or(0)
}

#[test]
fn the_driver_on_another_host_runs_the_seeds_episodes_over_the_link_tunnel() {
    let _one = ONE_PAIR.lock().unwrap_or_else(|e| e.into_inner());
    let hosts = hosts();

    // The same profile on one host, for the episodes and the latency to
    // compare against.
    let one_host = Run::new("one");
    let profile = write_profile(one_host.dir.path(), None);
    let out = one_host.run(&profile, &[], Duration::from_secs(240));
    assert_success(&out);
    let reference = one_host.summary();
    assert_eq!(reference["ended"], "completed", "{reference}");

    let main = Run::new("lkm");
    let robot = Run::new("lkr");
    let profile = write_profile(main.dir.path(), Some(&hosts.main_address));
    let certificates = main.dir.path().join("link-certs");
    let endpoint = format!("tls/{}:7447", hosts.main_address);
    // The main host first: its clock waits for the robot's host.
    let main_child = Spawned::start(&mut Hosts::inside(
        &hosts.main,
        &main.command(&profile, &[]),
    ));
    std::thread::sleep(Duration::from_secs(3));
    // Two intruders on the robot's network try to join before the robot
    // does: one with no certificate, one with a certificate of another
    // authority (`teleop link-certs` run again). Neither gets in.
    let foreign = link_certificates(&main.dir.path().join("foreign"), &hosts.main_address);
    let ca = certificates.join("ca.pem");
    intruder(
        &hosts.robot,
        main.dir.path(),
        &endpoint,
        &format!(
            "root_ca_certificate: \"{}\", enable_mtls: true",
            ca.display()
        ),
        3,
    );
    intruder(
        &hosts.robot,
        main.dir.path(),
        &endpoint,
        &format!(
            "root_ca_certificate: \"{}\", connect_certificate: \"{}\", connect_private_key: \"{}\", enable_mtls: true",
            ca.display(),
            foreign.join("remote.pem").display(),
            foreign.join("remote.key").display()
        ),
        3,
    );
    let robot_child = Spawned::start(&mut Hosts::inside(
        &hosts.robot,
        &robot.command(&profile, &["--remote"]),
    ));
    // While the episodes run, a second host with the robot host's
    // certificate plays an operator of its own: the link drops its operator
    // input (the episodes below stay those of the main host's operator).
    run_dir_of(&robot);
    std::thread::sleep(Duration::from_secs(2));
    let rogue = rogue_operator(&hosts.robot, &profile, 6);
    assert!(
        !rogue.log_lines("operator", "").is_empty(),
        "the rogue's operator ran"
    );
    let main_out = main_child.wait(Duration::from_secs(240));
    let robot_out = robot_child.wait(Duration::from_secs(60));
    assert!(
        main_out.status.success(),
        "main host: {}\nrobot host: {}\ntunnel logs: {:?} {:?}",
        stderr_of(&main_out),
        stderr_of(&robot_out),
        main.log_lines("link-tunnel", ""),
        robot.log_lines("link-tunnel", "")
    );
    assert!(
        robot_out.status.success(),
        "robot host: {}",
        stderr_of(&robot_out)
    );
    let linked = main.summary();
    let robot_summary = robot.summary();
    assert_eq!(linked["ended"], "completed", "{linked}");
    assert_eq!(robot_summary["ended"], "completed", "{robot_summary}");
    // Each host ran its own stages, none restarted, nothing left behind.
    let names = |s: &Value| -> Vec<String> {
        s["services"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|x| x["name"].as_str().map(str::to_owned))
                    .collect()
            })
            .unwrap_or_default()
    };
    assert!(!names(&linked).contains(&"driver".to_owned()), "{linked}");
    assert_eq!(names(&robot_summary), ["driver"], "{robot_summary}");
    for s in [&linked, &robot_summary] {
        assert!(
            s["services"]
                .as_array()
                .is_some_and(|a| a.iter().all(|x| x["restarts"] == 0)),
            "{s}"
        );
    }
    main.assert_clean(&linked);
    robot.assert_clean(&robot_summary);
    assert_eq!(linked["deadline_misses"], 0, "{linked}");
    assert_eq!(linked["rejected_commands"], 0, "{linked}");
    // The seed's episodes, as on one host: outcomes, lengths and every
    // recorded observation and command.
    assert_eq!(
        linked["episodes"], reference["episodes"],
        "{linked}\n{reference}"
    );
    let across = Dataset::open(&main.dataset())
        .expect("dataset")
        .load_all()
        .expect("episodes");
    let local = Dataset::open(&one_host.dataset())
        .expect("dataset")
        .load_all()
        .expect("episodes");
    assert_eq!(across.len(), EPISODES as usize);
    assert_eq!(across.len(), local.len());
    for (a, b) in across.iter().zip(&local) {
        assert_eq!(a.observations, b.observations, "episode {}", a.meta.episode);
        assert_eq!(a.commands, b.commands, "episode {}", a.meta.episode);
    }

    // The intruders were refused in the handshake and the rogue's updates
    // by the access control, and the main host's link counted both.
    // (teleop-link counts them; iceoryx2's own tunnel, measured with
    // TELEOP_LINK_TUNNEL, does not.)
    let counted = std::env::var_os("TELEOP_LINK_TUNNEL").is_none();
    let (connections, samples) = (
        link_count(&main, "connections"),
        link_count(&main, "samples"),
    );
    eprintln!("main host's link refused {connections} connection(s) and {samples} sample(s)");
    assert!(
        !counted || connections >= 2,
        "{:?}",
        main.log_lines("link-tunnel", "")
    );
    // Among them the rogue operator's input, on its service's own channel.
    let [operator_input, _] = teleop_runtime::ipc::link_keys::channel_keys(
        shared_types::services::OPERATOR_INPUT,
        &shared_types::services::event_of(shared_types::services::OPERATOR_INPUT),
    )
    .expect("keys");
    let channel = operator_input.trim_end_matches("/*");
    assert!(
        !counted || (samples >= 1 && !main.log_lines("link-tunnel", channel).is_empty()),
        "the rogue's operator input refused: {:?}",
        main.log_lines("link-tunnel", "")
    );

    // What the link costs per hop (medians, this run against one host).
    let (across, local) = (hop_medians(&linked), hop_medians(&reference));
    assert!(
        across.iter().any(|(hop, _)| hop.starts_with("tick->")),
        "the breakdown has the driver's hops: {linked}"
    );
    let tick_to_command = |s: &Value| s["tick_to_command_ns"]["p50"].as_f64().unwrap_or(0.0);
    // The command's crossing to the driver is the breakdown's last hop
    // (command->command_received, from the driver's receipts).
    assert!(
        across
            .iter()
            .any(|(hop, _)| hop == "command->command_received"),
        "the breakdown has the command's delivery: {linked}"
    );
    let (ours, theirs) = (tick_to_command(&linked), tick_to_command(&reference));
    eprintln!("hop: one host p50 -> over the link p50 (added), microseconds");
    eprintln!(
        "  tick->command received: {:.1} -> {:.1} ({:+.1})",
        theirs / 1e3,
        ours / 1e3,
        (ours - theirs) / 1e3,
    );
    for (hop, ns) in &across {
        let base = local
            .iter()
            .find(|(h, _)| h == hop)
            .map_or(0.0, |(_, ns)| *ns);
        eprintln!(
            "  {hop}: {:.1} -> {:.1} ({:+.1})",
            base / 1e3,
            ns / 1e3,
            (ns - base) / 1e3
        );
    }
}

/// A fixed-rate group over the two hosts, started by the deploy script in
/// each namespace: the main host with `main_args`, the robot's host until
/// it is told to stop.
struct FixedRatePair {
    main: Spawned,
    robot: Spawned,
}

impl FixedRatePair {
    fn start(hosts: &Hosts, main: &Run, robot: &Run, profile: &str, main_args: &[&str]) -> Self {
        Self {
            main: Spawned::start(&mut Hosts::inside(
                &hosts.main,
                &main.command(profile, main_args),
            )),
            robot: Spawned::start(&mut Hosts::inside(
                &hosts.robot,
                &robot.command(profile, &["--remote"]),
            )),
        }
    }

    /// Waits up to `limit` for the main host's run to end (it must end
    /// well), then stops the robot's host.
    fn finish(self, limit: Duration) {
        let main_out = self.main.wait(limit);
        let mut robot = self.robot;
        robot.signal(libc::SIGINT);
        let robot_out = robot.wait(Duration::from_secs(60));
        assert!(
            main_out.status.success(),
            "main host: {}\nrobot host: {}",
            stderr_of(&main_out),
            stderr_of(&robot_out)
        );
    }
}

/// Each hop's (p50, p99) in microseconds from a summary's stage breakdown.
fn hop_percentiles(summary: &Value) -> Vec<(String, f64, f64)> {
    summary["stage_breakdown"]
        .as_array()
        .map(|hops| {
            hops.iter()
                .filter_map(|h| {
                    Some((
                        h["hop"].as_str()?.to_owned(),
                        h["ns"]["p50"].as_f64()? / 1e3,
                        h["ns"]["p99"].as_f64()? / 1e3,
                    ))
                })
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn a_fixed_rate_group_over_the_link_keeps_its_deadlines() {
    let _one = ONE_PAIR.lock().unwrap_or_else(|e| e.into_inner());
    let hosts = hosts();
    // 20 s here; TELEOP_LINK_SOAK_S=300 for the five minutes of
    // docs/two-hosts.md.
    let seconds: u64 = std::env::var("TELEOP_LINK_SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let run = "episodes = 0\n[clock]\nmode = \"fixed-rate\"\nrate-hz = 20\n";
    let one_host = Run::new("fro");
    let profile = write_profile_with(one_host.dir.path(), None, run);
    let duration = seconds.to_string();
    let out = one_host.run(
        &profile,
        &["--duration-s", &duration],
        Duration::from_secs(seconds + 120),
    );
    assert_success(&out);
    let reference = one_host.summary();

    let main = Run::new("frm");
    let robot = Run::new("frr");
    let profile = write_profile_with(main.dir.path(), Some(&hosts.main_address), run);
    FixedRatePair::start(
        &hosts,
        &main,
        &robot,
        &profile,
        &["--duration-s", &duration],
    )
    .finish(Duration::from_secs(seconds + 180));
    let linked = main.summary();
    let tick_to_command =
        |s: &Value, q: &str| s["tick_to_command_ns"][q].as_f64().unwrap_or(0.0) / 1e3;
    eprintln!(
        "fixed-rate 20 Hz for {seconds} s, one host -> over the link: ticks {} -> {}, misses {} -> {}, \
         tick->command p50 {:.1} -> {:.1} us, p99 {:.1} -> {:.1} us",
        reference["ticks"],
        linked["ticks"],
        reference["deadline_misses"],
        linked["deadline_misses"],
        tick_to_command(&reference, "p50"),
        tick_to_command(&linked, "p50"),
        tick_to_command(&reference, "p99"),
        tick_to_command(&linked, "p99")
    );
    let local = hop_percentiles(&reference);
    for (hop, p50, p99) in hop_percentiles(&linked) {
        let (b50, b99) = local
            .iter()
            .find(|(h, _, _)| *h == hop)
            .map_or((0.0, 0.0), |(_, a, b)| (*a, *b));
        eprintln!("  {hop}: p50 {b50:.1} -> {p50:.1} us, p99 {b99:.1} -> {p99:.1} us");
    }
    assert_eq!(linked["ended"], "completed (duration)", "{linked}");
    // Not 0: over five minutes here 3 of 6,001 ticks missed (a crossing
    // left for the link's next 50 ms cycle; docs/two-hosts.md).
    let ticks = linked["ticks"].as_u64().unwrap_or(0);
    let misses = linked["deadline_misses"].as_u64().unwrap_or(u64::MAX);
    assert!(ticks > 0 && misses * 100 <= ticks, "{linked}");
    teleop_integration_tests::assert_no_stall(&linked, 20.0);
    // A command that crossed too late for its tick (the miss above) is
    // rejected as stale by the driver; none is rejected otherwise.
    let rejected = linked["rejected_commands"].as_u64().unwrap_or(u64::MAX);
    assert!(rejected <= misses, "{linked}");
    main.assert_clean(&linked);
}

/// The pid of the teleop-link whose command line names a path under `dir`.
fn link_pid(dir: &std::path::Path) -> Option<i32> {
    let needle = dir.to_string_lossy().into_owned();
    std::fs::read_dir("/proc").ok()?.find_map(|e| {
        let e = e.ok()?;
        let pid: i32 = e.file_name().to_str()?.parse().ok()?;
        let cmdline =
            String::from_utf8_lossy(&std::fs::read(e.path().join("cmdline")).ok()?).into_owned();
        let argv0 = cmdline.split('\0').next()?;
        (argv0.ends_with("teleop-link") && cmdline.contains(&needle)).then_some(pid)
    })
}

#[test]
fn faults_across_the_link_are_reported_and_the_group_resumes() {
    let _one = ONE_PAIR.lock().unwrap_or_else(|e| e.into_inner());
    let hosts = hosts();
    let main = Run::new("fam");
    let robot = Run::new("far");
    let run = "episodes = 0\n[clock]\nmode = \"fixed-rate\"\nrate-hz = 20\n";
    let profile = write_profile_with(main.dir.path(), Some(&hosts.main_address), run);
    let pair = FixedRatePair::start(&hosts, &main, &robot, &profile, &["--duration-s", "45"]);
    run_dir_of(&main);
    std::thread::sleep(Duration::from_secs(10));

    // The driver on the robot's host killed: its launcher restarts it.
    let driver = teleop_integration_tests::service_pid(&robot.prefix, "teleop-driver-sim")
        .expect("the robot host's driver");
    // SAFETY: kill(2) on a pid of this test's own run.
    assert_eq!(unsafe { libc::kill(driver, libc::SIGKILL) }, 0);
    std::thread::sleep(Duration::from_secs(8));

    // The main host's link killed: its launcher starts it again.
    let link = link_pid(&main.runs_dir()).expect("the main host's link");
    // SAFETY: as above.
    assert_eq!(unsafe { libc::kill(link, libc::SIGKILL) }, 0);
    std::thread::sleep(Duration::from_secs(8));

    // The network cut for 2 s: the robot's end of the veth pair down.
    ip(&["-n", &hosts.robot, "link", "set", &hosts.veth_robot, "down"]);
    std::thread::sleep(Duration::from_secs(2));
    ip(&["-n", &hosts.robot, "link", "set", &hosts.veth_robot, "up"]);

    pair.finish(Duration::from_secs(180));
    let linked = main.summary();
    let robot_summary = robot.summary();
    eprintln!(
        "faults across the link: ticks {}, misses {}, rejected commands {} (main) {} (robot), \
         max command gap {} ms, link restarts {}, episodes {} written, {} discarded; robot: {}",
        linked["ticks"],
        linked["deadline_misses"],
        linked["rejected_commands"],
        robot_summary["rejected_commands"],
        linked["max_command_gap_ms"],
        linked["link_restarts"],
        linked["episodes_written"],
        linked["episodes_discarded"],
        robot_summary["services"]
    );
    assert_eq!(linked["ended"], "completed (duration)", "{linked}");
    assert_eq!(linked["link_restarts"], 1, "{linked}");
    let driver_restarts = robot_summary["services"]
        .as_array()
        .and_then(|a| a.iter().find(|s| s["name"] == "driver"))
        .map(|s| s["restarts"].clone());
    assert_eq!(
        driver_restarts,
        Some(serde_json::json!(1)),
        "{robot_summary}"
    );
    // The group came back after each fault: most of the run's ticks made a
    // command, and every episode that ended was written or discarded with
    // a reason, none lost.
    let ticks = linked["ticks"].as_u64().unwrap_or(0);
    assert!(ticks > 700, "{linked}");
    let ended = linked["episodes"].as_array().map_or(0, Vec::len) as u64;
    let written = linked["episodes_written"].as_u64().unwrap_or(0);
    let discarded = linked["episodes_discarded"].as_u64().unwrap_or(0);
    assert!(written >= 1, "{linked}");
    assert_eq!(written + discarded, ended, "{linked}");
    main.assert_clean(&linked);
    robot.assert_clean(&robot_summary);
}

/// `teleop swap-driver` run on the main host, the request crossing the link.
fn swap_across(hosts: &Hosts, main: &Run, to: &str) -> String {
    let mut swap =
        Command::new(teleop_integration_tests::workspace_root().join("target/release/teleop"));
    swap.args(["swap-driver", "--prefix", &main.prefix, to]);
    let out = Hosts::inside(&hosts.main, &swap)
        .output()
        .expect("teleop swap-driver");
    assert_success(&out);
    let text = String::from_utf8_lossy(&out.stderr).into_owned();
    // The tool confirms by the driver kind of the observations it receives
    // on the main host: the new driver's, across the link.
    assert!(text.contains(&format!("{to} driver running")), "{text}");
    text
}

#[test]
fn the_driver_on_the_other_host_is_swapped_to_another_kind_and_back() {
    let _one = ONE_PAIR.lock().unwrap_or_else(|e| e.into_inner());
    let hosts = hosts();
    let main = Run::new("fsm");
    let robot = Run::new("fsr");
    // The robot's host runs the hardware driver against the robot emulator
    // on its own loopback (the emulator's port is in its namespace only).
    let run = "episodes = 0\n[clock]\nmode = \"fixed-rate\"\nrate-hz = 20\n\
               [driver]\nkind = \"hardware\"\n\
               [hardware]\ncontroller = \"127.0.0.1:49231\"\nbind = \"127.0.0.1:0\"\n\
               [emulator]\nenabled = true\nport = 49231\nseed = 1\n";
    let profile = write_profile_with(main.dir.path(), Some(&hosts.main_address), run);
    let pair = FixedRatePair::start(&hosts, &main, &robot, &profile, &["--duration-s", "30"]);
    run_dir_of(&main);
    std::thread::sleep(Duration::from_secs(6));
    let to_sim = swap_across(&hosts, &main, "sim");
    std::thread::sleep(Duration::from_secs(6));
    let back = swap_across(&hosts, &main, "hardware");
    eprintln!("swap across the link: {} / {}", to_sim.trim(), back.trim());
    pair.finish(Duration::from_secs(120));
    let linked = main.summary();
    let robot_summary = robot.summary();
    eprintln!(
        "swaps on the robot's host: {}; main: ticks {}, misses {}, max command gap {} ms",
        robot_summary["swaps"],
        linked["ticks"],
        linked["deadline_misses"],
        linked["max_command_gap_ms"]
    );
    assert_eq!(linked["ended"], "completed (duration)", "{linked}");
    // The robot's host made both swaps, and the new driver got commands
    // after each.
    let swaps: Vec<(String, String, bool)> = robot_summary["swaps"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|s| {
                    (
                        s["from"].as_str().unwrap_or_default().to_owned(),
                        s["to"].as_str().unwrap_or_default().to_owned(),
                        s["gap_ms"].is_number(),
                    )
                })
                .collect()
        })
        .unwrap_or_default();
    assert_eq!(
        swaps,
        [
            ("hardware".to_owned(), "sim".to_owned(), true),
            ("sim".to_owned(), "hardware".to_owned(), true)
        ],
        "{robot_summary}"
    );
    // The group went on: most of the run's ticks made a command; each swap
    // aborted the episode it interrupted (the new driver starts its own
    // world), and every other episode that ended was written or discarded
    // with a reason.
    let ticks = linked["ticks"].as_u64().unwrap_or(0);
    assert!(ticks > 450, "{linked}");
    assert_eq!(linked["episodes_aborted"], 2, "{linked}");
    let ended = linked["episodes"].as_array().map_or(0, Vec::len) as u64;
    let written = linked["episodes_written"].as_u64().unwrap_or(0);
    let discarded = linked["episodes_discarded"].as_u64().unwrap_or(0);
    assert!(written >= 1, "{linked}");
    assert_eq!(written + discarded + 2, ended, "{linked}");
    main.assert_clean(&linked);
    robot.assert_clean(&robot_summary);
}

/// The pipeline bench.
fn bench_command() -> Command {
    Command::new(
        teleop_integration_tests::workspace_root().join("target/release/teleop-bench-pipeline"),
    )
}

/// The figures after `name` on the line of the bench's output that starts
/// with it and whose next word is `first` (a number for a run's row, a
/// hop for a crossing's), as numbers ("-" as None).
fn bench_row(stdout: &str, name: &str, first: impl Fn(&str) -> bool) -> Vec<Option<f64>> {
    let row = stdout
        .lines()
        .filter_map(|l| l.strip_prefix(name))
        .map(|rest| rest.split_whitespace().collect::<Vec<_>>())
        .find(|words| words.first().is_some_and(|w| first(w)))
        .unwrap_or_else(|| panic!("no row {name:?} in\n{stdout}"));
    row.iter()
        .skip_while(|w| w.parse::<f64>().is_err() && **w != "-")
        .map(|w| w.parse().ok())
        .collect()
}

#[test]
fn the_pipeline_bench_measures_the_group_over_two_hosts() {
    let _one = ONE_PAIR.lock().unwrap_or_else(|e| e.into_inner());
    // Its prefix starts every run's of the bench; its scratch goes in the
    // directory.
    let bench = Run::new("bth");
    // 15 s: an episode completes (about 7 s of seed 11), so the crossings'
    // hops are recorded.
    let mut c = bench_command();
    c.args([
        "--only",
        "two-hosts",
        "--two-hosts",
        "15",
        "--prefix",
        &bench.prefix,
    ])
    .env("TMPDIR", bench.dir.path());
    let tunnel = two_hosts::tunnel_from_env();
    if let Some(tunnel) = &tunnel {
        c.arg("--two-hosts-tunnel").arg(tunnel);
    }
    let child = Spawned::start(&mut c);
    let pid = child.id();
    let out = child.wait(Duration::from_secs(600));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    eprintln!("{stdout}");
    assert_success(&out);

    let mut runs = vec![
        "2 hosts: one host".to_owned(),
        "2 hosts: teleop-link".to_owned(),
    ];
    if let Some(tunnel) = &tunnel {
        let name = tunnel.file_name().map(|n| n.to_string_lossy().into_owned());
        runs.push(format!("2 hosts: {}", name.unwrap_or_default()));
    }
    for (i, run) in runs.iter().enumerate() {
        let is_number = |w: &str| w.parse::<f64>().is_ok();
        let row = bench_row(&stdout, run, is_number);
        // secs, ticks, ticks/s, misses, p50, p99, p99.9, max, episodes, cpu %.
        let [
            Some(secs),
            Some(ticks),
            Some(rate),
            Some(misses),
            Some(p50),
            Some(p99),
            Some(p999),
            Some(max),
            Some(episodes),
            Some(_cpu),
        ] = row[..]
        else {
            panic!("{run}: {row:?}");
        };
        assert!((14.0..=16.0).contains(&secs), "{run}: {row:?}");
        assert!(
            ticks > 0.0 && (15.0..=25.0).contains(&rate),
            "{run}: {row:?}"
        );
        assert!(misses <= ticks && episodes >= 1.0, "{run}: {row:?}");
        assert!(
            0.0 < p50 && p50 <= p99 && p99 <= p999 && p999 <= max && max < 1000.0,
            "{run}: {row:?}"
        );
        // Each crossing: p50, p99 and, over the link, what it added.
        for hop in ["tick->observation", "observation->operator_input"] {
            let row = bench_row(&stdout, run, |w| w == hop);
            let (Some(Some(p50)), Some(Some(p99))) = (row.first(), row.get(1)) else {
                panic!("{run} {hop}: {row:?}");
            };
            assert!(
                0.0 < *p50 && p50 <= p99 && *p99 < 1000.0,
                "{run} {hop}: {row:?}"
            );
            assert_eq!(
                row.get(2).is_some_and(Option::is_some),
                i > 0,
                "{run} {hop}: {row:?}"
            );
        }
        let row = bench_row(&stdout, run, |w| w == "tick->command");
        assert_eq!(row.first().copied().flatten(), Some(p50), "{run}: {row:?}");
    }

    // Nothing of it left: processes, shared memory, discovery directories,
    // namespaces, its scratch.
    assert_eq!(processes_under(&bench.prefix), Vec::<i32>::new());
    let left = teleop_runtime::ipc::shared_memory_files(&bench.prefix);
    assert!(left.is_empty(), "shared memory left: {left:?}");
    let discovery: Vec<_> = std::fs::read_dir("/tmp/iceoryx2")
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(&bench.prefix))
        .map(|e| e.path())
        .collect();
    assert!(discovery.is_empty(), "discovery left: {discovery:?}");
    let namespaces = Command::new("ip")
        .args(["netns", "list"])
        .output()
        .expect("ip netns list");
    let namespaces = String::from_utf8_lossy(&namespaces.stdout);
    assert!(
        !namespaces.contains(&format!("m{pid}_")) && !namespaces.contains(&format!("r{pid}_")),
        "{namespaces}"
    );
    let scratch = bench
        .dir
        .path()
        .join(format!("teleop-bench-pipeline-{pid}"));
    assert!(!scratch.exists(), "{} left", scratch.display());
}

#[test]
fn the_pipeline_bench_says_in_one_line_what_two_hosts_lack() {
    let empty = tempfile::tempdir().expect("temporary directory");
    for (env, value, says) in [
        (
            "CARGO_HOME",
            empty.path().as_os_str(),
            "teleop-link is not installed",
        ),
        ("PATH", empty.path().as_os_str(), "need `ip`"),
    ] {
        let out = bench_command()
            .args(["--only", "two-hosts", "--two-hosts", "5"])
            .env(env, value)
            .output()
            .expect("the bench");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{env}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(says),
            "{env}: {err}"
        );
        assert_eq!(err.trim_end().lines().count(), 1, "{env}: {err}");
    }
}
