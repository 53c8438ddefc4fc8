//! `teleop run`: start the group, watch it, stop it.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use shared_types::{
    CommandReceipt, DriverKind, DriverSwap, EpisodeEvent, RecorderStatus, Tick, services,
};
use teleop_runtime::ipc as rt_ipc;
use teleop_runtime::ipc::{IpcContext, MAX_BUFFER, new_waitset, wait_for_events};
use teleop_runtime::profile::{DriverSetting, Profile};

use crate::args::Overrides;
use crate::backoff::RestartPolicy;
use crate::children::{SpawnContext, bin_dir};
use crate::group::{Group, ServiceRecord, SwapRecord, driver_of};
use crate::monitor::Monitor;
use crate::summary::RunSummary;

/// How often the status line is refreshed.
const STATUS_INTERVAL: Duration = Duration::from_millis(250);
/// How long a service gets to stop after SIGTERM before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(5);
/// How long the launcher waits for the recorder to write the last episodes.
const RECORDER_FLUSH: Duration = Duration::from_secs(10);

/// Name of the assist service: while it is down ik-blend falls back to the
/// human action on its own.
pub const ASSIST: &str = "assist";

/// Name of the robot emulator, started first when the profile enables it.
pub const EMULATOR: &str = "robot-emulator";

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

/// How long `teleop swap-driver` waits for the new driver's observations.
const SWAP_CONFIRM: Duration = Duration::from_secs(20);

/// What `teleop swap-driver` saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwapSeen {
    /// The first tick observed by the new driver.
    pub first_tick: u64,
    /// From the last observation of the old driver (or, if none came after
    /// the request, from the request) to the first of the new one (ms).
    pub gap_ms: f64,
    /// Whether `gap_ms` starts at an observation of the old driver.
    pub gap_from_observation: bool,
}

/// `teleop swap-driver`: asks the launcher of the group under `prefix` to
/// replace its driver by one of kind `to`, and waits for the first
/// observation from the new driver (the request lives in this process's
/// shared memory until the launcher read it).
pub fn swap_driver(prefix: &str, to: DriverKind) -> Result<SwapSeen> {
    let ctx = IpcContext::new("swap-driver", prefix)?;
    let observations = ctx.inbox::<shared_types::Observation>(services::OBSERVATION, 16)?;
    let requests = ctx.outbox::<DriverSwap>(services::DRIVER_SWAP)?;
    if requests.subscribers() == 0 {
        anyhow::bail!(
            "no group is running under iceoryx2 prefix {prefix:?} (nothing listens on {})",
            services::DRIVER_SWAP
        );
    }
    requests.send(&DriverSwap {
        sequence: shared_types::monotonic_ns(),
        driver: to as u32,
        _reserved: 0,
    })?;
    let waitset = new_waitset()?;
    let _guard = waitset
        .attach_notification(observations.listener())
        .context("attaching observations")?;
    let deadline = Instant::now() + SWAP_CONFIRM;
    let requested_ns = shared_types::monotonic_ns();
    let mut last_old_ns = None;
    while Instant::now() < deadline {
        if !wait_for_events(&waitset, Some(Duration::from_millis(50)))? {
            anyhow::bail!("interrupted before the swap to {} was confirmed", to.name());
        }
        observations.drain_events();
        let mut seen = None;
        observations.for_each(|o| {
            if seen.is_some() {
                return;
            }
            let at = o.stamps.get(shared_types::Stage::Observation);
            if o.driver == to as u32 {
                let new = at.unwrap_or_else(shared_types::monotonic_ns);
                seen = Some(SwapSeen {
                    first_tick: o.tick,
                    gap_ms: new.saturating_sub(last_old_ns.unwrap_or(requested_ns)) as f64 / 1e6,
                    gap_from_observation: last_old_ns.is_some(),
                });
            } else {
                last_old_ns = at.or(last_old_ns);
            }
        })?;
        if let Some(seen) = seen {
            return Ok(seen);
        }
    }
    anyhow::bail!(
        "the swap to {} was requested but no observation from it arrived within {SWAP_CONFIRM:?} (see the run's launcher and driver logs)",
        to.name()
    )
}

