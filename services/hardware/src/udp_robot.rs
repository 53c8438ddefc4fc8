//! The hardware driver's robot: a controller on the other end of a UDP
//! socket, behind the [`Robot`] seam.
//!
//! Each control period [`Robot::step`] sends one [`JointCommand`] and waits
//! (at most the state timeout) for the [`JointState`] that answers it. A
//! state that does not come is a watchdog miss: the last state stands in
//! for it, as a real driver holds the last measurement. Every datagram is
//! validated (source, format, ranges, session, sequence) before it counts;
//! what fails is dropped and counted in [`Counters`].

use std::net::{SocketAddr, UdpSocket};
use std::time::Instant;

use shared_types::{DriverKind, Observation, TaskId, monotonic_ns};
use teleop_driver::{ApplyOutcome, Rejoin, Robot, StepStatus, episode_seed};
use teleop_kinematics::panda::{DOF, GRIPPER_MAX_SPEED, QD_MAX};
use teleop_stage_kit::{Throttle, warn_throttled};

use crate::auth::{Framing, MAX_DATAGRAM};
use crate::config::UdpRobotConfig;
use crate::error::{HardwareError, io_err};
use crate::link::LinkStats;
use crate::validate::{Counters, DropReason, SequenceGuard};
use crate::wire::{
    ACTION_DIM, FLAG_ATTACH, FLAG_RESET, FLAG_SETPOINT, Header, JointCommand, JointState,
    MAX_GRIPPER_DELTA, Packet, WireStatus, decode,
};

/// Receive buffer: larger than any valid packet, so an oversized datagram
/// shows up as a wrong size instead of being cut to a plausible one.
const RECV_BUFFER: usize = 2048;

/// Periods in a row without a valid state after which the episode is
/// aborted: the controller is gone or no longer serves this session (a
/// lossy link that drops this many in a row is not one to control on).
pub const SILENT_PERIODS_ABORT: u32 = 20;

/// A robot controller over UDP.
#[derive(Debug)]
pub struct UdpRobot {
    socket: UdpSocket,
    local: SocketAddr,
    config: UdpRobotConfig,
    framing: Framing,
    session: u32,
    /// Seq of the last command sent.
    seq: u64,
    states: SequenceGuard,
    last: Option<JointState>,
    /// The setpoint the next step sends, if a command came since the last.
    setpoint: Option<[f32; ACTION_DIM]>,
    /// The seed of a reset the controller has not acknowledged yet: until
    /// it does, every step resends it and the robot is not ready.
    pending_reset: Option<u64>,
    /// Periods in a row without a valid state.
    silent_periods: u32,
    gripper_max_speed: f64,
    counters: Counters,
    link: LinkStats,
    send_warning: Throttle,
    state_warning: Throttle,
}

impl UdpRobot {
    /// Binds the driver's socket; nothing is sent until the first reset.
    pub fn new(config: UdpRobotConfig) -> Result<Self, HardwareError> {
        config.check()?;
        let socket = UdpSocket::bind(config.bind).map_err(|source| HardwareError::Bind {
            addr: config.bind,
            source,
        })?;
        let local = socket.local_addr().map_err(io_err("local address"))?;
        // An identifier, not a secret: distinct per process and start.
        let session = (episode_seed(monotonic_ns(), u64::from(std::process::id())) as u32).max(1);
        let framing = Framing::with_key(config.key.clone());
        tracing::info!(
            %local,
            controller = %config.controller,
            session,
            authenticated = framing.is_authenticated(),
            "hardware driver socket bound"
        );
        Ok(Self {
            socket,
            local,
            config,
            framing,
            session,
            seq: 0,
            states: SequenceGuard::default(),
            last: None,
            setpoint: None,
            pending_reset: None,
            silent_periods: 0,
            gripper_max_speed: GRIPPER_MAX_SPEED,
            counters: Counters::default(),
            link: LinkStats::default(),
            send_warning: Throttle::per_second(),
            state_warning: Throttle::per_second(),
        })
    }

    /// [`Self::new`] for a run of `task`: refused unless the wire format
    /// carries it (gripper pick-and-place only).
    pub fn for_task(task: TaskId, config: UdpRobotConfig) -> Result<Self, HardwareError> {
        if task != TaskId::GripperPickPlace {
            return Err(HardwareError::WrongTask(task.spec().name.to_owned()));
        }
        Self::new(config)
    }

