//! The pipeline bench: runs the whole process group through the launcher
//! (recorder on) and prints tick-to-command percentiles at the driver,
//! deadline misses and every hop's latency (the run's `summary.json`
//! breakdown) for fixed-rate 20 Hz with the assist at gamma 0.5, 100 Hz and
//! 1 kHz without it, and the lockstep throughput.
//!
//! `teleop-bench-pipeline [--seconds-20hz S] [--seconds-100hz S] [--seconds-1khz S] [--seconds-lockstep S] [--model PATH] [--spin-us N,N..] [--console off,on,page] [--quick] [--two-hosts S [--two-hosts-tunnel PROGRAM]] [--only CASE,CASE..] [--prefix STEM]`
//!
//! Defaults: 30 s, 60 s, 60 s and 20 s. `--spin-us` runs each fixed-rate
//! case once per `realtime.spin-us` value, one after the other (default:
//! the profile's), so the values compare within one run. `--console` does
//! the same for the console: `off` (default), `on` (the console runs, no
//! page open) and `page` (a headless Chromium keeps the page open for the
//! run: `node tests/browser/watch.mjs`, which needs Debian's chromium and
//! `npm ci --prefix tests/browser`; it prints the frames the page received
//! and drew a second). With the console on, `off` runs too, first, and
//! each console case is compared with it: the baseline measured in the
//! same run, on the same machine. The assist case uses `--model`
//! (default `models/default.safetensors`, the deploy script's), and when it
//! is missing bootstraps a small one in the scratch directory (10 episodes:
//! the latency depends on the network's size, not on how well it learned).
//! The launcher binary is taken from beside this executable (build with
//! `cargo build --release --bins`). `--only CASE,CASE..` runs only the
//! cases named (`fixed-20hz-ast`, `fixed-100hz`, `fixed-1khz`,
//! `lockstep-20hz`, `lockstep-240hz`, `two-hosts`); `--prefix STEM` starts
//! every run's iceoryx2 prefix (default `tlpbp<pid>_`).
//!
//! `--two-hosts S` adds the two-host case, after the others: the
//! fixed-rate 20 Hz group without the assist (gripper pick-and-place, seed
//! 11, skilled operator, `episodes = 0`, the two-host test's profile) for
//! S seconds, first on one host (the reference), then over two hosts: two
//! network namespaces on this machine joined by a veth pair, the driver in
//! one (the robot's host) and every other stage in the other (the main
//! host), each host's launcher started inside its namespace, joined by
//! teleop-link (`~/.cargo/bin/teleop-link`, "after"); with
//! `--two-hosts-tunnel PROGRAM` (`iox2-link-tunnel-zenoh`, iceoryx2's
//! own: "before") also over the link with that program, all in one run on
//! one machine. It needs root (the namespaces) and `ip`, and says so in one
//! line when either or teleop-link is missing. Each run prints a row like
//! the others (the main host's figures; cpu % is both hosts' services),
//! then each run's per-crossing figures. "Per crossing" is a hop of the
//! recorded stage breakdown whose two stages are stamped on different
//! hosts (with the driver on the robot's host: tick->observation, the tick
//! crossing to the driver, observation->operator_input, the observation
//! crossing back, and command->command_received, the command crossing to
//! the driver, from the driver's receipts; each hop also holds the work of
//! the stage that stamps its end), its p50 and p99, and what the run over
//! the link adds to the same hop on one host ("added": link less
//! reference, percentile for percentile); the whole loop, tick->command,
//! is shown with its p50 and p99 added. The namespaces
//! share CLOCK_MONOTONIC, so the two hosts' stamps compare directly. The
//! per-hop figures need an episode to complete (about 10 s at 20 Hz). The
//! namespaces are removed and every process stopped on failure and on
//! Ctrl-C too.

use std::path::{Path, PathBuf};
use std::process::Command;

mod two_hosts_case;

