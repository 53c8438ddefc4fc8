//! The supervision loop of `teleop run`: starts the group, folds what it
//! publishes into the [`Monitor`], shows the status line, restarts what
//! dies, swaps the driver on request, and stops the group when the run
//! ends.

mod ports;
mod status;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use shared_types::graph::{Process, Role, role_mask};
use shared_types::{DriverKind, HostReady};
use teleop_profile::Profile;
use teleop_runtime::ipc::{IpcContext, new_waitset, wait_for_events};

use crate::backoff::RestartPolicy;
use crate::children::{SpawnContext, bin_dir};
use crate::group::{Group, ServiceRecord, SwapRecord};
use crate::link_tunnel::LinkTunnel;
use crate::monitor::Monitor;
use crate::plan::{driver_kind, processes_of};
use ports::{Inboxes, Ports};
use status::{StatusLine, announce};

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

/// How often the supervision loop runs (reaps and restarts services, and
/// reads its inboxes when nothing else wakes it).
const SUPERVISION_INTERVAL: Duration = Duration::from_millis(20);

/// How a run is supervised, beside its profile.
#[derive(Debug, Clone)]
pub struct SuperviseOptions {
    /// The run's iceoryx2 prefix.
    pub prefix: String,
    /// The run directory (logs, the recorder's output, the summary).
    pub run_dir: PathBuf,
    /// The run's id (the services get it).
    pub run_id: String,
    /// The effective profile file the services read.
    pub effective: PathBuf,
    /// No status line, no progress messages.
    pub quiet: bool,
    /// End the run this long after the first tick.
    pub duration_limit: Option<Duration>,
}

/// Starts the services, watches them until the run ends, restarts those
/// that die, swaps the driver on request, stops them. The launcher's own
/// ports live only inside, so they are gone before cleanup.
pub fn supervise(profile: &Profile, options: &SuperviseOptions) -> Result<Supervised> {
    let ctx = IpcContext::new(Process::Launcher.name(), &options.prefix)?;
    let ports = Ports::open(&ctx)?;
    let bin_dir = bin_dir()?;
    announce(profile, options)?;
    let mut run = Supervisor::start(profile, options, bin_dir)?;

    let waitset = new_waitset().context("creating the launcher's WaitSet")?;
    let _episode_guard = waitset
        .attach_notification(ports.inboxes.episodes.listener())
        .context("attaching episode events")?;
    let _status_guard = waitset
        .attach_notification(ports.inboxes.recorder_status.listener())
        .context("attaching recorder status")?;
    let _swap_guard = waitset
        .attach_notification(ports.swap_requests.listener())
        .context("attaching driver swap requests")?;
    let _interval = waitset
        .attach_interval(SUPERVISION_INTERVAL)
        .context("attaching the supervision interval")?;
    let ended = loop {
        if !wait_for_events(&waitset, None)? {
            break "interrupted".to_owned();
        }
        if let Some(reason) = run.round(&ctx, &ports)? {
            break reason;
        }
    };
    run.finish(&ports, ended)
}

/// One run's state while it is supervised: the group, the link, what it
/// saw so far.
struct Supervisor<'a> {
    profile: &'a Profile,
    prefix: &'a str,
    run_dir: &'a Path,
    quiet: bool,
    duration_limit: Option<Duration>,
    /// The roles this host plays, and what they need to be ready (the
    /// other host waits for them over the link).
    roles_here: Vec<Role>,
    readiness_here: Vec<shared_types::graph::Requirement>,
    gamma: f32,
    group: Group,
    tunnel: Option<LinkTunnel>,
    link_restarts: u64,
    monitor: Monitor,
    status: StatusLine,
    /// From the first service's start.
    spawned: Instant,
    /// From the first tick.
    started: Option<Instant>,
}

