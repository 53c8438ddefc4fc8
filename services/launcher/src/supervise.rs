//! The supervision loop of `teleop run`: starts the group, folds what it
//! publishes into the [`Monitor`], shows the status line, restarts what
//! dies, swaps the driver on request, and stops the group when the run
//! ends.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use shared_types::graph::{Process, Role, role_mask};
use shared_types::{
    CommandReceipt, DriverKind, DriverSwap, EpisodeEvent, GroupStatus, HostReady, RecorderStatus,
    Tick,
};
use teleop_profile::Profile;
use teleop_runtime::ipc as rt_ipc;
use teleop_runtime::ipc::{IpcContext, new_waitset, wait_for_events};

use crate::backoff::RestartPolicy;
use crate::children::{SpawnContext, bin_dir};
use crate::group::{Group, RecoverySignal, ServiceRecord, SwapRecord};
use crate::link_tunnel::LinkTunnel;
use crate::monitor::Monitor;
use crate::plan::{driver_kind, processes_of};

/// How often the status line is refreshed.
const STATUS_INTERVAL: Duration = Duration::from_millis(250);
/// How long a service gets to stop after SIGTERM before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(5);
/// How long the launcher waits for the recorder to write the last episodes.
const RECORDER_FLUSH: Duration = Duration::from_secs(15);

/// What [`supervise`] saw of a run.
#[derive(Debug)]
pub struct Supervised {
    /// Everything the group published, folded.
    pub monitor: Monitor,
    /// Why the run ended (see [`crate::RunSummary::ended`]).
    pub ended: String,
    /// From the first tick to the end (s).
    pub duration_s: f64,
    /// Services that had to be killed at shutdown.
    pub killed: Vec<String>,
    /// Every process id the group had.
    pub pids: Vec<u32>,
    /// Per service: restarts and recovery times.
    pub services: Vec<ServiceRecord>,
    /// The driver swaps.
    pub swaps: Vec<SwapRecord>,
    /// From the first service's start to the last one's exit (s).
    pub wall_s: f64,
    /// Times the link tunnel was started again after it exited.
    pub link_restarts: u64,
}

/// Restarts of the link tunnel before the run gives up.
const MAX_LINK_RESTARTS: u64 = 5;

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
                let shared = r.source == shared_types::CommandSource::Shared as u32;
                group.on_command(at, shared, monitor);
            }
        })?;
        self.episodes.for_each(|e| monitor.on_episode(e))?;
        if let Some(s) = self.recorder_status.latest()? {
            monitor.on_recorder_status(&s);
            group.on_signal(RecoverySignal::RecorderStatus, shared_types::monotonic_ns());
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
pub fn supervise(
    profile: &Profile,
    prefix: &str,
    run_dir: &Path,
    run_id: String,
    effective: PathBuf,
    quiet: bool,
    duration_limit: Option<Duration>,
) -> Result<Supervised> {
    let ctx = IpcContext::new(Process::Launcher.name(), prefix)?;
    let me = Role::Launcher;
    let inboxes = Inboxes {
        ticks: ctx.subscribe::<Tick>(me)?,
        receipts: ctx.subscribe::<CommandReceipt>(me)?,
        episodes: ctx.subscribe::<EpisodeEvent>(me)?,
        recorder_status: ctx.subscribe::<RecorderStatus>(me)?,
    };
    let controls = ctx.subscribe::<shared_types::ControlUpdate>(me)?;
    let run_controls = ctx.subscribe::<shared_types::RunControl>(me)?;
    let swap_requests = ctx.subscribe::<DriverSwap>(me)?;
    let group_status = ctx.publish::<GroupStatus>(me)?;
    let link = &profile.link;
    let host_ready = ctx.publish::<HostReady>(me)?;
    let roles_here: Vec<Role> = profile
        .group_options()
        .roles()
        .into_iter()
        .filter(|&r| link.plays_here(r))
        .collect();
    let readiness_here = profile
        .group_options()
        .readiness_on_host(|r| link.plays_here(r));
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
    if profile.console.enabled && link.plays_here(Role::Console) {
        crate::console_secret::announce(profile, run_dir)?;
    }
    if link.is_linked() {
        let elsewhere: Vec<&str> = profile.roles_elsewhere().iter().map(|r| r.name()).collect();
        eprintln!(
            "teleop: a group over two hosts: {} on the other host, linked {} {}",
            elsewhere.join(", "),
            match link.side {
                teleop_profile::LinkSide::Main => "listening on",
                teleop_profile::LinkSide::Remote => "to",
            },
            link.endpoint
        );
    }
    // Before the stages: it mirrors the other host's services as they come.
    let mut link_restarts = 0;
    let mut tunnel = if link.is_linked() {
        Some(LinkTunnel::start(profile, run_dir)?)
    } else {
        None
    };
    let spawned = Instant::now();
    let mut group = Group::start(
        &processes_of(profile),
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
        // Before the receipts: the first command after a resume starts the
        // command gap afresh.
        run_controls.for_each(|c| {
            let was = monitor.paused_since_ns.is_some();
            monitor.on_run_control(c, shared_types::monotonic_ns());
            if monitor.paused_since_ns.is_some() != was && !quiet && !tty {
                eprintln!(
                    "teleop: {} on request",
                    if was { "resumed" } else { "paused" }
                );
            }
        })?;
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
                for process in died {
                    on_death(&mut monitor, process, elapsed, quiet);
                }
            }
        }
        if let Some(reason) = group.restart_due(&mut monitor) {
            break reason;
        }
        if let Some(t) = tunnel.as_mut()
            && let Some(status) = t.poll_exit()
        {
            // The other host's stages wait for it: started again at once
            // (its log goes on in the same file), a few times at most.
            if link_restarts >= MAX_LINK_RESTARTS {
                break format!(
                    "failed: the link tunnel exited ({status}) after {link_restarts} restarts; see {}",
                    t.log.display()
                );
            }
            link_restarts += 1;
            tracing::warn!(%status, restarts = link_restarts, "link tunnel exited; restarting it");
            eprintln!(
                "teleop: the link tunnel exited ({status}); restarting it ({link_restarts} of at most {MAX_LINK_RESTARTS})"
            );
            *t = LinkTunnel::start(profile, run_dir)?;
        }
        // Every request in order (one per `teleop swap-driver` call, which
        // holds the group's swap lock while it waits), not only the latest.
        let mut swaps = Vec::new();
        swap_requests.for_each(|r| swaps.push(*r))?;
        if !link.plays_here(Role::Driver) && !swaps.is_empty() {
            // The launcher of the driver's host swaps it.
            tracing::info!(
                requests = swaps.len(),
                "driver swap left to the driver's host"
            );
            swaps.clear();
        }
        let mut swap_failed = None;
        for request in swaps {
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
                        swap_failed = Some(format!("failed: driver swap: {e:#}"));
                        break;
                    }
                }
                Err(_) => tracing::warn!(
                    driver = request.driver,
                    "swap request for an unknown driver kind dropped"
                ),
            }
        }
        if let Some(reason) = swap_failed {
            break reason;
        }

        if last_status.elapsed() >= STATUS_INTERVAL {
            last_status = Instant::now();
            monitor.update_rate(shared_types::monotonic_ns());
            // One host speaks for the group: the main one.
            if link.side == teleop_profile::LinkSide::Main {
                group_status.publish(&monitor.group_status(elapsed, profile.episodes, gamma))?;
            }
            if link.is_linked() && ctx.unmet_readiness(&readiness_here)?.is_none() {
                host_ready.publish(&HostReady {
                    roles: role_mask(&roles_here),
                    stamp_ns: shared_types::monotonic_ns(),
                })?;
            }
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
            break "completed".to_owned();
        }
    };
    if tty {
        eprintln!();
    }
    // The loop's time: the wait for the recorder below is not the loop's.
    let duration = started.map_or(0.0, |s| s.elapsed().as_secs_f64());
    let mut ended = ended;
    if profile.recorder.enabled
        && link.plays_here(Role::Recorder)
        && !ended.starts_with("failed")
        && !flush_recorder(&mut group, &inboxes, &mut monitor, prefix)?
    {
        ended.push_str(" (recorder did not confirm every episode)");
    }
    let killed = group.stop_all(STOP_GRACE);
    if let Some(t) = tunnel.as_mut() {
        t.stop(STOP_GRACE);
    }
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
        link_restarts,
    })
}