use anyhow::{Context, Result, bail};
use serde_json::Value;
use two_hosts_case::TwoHostsSetup;

/// Whether the console runs, and a page watches it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Console {
    Off,
    On,
    Page,
}

impl Console {
    fn parse(text: &str) -> Result<Self, String> {
        Ok(match text {
            "off" => Console::Off,
            "on" => Console::On,
            "page" => Console::Page,
            other => return Err(format!("{other:?} is not off, on or page")),
        })
    }

    fn suffix(self) -> &'static str {
        match self {
            Console::Off => "",
            Console::On => " console",
            Console::Page => " console+page",
        }
    }
}

/// A port free right now on loopback.
fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// Whether the console on `port` serves its page.
fn page_served(port: u16) -> bool {
    use std::io::{Read, Write};
    let Ok(mut s) = std::net::TcpStream::connect(("127.0.0.1", port)) else {
        return false;
    };
    let _ = s.set_read_timeout(Some(std::time::Duration::from_secs(1)));
    let request = format!("GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n");
    let mut buf = [0u8; 64];
    s.write_all(request.as_bytes()).is_ok()
        && s.read(&mut buf)
            .is_ok_and(|n| String::from_utf8_lossy(&buf[..n]).contains(" 200 "))
}

struct Case {
    name: &'static str,
    mode: &'static str,
    rate_hz: f64,
    seconds: f64,
    /// The assist at gamma 0.5 with this model, or human-only.
    assist: Option<PathBuf>,
}

/// The profile with `realtime.spin-us` set to `spin_us` (None: as it is)
/// and the console on `console_port` (None: as it is).
fn profile_with(
    profile: &Path,
    spin_us: Option<u32>,
    console_port: Option<u16>,
    scratch: &Path,
) -> Result<PathBuf> {
    if spin_us.is_none() && console_port.is_none() {
        return Ok(profile.to_owned());
    }
    let mut text = std::fs::read_to_string(profile)
        .with_context(|| format!("reading {}", profile.display()))?;
    for (table, flag) in [("[realtime]", "--spin-us"), ("[console]", "--console")] {
        if text.lines().any(|l| l.trim() == table) {
            bail!(
                "{} has a {table} table: set it there instead of {flag}",
                profile.display()
            );
        }
    }
    if let Some(spin) = spin_us {
        text.push_str(&format!("\n[realtime]\nspin-us = {spin}\n"));
    }
    if let Some(port) = console_port {
        text.push_str(&format!(
            "\n[console]\nenabled = true\nbind = \"127.0.0.1:{port}\"\n"
        ));
    }
    let path = scratch.join(format!(
        "profile-spin-{}-console-{}.toml",
        spin_us.map_or("default".to_owned(), |s| s.to_string()),
        console_port.unwrap_or(0)
    ));
    std::fs::write(&path, text)?;
    Ok(path)
}

