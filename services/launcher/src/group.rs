//! The supervised process group: every service is restarted with backoff
//! when it dies, and the driver can be swapped for another kind while the
//! rest keeps running.
//!
//! A replacement never meets its predecessor: the dead (or stopped)
//! process is reaped and its iceoryx2 node removed before the replacement
//! opens its ports, and the replacement gets the group's progress
//! (`--resume`) so ticks and episode numbers go on where they were.

use std::time::Instant;

use anyhow::{Result, bail};
use serde::Serialize;
use shared_types::graph::{Process, Role};
use shared_types::{DriverKind, monotonic_ns};
use teleop_runtime::Resume;
use teleop_runtime::ipc as rt_ipc;

use crate::backoff::{Backoff, RestartPolicy, Verdict};
use crate::children::{Service, SpawnContext};
use crate::monitor::Monitor;

/// How long a stopped driver gets to exit during a swap before it is killed.
/// Longer than a hardware driver's reset timeout (2 s by default), which it
/// may be blocked in.
const SWAP_GRACE: std::time::Duration = std::time::Duration::from_secs(5);

/// How long each service gets to exit when a group is dropped without
/// [`Group::stop_all`] (a supervision round that failed).
const DROP_GRACE: std::time::Duration = std::time::Duration::from_secs(2);

/// The arguments that start a replacement where the group is.
fn resume_args(resume: &Resume) -> Vec<String> {
    vec!["--resume".to_owned(), resume.to_string()]
}

/// What a service's deaths cost, for the summary.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ServiceRecord {
    /// The service: its role's name (`driver` whichever kind runs).
    pub name: String,
    /// Times it died and was started again.
    pub restarts: u32,
    /// Per outage: from the launcher noticing the death to the
    /// replacement's own first output ([`recovery_signal`]) (ms). A
    /// service that died again before it recovered has one outage.
    pub recovery_ms: Vec<f64>,
}

/// What ends a service's outage: its replacement's own first output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecoverySignal {
    /// A command reached the driver: the loop flows again (the clock, the
    /// driver, the operator and ik-blend are each on its path).
    Command,
    /// A command made from the agent's reply reached the driver (the loop
    /// flows without the assist, on the human action).
    SharedCommand,
    /// The recorder published its status, which a replacement does once
    /// it is subscribed and recording.
    RecorderStatus,
}

/// The output that ends an outage of `role`.
pub fn recovery_signal(role: Role) -> RecoverySignal {
    match role {
        Role::Assist => RecoverySignal::SharedCommand,
        Role::Recorder => RecoverySignal::RecorderStatus,
        _ => RecoverySignal::Command,
    }
}

/// One driver swap, for the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SwapRecord {
    /// The driver kind before.
    pub from: String,
    /// The driver kind after.
    pub to: String,
    /// From the last command the old driver received to the first the new
    /// one received (ms); `None` if no command came after the swap.
    pub gap_ms: Option<f64>,
}

/// A service slot of the group, holding the current process if one runs.
#[derive(Debug)]
struct Member {
    id: Process,
    process: Option<Service>,
    backoff: Backoff,
    restart_at: Option<Instant>,
    /// When the launcher noticed the death, until the loop recovered.
    died_ns: Option<u64>,
    /// When the replacement was started (recovery counts from the first
    /// command after this).
    respawned_ns: Option<u64>,
    record: ServiceRecord,
    pids: Vec<u32>,
}

/// A swap in progress, waiting for the new driver's first command.
#[derive(Debug)]
struct PendingSwap {
    last_command_ns: Option<u64>,
    respawned_ns: u64,
}

/// The running group.
#[derive(Debug)]
pub struct Group {
    members: Vec<Member>,
    spawn: SpawnContext,
    policy: RestartPolicy,
    driver: DriverKind,
    pending_swap: Option<PendingSwap>,
    swaps: Vec<SwapRecord>,
    /// Services that had to be killed when they were stopped for good.
    killed: Vec<String>,
}

