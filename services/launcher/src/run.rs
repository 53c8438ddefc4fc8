//! `teleop run`: start the group, watch it, stop it.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use shared_types::{CommandReceipt, EpisodeEvent, RecorderStatus, Tick, services};
use teleop_runtime::ipc as rt_ipc;
use teleop_runtime::ipc::{IpcContext, MAX_BUFFER, new_waitset, wait_for_events};
use teleop_runtime::profile::Profile;

use crate::args::Overrides;
use crate::children::{Service, SpawnContext, bin_dir};
use crate::monitor::Monitor;
use crate::summary::RunSummary;

/// How often the status line is refreshed.
const STATUS_INTERVAL: Duration = Duration::from_millis(250);
/// How long a service gets to stop after SIGTERM before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(5);
/// How long the launcher waits for the recorder to write the last episodes.
const RECORDER_FLUSH: Duration = Duration::from_secs(10);

/// Name of the optional assist service: if it dies the run goes on
/// (ik-blend falls back to the human action on its own).
pub const ASSIST: &str = "assist";

/// Whether `profile` runs the assist process: whenever it names a model,
/// so gamma can be raised from 0 while running (ik-blend only asks the
/// agent while gamma > 0).
pub fn wants_assist(profile: &Profile) -> bool {
    profile.agent.model.is_some()
}

/// How long `teleop set-gamma` waits for a command made with the new gamma.
const SET_GAMMA_CONFIRM: Duration = Duration::from_secs(2);

/// `teleop set-gamma`: publishes the new gamma to the group running under
/// `prefix` and waits until a command made with it reaches the wire (the
/// update lives in this process's shared memory until ik-blend has read it,
/// so the process must not exit before). Returns the first tick with the
/// new gamma.
pub fn set_gamma(prefix: &str, gamma: f32) -> Result<u64> {
    let ctx = IpcContext::new("set-gamma", prefix)?;
    let commands = ctx.inbox::<shared_types::Command>(services::COMMAND, 16)?;
    let control = ctx.outbox::<shared_types::ControlUpdate>(services::CONTROL)?;
    if control.subscribers() == 0 {
        anyhow::bail!(
            "no group is running under iceoryx2 prefix {prefix:?} (nothing listens on {})",
            services::CONTROL
        );
    }
    control.send(&shared_types::ControlUpdate {
        sequence: shared_types::monotonic_ns(),
        gamma,
        _reserved: 0,
    })?;
    let waitset = new_waitset()?;
    let _guard = waitset
        .attach_notification(commands.listener())
        .context("attaching commands")?;
    let deadline = Instant::now() + SET_GAMMA_CONFIRM;
    while Instant::now() < deadline {
        if !wait_for_events(&waitset, Some(Duration::from_millis(50)))? {
            anyhow::bail!("interrupted before gamma {gamma} was confirmed");
        }
        commands.drain_events();
        let mut confirmed = None;
        commands.for_each(|c| {
            if confirmed.is_none() && (c.gamma - gamma).abs() < 1e-6 {
                confirmed = Some(c.tick);
            }
        })?;
        if let Some(tick) = confirmed {
            return Ok(tick);
        }
    }
    anyhow::bail!(
        "gamma {gamma} was sent but no command made with it arrived within {SET_GAMMA_CONFIRM:?} (is the loop ticking?)"
    )
}

/// The services in start order: consumers first, the clock last.
fn services_of(profile: &Profile) -> Vec<(&'static str, &'static str)> {
    let mut list = Vec::new();
    if profile.recorder.enabled {
        list.push(("recorder", "teleop-recorder"));
    }
    list.push(("ik-blend", "teleop-ik-blend"));
    if wants_assist(profile) {
        list.push((ASSIST, "teleop-assist"));
    }
    list.extend([
        ("operator", "teleop-operator"),
        ("driver-sim", "teleop-driver-sim"),
        ("clock", "teleop-clock"),
    ]);
    list
}

fn make_run_dir(runs_dir: &Path) -> Result<(PathBuf, String)> {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    let run_id = format!("run{:x}-{}", now.as_millis(), std::process::id());
    let dir = runs_dir.join(&run_id);
    std::fs::create_dir_all(dir.join("logs"))
        .with_context(|| format!("creating the run directory {}", dir.display()))?;
    Ok((dir, run_id))
}