/// The services in start order: consumers first, the clock last.
fn services_of(profile: &Profile) -> Vec<(&'static str, &'static str)> {
    let mut list = Vec::new();
    if profile.emulator.enabled {
        // The robot before its driver; not an iceoryx2 service.
        list.push((EMULATOR, "teleop-robot-emulator"));
    }
    if profile.recorder.enabled {
        list.push(("recorder", "teleop-recorder"));
    }
    list.push(("ik-blend", "teleop-ik-blend"));
    if wants_assist(profile) {
        list.push((ASSIST, "teleop-assist"));
    }
    list.push(("operator", "teleop-operator"));
    list.push(driver_of(driver_kind(profile)));
    list.push(("clock", "teleop-clock"));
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

/// `teleop run`: loads `profile_path` with `overrides`, bootstraps the
/// agent model if the profile asks for a missing one, checks the model,
/// then starts the group and runs it to the end (the episode budget, a
/// signal, or `duration` of ticking). Returns the summary; the caller
/// prints it.
pub fn launch(
    profile_path: &Path,
    overrides: &Overrides,
    prefix: Option<String>,
    quiet: bool,
    duration: Option<Duration>,
) -> Result<RunSummary> {
    let mut profile = Profile::load(profile_path)?;
    overrides.apply(&mut profile)?;
    crate::bootstrap::bootstrap(&profile, prefix.clone(), quiet)?;
    crate::bootstrap::check_model(&profile)?;
    launch_profile(&profile, prefix, quiet, duration)
}

/// Starts the group for a profile already loaded (and validated) and runs
/// it to the end; no bootstrap (the bootstrap's own collection run).
pub fn launch_profile(
    profile: &Profile,
    prefix: Option<String>,
    quiet: bool,
    duration: Option<Duration>,
) -> Result<RunSummary> {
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
        profile, &prefix, &run_dir, run_id, effective, quiet, duration,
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
    summary.assist = wants_assist(profile);
    summary.service_pids = run.pids;
    summary.services = run.services;
    summary.swaps = run.swaps;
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
    services: Vec<ServiceRecord>,
    swaps: Vec<SwapRecord>,
    /// From the first service's start to the last one's exit (s).
    wall_s: f64,
}

/// The launcher's subscriptions to the loop's progress.
struct Inboxes {
    ticks: rt_ipc::Inbox<Tick>,
    receipts: rt_ipc::Inbox<CommandReceipt>,
    episodes: rt_ipc::Inbox<EpisodeEvent>,
    recorder_status: rt_ipc::Inbox<RecorderStatus>,
}

impl Inboxes {
    /// Folds everything that arrived into the monitor (and the group's
    /// recovery and swap bookkeeping).
    fn read(&self, monitor: &mut Monitor, group: &mut Group) -> Result<()> {
        self.ticks.for_each(|t| monitor.on_tick(t))?;
        self.receipts.for_each(|r| {
            monitor.on_receipt(r);
            if let Some(at) = r.stamps.get(shared_types::Stage::CommandReceived) {
                group.on_command(at, monitor);
            }
        })?;
        self.episodes.for_each(|e| monitor.on_episode(e))?;
        if let Some(s) = self.recorder_status.latest()? {
            monitor.on_recorder_status(&s);
        }
        Ok(())
    }
}

/// How often the launcher reaps and restarts services (and reads its
/// inboxes when nothing else wakes it).
const SUPERVISION_INTERVAL: Duration = Duration::from_millis(20);

/// Starts the services, watches them until the run ends, restarts those
/// that die, swaps the driver on request, stops them. The launcher's own
/// ports live only inside, so they are gone before cleanup.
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
    let inboxes = Inboxes {
        ticks: ctx.inbox::<Tick>(services::TICK, MAX_BUFFER)?,
        receipts: ctx.inbox::<CommandReceipt>(services::COMMAND_RECEIPT, MAX_BUFFER)?,
        episodes: ctx.inbox::<EpisodeEvent>(services::EPISODE_EVENT, MAX_BUFFER)?,
        recorder_status: ctx.inbox::<RecorderStatus>(services::RECORDER_STATUS, 16)?,
    };
    let controls = ctx.inbox::<shared_types::ControlUpdate>(services::CONTROL, 4)?;
    let swap_requests = ctx.inbox::<DriverSwap>(services::DRIVER_SWAP, 4)?;
    let mut gamma = profile.agent.gamma;

    let spawn = SpawnContext {
        bin_dir: bin_dir()?,
        profile: effective,
        run_dir: run_dir.to_owned(),
        prefix: prefix.to_owned(),
        run_id,
    };
    eprintln!(
        "teleop: {} at {} Hz ({}), {} driver, operator {}, {} episodes, run dir {}, iceoryx2 prefix {prefix}",
        profile.task,
        profile.clock.rate_hz,
        profile.clock.mode_name(),
        driver_kind(profile).name(),
        profile.operator.profile.name(),
        if profile.episodes > 0 {
            profile.episodes.to_string()
        } else {
            "unlimited".to_owned()
        },
        run_dir.display()
    );
    let spawned = Instant::now();
    let mut group = Group::start(
        &services_of(profile),
        driver_kind(profile),
        spawn,
        RestartPolicy::default(),
    )?;

    let waitset = new_waitset().context("creating the launcher's WaitSet")?;
    let _episode_guard = waitset
        .attach_notification(inboxes.episodes.listener())
        .context("attaching episode events")?;
    let _status_guard = waitset
        .attach_notification(inboxes.recorder_status.listener())
        .context("attaching recorder status")?;
    let _swap_guard = waitset
        .attach_notification(swap_requests.listener())
        .context("attaching driver swap requests")?;
    let _interval = waitset
        .attach_interval(SUPERVISION_INTERVAL)
        .context("attaching the supervision interval")?;

    let tty = std::io::stderr().is_terminal() && !quiet;
    let mut monitor = Monitor::new();
    let mut started: Option<Instant> = None;
    let mut last_status = Instant::now();
    let mut last_plain_status = Instant::now();
    let mut budget_reached_at: Option<Instant> = None;
    let ended = loop {
        if !wait_for_events(&waitset, None)? {
            break "interrupted".to_owned();
        }
        inboxes.episodes.drain_events();
        inboxes.recorder_status.drain_events();
        swap_requests.drain_events();
        if let Some(update) = controls.latest()?
            && shared_types::is_valid_gamma(update.gamma)
        {
            gamma = update.gamma;
        }
        inboxes.read(&mut monitor, &mut group)?;
        if started.is_none() && monitor.ticks > 0 {
            started = Some(Instant::now());
        }
        let elapsed = started.map_or(0.0, |s| s.elapsed().as_secs_f64());

        let exited = group.poll_exits();
        if !exited.is_empty() {
            // What they published just before dying counts toward their
            // totals, before their replacements start from 0.
            inboxes.read(&mut monitor, &mut group)?;
        }
        match group.on_exits(&exited, &mut monitor, started.is_some(), prefix) {
            Err(reason) => break reason,
            Ok(died) => {
                for name in died {
                    on_death(&mut monitor, name, elapsed, quiet);
                }
            }
        }
        if let Some(reason) = group.restart_due(&mut monitor) {
            break reason;
        }
        if let Some(request) = swap_requests.latest()? {
            match DriverKind::try_from(request.driver) {
                Ok(to) => {
                    if !quiet {
                        eprintln!(
                            "\nteleop: swapping the driver {} -> {}",
                            group.driver().name(),
                            to.name()
                        );
                    }
                    let swapped = group.stop_driver_for_swap(to).and_then(|stopped| {
                        if stopped {
                            // The old driver's last messages, then where to resume.
                            inboxes.read(&mut monitor, &mut group)?;
                            group.start_swapped_driver(to, &mut monitor, prefix)?;
                        }
                        Ok(())
                    });
                    if let Err(e) = swapped {
                        break format!("failed: driver swap: {e:#}");
                    }
                }
                Err(_) => tracing::warn!(
                    driver = request.driver,
                    "swap request for an unknown driver kind dropped"
                ),
            }
        }

        if last_status.elapsed() >= STATUS_INTERVAL {
            last_status = Instant::now();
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
        }
        if let (Some(limit), Some(t0)) = (duration_limit, started)
            && t0.elapsed() >= limit
        {
            break "completed (duration)".to_owned();
        }
        if profile.episodes > 0 && monitor.episodes_completed() >= profile.episodes {
            let since = *budget_reached_at.get_or_insert_with(Instant::now);
            if !profile.recorder.enabled || monitor.recorder_caught_up() {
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
    let killed = group.stop_all(STOP_GRACE);
    // The recorder's last status arrives while it stops.
    if let Some(s) = inboxes.recorder_status.latest()? {
        monitor.on_recorder_status(&s);
    }
    Ok(Supervised {
        monitor,
        ended,
        duration_s: duration,
        killed,
        pids: group.all_pids(),
        services: group.records(),
        swaps: group.swaps().to_vec(),
        wall_s: spawned.elapsed().as_secs_f64(),
    })
}

/// Service `name` died and will be restarted: say so. The assist's death
/// is also noted in the summary (ik-blend falls back to the human action
/// while it is gone).
fn on_death(monitor: &mut Monitor, name: &str, elapsed_s: f64, quiet: bool) {
    if name == ASSIST && monitor.assist_lost_at_s.is_none() {
        monitor.assist_lost_at_s = Some(elapsed_s);
    }
    if !quiet {
        let fallback = match name {
            ASSIST => "human-only control until it is back",
            "recorder" => "episodes in progress are not recorded",
            "clock" => "no ticks until it is back",
            "operator" | "ik-blend" => "the robot holds its last command",
            _ => "the loop waits for its driver",
        };
        eprintln!("\nteleop: warning: {name} died at {elapsed_s:.1} s; restarting it ({fallback})");
    }
}

/// The driver kind `profile` starts with.
fn driver_kind(profile: &Profile) -> DriverKind {
    match profile.driver.kind {
        DriverSetting::Sim => DriverKind::Sim,
        DriverSetting::Hardware => DriverKind::Hardware,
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