impl Group {
    /// Starts `services` in order; `driver` is the kind of the driver
    /// among them. On a failed start, stops those started.
    pub fn start(
        services: &[Process],
        driver: DriverKind,
        spawn: SpawnContext,
        policy: RestartPolicy,
    ) -> Result<Self> {
        let mut group = Self {
            members: Vec::new(),
            spawn,
            policy,
            driver,
            pending_swap: None,
            swaps: Vec::new(),
            killed: Vec::new(),
        };
        for &id in services {
            match Service::spawn(id, &group.spawn) {
                Ok(s) => {
                    tracing::info!(name = id.name(), pid = s.pid(), "started");
                    group.members.push(Member {
                        id,
                        pids: vec![s.pid()],
                        process: Some(s),
                        backoff: Backoff::new(policy, Instant::now()),
                        restart_at: None,
                        died_ns: None,
                        respawned_ns: None,
                        record: ServiceRecord {
                            // One record for the driver slot, whatever kind runs.
                            name: id.role().name().to_owned(),
                            ..ServiceRecord::default()
                        },
                    });
                }
                Err(e) => {
                    group.stop_all(std::time::Duration::from_secs(5));
                    return Err(e);
                }
            }
        }
        Ok(group)
    }

    /// The driver kind running (or being restarted).
    pub fn driver(&self) -> DriverKind {
        self.driver
    }

    /// Reaps the services that exited since the last call and returns them
    /// (index and status). The caller reads what they published before
    /// they died, then hands them to [`Group::on_exits`].
    pub fn poll_exits(&mut self) -> Vec<(usize, std::process::ExitStatus)> {
        let mut exited = Vec::new();
        for (i, m) in self.members.iter_mut().enumerate() {
            if let Some(status) = m.process.as_mut().and_then(Service::poll_exit) {
                m.process = None;
                exited.push((i, status));
            }
        }
        exited
    }

    /// Handles services that exited. Before the loop has started
    /// (`started` false) a death is a start-up failure and ends the run;
    /// afterwards the dead services' iceoryx2 nodes are removed and their
    /// restarts scheduled. Returns their names, or why the run must end.
    pub fn on_exits(
        &mut self,
        exited: &[(usize, std::process::ExitStatus)],
        monitor: &mut Monitor,
        started: bool,
        prefix: &str,
    ) -> Result<Vec<Process>, String> {
        let now = Instant::now();
        let mut died = Vec::new();
        for &(i, status) in exited {
            let m = &mut self.members[i];
            if !started {
                return Err(format!(
                    "failed: {} exited ({status}) before the loop started",
                    m.id
                ));
            }
            died.push(m.id);
            monitor.on_service_replaced(m.id);
            // Dying again before the loop recovered extends the same outage.
            m.died_ns = m.died_ns.or(Some(monotonic_ns()));
            m.respawned_ns = None;
            match m.backoff.on_death(now) {
                Verdict::RestartAt(at) => {
                    tracing::info!(name = m.id.name(), %status, "died; restarting");
                    m.restart_at = Some(at);
                }
                Verdict::GiveUp { deaths } => {
                    return Err(format!(
                        "failed: {} died {deaths} times in a row (last: {status})",
                        m.id
                    ));
                }
            }
        }
        if !died.is_empty() {
            // The dead nodes' ports go now, so nobody waits on them and the
            // replacement finds free publisher slots.
            match rt_ipc::remove_stale_nodes(prefix) {
                Ok(c) => tracing::info!(removed = c.removed, "dead iceoryx2 nodes removed"),
                Err(e) => tracing::warn!(error = %e, "could not remove dead iceoryx2 nodes"),
            }
        }
        monitor.down = self
            .members
            .iter()
            .filter(|m| m.process.is_none())
            .map(|m| m.id)
            .collect();
        Ok(died)
    }

    /// Starts the replacements whose backoff has passed. Returns why the
    /// run must end, if a replacement cannot be started.
    pub fn restart_due(&mut self, monitor: &mut Monitor) -> Option<String> {
        let now = Instant::now();
        self.restart_where(monitor, |m| m.restart_at.is_some_and(|at| at <= now))
    }