/// Starts the group for `profile_path` and runs it to the end (the
/// episode budget, a signal, or `duration` of ticking). Returns the
/// summary; the caller prints it.
pub fn launch(
    profile_path: &Path,
    overrides: &Overrides,
    prefix: Option<String>,
    quiet: bool,
    duration: Option<Duration>,
) -> Result<RunSummary> {
    let mut profile = Profile::load(profile_path)?;
    overrides.apply(&mut profile)?;
    let (run_dir, run_id) = make_run_dir(&profile.logging.runs_dir)?;
    let effective = run_dir.join("profile.toml");
    std::fs::write(&effective, profile.to_toml_string())
        .context("writing the effective profile")?;
    let prefix = prefix
        .or_else(|| std::env::var(rt_ipc::PREFIX_ENV).ok())
        .unwrap_or_else(|| format!("tlp{}_", std::process::id()));
    let _log = teleop_runtime::logging::init("launcher", Some(&run_dir), "warn")?;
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
    let run = supervise(
        &profile, &prefix, &run_dir, run_id, effective, quiet, duration,
    )?;
    let removed = rt_ipc::remove_run_resources(&prefix).unwrap_or_else(|e| {
        tracing::warn!(error = %e, "could not remove the run's iceoryx2 resources");
        0
    });
    tracing::info!(removed, "iceoryx2 resources of the run removed");
    let mut summary = RunSummary::from_monitor(
        &run.monitor,
        run_dir.clone(),
        prefix.clone(),
        run.ended,
        run.duration_s,
    );
    summary.killed = run.killed;
    summary.assist = wants_assist(&profile);
    summary.service_pids = run.pids;
    summary.services_cpu_s = children_cpu_seconds() - cpu_before;
    if run.wall_s > 0.0 {
        summary.services_cpu_percent = 100.0 * summary.services_cpu_s / run.wall_s;
    }
    summary.leftover_shared_memory = rt_ipc::shared_memory_files(&prefix).len();
    let json = serde_json::to_string_pretty(&summary).context("serialising the summary")?;
    std::fs::write(run_dir.join("summary.json"), json).context("writing summary.json")?;
    Ok(summary)
}

/// What [`supervise`] saw of a run.
struct Supervised {
    monitor: Monitor,
    ended: String,
    duration_s: f64,
    killed: Vec<String>,
    pids: Vec<u32>,
    /// From the first service's start to the last one's exit (s).
    wall_s: f64,
}

/// Starts the services, watches them until the run ends, stops them. The
/// launcher's own ports live only inside, so they are gone before cleanup.
fn supervise(
    profile: &Profile,
    prefix: &str,
    run_dir: &Path,
    run_id: String,
    effective: PathBuf,
    quiet: bool,
    duration_limit: Option<Duration>,
) -> Result<Supervised> {
    let ctx = IpcContext::new("launcher", prefix)?;
    let ticks = ctx.inbox::<Tick>(services::TICK, MAX_BUFFER)?;
    let receipts = ctx.inbox::<CommandReceipt>(services::COMMAND_RECEIPT, MAX_BUFFER)?;
    let episodes = ctx.inbox::<EpisodeEvent>(services::EPISODE_EVENT, MAX_BUFFER)?;
    let recorder_status = ctx.inbox::<RecorderStatus>(services::RECORDER_STATUS, 16)?;
    let controls = ctx.inbox::<shared_types::ControlUpdate>(services::CONTROL, 4)?;
    let mut gamma = profile.agent.gamma;

    let spawn = SpawnContext {
        bin_dir: bin_dir()?,
        profile: effective,
        run_dir: run_dir.to_owned(),
        prefix: prefix.to_owned(),
        run_id,
    };
    eprintln!(
        "teleop: {} at {} Hz ({}), operator {}, {} episodes, run dir {}, iceoryx2 prefix {prefix}",
        profile.task,
        profile.clock.rate_hz,
        profile.clock.mode_name(),
        profile.operator.profile.name(),
        if profile.episodes > 0 {
            profile.episodes.to_string()
        } else {
            "unlimited".to_owned()
        },
        run_dir.display()
    );
    let mut group = Vec::new();
    let spawned = Instant::now();
    for (name, binary) in services_of(profile) {
        match Service::spawn(name, binary, &spawn) {
            Ok(s) => {
                tracing::info!(name, pid = s.pid(), "started");
                group.push(s);
            }
            Err(e) => {
                stop_all(&mut group);
                return Err(e);
            }
        }
    }

    let waitset = new_waitset().context("creating the launcher's WaitSet")?;
    let _episode_guard = waitset
        .attach_notification(episodes.listener())
        .context("attaching episode events")?;
    let _status_guard = waitset
        .attach_notification(recorder_status.listener())
        .context("attaching recorder status")?;
    let _interval = waitset
        .attach_interval(STATUS_INTERVAL)
        .context("attaching the status interval")?;

    let tty = std::io::stderr().is_terminal() && !quiet;
    let mut monitor = Monitor::new();
    let mut started: Option<Instant> = None;
    let mut last_plain_status = Instant::now();
    let mut budget_reached_at: Option<Instant> = None;
    let ended = loop {
        if !wait_for_events(&waitset, None)? {
            break "interrupted".to_owned();
        }
        episodes.drain_events();
        recorder_status.drain_events();
        if let Some(update) = controls.latest()?
            && shared_types::is_valid_gamma(update.gamma)
        {
            gamma = update.gamma;
        }
        ticks.for_each(|t| monitor.on_tick(t))?;
        receipts.for_each(|r| monitor.on_receipt(r))?;
        episodes.for_each(|e| monitor.on_episode(e))?;
        if let Some(s) = recorder_status.latest()? {
            monitor.recorder = s;
        }
        if started.is_none() && monitor.ticks > 0 {
            started = Some(Instant::now());
        }
        let elapsed = started.map_or(0.0, |s| s.elapsed().as_secs_f64());
        let assist_lost = monitor.assist_lost_at_s.is_some();
        if let Some(dead) = group
            .iter_mut()
            .filter(|s| !(assist_lost && s.name == ASSIST))
            .find_map(|s| s.poll_exit().map(|st| (s.name, st)))
        {
            if dead.0 != ASSIST {
                break format!("failed: {} exited ({})", dead.0, dead.1);
            }
            on_assist_lost(&mut monitor, prefix, elapsed, dead.1, quiet);
        }
        monitor.update_rate(shared_types::monotonic_ns());
        if tty {
            eprint!(
                "\r\x1b[2K{}",
                monitor.status_line(elapsed, profile.episodes, gamma)
            );
            let _ = std::io::stderr().flush();
        } else if !quiet && last_plain_status.elapsed() >= Duration::from_secs(2) {
            eprintln!("{}", monitor.status_line(elapsed, profile.episodes, gamma));
            last_plain_status = Instant::now();
        }
        if let (Some(limit), Some(t0)) = (duration_limit, started)
            && t0.elapsed() >= limit
        {
            break "completed (duration)".to_owned();
        }
        if profile.episodes > 0 && monitor.episodes_ended() >= profile.episodes {
            let since = *budget_reached_at.get_or_insert_with(Instant::now);
            let recorded = monitor.recorder.episodes_written + monitor.recorder.episodes_discarded;
            if !profile.recorder.enabled || recorded >= profile.episodes {
                break "completed".to_owned();
            }
            if since.elapsed() > RECORDER_FLUSH {
                break "completed (recorder did not confirm every episode)".to_owned();
            }
        }
    };
    if tty {
        eprintln!();
    }
    let duration = started.map_or(0.0, |s| s.elapsed().as_secs_f64());
    let killed = stop_all(&mut group);
    // The recorder's last status arrives while it stops.
    if let Some(s) = recorder_status.latest()? {
        monitor.recorder = s;
    }
    let pids = group.iter().map(Service::pid).collect();
    Ok(Supervised {
        monitor,
        ended,
        duration_s: duration,
        killed,
        pids,
        wall_s: spawned.elapsed().as_secs_f64(),
    })
}