/// Before the group stops: every episode that ended must be handled by a
/// recorder, the one running or one started now (without the backoff's
/// wait) in place of one that died, while the publishers' history still
/// holds the episode. The clock stops first, so no more episodes end.
/// Returns whether the recorder caught up within [`RECORDER_FLUSH`].
fn flush_recorder(
    group: &mut Group,
    inboxes: &Inboxes,
    monitor: &mut Monitor,
    prefix: &str,
) -> Result<bool> {
    inboxes.read(monitor, group)?;
    if monitor.recorder_caught_up() {
        return Ok(true);
    }
    group.stop_member(Process::Clock, STOP_GRACE);
    let deadline = Instant::now() + RECORDER_FLUSH;
    tracing::info!("waiting for the recorder to write the episodes that ended");
    loop {
        let exited = group.poll_exits();
        inboxes.read(monitor, group)?;
        if monitor.recorder_caught_up() {
            return Ok(true);
        }
        // Restarts are scheduled, and only the recorder's is done now.
        if let Err(reason) = group.on_exits(&exited, monitor, true, prefix) {
            tracing::warn!(%reason, "while waiting for the recorder");
            return Ok(false);
        }
        if let Some(reason) = group.restart_now(Process::Recorder, monitor) {
            tracing::warn!(%reason, "while waiting for the recorder");
            return Ok(false);
        }
        if Instant::now() > deadline {
            tracing::warn!(
                last = monitor.recorder.last_episode,
                "the recorder did not confirm every episode in time"
            );
            return Ok(false);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// `process` died and will be restarted: say so, with what the loop does
/// meanwhile (from the graph). The assist's death is also noted in the
/// summary (ik-blend falls back to the human action while it is gone).
fn on_death(monitor: &mut Monitor, process: Process, elapsed_s: f64, quiet: bool) {
    let role = process.role();
    if role == Role::Assist && monitor.assist_lost_at_s.is_none() {
        monitor.assist_lost_at_s = Some(elapsed_s);
    }
    if !quiet {
        let fallback = role.while_down();
        eprintln!(
            "\nteleop: warning: {process} died at {elapsed_s:.1} s; restarting it ({fallback})"
        );
    }
}