    /// Starts `process`'s replacement now if it waits for one, whatever
    /// its backoff says (the run is ending and only it can finish what is
    /// left). Returns why, if it cannot be started.
    pub fn restart_now(&mut self, process: Process, monitor: &mut Monitor) -> Option<String> {
        self.restart_where(monitor, |m| m.id == process && m.restart_at.is_some())
    }

    /// Stops `process` (SIGTERM, then SIGKILL after `grace`) for good: it
    /// is not restarted.
    pub fn stop_member(&mut self, process: Process, grace: std::time::Duration) {
        if let Some(m) = self.members.iter_mut().find(|m| m.id == process) {
            m.restart_at = None;
            if let Some(mut p) = m.process.take() {
                let (status, killed) = p.stop(grace);
                tracing::info!(name = m.id.name(), ?status, killed, "stopped");
                if killed {
                    self.killed.push(m.id.name().to_owned());
                }
            }
        }
    }

    fn restart_where(
        &mut self,
        monitor: &mut Monitor,
        due: impl Fn(&Member) -> bool,
    ) -> Option<String> {
        let now = Instant::now();
        let resume = monitor.resume();
        for m in &mut self.members {
            if m.process.is_some() || !due(m) {
                continue;
            }
            // The emulator plays the robot: it has no group progress to resume.
            let args = if m.id.role().resumes() {
                resume_args(&resume)
            } else {
                Vec::new()
            };
            match Service::spawn_with(m.id, &self.spawn, &args) {
                Ok(s) => {
                    tracing::info!(name = m.id.name(), pid = s.pid(), %resume, "restarted");
                    m.pids.push(s.pid());
                    m.process = Some(s);
                    m.restart_at = None;
                    m.respawned_ns = Some(monotonic_ns());
                    m.backoff.on_start(now);
                    m.record.restarts += 1;
                    monitor.restarts += 1;
                }
                Err(e) => return Some(format!("failed: restarting {}: {e:#}", m.id)),
            }
        }
        monitor.down.retain(|id| {
            self.members
                .iter()
                .any(|m| m.id == *id && m.process.is_none())
        });
        None
    }

    /// A recovery signal at `at_ns`: completes the outage of every
    /// replaced service it ends.
    pub fn on_signal(&mut self, signal: RecoverySignal, at_ns: u64) {
        for m in &mut self.members {
            if let (Some(died), Some(respawned)) = (m.died_ns, m.respawned_ns)
                && at_ns > respawned
                && recovery_signal(m.id.role()) == signal
            {
                m.record
                    .recovery_ms
                    .push(at_ns.saturating_sub(died) as f64 / 1e6);
                m.died_ns = None;
                m.respawned_ns = None;
                m.backoff.on_recovered();
            }
        }
    }

    /// A command reached the driver at `at_ns`, made from the agent's
    /// reply when `shared`: completes the recovery of replaced services and
    /// a pending swap.
    pub fn on_command(&mut self, at_ns: u64, shared: bool, monitor: &mut Monitor) {
        self.on_signal(RecoverySignal::Command, at_ns);
        if shared {
            self.on_signal(RecoverySignal::SharedCommand, at_ns);
        }
        if let Some(p) = &self.pending_swap
            && at_ns > p.respawned_ns
        {
            let gap_ms = p
                .last_command_ns
                .map(|t| at_ns.saturating_sub(t) as f64 / 1e6);
            if let Some(swap) = self.swaps.last_mut() {
                swap.gap_ms = gap_ms;
                monitor.last_swap = Some(format!(
                    "swap {}->{} gap {:.0} ms",
                    swap.from,
                    swap.to,
                    gap_ms.unwrap_or(f64::NAN)
                ));
            }
            tracing::info!(driver = self.driver.name(), ?gap_ms, "driver swap complete");
            self.pending_swap = None;
        }
    }

