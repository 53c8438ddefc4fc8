//! A robot controller on loopback: the other end of
//! [`teleop_hardware::UdpRobot`], for the group without a robot
//! (`teleop-robot-emulator`) and the hardware driver's tests. Its own
//! crate, so the hardware driver links neither rapier nor the simulator.
//!
//! It runs its own physics of the same arm and task (the rapier3d
//! pick-and-place, [`SimRobot`]) and behaves like an arm
//! controller that the driver streams commands to:
//!
//! - Each valid [`JointCommand`] steps the physics one control period
//!   (the action is a per-period delta); the [`JointState`] after it is
//!   sent back after the configured latency plus a seeded uniform jitter,
//!   through a delay line, so the receive path never waits.
//! - Packets are lost with the configured probability in both directions
//!   (seeded).
//! - A `RESET` starts an episode and opens a session: it binds the
//!   emulator to the sender's address and session id. Motion commands of
//!   another session or address are dropped (a new driver takes over with
//!   a `RESET`, as after a live swap).
//! - An `ATTACH` for the episode in progress (its seed) opens a session
//!   without a reset: a restarted driver goes on where its predecessor
//!   left the robot (the physics steps only on commands, so nothing moved
//!   while no driver was there). It clears no safety stop. An `ATTACH` for
//!   any other episode is dropped.
//! - Watchdog: when no valid command has arrived for `watchdog_cycles`
//!   control periods, it halts: the physics stands still (position held),
//!   every state carries the safety-stop flag and motion commands are
//!   answered but not executed, until a `RESET` clears it. Before the first
//!   `RESET` it is halted too.
//!
//! Every datagram goes through the same [`decode`] and [`Counters`] as the
//! driver's.

#![warn(missing_docs)]

mod delay;
mod thread;

use std::collections::VecDeque;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared_types::{TaskId, monotonic_ns};
use teleop_driver::{Robot, StepStatus};
use teleop_sim::SimRobot;

use delay::DelayLine;
use teleop_hardware::auth::{Framing, MAX_DATAGRAM};
use teleop_hardware::validate::{Counters, DropReason, SequenceGuard};
use teleop_hardware::wire::{
    FLAG_SAFETY_STOP, Header, JointCommand, JointState, Packet, WireStatus, decode,
};
use teleop_hardware::{EmulatorConfig, HardwareError, io_err};
pub use thread::EmulatorThread;

/// Replaced sessions remembered, so their replayed resets are refused.
const RETIRED_SESSIONS: usize = 64;

/// How often the loop looks at the stop request while idle.
const POLL: Duration = Duration::from_millis(20);

/// What the emulator did, besides dropping packets.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EmulatorStats {
    /// Valid commands processed (resets included).
    pub commands: u64,
    /// Resets applied.
    pub resets: u64,
    /// Attaches answered (a restarted driver going on with the episode).
    pub attaches: u64,
    /// Control periods stepped.
    pub steps: u64,
    /// States sent (or queued).
    pub states_sent: u64,
    /// Commands lost on the way in (configured loss).
    pub lost_in: u64,
    /// States lost on the way out (configured loss or a full delay line).
    pub lost_out: u64,
    /// Times the watchdog halted the robot.
    pub safety_stops: u64,
    /// Motion commands refused because of a safety stop.
    pub refused_in_stop: u64,
}

/// Counters and stats at the end of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EmulatorReport {
    /// Dropped datagrams by reason.
    pub counters: Counters,
    /// Everything else.
    pub stats: EmulatorStats,
}

impl std::fmt::Display for EmulatorReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = &self.stats;
        write!(
            f,
            "commands {} resets {} attaches {} steps {} states {} lost in {} lost out {} safety stops {} refused in stop {}; {}",
            s.commands,
            s.resets,
            s.attaches,
            s.steps,
            s.states_sent,
            s.lost_in,
            s.lost_out,
            s.safety_stops,
            s.refused_in_stop,
            self.counters
        )
    }
}

/// The driver the emulator serves: the sender of the last `RESET`.
#[derive(Debug, Clone, Copy)]
struct Peer {
    addr: SocketAddr,
    session: u32,
}

/// The emulated controller.
pub struct Emulator {
    config: EmulatorConfig,
    socket: UdpSocket,
    local: SocketAddr,
    robot: SimRobot,
    rng: ChaCha8Rng,
    delay: Option<DelayLine>,
    report: EmulatorReport,
    peer: Option<Peer>,
    /// Sessions that were replaced: a replayed `RESET` of one cannot take
    /// the controller back (the newest [`RETIRED_SESSIONS`]).
    retired: VecDeque<u32>,
    framing: Framing,
    commands: SequenceGuard,
    seq: u64,
    last_valid: Instant,
    halted: bool,
    reset_count: u32,
    episode_seed: u64,
    episode_tick: u64,
    status: WireStatus,
}

