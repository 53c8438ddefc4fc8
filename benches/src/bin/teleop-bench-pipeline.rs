//! The pipeline bench: runs the whole process group through the launcher
//! (recorder on) and prints tick-to-command percentiles at the driver,
//! deadline misses and every hop's latency (the run's `summary.json`
//! breakdown) for fixed-rate 20 Hz with the assist at gamma 0.5, 100 Hz and
//! 1 kHz without it, and the lockstep throughput.
//!
//! `teleop-bench-pipeline [--seconds-20hz S] [--seconds-100hz S] [--seconds-1khz S] [--seconds-lockstep S] [--model PATH] [--spin-us N,N..] [--quick]`
//!
//! Defaults: 30 s, 60 s, 60 s and 20 s. `--spin-us` runs each fixed-rate
//! case once per `realtime.spin-us` value, one after the other (default:
//! the profile's), so the values compare within one run. The assist case uses `--model`
//! (default `models/default.safetensors`, the deploy script's), and when it
//! is missing bootstraps a small one in the scratch directory (10 episodes:
//! the latency depends on the network's size, not on how well it learned).
//! The launcher binary is taken from beside this executable (build with
//! `cargo build --release --bins`).

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::Value;

struct Case {
    name: &'static str,
    mode: &'static str,
    rate_hz: f64,
    seconds: f64,
    /// The assist at gamma 0.5 with this model, or human-only.
    assist: Option<PathBuf>,
}

/// The profile with `realtime.spin-us` set to `spin_us` (None: as it is).
fn profile_with_spin(profile: &Path, spin_us: Option<u32>, scratch: &Path) -> Result<PathBuf> {
    let Some(spin) = spin_us else {
        return Ok(profile.to_owned());
    };
    let text = std::fs::read_to_string(profile)
        .with_context(|| format!("reading {}", profile.display()))?;
    if text.lines().any(|l| l.trim() == "[realtime]") {
        bail!(
            "{} has a [realtime] table: set spin-us there instead of --spin-us",
            profile.display()
        );
    }
    let path = scratch.join(format!("profile-spin-{spin}.toml"));
    std::fs::write(&path, format!("{text}\n[realtime]\nspin-us = {spin}\n"))?;
    Ok(path)
}

fn run_case(launcher: &Path, profile: &Path, case: &Case, scratch: &Path) -> Result<Value> {
    let runs = scratch.join(format!("runs-{}", case.name));
    let prefix = format!("tlpbp{}_{}_", std::process::id(), case.rate_hz as u64);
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
    // The latest run (a bootstrap before it has its own run directory);
    // run ids start with the time in hex, so they sort by start.
    let dir = std::fs::read_dir(&runs)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .max()
        .context("no run directory")?;
    let text = std::fs::read_to_string(dir.join("summary.json")).context("reading summary.json")?;
    Ok(serde_json::from_str(&text)?)
}

fn main() -> Result<()> {
    let mut secs = (60.0, 60.0, 20.0);
    let mut secs_20hz = 30.0;
    let mut model: Option<PathBuf> = None;
    let mut spins: Vec<Option<u32>> = vec![None];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut num = |name: &str| -> Result<f64> {
            args.next()
                .with_context(|| format!("{name} needs seconds"))?
                .parse()
                .with_context(|| name.to_owned())
        };
        match a.as_str() {
            "--seconds-20hz" => secs_20hz = num("--seconds-20hz")?,
            "--model" => model = Some(args.next().context("--model needs a path")?.into()),
            "--spin-us" => {
                let list = args.next().context("--spin-us needs values")?;
                spins = list
                    .split(',')
                    .map(|v| v.trim().parse().map(Some))
                    .collect::<Result<_, _>>()
                    .with_context(|| format!("--spin-us {list:?}: expected N,N.."))?;
            }
            "--seconds-100hz" => secs.0 = num("--seconds-100hz")?,
            "--seconds-1khz" => secs.1 = num("--seconds-1khz")?,
            "--seconds-lockstep" => secs.2 = num("--seconds-lockstep")?,
            "--quick" => {
                secs = (10.0, 10.0, 5.0);
                // An episode takes about 10 s at 20 Hz: the breakdown needs one.
                secs_20hz = 25.0;
            }
            other => bail!(
                "unknown argument {other:?}\nusage: teleop-bench-pipeline [--seconds-20hz S] [--seconds-100hz S] [--seconds-1khz S] [--seconds-lockstep S] [--model PATH] [--spin-us N,N..] [--quick]"
            ),
        }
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
        eprintln!(
            "{} is missing: the 20 Hz case bootstraps a small model first",
            model.display()
        );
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
    println!(
        "pipeline bench: clock, driver-sim, operator, ik-blend, recorder and launcher (+ assist at gamma 0.5 in the -ast case, else gamma 0)"
    );
    println!(
        "{:<23} {:>7} {:>9} {:>10} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>6}",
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
    let mut breakdowns = Vec::new();
    let runs = cases.iter().flat_map(|case| {
        // Spinning is for fixed-rate runs only (the loop is busy in lockstep).
        let spins = if case.mode == "fixed-rate" {
            spins.clone()
        } else {
            vec![None]
        };
        spins.into_iter().map(move |spin| (case, spin))
    });
    for (case, spin) in runs {
        let name = match spin {
            Some(us) => format!("{} spin{us}", case.name),
            None => case.name.to_owned(),
        };
        eprintln!("running {name} for {} s ...", case.seconds);
        let profile = profile_with_spin(&profile, spin, &scratch)?;
        let s = run_case(&launcher, &profile, case, &scratch)?;
        breakdowns.push((name.clone(), s["stage_breakdown"].clone()));
        let l = &s["tick_to_command_ns"];
        let ms = |v: &Value| v.as_f64().unwrap_or(0.0) / 1e6;
        println!(
            "{:<23} {:>7.1} {:>9} {:>10.0} {:>7} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>9} {:>6.1}",
            name,
            s["duration_s"].as_f64().unwrap_or(0.0),
            s["ticks"],
            s["ticks_per_s"].as_f64().unwrap_or(0.0),
            s["deadline_misses"],
            ms(&l["p50"]),
            ms(&l["p99"]),
            ms(&l["p999"]),
            ms(&l["max"]),
            s["episodes"].as_array().map_or(0, Vec::len),
            s["services_cpu_percent"].as_f64().unwrap_or(0.0),
        );
    }
    let _ = std::fs::remove_dir_all(&scratch);
    println!("cpu %: the services' CPU time over the run, in % of one core");
    println!(
        "tick->command: the clock's tick stamp to the command's arrival at the driver (the physics runs ahead of the tick, after the command's receipt)"
    );
    println!("\nper hop, from the stage stamps of the recorded episodes (us: p50 / p99 / p99.9):");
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
    Ok(())
}