    /// First half of a swap to a driver of kind `to`: stops the running
    /// driver (SIGTERM, then SIGKILL) and reaps it. Returns false when `to`
    /// already runs (nothing to do). The caller reads what the old driver
    /// published, then calls [`Group::start_swapped_driver`].
    pub fn stop_driver_for_swap(&mut self, to: DriverKind) -> Result<bool> {
        if to == self.driver {
            tracing::info!(
                driver = to.name(),
                "swap requested to the running driver: ignored"
            );
            return Ok(false);
        }
        let old = Process::driver(self.driver);
        let Some(m) = self.members.iter_mut().find(|m| m.id == old) else {
            bail!("no {old} in the group");
        };
        if let Some(mut old) = m.process.take() {
            let (status, killed) = old.stop(SWAP_GRACE);
            tracing::info!(
                name = m.id.name(),
                ?status,
                killed,
                "driver stopped for the swap"
            );
        }
        Ok(true)
    }

    /// Second half of a swap: removes the old driver's node and starts the
    /// driver of kind `to` where the group is. The other services keep
    /// running.
    pub fn start_swapped_driver(
        &mut self,
        to: DriverKind,
        monitor: &mut Monitor,
        prefix: &str,
    ) -> Result<()> {
        let old = Process::driver(self.driver);
        let Some(index) = self.members.iter().position(|m| m.id == old) else {
            bail!("no {old} in the group");
        };
        let last_command_ns = monitor.last_command_ns;
        monitor.on_service_replaced(old);
        rt_ipc::remove_stale_nodes(prefix)?;
        let id = Process::driver(to);
        let resume = monitor.resume();
        let new = Service::spawn_with(id, &self.spawn, &resume_args(&resume))?;
        let m = &mut self.members[index];
        tracing::info!(from = m.id.name(), to = id.name(), pid = new.pid(), %resume, "driver swapped");
        m.id = id;
        m.pids.push(new.pid());
        m.process = Some(new);
        m.restart_at = None;
        // A driver that had died and waited for its restart recovers now.
        m.respawned_ns = m.died_ns.map(|_| monotonic_ns());
        m.backoff = Backoff::new(self.policy, Instant::now());
        self.swaps.push(SwapRecord {
            from: self.driver.name().to_owned(),
            to: to.name().to_owned(),
            gap_ms: None,
        });
        monitor.last_swap = Some(format!("swap {}->{} ...", self.driver.name(), to.name()));
        self.driver = to;
        self.pending_swap = Some(PendingSwap {
            last_command_ns,
            respawned_ns: monotonic_ns(),
        });
        Ok(())
    }

    /// Stops every service in the graph's stop order, the reverse of the
    /// start order (the clock before the recorder, so it writes what
    /// finished). Returns those that had to be killed, here or in an
    /// earlier [`Group::stop_member`].
    pub fn stop_all(&mut self, grace: std::time::Duration) -> Vec<String> {
        for i in (0..self.members.len()).rev() {
            let id = self.members[i].id;
            self.stop_member(id, grace);
        }
        self.killed.clone()
    }

    /// The current process id of `id`, if it runs.
    pub fn pid_of(&self, id: Process) -> Option<u32> {
        self.members
            .iter()
            .find(|m| m.id == id)
            .and_then(|m| m.process.as_ref())
            .map(Service::pid)
    }

    /// Every process id the group ever had (all reaped once stopped).
    pub fn all_pids(&self) -> Vec<u32> {
        self.members.iter().flat_map(|m| m.pids.clone()).collect()
    }

    /// Per service: restarts and recovery times.
    pub fn records(&self) -> Vec<ServiceRecord> {
        self.members.iter().map(|m| m.record.clone()).collect()
    }

    /// The driver swaps so far.
    pub fn swaps(&self) -> &[SwapRecord] {
        &self.swaps
    }
}

/// A group dropped on an error path stops its services in order, so they
/// remove their iceoryx2 nodes themselves rather than die by the
/// parent-death signal. A no-op after [`Group::stop_all`].
impl Drop for Group {
    fn drop(&mut self) {
        self.stop_all(DROP_GRACE);
    }
}