impl std::fmt::Debug for Emulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Emulator")
            .field("local", &self.local)
            .field("config", &self.config)
            .field("halted", &self.halted)
            .finish_non_exhaustive()
    }
}

impl Emulator {
    /// Builds the physics and binds the socket.
    pub fn bind(config: EmulatorConfig) -> Result<Self, HardwareError> {
        config.check()?;
        let robot = SimRobot::new(
            TaskId::GripperPickPlace,
            config.control_period,
            config.episode_timeout,
        )
        .map_err(|e| HardwareError::Sim(Box::new(e)))?;
        let socket = UdpSocket::bind(config.bind).map_err(|source| HardwareError::Bind {
            addr: config.bind,
            source,
        })?;
        let local = socket.local_addr().map_err(io_err("local address"))?;
        let delay = if config.latency.is_zero() && config.jitter.is_zero() {
            None
        } else {
            Some(DelayLine::new(&socket)?)
        };
        Ok(Self {
            framing: Framing::with_key(config.key.clone()),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            config,
            socket,
            local,
            robot,
            delay,
            report: EmulatorReport::default(),
            peer: None,
            retired: VecDeque::new(),
            commands: SequenceGuard::default(),
            seq: 0,
            last_valid: Instant::now(),
            halted: true,
            reset_count: 0,
            episode_seed: 0,
            episode_tick: 0,
            status: WireStatus::Running,
        })
    }