/// The optional assist process is gone: note it and let the run go on.
/// Its dead node's ports are removed so ik-blend sees no subscriber on the
/// request service and stops asking (human-only control, no waiting).
fn on_assist_lost(
    monitor: &mut Monitor,
    prefix: &str,
    elapsed_s: f64,
    status: std::process::ExitStatus,
    quiet: bool,
) {
    monitor.assist_lost_at_s = Some(elapsed_s);
    tracing::warn!(
        %status,
        at_s = elapsed_s,
        "assist exited: the run goes on with human-only control"
    );
    if !quiet {
        eprintln!(
            "\nteleop: warning: assist exited ({status}) at {elapsed_s:.1} s; the run goes on with human-only control"
        );
    }
    match rt_ipc::remove_stale_nodes(prefix) {
        Ok(c) => tracing::info!(removed = c.removed, "assist's iceoryx2 node removed"),
        Err(e) => tracing::warn!(error = %e, "could not remove the assist's iceoryx2 node"),
    }
}

/// CPU seconds (user + system) used by the reaped services.
fn children_cpu_seconds() -> f64 {
    // SAFETY: rusage is plain old data; all-zero is a valid value.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage writes into the valid, zeroed rusage struct.
    if unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) } != 0 {
        return 0.0;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    secs(usage.ru_utime) + secs(usage.ru_stime)
}

/// Stops every service, the clock first and the recorder last (so it
/// writes what finished). Returns the names of those that had to be killed.
fn stop_all(group: &mut [Service]) -> Vec<String> {
    let mut killed = Vec::new();
    for service in group.iter_mut().rev() {
        let (status, was_killed) = service.stop(STOP_GRACE);
        tracing::info!(name = service.name, ?status, was_killed, "stopped");
        if was_killed {
            killed.push(service.name.to_owned());
        }
    }
    killed
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(profile: &Profile) -> Vec<&'static str> {
        services_of(profile).into_iter().map(|(n, _)| n).collect()
    }

    #[test]
    fn the_assist_starts_after_ik_blend_whenever_a_model_is_set() {
        let mut p = Profile::default();
        assert!(!names(&p).contains(&ASSIST));
        p.agent.model = Some(PathBuf::from("agent.safetensors"));
        // With a model the assist runs even at gamma 0: gamma can be raised live.
        assert_eq!(
            names(&p),
            [
                "recorder",
                "ik-blend",
                ASSIST,
                "operator",
                "driver-sim",
                "clock"
            ]
        );
        p.agent.model = None;
        assert!(!names(&p).contains(&ASSIST), "no model, no assist");
    }
}