/// Keeps a headless page on the console at `port` for `seconds` (once it
/// serves); its JSON line (frames received and drawn a second).
fn watch_page(root: &Path, port: u16, seconds: f64) -> Result<Value> {
    let start = std::time::Instant::now();
    while !page_served(port) {
        if start.elapsed() > std::time::Duration::from_secs(60) {
            bail!("the console did not serve its page on port {port} within 60 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let out = Command::new("node")
        .arg(root.join("tests/browser/watch.mjs"))
        .args(["--url", &format!("http://127.0.0.1:{port}/")])
        .args(["--seconds", &format!("{}", (seconds - 3.0).max(1.0))])
        .output()
        .context("running node tests/browser/watch.mjs (needs node, chromium and npm ci --prefix tests/browser)")?;
    if !out.status.success() {
        bail!(
            "the page watcher failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    serde_json::from_slice(&out.stdout).context("the page watcher's JSON")
}

fn run_case(
    launcher: &Path,
    profile: &Path,
    case: &Case,
    stem: &str,
    scratch: &Path,
) -> Result<Value> {
    let runs = scratch.join(format!("runs-{}", case.name));
    let prefix = format!("{stem}{}_", case.rate_hz as u64);
    let status = Command::new(launcher)
        .args(["run", "--profile"])
        .arg(profile)
        .args([
            "--mode",
            case.mode,
            "--rate-hz",
            &case.rate_hz.to_string(),
            "--episodes",
            "0",
        ])
        .args([
            "--duration-s",
            &case.seconds.to_string(),
            "--quiet",
            "--prefix",
            &prefix,
        ])
        .args(match &case.assist {
            Some(model) => vec![
                "--gamma".into(),
                "0.5".into(),
                "--model".into(),
                model.clone().into_os_string(),
                "--bootstrap-episodes".into(),
                "10".into(),
            ],
            None => vec!["--no-agent".into()],
        })
        .arg("--runs-dir")
        .arg(&runs)
        .arg("--dataset")
        .arg(scratch.join(format!("dataset-{}", case.name)))
        .stdout(std::process::Stdio::null())
        .status()
        .with_context(|| format!("running {}", launcher.display()))?;
    if !status.success() {
        bail!("{} failed: {status}", case.name);
    }
    latest_summary(&runs)
}

/// The `summary.json` of the latest run under `runs` (a bootstrap before
/// it has its own run directory); run ids start with the time in hex, so
/// they sort by start.
fn latest_summary(runs: &Path) -> Result<Value> {
    let dir = std::fs::read_dir(runs)
        .with_context(|| format!("reading {}", runs.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .max()
        .with_context(|| format!("no run directory under {}", runs.display()))?;
    let path = dir.join("summary.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))
}

/// The pipeline bench: the whole group through the launcher, per case
/// tick-to-command percentiles, misses and every hop.
#[derive(Debug, clap::Parser)]
#[command(name = "teleop-bench-pipeline", version)]
struct Cli {
    /// Seconds of the 20 Hz case with the assist at gamma 0.5.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    seconds_20hz: f64,
    /// Seconds of the 100 Hz case.
    #[arg(long, value_name = "S", default_value_t = 60.0)]
    seconds_100hz: f64,
    /// Seconds of the 1 kHz case.
    #[arg(long, value_name = "S", default_value_t = 60.0)]
    seconds_1khz: f64,
    /// Seconds of each lockstep case.
    #[arg(long, value_name = "S", default_value_t = 20.0)]
    seconds_lockstep: f64,
    /// The 20 Hz case's model (default: models/default.safetensors,
    /// bootstrapped into the scratch directory when missing).
    #[arg(long, value_name = "PATH")]
    model: Option<PathBuf>,
    /// Run each fixed-rate case once per realtime.spin-us value.
    #[arg(long, value_name = "N,N..", value_delimiter = ',')]
    spin_us: Vec<u32>,
    /// Run each fixed-rate case once per console setting: off, on (no
    /// page) or page (a headless Chromium watching).
    #[arg(long, value_name = "off,on,page", value_delimiter = ',', default_value = "off", value_parser = Console::parse)]
    console: Vec<Console>,
    /// 10 s, 10 s and 5 s (25 s at 20 Hz, so an episode completes).
    #[arg(long)]
    quick: bool,
    /// Also run the fixed-rate 20 Hz group without the assist for S
    /// seconds on one host, then over two hosts (network namespaces joined
    /// by a veth pair, the driver on the robot's host) with teleop-link;
    /// needs root, ip and teleop-link.
    #[arg(long, value_name = "S")]
    two_hosts: Option<f64>,
    /// The two-host case also over the link with this tunnel program (a
    /// path, or a name on PATH or in ~/.cargo/bin: iox2-link-tunnel-zenoh
    /// for iceoryx2's own).
    #[arg(long, value_name = "PROGRAM", requires = "two_hosts")]
    two_hosts_tunnel: Option<PathBuf>,
    /// Run only these cases: fixed-20hz-ast, fixed-100hz, fixed-1khz,
    /// lockstep-20hz, lockstep-240hz, two-hosts (with --two-hosts).
    #[arg(long, value_name = "CASE,CASE..", value_delimiter = ',', value_parser = parse_case_name)]
    only: Vec<String>,
    /// The start of every run's iceoryx2 prefix (default tlpbp<pid>_).
    #[arg(long, value_name = "STEM")]
    prefix: Option<String>,
}

/// Every case's name, as `--only` takes them.
const CASE_NAMES: [&str; 6] = [
    "fixed-20hz-ast",
    "fixed-100hz",
    "fixed-1khz",
    "lockstep-20hz",
    "lockstep-240hz",
    TWO_HOSTS,
];

/// The two-host case's name.
const TWO_HOSTS: &str = "two-hosts";

fn parse_case_name(text: &str) -> Result<String, String> {
    if CASE_NAMES.contains(&text) {
        Ok(text.to_owned())
    } else {
        Err(format!("{text:?} is not a case: {}", CASE_NAMES.join(", ")))
    }
}

/// The longest suffix a run adds to the prefix stem (`1000_`, `2h1m_`).
const PREFIX_SUFFIX_LEN: usize = 5;

fn main() -> std::process::ExitCode {
    use clap::Parser as _;
    teleop_runtime::cli::exit_code(run(Cli::parse()))
}

fn run(cli: Cli) -> Result<()> {
    let selected = |name: &str| cli.only.is_empty() || cli.only.iter().any(|c| c == name);
    let two_hosts_seconds = cli.two_hosts.filter(|_| selected(TWO_HOSTS));
    if cli.two_hosts.is_none() && cli.only.iter().any(|c| c == TWO_HOSTS) {
        bail!("--only two-hosts needs --two-hosts S (its seconds)");
    }
    if let Some(s) = cli.two_hosts
        && !(s.is_finite() && s > 0.0)
    {
        bail!("--two-hosts {s}: the seconds must be more than 0");
    }
    let stem = cli
        .prefix
        .clone()
        .unwrap_or_else(|| format!("tlpbp{}_", std::process::id()));
    let max_stem = teleop_runtime::ipc::MAX_PREFIX_LEN - PREFIX_SUFFIX_LEN;
    if stem.len() > max_stem {
        bail!(
            "--prefix {stem:?} is {} bytes: at most {max_stem}",
            stem.len()
        );
    }
    // What the two-host case needs, before any case runs.
    let two_hosts = match two_hosts_seconds {
        Some(seconds) => Some(TwoHostsSetup::check(
            seconds,
            cli.two_hosts_tunnel.as_deref(),
        )?),
        None => None,
    };
    let (mut secs, mut secs_20hz) = (
        (cli.seconds_100hz, cli.seconds_1khz, cli.seconds_lockstep),
        cli.seconds_20hz,
    );
    if cli.quick {
        secs = (10.0, 10.0, 5.0);
        // An episode takes about 10 s at 20 Hz: the breakdown needs one.
        secs_20hz = 25.0;
    }
    let model = cli.model;
    let spins: Vec<Option<u32>> = if cli.spin_us.is_empty() {
        vec![None]
    } else {
        cli.spin_us.into_iter().map(Some).collect()
    };
    // A console case is compared with the same case without it, run first.
    let mut consoles = cli.console;
    if consoles.iter().any(|c| *c != Console::Off) {
        consoles.retain(|c| *c != Console::Off);
        consoles.insert(0, Console::Off);
    }
    let exe = std::env::current_exe()?;
    let bin_dir = exe.parent().context("bench executable has no directory")?;
    let launcher = bin_dir.join("teleop");
    let root: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let profile = root.join("deploy/profiles/default.toml");
    let scratch =
        std::env::temp_dir().join(format!("teleop-bench-pipeline-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let model = model.unwrap_or_else(|| root.join("models/default.safetensors"));
    let model = if model.exists() {
        model
    } else {
        if selected("fixed-20hz-ast") {
            eprintln!(
                "{} is missing: the 20 Hz case bootstraps a small model first",
                model.display()
            );
        }
        scratch.join("model.safetensors")
    };
    let cases = [
        Case {
            name: "fixed-20hz-ast",
            mode: "fixed-rate",
            rate_hz: 20.0,
            seconds: secs_20hz,
            assist: Some(model),
        },
        Case {
            name: "fixed-100hz",
            mode: "fixed-rate",
            rate_hz: 100.0,
            seconds: secs.0,
            assist: None,
        },
        Case {
            name: "fixed-1khz",
            mode: "fixed-rate",
            rate_hz: 1000.0,
            seconds: secs.1,
            assist: None,
        },
        Case {
            name: "lockstep-20hz",
            mode: "lockstep",
            rate_hz: 20.0,
            seconds: secs.2,
            assist: None,
        },
        Case {
            name: "lockstep-240hz",
            mode: "lockstep",
            rate_hz: 240.0,
            seconds: secs.2,
            assist: None,
        },
    ];
    let cases: Vec<&Case> = cases.iter().filter(|c| selected(c.name)).collect();
    if cases.is_empty() {
        // --only two-hosts (checked above: the case is on).
        if let Some(setup) = two_hosts {
            setup.run(&launcher, &stem, &scratch)?;
        }
        let _ = std::fs::remove_dir_all(&scratch);
        return Ok(());
    }
    println!(
        "pipeline bench: clock, driver-sim, operator, ik-blend, recorder and launcher (+ assist up to gamma 0.5, the default profile's adaptive gamma, in the -ast case, else gamma 0)"
    );
    print_header(23);
    let mut breakdowns = Vec::new();
    let mut pages = Vec::new();
    // (case, spin, console, summary): for the comparisons with `off`.
    let mut results: Vec<(&str, Option<u32>, Console, Value)> = Vec::new();
    let runs = cases.iter().copied().flat_map(|case| {
        // Spinning and the console are for fixed-rate runs only (the loop
        // is busy in lockstep).
        let (spins, consoles) = if case.mode == "fixed-rate" {
            (spins.clone(), consoles.clone())
        } else {
            (vec![None], vec![Console::Off])
        };
        spins.into_iter().flat_map(move |spin| {
            consoles
                .clone()
                .into_iter()
                .map(move |console| (case, spin, console))
        })
    });
    for (case, spin, console) in runs {
        let name = match spin {
            Some(us) => format!("{} spin{us}{}", case.name, console.suffix()),
            None => format!("{}{}", case.name, console.suffix()),
        };
        eprintln!("running {name} for {} s ...", case.seconds);
        let port = (console != Console::Off).then(free_port).transpose()?;
        let profile = profile_with(&profile, spin, port, &scratch)?;
        let (s, page) = std::thread::scope(|scope| -> Result<(Value, Option<Value>)> {
            let watcher = match (console, port) {
                (Console::Page, Some(port)) => {
                    let root = &root;
                    Some(scope.spawn(move || watch_page(root, port, case.seconds)))
                }
                _ => None,
            };
            let s = run_case(&launcher, &profile, case, &stem, &scratch)?;
            let page = match watcher {
                Some(w) => Some(
                    w.join()
                        .map_err(|_| anyhow::anyhow!("the page watcher panicked"))??,
                ),
                None => None,
            };
            Ok((s, page))
        })?;
        if let Some(page) = page {
            pages.push((name.clone(), page));
        }
        breakdowns.push((name.clone(), s["stage_breakdown"].clone()));
        results.push((case.name, spin, console, s.clone()));
        let cpu = s["services_cpu_percent"].as_f64().unwrap_or(0.0);
        print_row(23, &name, &s, cpu);
    }
    println!("cpu %: the services' CPU time over the run, in % of one core");
    println!(
        "tick->command: the clock's tick stamp to the command's arrival at the driver (the physics runs ahead of the tick, after the command's receipt)"
    );
    let compared: Vec<String> = results
        .iter()
        .filter(|(_, _, console, _)| *console != Console::Off)
        .filter_map(|(case, spin, console, s)| {
            let (_, _, _, base) = results
                .iter()
                .find(|(c, sp, co, _)| c == case && sp == spin && *co == Console::Off)?;
            let p99 = |v: &Value| v["tick_to_command_ns"]["p99"].as_f64().unwrap_or(0.0) / 1e6;
            let misses = |v: &Value| v["deadline_misses"].as_u64().unwrap_or(0);
            Some(format!(
                "{:<23} misses {} against {} off, tick->command p99 {:.3} ms against {:.3} ms off ({:.2}x)",
                format!(
                    "{case}{}{}",
                    spin.map_or(String::new(), |us| format!(" spin{us}")),
                    console.suffix()
                ),
                misses(s),
                misses(base),
                p99(s),
                p99(base),
                p99(s) / p99(base).max(1e-9)
            ))
        })
        .collect();
    if !compared.is_empty() {
        println!("\nthe console against the same case without it, in this run:");
        for line in compared {
            println!("{line}");
        }
    }
    if !pages.is_empty() {
        println!(
            "\nthe console's page (headless Chromium, WebGL in software where there is no GPU):"
        );
        for (name, page) in &pages {
            println!(
                "{name:<23} {:.1} frames received a second, {:.1} drawn",
                page["frames_per_s"].as_f64().unwrap_or(0.0),
                page["drawn_per_s"].as_f64().unwrap_or(0.0)
            );
        }
    }
    println!(
        "\nper hop, from the stage stamps of the recorded episodes, the last from the driver's receipts (us: p50 / p99 / p99.9):"
    );
    for (name, hops) in breakdowns {
        let us = |v: &Value| v.as_f64().unwrap_or(0.0) / 1e3;
        let line: Vec<String> = hops
            .as_array()
            .map(Vec::as_slice)
            .unwrap_or_default()
            .iter()
            .map(|h| {
                let ns = &h["ns"];
                format!(
                    "{} {:.0}/{:.0}/{:.0}",
                    h["hop"].as_str().unwrap_or("?"),
                    us(&ns["p50"]),
                    us(&ns["p99"]),
                    us(&ns["p999"])
                )
            })
            .collect();
        println!("{name:<23} {}", line.join(", "));
    }
    if let Some(setup) = two_hosts {
        println!();
        setup.run(&launcher, &stem, &scratch)?;
    }
    let _ = std::fs::remove_dir_all(&scratch);
    Ok(())
}

/// The header of the cases' table, its first column `width` wide.
fn print_header(width: usize) {
    println!(
        "{:<width$} {:>7} {:>9} {:>10} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>6}",
        "case",
        "secs",
        "ticks",
        "ticks/s",
        "misses",
        "p50 ms",
        "p99 ms",
        "p99.9 ms",
        "max ms",
        "episodes",
        "cpu %"
    );
}

/// One case's row from its run's `summary.json`, with `cpu_percent`.
fn print_row(width: usize, name: &str, s: &Value, cpu_percent: f64) {
    let l = &s["tick_to_command_ns"];
    let ms = |v: &Value| v.as_f64().unwrap_or(0.0) / 1e6;
    println!(
        "{:<width$} {:>7.1} {:>9} {:>10.1} {:>7} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>9} {:>6.1}",
        name,
        s["duration_s"].as_f64().unwrap_or(0.0),
        s["ticks"].as_u64().unwrap_or(0),
        s["ticks_per_s"].as_f64().unwrap_or(0.0),
        s["deadline_misses"].as_u64().unwrap_or(0),
        ms(&l["p50"]),
        ms(&l["p99"]),
        ms(&l["p999"]),
        ms(&l["max"]),
        s["episodes"].as_array().map_or(0, Vec::len),
        cpu_percent,
    );
}
