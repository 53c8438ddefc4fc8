//! The pipeline bench's two-host case: the fixed-rate 20 Hz group on one
//! host, then across two network namespaces with each tunnel, in one run on
//! one machine, with each crossing's percentiles against one host.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::Value;
use teleop_benches::guarded::{self, Guarded};
use teleop_benches::two_hosts::{self, Hosts};

use super::{latest_summary, print_header, print_row};

/// The two-host case's run: the two-host test's fixed-rate profile.
const TWO_HOSTS_PROFILE: &str = "task = \"gripper-pick-place\"\nseed = 11\nepisodes = 0\n\
                                 [clock]\nmode = \"fixed-rate\"\nrate-hz = 20\n\
                                 [operator]\nprofile = \"skilled\"\n";

/// How long a host's launcher may take past its run's seconds (start,
/// readiness across the link, stop).
const HOST_GRACE_S: f64 = 180.0;

/// The two-host case, its prerequisites checked.
pub(crate) struct TwoHostsSetup {
    seconds: f64,
    /// The tunnel programs over the link, in order: teleop-link, then the
    /// one `--two-hosts-tunnel` names.
    tunnels: Vec<PathBuf>,
}

/// One of the two-host case's runs: its name and the main host's summary
/// (the robot host's services' CPU added).
struct TwoHostsRun {
    name: String,
    summary: Value,
    cpu_percent: f64,
}

/// Removes what the runs under these prefixes left in shared memory, once
/// their processes are gone (on failure too).
struct Prefixes(Vec<String>);

impl Drop for Prefixes {
    fn drop(&mut self) {
        for prefix in &self.0 {
            let _ = teleop_runtime::ipc::remove_run_resources(prefix);
        }
    }
}

impl TwoHostsSetup {
    /// Checks root, `ip`, teleop-link and `tunnel` (one line each when
    /// missing).
    pub(crate) fn check(seconds: f64, tunnel: Option<&Path>) -> Result<Self> {
        two_hosts::check_can_create().context("--two-hosts")?;
        let mut tunnels = vec![two_hosts::installed_link_program().context("--two-hosts")?];
        if let Some(program) = tunnel {
            tunnels.push(two_hosts::find_program(program).with_context(|| {
                format!(
                    "--two-hosts-tunnel: {} was not found (a path, or a name on PATH or in ~/.cargo/bin)",
                    program.display()
                )
            })?);
        }
        Ok(Self { seconds, tunnels })
    }