    /// Where it listens.
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Serves commands until `stop()` returns true (checked at least every
    /// 20 ms); returns the counters.
    pub fn run(mut self, stop: impl Fn() -> bool) -> Result<EmulatorReport, HardwareError> {
        tracing::info!(local = %self.local, config = ?self.config, "robot emulator listening");
        let mut buf = [0u8; 2048];
        while !stop() {
            let timeout = self.watchdog_left().map_or(POLL, |left| left.min(POLL));
            self.socket
                .set_read_timeout(Some(timeout.max(Duration::from_micros(100))))
                .map_err(io_err("set the receive timeout"))?;
            match self.socket.recv_from(&mut buf) {
                Ok((n, src)) => self.on_datagram(&mut buf[..n], src, Instant::now()),
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => tracing::debug!(error = %e, "receive failed"),
            }
            self.check_watchdog();
        }
        // Sends what is still in the delay line before reporting.
        self.delay.take();
        tracing::info!("robot emulator stopped: {}", self.report);
        Ok(self.report)
    }

    /// Time until the watchdog fires; None while it is not armed.
    fn watchdog_left(&self) -> Option<Duration> {
        if self.halted || self.peer.is_none() {
            return None;
        }
        Some(
            self.config
                .watchdog()
                .saturating_sub(self.last_valid.elapsed()),
        )
    }

    fn check_watchdog(&mut self) {
        if self.watchdog_left().is_some_and(|left| left.is_zero()) {
            self.halted = true;
            self.report.stats.safety_stops += 1;
            tracing::warn!(
                cycles = self.config.watchdog_cycles,
                "no valid command for the watchdog period: safety stop"
            );
        }
    }

    fn on_datagram(&mut self, bytes: &mut [u8], src: SocketAddr, arrived: Instant) {
        if self.lose() {
            self.report.stats.lost_in += 1;
            return;
        }
        let plain = match self.framing.open(bytes) {
            Ok(plain) => plain,
            Err(reason) => {
                tracing::debug!(%src, "datagram without a valid tag dropped");
                return self.drop_packet(reason);
            }
        };
        let command = match decode(plain) {
            Ok(Packet::Command(c)) => c,
            Ok(Packet::State(_)) => return self.drop_packet(DropReason::Kind),
            Err(e) => {
                tracing::debug!(error = %e, %src, "datagram dropped");
                return self.drop_packet(DropReason::from(&e));
            }
        };
        let current = self
            .peer
            .filter(|p| p.session == command.header.session && p.addr == src);
        if command.opens_session() && current.is_none() {
            if self.retired.contains(&command.header.session) {
                // A replayed reset of a driver that was replaced.
                return self.drop_packet(DropReason::Sequence);
            }
            if command.is_attach()
                && (self.reset_count == 0 || command.episode_seed != self.episode_seed)
            {
                // Not the episode in progress: nothing to go on with.
                tracing::info!(%src, seed = command.episode_seed, "attach to another episode refused");
                return self.drop_packet(DropReason::Sequence);
            }
            // A new driver (or a restarted one) takes over.
            if let Some(old) = self.peer {
                if self.retired.len() == RETIRED_SESSIONS {
                    self.retired.pop_front();
                }
                self.retired.push_back(old.session);
            }
            self.peer = Some(Peer {
                addr: src,
                session: command.header.session,
            });
            self.commands = SequenceGuard::default();
            tracing::info!(%src, session = command.header.session, attach = command.is_attach(), "new session");
        } else if current.is_none() {
            let reason = match self.peer {
                Some(p) if p.addr != src => DropReason::Source,
                _ => DropReason::Sequence,
            };
            return self.drop_packet(reason);
        }
        if !self.commands.accept(command.header.seq) {
            return self.drop_packet(DropReason::Sequence);
        }
        self.last_valid = arrived;
        self.report.stats.commands += 1;
        self.execute(&command);
        self.reply(src, &command, arrived);
    }

    fn execute(&mut self, command: &JointCommand) {
        if command.is_reset() {
            self.robot.reset(command.episode_seed);
            self.episode_seed = command.episode_seed;
            self.episode_tick = 0;
            self.status = WireStatus::Running;
            self.reset_count = self.reset_count.wrapping_add(1);
            self.halted = false;
            self.report.stats.resets += 1;
            return;
        }
        if command.is_attach() {
            // Answered with the state as it is: no step, no reset.
            self.report.stats.attaches += 1;
            return;
        }
        if self.halted {
            self.report.stats.refused_in_stop += 1;
            return;
        }
        if command.has_setpoint() {
            // Rejection cannot happen: decode refused non-finite actions.
            self.robot.apply(&command.action);
        }
        self.status = match self.robot.step() {
            StepStatus::Running => WireStatus::Running,
            StepStatus::Succeeded => WireStatus::Succeeded,
            // The simulation never aborts; the wire has no such status.
            StepStatus::TimedOut | StepStatus::Aborted => WireStatus::TimedOut,
        };
        self.episode_tick += 1;
        self.report.stats.steps += 1;
    }

    fn state(&mut self, command: &JointCommand) -> JointState {
        self.seq += 1;
        let sim = self.robot.sim();
        let r = sim.robot_state();
        JointState {
            header: Header {
                session: command.header.session,
                flags: if self.halted { FLAG_SAFETY_STOP } else { 0 },
                seq: self.seq,
                send_time_ns: 0,
            },
            command_seq: command.header.seq,
            command_send_time_ns: command.header.send_time_ns,
            episode_seed: self.episode_seed,
            episode_tick: self.episode_tick,
            reset_count: self.reset_count,
            status: self.status,
            q: r.arm_q(),
            qd: core::array::from_fn(|i| r.qd[i]),
            gripper_width: r.gripper_width,
            tcp_position: r.tcp_position,
            tcp_orientation: r.tcp_orientation,
            flange_position: r.flange_position,
            observation: {
                let mut obs = [0.0; teleop_hardware::wire::OBS_DIM];
                sim.observe(&mut obs);
                obs
            },
        }
    }

    fn reply(&mut self, to: SocketAddr, command: &JointCommand, arrived: Instant) {
        let mut state = self.state(command);
        if self.lose() {
            self.report.stats.lost_out += 1;
            return;
        }
        let jitter = if self.config.jitter.is_zero() {
            Duration::ZERO
        } else {
            self.config.jitter.mul_f64(self.rng.random::<f64>())
        };
        let due = arrived + self.config.latency + jitter;
        // Stamped when queued: the delay line stands for the wire.
        state.header.send_time_ns = monotonic_ns();
        let mut out = [0u8; MAX_DATAGRAM];
        let datagram = self.framing.seal(&state.encode(), &mut out);
        let sent = match &mut self.delay {
            Some(line) => line.push(due, datagram, to),
            None => self.socket.send_to(datagram, to).is_ok(),
        };
        if sent {
            self.report.stats.states_sent += 1;
        } else {
            self.report.stats.lost_out += 1;
        }
    }

    fn lose(&mut self) -> bool {
        self.config.loss > 0.0 && self.rng.random::<f64>() < self.config.loss
    }

    fn drop_packet(&mut self, reason: DropReason) {
        self.report.counters.record(reason);
    }
}