    /// The driver's own address (where states must be sent).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// This driver's session id (echoed in every valid state).
    pub fn session(&self) -> u32 {
        self.session
    }

    /// Dropped datagrams by reason.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Link counters and round-trip times.
    pub fn link(&self) -> &LinkStats {
        &self.link
    }

    /// Mutable link stats (to clear the round-trip histogram).
    pub fn link_mut(&mut self) -> &mut LinkStats {
        &mut self.link
    }

    /// The last valid state, if any came.
    pub fn last_state(&self) -> Option<&JointState> {
        self.last.as_ref()
    }

    /// Logs the counters (also done when the robot is dropped).
    pub fn log_counters(&self) {
        let l = &self.link;
        tracing::info!(
            commands = l.commands_sent,
            states = l.states_accepted,
            watchdog_misses = l.watchdog_misses,
            resets = l.resets,
            reset_timeouts = l.reset_timeouts,
            safety_stops = l.safety_stops,
            rtt_p50_us = l.rtt_quantile(0.5).as_secs_f64() * 1e6,
            rtt_p99_us = l.rtt_quantile(0.99).as_secs_f64() * 1e6,
            "hardware link: {}",
            self.counters
        );
    }

    fn send(&mut self, flags: u32, episode_seed: u64, action: [f32; ACTION_DIM]) -> u64 {
        self.seq += 1;
        let command = JointCommand {
            header: Header {
                session: self.session,
                flags,
                seq: self.seq,
                send_time_ns: monotonic_ns(),
            },
            episode_seed,
            action,
        };
        let mut out = [0u8; MAX_DATAGRAM];
        let datagram = self.framing.seal(&command.encode(), &mut out);
        match self.socket.send_to(datagram, self.config.controller) {
            Ok(_) => self.link.commands_sent += 1,
            // A lost send is a lost packet: the wait below times out.
            Err(e) => warn_throttled!(
                self.send_warning,
                seq = self.seq,
                error = %e,
                "sending a command failed"
            ),
        }
        self.seq
    }

    /// Reads datagrams until a valid state answers command `want` (or a
    /// later one), or until `deadline`.
    fn receive_until(&mut self, want: u64, deadline: Instant) -> Option<JointState> {
        let mut buf = [0u8; RECV_BUFFER];
        loop {
            let left = deadline.checked_duration_since(Instant::now())?;
            if left.is_zero() {
                return None;
            }
            if let Err(e) = self.socket.set_read_timeout(Some(left)) {
                tracing::warn!(error = %e, "setting the receive timeout failed");
                return None;
            }
            match self.socket.recv_from(&mut buf) {
                Ok((n, src)) => {
                    if let Some(state) = self.accept(&mut buf[..n], src)
                        && state.command_seq >= want
                    {
                        return Some(state);
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return None;
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    tracing::debug!(error = %e, "receive failed");
                }
            }
        }
    }

    /// Reads states until one acknowledges the reset to `seed` (sent as
    /// command `first` or later) or `until`; on an ack the robot is ready.
    fn await_reset_ack(&mut self, first: u64, seed: u64, until: Instant) -> bool {
        while let Some(state) = self.receive_until(first, until) {
            if state.episode_seed == seed && !state.safety_stop() {
                self.link.resets += 1;
                self.pending_reset = None;
                return true;
            }
        }
        false
    }

    /// Sends `ATTACH` for `seed` (again every fifth of the reset timeout)
    /// until the controller answers in that episode or the reset timeout
    /// passes.
    fn attach(&mut self, seed: u64) -> Option<JointState> {
        let start = Instant::now();
        let deadline = start + self.config.reset_timeout;
        let retry = (self.config.reset_timeout / 5).max(self.config.state_timeout);
        let mut first = None;
        while Instant::now() < deadline {
            let seq = self.send(FLAG_ATTACH, seed, [0.0; ACTION_DIM]);
            let first = *first.get_or_insert(seq);
            let until = (Instant::now() + retry).min(deadline);
            while let Some(state) = self.receive_until(first, until) {
                if state.episode_seed == seed {
                    tracing::debug!(seed, waited = ?start.elapsed(), "attach answered");
                    return Some(state);
                }
            }
        }
        None
    }

    /// Validates one datagram; a valid state becomes the last state.
    fn accept(&mut self, bytes: &mut [u8], src: SocketAddr) -> Option<JointState> {
        if src != self.config.controller {
            return self.drop_packet(DropReason::Source, &src);
        }
        let plain = match self.framing.open(bytes) {
            Ok(plain) => plain,
            Err(reason) => return self.drop_packet(reason, &"no valid tag"),
        };
        let state = match decode(plain) {
            Ok(Packet::State(s)) => s,
            Ok(Packet::Command(_)) => return self.drop_packet(DropReason::Kind, &"a command"),
            Err(e) => return self.drop_packet(DropReason::from(&e), &e),
        };
        // Foreign session, an ack of a command never sent, or an old seq.
        if state.header.session != self.session
            || state.command_seq > self.seq
            || !self.states.accept(state.header.seq)
        {
            return self.drop_packet(DropReason::Sequence, &state.header.seq);
        }
        self.link.states_accepted += 1;
        self.last = Some(state);
        Some(state)
    }

    fn drop_packet(
        &mut self,
        reason: DropReason,
        what: &dyn std::fmt::Display,
    ) -> Option<JointState> {
        self.counters.record(reason);
        tracing::debug!(?reason, %what, "datagram dropped");
        None
    }
}

impl Drop for UdpRobot {
    fn drop(&mut self) {
        self.log_counters();
    }
}

impl Robot for UdpRobot {
    fn kind(&self) -> DriverKind {
        DriverKind::Hardware
    }

