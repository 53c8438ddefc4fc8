//! The group over two hosts: the simulated driver in one network namespace
//! (the robot's PC), every other stage in another (the operator's PC),
//! joined by iceoryx2's zenoh link tunnel over a veth pair, both started
//! with the deploy script on one profile. The lockstep run must complete
//! its episodes exactly as the same profile does on one host (same seed,
//! same episodes, value for value), and the test reports what each hop of
//! the loop costs across the link against one host.
//!
//! The namespaces, the veth pair and the 10.77.x.0/30 addresses are the
//! test's own; it needs root (CAP_NET_ADMIN) and `iox2-link-tunnel-zenoh`
//! (`.ci/run` installs it).

use std::process::{Command, Output};
use std::time::Duration;

use serde_json::Value;
use teleop_integration_tests::{Run, Spawned, assert_success};
use teleop_recorder::Dataset;

const EPISODES: u64 = 3;

/// Two network namespaces joined by a veth pair, removed on drop.
struct Hosts {
    main: String,
    robot: String,
    main_address: String,
}

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("running ip");
    assert!(
        out.status.success(),
        "ip {} failed: {} (the two-host test needs root to create network namespaces)",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr).trim()
    );
}

impl Hosts {
    fn create() -> Self {
        let id = std::process::id();
        let (main, robot) = (format!("tlh_m{id}"), format!("tlh_r{id}"));
        // Interface names have at most 15 bytes.
        let (veth_main, veth_robot) = (format!("tlm{id}"), format!("tlr{id}"));
        let subnet = id % 250;
        let hosts = Self {
            main: main.clone(),
            robot: robot.clone(),
            main_address: format!("10.77.{subnet}.1"),
        };
        ip(&["netns", "add", &main]);
        ip(&["netns", "add", &robot]);
        ip(&[
            "link",
            "add",
            &veth_main,
            "netns",
            &main,
            "type",
            "veth",
            "peer",
            "name",
            &veth_robot,
            "netns",
            &robot,
        ]);
        for (ns, dev, address) in [
            (&main, &veth_main, format!("10.77.{subnet}.1/30")),
            (&robot, &veth_robot, format!("10.77.{subnet}.2/30")),
        ] {
            ip(&["-n", ns, "addr", "add", &address, "dev", dev]);
            ip(&["-n", ns, "link", "set", dev, "up"]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
        }
        hosts
    }

    /// `command` run inside namespace `ns`.
    fn inside(ns: &str, command: &Command) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns]).arg(command.get_program());
        c.args(command.get_args());
        for (key, value) in command.get_envs() {
            if let Some(value) = value {
                c.env(key, value);
            }
        }
        if let Some(dir) = command.get_current_dir() {
            c.current_dir(dir);
        }
        c
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // What a failed run left in them (processes outlive their
        // namespace's name), then the namespaces: deleting one deletes its
        // end of the veth pair, and the pair.
        for ns in [&self.main, &self.robot] {
            if let Ok(out) = Command::new("ip").args(["netns", "pids", ns]).output() {
                for pid in String::from_utf8_lossy(&out.stdout).split_whitespace() {
                    let _ = Command::new("kill").args(["-9", pid]).status();
                }
            }
        }
        for ns in [&self.main, &self.robot] {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

fn write_profile(dir: &std::path::Path, endpoint: Option<&str>) -> String {
    let mut text = format!(
        "task = \"gripper-pick-place\"\nseed = 11\nepisodes = {EPISODES}\n\
         [clock]\nmode = \"lockstep\"\nrate-hz = 20\n[operator]\nprofile = \"skilled\"\n"
    );
    if let Some(endpoint) = endpoint {
        text.push_str(&format!(
            "[link]\nremote = [\"driver\"]\nendpoint = \"tcp/{endpoint}:7447\"\n"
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

#[test]
fn the_driver_on_another_host_runs_the_seeds_episodes_over_the_link_tunnel() {
    let hosts = Hosts::create();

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
    // The robot's host first: its tunnel keeps trying until the main
    // host's listens.
    let robot_child = Spawned::start(&mut Hosts::inside(
        &hosts.robot,
        &robot.command(&profile, &["--remote"]),
    ));
    let main_out = Spawned::start(&mut Hosts::inside(
        &hosts.main,
        &main.command(&profile, &[]),
    ))
    .wait(Duration::from_secs(240));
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

    // What the link costs per hop (medians, this run against one host).
    let (across, local) = (hop_medians(&linked), hop_medians(&reference));
    assert!(
        across.iter().any(|(hop, _)| hop.starts_with("tick->")),
        "the breakdown has the driver's hops: {linked}"
    );
    let tick_to_command = |s: &Value| s["tick_to_command_ns"]["p50"].as_f64().unwrap_or(0.0);
    // The stamps recorded stop at the command's sending; its crossing to
    // the driver shows in the tick-to-command figure (the driver's receipt).
    let (ours, theirs) = (tick_to_command(&linked), tick_to_command(&reference));
    let hops_sum = |hops: &[(String, f64)]| hops.iter().map(|(_, ns)| ns).sum::<f64>();
    eprintln!("hop: one host p50 -> over the link p50 (added), microseconds");
    eprintln!(
        "  tick->command received: {:.1} -> {:.1} ({:+.1}); command->driver by difference: {:.1} -> {:.1}",
        theirs / 1e3,
        ours / 1e3,
        (ours - theirs) / 1e3,
        (theirs - hops_sum(&local)) / 1e3,
        (ours - hops_sum(&across)) / 1e3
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