impl<'a> Supervisor<'a> {
    /// Starts the link tunnel (first: it mirrors the other host's services
    /// as they come) and the group.
    fn start(
        profile: &'a Profile,
        options: &'a SuperviseOptions,
        bin_dir: PathBuf,
    ) -> Result<Self> {
        let link = &profile.link;
        let roles_here = profile
            .group_options()
            .roles()
            .into_iter()
            .filter(|&r| link.plays_here(r))
            .collect();
        let readiness_here = profile
            .group_options()
            .readiness_on_host(|r| link.plays_here(r));
        let tunnel = if link.is_linked() {
            Some(LinkTunnel::start(profile, &options.run_dir)?)
        } else {
            None
        };
        let spawn = SpawnContext {
            bin_dir,
            profile: options.effective.clone(),
            run_dir: options.run_dir.clone(),
            prefix: options.prefix.clone(),
            run_id: options.run_id.clone(),
        };
        let spawned = Instant::now();
        let group = Group::start(
            &processes_of(profile),
            driver_kind(profile),
            spawn,
            RestartPolicy::default(),
        )?;
        Ok(Self {
            profile,
            prefix: &options.prefix,
            run_dir: &options.run_dir,
            quiet: options.quiet,
            duration_limit: options.duration_limit,
            roles_here,
            readiness_here,
            gamma: profile.agent.gamma,
            group,
            tunnel,
            link_restarts: 0,
            monitor: Monitor::new(),
            status: StatusLine::new(options.quiet),
            spawned,
            started: None,
        })
    }

    /// One wake-up of the loop: read, reap and restart, keep the link up,
    /// swap the driver, show the status. Returns why the run ended, if it
    /// did.
    fn round(&mut self, ctx: &IpcContext, ports: &Ports) -> Result<Option<String>> {
        ports.inboxes.episodes.drain_events();
        ports.inboxes.recorder_status.drain_events();
        ports.swap_requests.drain_events();
        self.read_controls(ports)?;
        ports.inboxes.read(&mut self.monitor, &mut self.group)?;
        if self.started.is_none() && self.monitor.ticks > 0 {
            self.started = Some(Instant::now());
        }
        if let Some(reason) = self.reap_and_restart(ports)? {
            return Ok(Some(reason));
        }
        if let Some(reason) = self.keep_link_up()? {
            return Ok(Some(reason));
        }
        if let Some(reason) = self.swap_driver(ports)? {
            return Ok(Some(reason));
        }
        if self.status.due() {
            self.report_status(ctx, ports)?;
        }
        Ok(self.run_done())
    }

    /// Seconds since the first tick (0 before it).
    fn elapsed_s(&self) -> f64 {
        self.started.map_or(0.0, |s| s.elapsed().as_secs_f64())
    }

    /// The gamma the person set, and pause / resume requests.
    fn read_controls(&mut self, ports: &Ports) -> Result<()> {
        if let Some(update) = ports.controls.latest()?
            && shared_types::is_valid_gamma(update.gamma)
        {
            self.gamma = update.gamma;
        }
        // Before the receipts: the first command after a resume starts the
        // command gap afresh.
        let plain = !self.quiet && !self.status.tty;
        let monitor = &mut self.monitor;
        ports.run_controls.for_each(|c| {
            let was = monitor.paused_since_ns.is_some();
            monitor.on_run_control(c, shared_types::monotonic_ns());
            if monitor.paused_since_ns.is_some() != was && plain {
                eprintln!(
                    "teleop: {} on request",
                    if was { "resumed" } else { "paused" }
                );
            }
        })?;
        Ok(())
    }

    /// Reaps the services that exited and restarts them when due.
    fn reap_and_restart(&mut self, ports: &Ports) -> Result<Option<String>> {
        let exited = self.group.poll_exits();
        if !exited.is_empty() {
            // What they published just before dying counts toward their
            // totals, before their replacements start from 0.
            ports.inboxes.read(&mut self.monitor, &mut self.group)?;
        }
        let elapsed = self.elapsed_s();
        match self.group.on_exits(
            &exited,
            &mut self.monitor,
            self.started.is_some(),
            self.prefix,
        ) {
            Err(reason) => return Ok(Some(reason)),
            Ok(died) => {
                for process in died {
                    on_death(&mut self.monitor, process, elapsed, self.quiet);
                }
            }
        }
        Ok(self.group.restart_due(&mut self.monitor))
    }

    /// Starts the link tunnel again when it exited: the other host's
    /// stages wait for it (its log goes on in the same file), a few times
    /// at most.
    fn keep_link_up(&mut self) -> Result<Option<String>> {
        let Some(t) = self.tunnel.as_mut() else {
            return Ok(None);
        };
        let Some(status) = t.poll_exit() else {
            return Ok(None);
        };
        if self.link_restarts >= MAX_LINK_RESTARTS {
            return Ok(Some(format!(
                "failed: the link tunnel exited ({status}) after {} restarts; see {}",
                self.link_restarts,
                t.log.display()
            )));
        }
        self.link_restarts += 1;
        let restarts = self.link_restarts;
        tracing::warn!(%status, restarts, "link tunnel exited; restarting it");
        eprintln!(
            "teleop: the link tunnel exited ({status}); restarting it ({restarts} of at most {MAX_LINK_RESTARTS})"
        );
        *t = LinkTunnel::start(self.profile, self.run_dir)?;
        Ok(None)
    }