    fn task(&self) -> TaskId {
        TaskId::GripperPickPlace
    }

    /// Sends `RESET` (again every fifth of the reset timeout while no ack
    /// comes: a reset is idempotent) until a state acknowledges one. Past
    /// the reset timeout the robot stays not ready and each step resends it.
    fn reset(&mut self, seed: u64) {
        self.setpoint = None;
        self.pending_reset = Some(seed);
        self.silent_periods = 0;
        let start = Instant::now();
        let deadline = start + self.config.reset_timeout;
        let retry = (self.config.reset_timeout / 5).max(self.config.state_timeout);
        let mut first = None;
        while Instant::now() < deadline {
            let seq = self.send(FLAG_RESET, seed, [0.0; ACTION_DIM]);
            let first = *first.get_or_insert(seq);
            let until = (Instant::now() + retry).min(deadline);
            if self.await_reset_ack(first, seed, until) {
                tracing::debug!(seed, waited = ?start.elapsed(), "reset acknowledged");
                return;
            }
        }
        self.link.reset_timeouts += 1;
        tracing::error!(
            seed,
            timeout = ?self.config.reset_timeout,
            controller = %self.config.controller,
            "the robot controller did not acknowledge the reset (is it running and reachable?); retrying every period"
        );
    }

    fn ready(&self) -> bool {
        self.pending_reset.is_none()
    }

    /// Sends `ATTACH` for the episode (again every fifth of the reset
    /// timeout) until the controller answers in it: it then serves this
    /// driver's session, with the arm where the last driver left it. A
    /// controller in a safety stop (its watchdog fired while no driver was
    /// there), on another episode, or silent for the reset timeout refuses.
    fn rejoin(&mut self, episode_seed: u64) -> Rejoin {
        self.setpoint = None;
        self.pending_reset = None;
        self.silent_periods = 0;
        match self.attach(episode_seed) {
            Some(state) if state.safety_stop() => {
                self.link.safety_stops += 1;
                Rejoin::Refused(
                    "the controller is in a safety stop: its watchdog fired while no driver was there"
                        .to_owned(),
                )
            }
            Some(_) => Rejoin::Rejoined,
            None => {
                self.last = None;
                Rejoin::Refused(format!(
                    "the controller at {} did not take the attach within {:?} (another episode, or not reachable)",
                    self.config.controller, self.config.reset_timeout
                ))
            }
        }
    }