    /// Runs the case (one host, then over the link per tunnel) and prints
    /// its rows and per-crossing figures.
    pub(crate) fn run(&self, launcher: &Path, stem: &str, scratch: &Path) -> Result<()> {
        // Ctrl-C now unwinds: the guards stop the hosts' launchers, the
        // namespaces go, the prefixes are cleaned.
        guarded::stop_on_signals()?;
        let mut prefixes = Prefixes(Vec::new());
        let seconds = self.seconds;
        let mut runs = Vec::new();
        let name = "2 hosts: one host".to_owned();
        eprintln!("running {name} for {seconds} s ...");
        let dir = scratch.join("two-hosts-0");
        std::fs::create_dir_all(&dir)?;
        let profile = dir.join("one-host.toml");
        std::fs::write(&profile, TWO_HOSTS_PROFILE)?;
        let prefix = format!("{stem}2h0o_");
        prefixes.0.push(prefix.clone());
        let one = dir.join("one");
        let command = host_command(launcher, &profile, &prefix, &one, seconds, false);
        let mut host = Guarded::start(&mut logged(command, &one)?, "the one-host run")?;
        let status = host.wait(secs(seconds + HOST_GRACE_S))?;
        if !status.success() {
            bail!(
                "the one-host run failed ({status}): {}",
                log_tail(&dir.join("one"))
            );
        }
        let summary = latest_summary(&dir.join("one/runs"))?;
        let cpu_percent = summary["services_cpu_percent"].as_f64().unwrap_or(0.0);
        runs.push(TwoHostsRun {
            name,
            summary,
            cpu_percent,
        });
        for (i, tunnel) in self.tunnels.iter().enumerate() {
            let program = tunnel.file_name().map_or_else(
                || tunnel.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            let name = format!("2 hosts: {program}");
            eprintln!("running {name} for {seconds} s ...");
            let dir = scratch.join(format!("two-hosts-{}", i + 1));
            std::fs::create_dir_all(&dir)?;
            let (main, robot) = (
                format!("{stem}2h{}m_", i + 1),
                format!("{stem}2h{}r_", i + 1),
            );
            prefixes.0.extend([main.clone(), robot.clone()]);
            let (summary, cpu_percent) =
                over_the_link(launcher, tunnel, &dir, (&main, &robot), seconds)?;
            runs.push(TwoHostsRun {
                name,
                summary,
                cpu_percent,
            });
        }
        drop(prefixes);
        print_two_hosts(&runs, seconds);
        Ok(())
    }
}

/// `seconds` as a duration (the bench's arguments are checked finite).
fn secs(seconds: f64) -> std::time::Duration {
    std::time::Duration::from_secs_f64(seconds.max(0.0))
}

/// The launcher's command for one host: `profile` under `prefix`, its runs
/// and dataset in `dir`; the main host (or one host) for `seconds`, the
/// robot's host (`remote`) until stopped.
fn host_command(
    launcher: &Path,
    profile: &Path,
    prefix: &str,
    dir: &Path,
    seconds: f64,
    remote: bool,
) -> Command {
    let mut c = Command::new(launcher);
    c.args(["run", "--profile"])
        .arg(profile)
        .args(["--quiet", "--prefix", prefix])
        .arg("--runs-dir")
        .arg(dir.join("runs"))
        .arg("--dataset")
        .arg(dir.join("dataset"));
    if remote {
        c.arg("--remote");
    } else {
        c.args(["--duration-s", &seconds.to_string()]);
    }
    c
}

/// `command` with its output in `dir/output.log` (kept off the bench's
/// table; [`log_tail`] quotes it on failure) and no input.
fn logged(mut command: Command, dir: &Path) -> Result<Command> {
    std::fs::create_dir_all(dir)?;
    let log = std::fs::File::create(dir.join("output.log"))?;
    command
        .stdin(std::process::Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log);
    Ok(command)
}

/// The last line of a host's output, and where the rest is.
fn log_tail(dir: &Path) -> String {
    let path = dir.join("output.log");
    let text = std::fs::read_to_string(&path).unwrap_or_default();
    let last = text.lines().rev().find(|l| !l.trim().is_empty());
    format!(
        "{} (its output: {})",
        last.unwrap_or("no output").trim(),
        path.display()
    )
}

/// One run over the link with `tunnel`: a fresh pair of hosts, the main
/// host for `seconds` and the robot's host until the main host's run
/// ended; the main host's summary and both hosts' services' CPU (%).
fn over_the_link(
    launcher: &Path,
    tunnel: &Path,
    dir: &Path,
    (main_prefix, robot_prefix): (&str, &str),
    seconds: f64,
) -> Result<(Value, f64)> {
    // Dropped last: the namespaces go after the launchers stopped.
    let hosts = Hosts::create()?;
    let certificates = two_hosts::link_certificates(launcher, dir, &hosts.main_address)?;
    let profile = dir.join("linked.toml");
    std::fs::write(
        &profile,
        format!(
            "{TWO_HOSTS_PROFILE}{}",
            two_hosts::link_section(&hosts.main_address, &certificates, Some(tunnel))
        ),
    )?;
    let (main_dir, robot_dir) = (dir.join("main"), dir.join("robot"));
    let inside = |ns: &str, prefix: &str, dir: &Path, remote: bool| {
        let command = host_command(launcher, &profile, prefix, dir, seconds, remote);
        logged(Hosts::inside(ns, &command), dir)
    };
    let mut main = Guarded::start(
        &mut inside(&hosts.main, main_prefix, &main_dir, false)?,
        "the main host",
    )?;
    let mut robot = Guarded::start(
        &mut inside(&hosts.robot, robot_prefix, &robot_dir, true)?,
        "the robot's host",
    )?;
    let main_status = main.wait(secs(seconds + HOST_GRACE_S)).inspect_err(|_| {
        // Both asked at once: the guards' stops then wait in parallel.
        main.signal(libc::SIGTERM);
        robot.signal(libc::SIGTERM);
    })?;
    robot.signal(libc::SIGINT);
    // A robot host slow to stop loses nothing measured: its guard stops it.
    let robot_exit = robot.wait(secs(60.0));
    let robot_ok = robot_exit.as_ref().is_ok_and(|s| s.success());
    let robot_status = match robot_exit {
        Ok(status) => status.to_string(),
        Err(e) => format!("not in time ({e:#})"),
    };
    if !main_status.success() {
        bail!(
            "the main host's run failed ({main_status}): {}; the robot's host: {}",
            log_tail(&main_dir),
            log_tail(&robot_dir)
        );
    }
    let summary = latest_summary(&main_dir.join("runs"))?;
    let robot_cpu = latest_summary(&robot_dir.join("runs"))
        .ok()
        .and_then(|s| s["services_cpu_percent"].as_f64());
    if !robot_ok || robot_cpu.is_none() {
        eprintln!(
            "note: the robot's host ended {robot_status}{}: {}",
            if robot_cpu.is_none() {
                ", no summary"
            } else {
                ""
            },
            log_tail(&robot_dir)
        );
    }
    let cpu = summary["services_cpu_percent"].as_f64().unwrap_or(0.0) + robot_cpu.unwrap_or(0.0);
    Ok((summary, cpu))
}

/// A hop's percentile `q` (`p50`, `p99`) in a summary's stage breakdown
/// (ns).
fn hop_ns(summary: &Value, hop: &str, q: &str) -> Option<f64> {
    summary["stage_breakdown"]
        .as_array()?
        .iter()
        .find(|h| h["hop"] == hop)?["ns"][q]
        .as_f64()
}

/// The two-host case's rows (one host first), then each run's crossings
/// against the one-host run.
fn print_two_hosts(runs: &[TwoHostsRun], seconds: f64) {
    println!(
        "two hosts: fixed-rate 20 Hz, no assist (gripper pick-and-place, seed 11, skilled), {seconds} s each: on one host, \
         then the driver in one network namespace (the robot's host) and every other stage in another (the main host), \
         joined by a veth pair on this machine and the link program named"
    );
    print_header(32);
    for run in runs {
        print_row(32, &run.name, &run.summary, run.cpu_percent);
    }
    println!(
        "the main host's figures (its clock, its receipts of the driver's); cpu %: both hosts' services and links, in % of one core"
    );
    let Some((reference, linked)) = runs.split_first() else {
        return;
    };
    for run in linked {
        let ended = run.summary["ended"].as_str().unwrap_or("?");
        if ended != "completed (duration)" {
            println!("note: {} ended {ended:?}", run.name);
        }
    }
    println!(
        "\nper crossing: a hop of the recorded stage breakdown whose two stages are stamped on different hosts (the driver,\n\
         which stamps observation and command_received, on the robot's host; the clock, operator and ik-blend on the main\n\
         host): tick->observation, the tick crossing to the driver, observation->operator_input, the observation\n\
         crossing back, and command->command_received, the command crossing to the driver (from its receipts); each\n\
         hop also holds the work of the stage that stamps its end. p50 and p99 in ms; added: this run less the one-host\n\
         run of this bench, percentile for percentile. The whole loop, tick->command, holds all three crossings. The\n\
         namespaces share CLOCK_MONOTONIC, so the hosts' stamps compare."
    );
    // The crossings, in loop order, as either run recorded them.
    let mut hops: Vec<String> = Vec::new();
    for run in runs {
        for h in run.summary["stage_breakdown"]
            .as_array()
            .into_iter()
            .flatten()
        {
            if let Some(hop) = h["hop"].as_str()
                && two_hosts::hop_crosses(hop, &two_hosts::REMOTE_ROLES) == Some(true)
                && !hops.iter().any(|x| x == hop)
            {
                hops.push(hop.to_owned());
            }
        }
    }
    // The receipts' hop is there without an episode; the others need one.
    let recorded = |r: &TwoHostsRun| r.summary["stage_breakdown_episodes"].as_u64().unwrap_or(0);
    if runs.iter().any(|r| recorded(r) == 0) {
        println!(
            "no recorded episode: the per-hop figures need one to complete (about 10 s at 20 Hz; give --two-hosts more seconds)"
        );
    }
    println!(
        "{:<32} {:<46} {:>9} {:>9} {:>10} {:>10}",
        "case", "crossing", "p50 ms", "p99 ms", "added p50", "added p99"
    );
    let fmt = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |ns| format!("{:.3}", ns / 1e6));
    let added = |v: Option<f64>, base: Option<f64>| match (v, base) {
        (Some(v), Some(b)) => format!("{:+.3}", (v - b) / 1e6),
        _ => "-".to_owned(),
    };
    for (i, run) in runs.iter().enumerate() {
        let s = &run.summary;
        // The reference's own row has nothing added.
        let base = |v: Option<f64>| (i > 0).then_some(v).flatten();
        let mut rows: Vec<(String, [Option<f64>; 4])> = hops
            .iter()
            .map(|hop| {
                let (p50, p99) = (hop_ns(s, hop, "p50"), hop_ns(s, hop, "p99"));
                let label = match hop.as_str() {
                    "tick->observation" => format!("{hop} (the tick)"),
                    "observation->operator_input" => format!("{hop} (the observation)"),
                    "command->command_received" => format!("{hop} (the command)"),
                    _ => hop.clone(),
                };
                let (b50, b99) = (
                    hop_ns(&reference.summary, hop, "p50"),
                    hop_ns(&reference.summary, hop, "p99"),
                );
                (label, [p50, p99, base(b50), base(b99)])
            })
            .collect();
        let loop_ns = |v: &Value, q: &str| v["tick_to_command_ns"][q].as_f64();
        rows.push((
            "tick->command (whole loop)".to_owned(),
            [
                loop_ns(s, "p50"),
                loop_ns(s, "p99"),
                base(loop_ns(&reference.summary, "p50")),
                base(loop_ns(&reference.summary, "p99")),
            ],
        ));
        for (label, [p50, p99, b50, b99]) in rows {
            println!(
                "{:<32} {:<46} {:>9} {:>9} {:>10} {:>10}",
                run.name,
                label,
                fmt(p50),
                fmt(p99),
                added(p50, b50),
                added(p99, b99)
            );
        }
    }
}