    /// Every swap request in order (one per `teleop swap-driver` call,
    /// which holds the group's swap lock while it waits), not only the
    /// latest; on a host without the driver, left to the driver's host.
    fn swap_driver(&mut self, ports: &Ports) -> Result<Option<String>> {
        let mut swaps = Vec::new();
        ports.swap_requests.for_each(|r| swaps.push(*r))?;
        if swaps.is_empty() {
            return Ok(None);
        }
        if !self.profile.link.plays_here(Role::Driver) {
            tracing::info!(
                requests = swaps.len(),
                "driver swap left to the driver's host"
            );
            return Ok(None);
        }
        for request in swaps {
            let Ok(to) = DriverKind::try_from(request.driver) else {
                tracing::warn!(
                    driver = request.driver,
                    "swap request for an unknown driver kind dropped"
                );
                continue;
            };
            if !self.quiet {
                eprintln!(
                    "\nteleop: swapping the driver {} -> {}",
                    self.group.driver().name(),
                    to.name()
                );
            }
            let swapped = self.group.stop_driver_for_swap(to).and_then(|stopped| {
                if stopped {
                    // The old driver's last messages, then where to resume.
                    ports.inboxes.read(&mut self.monitor, &mut self.group)?;
                    self.group
                        .start_swapped_driver(to, &mut self.monitor, self.prefix)?;
                }
                Ok(())
            });
            if let Err(e) = swapped {
                return Ok(Some(format!("failed: driver swap: {e:#}")));
            }
        }
        Ok(None)
    }

    /// The group's status for the console and the Python client (the main
    /// host speaks for the group), this host's readiness for the other
    /// one, and the status line.
    fn report_status(&mut self, ctx: &IpcContext, ports: &Ports) -> Result<()> {
        let elapsed = self.elapsed_s();
        let (link, episodes) = (&self.profile.link, self.profile.episodes);
        self.monitor.update_rate(shared_types::monotonic_ns());
        if link.side == teleop_profile::LinkSide::Main {
            ports
                .group_status
                .publish(&self.monitor.group_status(elapsed, episodes, self.gamma))?;
        }
        if link.is_linked() && ctx.unmet_readiness(&self.readiness_here)?.is_none() {
            ports.host_ready.publish(&HostReady {
                roles: role_mask(&self.roles_here),
                stamp_ns: shared_types::monotonic_ns(),
            })?;
        }
        let line = self.monitor.status_line(elapsed, episodes, self.gamma);
        self.status.show(line);
        Ok(())
    }

    /// Why the run ended by itself, if it did: its duration, or its
    /// episodes.
    fn run_done(&self) -> Option<String> {
        if let (Some(limit), Some(t0)) = (self.duration_limit, self.started)
            && t0.elapsed() >= limit
        {
            return Some("completed (duration)".to_owned());
        }
        let episodes = self.profile.episodes;
        (episodes > 0 && self.monitor.episodes_completed() >= episodes)
            .then(|| "completed".to_owned())
    }

    /// Lets the recorder write the episodes that ended, stops the group
    /// and the link, and says what the run was.
    fn finish(mut self, ports: &Ports, ended: String) -> Result<Supervised> {
        if self.status.tty {
            eprintln!();
        }
        // The loop's time: the wait for the recorder below is not the loop's.
        let duration_s = self.elapsed_s();
        let mut ended = ended;
        if self.profile.recorder.enabled
            && self.profile.link.plays_here(Role::Recorder)
            && !ended.starts_with("failed")
            && !flush_recorder(
                &mut self.group,
                &ports.inboxes,
                &mut self.monitor,
                self.prefix,
            )?
        {
            ended.push_str(" (recorder did not confirm every episode)");
        }
        let killed = self.group.stop_all(STOP_GRACE);
        if let Some(t) = self.tunnel.as_mut() {
            t.stop(STOP_GRACE);
        }
        // The recorder's last status arrives while it stops.
        if let Some(s) = ports.inboxes.recorder_status.latest()? {
            self.monitor.on_recorder_status(&s);
        }
        Ok(Supervised {
            monitor: self.monitor,
            ended,
            duration_s,
            killed,
            pids: self.group.all_pids(),
            services: self.group.records(),
            swaps: self.group.swaps().to_vec(),
            wall_s: self.spawned.elapsed().as_secs_f64(),
            link_restarts: self.link_restarts,
        })
    }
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
