//! The pipeline bench: runs the whole process group through the launcher
//! (all six processes, recorder on) and prints tick-to-command percentiles
//! at the driver and deadline misses for fixed-rate 100 Hz and 1 kHz, and
//! the lockstep throughput.
//!
//! `teleop-bench-pipeline [--seconds-100hz S] [--seconds-1khz S] [--seconds-lockstep S] [--quick]`
//!
//! Defaults: 60 s, 60 s and 20 s. The launcher binary is taken from beside
//! this executable (build with `cargo build --release --bins`).

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use hdrhistogram::Histogram;
use serde_json::Value;
use shared_types::Stage;
use teleop_recorder::Dataset;

struct Case {
    name: &'static str,
    mode: &'static str,
    rate_hz: f64,
    seconds: f64,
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
            "--no-agent",
            "--prefix",
            &prefix,
        ])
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
    let dir = std::fs::read_dir(&runs)?
        .next()
        .context("no run directory")??
        .path();
    let text = std::fs::read_to_string(dir.join("summary.json")).context("reading summary.json")?;
    Ok(serde_json::from_str(&text)?)
}

fn main() -> Result<()> {
    let mut secs = (60.0, 60.0, 20.0);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut num = |name: &str| -> Result<f64> {
            args.next()
                .with_context(|| format!("{name} needs seconds"))?
                .parse()
                .with_context(|| name.to_owned())
        };
        match a.as_str() {
            "--seconds-100hz" => secs.0 = num("--seconds-100hz")?,
            "--seconds-1khz" => secs.1 = num("--seconds-1khz")?,
            "--seconds-lockstep" => secs.2 = num("--seconds-lockstep")?,
            "--quick" => secs = (10.0, 10.0, 5.0),
            other => bail!(
                "unknown argument {other:?}\nusage: teleop-bench-pipeline [--seconds-100hz S] [--seconds-1khz S] [--seconds-lockstep S] [--quick]"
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
    let cases = [
        Case {
            name: "fixed-100hz",
            mode: "fixed-rate",
            rate_hz: 100.0,
            seconds: secs.0,
        },
        Case {
            name: "fixed-1khz",
            mode: "fixed-rate",
            rate_hz: 1000.0,
            seconds: secs.1,
        },
        Case {
            name: "lockstep-20hz",
            mode: "lockstep",
            rate_hz: 20.0,
            seconds: secs.2,
        },
        Case {
            name: "lockstep-240hz",
            mode: "lockstep",
            rate_hz: 240.0,
            seconds: secs.2,
        },
    ];
    println!(
        "pipeline bench: 6 processes (clock, driver-sim, operator, ik-blend, recorder, launcher), gamma 0"
    );
    println!(
        "{:<15} {:>7} {:>9} {:>10} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "case",
        "secs",
        "ticks",
        "ticks/s",
        "misses",
        "p50 ms",
        "p99 ms",
        "p99.9 ms",
        "max ms",
        "episodes"
    );
    let mut breakdowns = Vec::new();
    for case in &cases {
        eprintln!("running {} for {} s ...", case.name, case.seconds);
        let s = run_case(&launcher, &profile, case, &scratch)?;
        breakdowns.push((
            case.name,
            stage_breakdown(&scratch.join(format!("dataset-{}", case.name)))?,
        ));
        let l = &s["tick_to_command_ns"];
        let ms = |v: &Value| v.as_f64().unwrap_or(0.0) / 1e6;
        println!(
            "{:<15} {:>7.1} {:>9} {:>10.0} {:>7} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>9}",
            case.name,
            s["duration_s"].as_f64().unwrap_or(0.0),
            s["ticks"],
            s["ticks_per_s"].as_f64().unwrap_or(0.0),
            s["deadline_misses"],
            ms(&l["p50"]),
            ms(&l["p99"]),
            ms(&l["p999"]),
            ms(&l["max"]),
            s["episodes"].as_array().map_or(0, Vec::len),
        );
    }
    let _ = std::fs::remove_dir_all(&scratch);
    println!(
        "tick->command: the clock's tick stamp to the command's arrival at the driver (the physics runs ahead of the tick, after the command's receipt)"
    );
    println!("\nper hop, from the stage stamps of the recorded episodes (us: p50 / p99 / p99.9):");
    for (name, hops) in breakdowns {
        let line: Vec<String> = hops
            .iter()
            .map(|(hop, h)| {
                format!(
                    "{hop} {:.0}/{:.0}/{:.0}",
                    h.value_at_quantile(0.5) as f64 / 1e3,
                    h.value_at_quantile(0.99) as f64 / 1e3,
                    h.value_at_quantile(0.999) as f64 / 1e3
                )
            })
            .collect();
        println!("{name:<15} {}", line.join(", "));
    }
    Ok(())
}

/// Each hop's latency (ns) over every row of the episodes in `dataset`:
/// from each stamped stage to the next stamped one.
fn stage_breakdown(dataset: &Path) -> Result<Vec<(String, Histogram<u64>)>> {
    let mut hops: Vec<(String, Histogram<u64>)> = Vec::new();
    let Ok(dataset) = Dataset::open(dataset) else {
        return Ok(hops);
    };
    for record in dataset.load_all()? {
        for t in 0..record.len() {
            let stamps = record.stamps_of(t);
            let mut last: Option<(Stage, u64)> = None;
            for stage in Stage::ALL {
                let ns = stamps[stage as usize];
                if ns == 0 {
                    continue;
                }
                if let Some((from, at)) = last
                    && ns >= at
                {
                    let name = format!("{}->{}", from.name(), stage.name());
                    let i = match hops.iter().position(|(n, _)| *n == name) {
                        Some(i) => i,
                        None => {
                            hops.push((name, Histogram::new_with_bounds(1, 60_000_000_000, 3)?));
                            hops.len() - 1
                        }
                    };
                    hops[i].1.saturating_record((ns - at).max(1));
                }
                last = Some((stage, ns));
            }
        }
    }
    Ok(hops)
}