    /// Refuses a wrong size or non-finite values; clamps each delta to the
    /// velocity limits of one control period (the controller enforces the
    /// joint and gripper ranges, where it knows the measured state).
    fn apply(&mut self, action: &[f32]) -> ApplyOutcome {
        let Ok(action) = <[f32; ACTION_DIM]>::try_from(action) else {
            return ApplyOutcome::Rejected;
        };
        if !action.iter().all(|v| v.is_finite()) {
            return ApplyOutcome::Rejected;
        }
        let t = self.config.control_period;
        let mut out = action;
        let mut clamped = false;
        let limits = QD_MAX
            .map(|qd| qd * t)
            .into_iter()
            .chain([(self.gripper_max_speed * t).min(f64::from(MAX_GRIPPER_DELTA))]);
        for (v, max) in out.iter_mut().zip(limits) {
            let raw = f64::from(*v);
            if raw.abs() > max {
                let mut c = raw.clamp(-max, max) as f32;
                // Never round inside the limit: the controller clamps the
                // sub-ulp excess to exactly the limit, as if it got `raw`.
                if f64::from(c).abs() < max {
                    c = if c > 0.0 { c.next_up() } else { c.next_down() };
                }
                *v = c;
                clamped = true;
            }
        }
        self.setpoint = Some(out);
        ApplyOutcome::Applied { clamped }
    }

    fn step(&mut self) -> StepStatus {
        if let Some(seed) = self.pending_reset {
            // Not ready: this period only asks for the reset again.
            let seq = self.send(FLAG_RESET, seed, [0.0; ACTION_DIM]);
            let deadline = Instant::now() + self.config.state_timeout;
            if self.await_reset_ack(seq, seed, deadline) {
                tracing::info!(seed, "reset acknowledged late: the robot is ready");
            }
            self.setpoint = None;
            return StepStatus::Running;
        }
        let (flags, action) = match self.setpoint.take() {
            Some(a) => (FLAG_SETPOINT, a),
            None => (0, [0.0; ACTION_DIM]),
        };
        let seq = self.send(flags, 0, action);
        let deadline = Instant::now() + self.config.state_timeout;
        match self.receive_until(seq, deadline) {
            Some(state) => {
                let rtt = monotonic_ns().saturating_sub(state.command_send_time_ns);
                self.link.record_rtt(rtt);
                self.silent_periods = 0;
            }
            None => {
                self.link.watchdog_misses += 1;
                self.silent_periods += 1;
                let misses = self.link.watchdog_misses;
                warn_throttled!(self.state_warning, seq, misses, timeout = ?self.config.state_timeout, "no state in time; reusing the last one");
            }
        }
        if self.silent_periods >= SILENT_PERIODS_ABORT {
            // The controller went away (restarted, or lost our session):
            // the last state is no longer the robot's. End the episode; the
            // next one's reset opens a new session when it answers again.
            tracing::error!(
                periods = self.silent_periods,
                controller = %self.config.controller,
                "no state from the controller for {SILENT_PERIODS_ABORT} periods: episode aborted"
            );
            self.silent_periods = 0;
            return StepStatus::Aborted;
        }
        let Some(state) = self.last else {
            return StepStatus::Running;
        };
        if state.safety_stop() {
            // The next episode's reset clears the stop.
            self.link.safety_stops += 1;
            tracing::warn!(seq, "controller safety stop; episode aborted");
            return StepStatus::Aborted;
        }
        match state.status {
            WireStatus::Running => StepStatus::Running,
            WireStatus::Succeeded => StepStatus::Succeeded,
            WireStatus::TimedOut => StepStatus::TimedOut,
        }
    }

    /// The last valid state; no values before the first one or while a
    /// reset is unacknowledged (so no stage acts on a made-up or stale
    /// observation).
    fn observe(&self, out: &mut Observation) {
        out.task = TaskId::GripperPickPlace as u32;
        out.driver = DriverKind::Hardware as u32;
        let Some(s) = self.last.as_ref().filter(|_| self.pending_reset.is_none()) else {
            out.set_values(&[]);
            return;
        };
        out.set_values(&s.observation);
        let robot = &mut out.robot;
        robot.joint_count = DOF as u32;
        robot.joint_positions[..DOF].copy_from_slice(&s.q);
        robot.joint_velocities[..DOF].copy_from_slice(&s.qd);
        robot.gripper_width = s.gripper_width;
        robot.tcp_position = s.tcp_position;
        robot.tcp_orientation = s.tcp_orientation;
        robot.flange_position = s.flange_position;
    }
}
