//! One run of the group: its run directory and iceoryx2 prefix, the
//! supervision loop, the cleanup and the summary.

use std::time::Duration;

use anyhow::{Context, Result};
use shared_types::graph::Process;
use teleop_profile::Profile;
use teleop_runtime::ipc as rt_ipc;

use crate::breakdown::StageBreakdown;
use crate::latency_plot;
use crate::monitor::Monitor;
use crate::plan::wants_assist;
use crate::rundir::RunDir;
use crate::rusage::children_cpu_seconds;
use crate::summary::RunSummary;
use crate::supervise::{SuperviseOptions, supervise};

/// Starts the group for a profile already loaded (and validated) and runs
/// it to the end; no bootstrap (the bootstrap's own collection run).
pub fn launch_profile(
    profile: &Profile,
    prefix: Option<String>,
    quiet: bool,
    duration: Option<Duration>,
) -> Result<RunSummary> {
    let dir = RunDir::create(&profile.logging.runs_dir)?;
    let effective = dir.write_profile(profile)?;
    let run_dir = dir.path.clone();
    let prefix = prefix
        .or_else(|| std::env::var(rt_ipc::PREFIX_ENV).ok())
        .unwrap_or_else(|| format!("tlp{}_", std::process::id()));
    let _log = teleop_runtime::logging::init(Process::Launcher.name(), Some(&run_dir), "warn")?;
    // The iceoryx2 tools and the Python client find the group from here:
    // `cd <run dir> && iox2 service list`.
    rt_ipc::write_run_config(&prefix, &run_dir)
        .context("writing the run's iceoryx2 configuration")?;
    let stale = rt_ipc::remove_stale_nodes(&prefix)?;
    if stale.removed > 0 {
        tracing::warn!(
            removed = stale.removed,
            "removed stale iceoryx2 nodes of an earlier run"
        );
    }
    // SAFETY: setting an environment variable before any thread of ours
    // reads it; the services inherit it.
    unsafe { std::env::set_var(rt_ipc::PREFIX_ENV, &prefix) };
    // deploy/run.sh execs the launcher after `cargo build`: that child's CPU
    // time is already counted, so only the difference is the services'.
    let cpu_before = children_cpu_seconds();
    let options = SuperviseOptions {
        prefix: prefix.clone(),
        run_dir: run_dir.clone(),
        run_id: dir.id.clone(),
        effective,
        quiet,
        duration_limit: duration,
    };
    // The run's resources go whether supervision ended or failed.
    let run = supervise(profile, &options);
    let removed = remove_resources_once_nodes_close(&prefix);
    tracing::info!(removed, "iceoryx2 resources of the run removed");
    let _ = std::fs::remove_file(crate::swap_lock::SwapLock::path(&prefix));
    let run = run?;
    let mut summary = RunSummary::from_monitor(
        &run.monitor,
        run_dir.clone(),
        prefix.clone(),
        run.ended,
        run.duration_s,
    );
    summary.killed = run.killed;
    summary.assist = wants_assist(profile);
    summary.service_pids = run.pids;
    summary.services = run.services;
    summary.swaps = run.swaps;
    summary.link_restarts = run.link_restarts;
    summary.services_cpu_s = children_cpu_seconds() - cpu_before;
    if run.wall_s > 0.0 {
        summary.services_cpu_percent = 100.0 * summary.services_cpu_s / run.wall_s;
    }
    summary.leftover_shared_memory = rt_ipc::shared_memory_files(&prefix).len();
    add_latency_breakdown(&mut summary, &run.monitor, profile, &dir);
    dir.write_summary(&summary)?;
    Ok(summary)
}

/// How long the run's resources wait for its last nodes to close: a
/// service stopped a moment ago may still be closing its node.
const NODES_CLOSE_WITHIN: Duration = Duration::from_secs(3);

/// Removes the run's iceoryx2 resources once no node of `prefix` is alive
/// (waiting up to [`NODES_CLOSE_WITHIN`]); the paths removed. What cannot
/// be removed is logged, by name, and left.
fn remove_resources_once_nodes_close(prefix: &str) -> usize {
    let start = std::time::Instant::now();
    loop {
        match rt_ipc::remove_run_resources(prefix) {
            Ok(removed) => return removed,
            Err(e) if start.elapsed() >= NODES_CLOSE_WITHIN => {
                tracing::warn!(
                    error = %e,
                    left = ?rt_ipc::shared_memory_files(prefix),
                    "could not remove the run's iceoryx2 resources"
                );
                return 0;
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

/// The per-hop breakdown from the episodes this run recorded, and the
/// latency plot beside `summary.json`. Neither is worth failing a run
/// over: what goes wrong is logged and the summary goes without it.
fn add_latency_breakdown(
    summary: &mut RunSummary,
    monitor: &Monitor,
    profile: &Profile,
    dir: &RunDir,
) {
    let read = profile
        .recorder
        .enabled
        .then(|| StageBreakdown::of_run(&profile.recorder.dataset, &dir.id))
        .and_then(|r| {
            r.map_err(|e| {
                tracing::warn!(error = %e, "reading the run's episodes for the latency breakdown");
            })
            .ok()
        });
    if let Some(b) = &read {
        // The truth on disk: a recorder killed between writing a file and
        // reporting it never counted it, and its replacement skips it.
        summary.episodes_written = b.episodes as u64;
        summary.rows_with_gaps = b.rows_with_gaps as u64;
    }
    let mut breakdown = read.unwrap_or_default();
    breakdown.merge(&monitor.delivery);
    summary.stage_breakdown = breakdown.percentiles();
    summary.stage_breakdown_episodes = breakdown.episodes;
    if monitor.latency_histogram().is_empty() {
        return;
    }
    let path = dir.path.join("latency.png");
    let title = format!("{} at {} Hz", dir.id, profile.clock.rate_hz);
    match latency_plot::write(&path, &title, monitor.latency_histogram(), &breakdown) {
        Ok(text) => {
            if !text {
                tracing::warn!(
                    "no TTF font found (set TELEOP_PLOT_FONT): latency.png has no labels"
                );
            }
            summary.latency_plot = Some(path);
        }
        Err(e) => tracing::warn!(error = %e, "latency.png not written"),
    }
}
