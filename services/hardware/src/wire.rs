//! The UDP wire format between the hardware driver and a robot controller.
//!
//! It has the shape of what arm controllers expose at up to 1 kHz (Franka
//! FCI, UR RTDE): one fixed-size little-endian datagram per direction and
//! control period. The driver sends a [`JointCommand`] each period; the
//! controller steps one period on it and answers with a [`JointState`].
//! Every packet starts with the same 32-byte header.
//!
//! # Header (32 bytes, both kinds)
//!
//! | offset | field | type | meaning |
//! |---|---|---|---|
//! | 0 | magic | u32 | [`MAGIC`] (the bytes `TLRC`) |
//! | 4 | version | u16 | [`VERSION`] (1) |
//! | 6 | kind | u16 | 1 = [`JointCommand`], 2 = [`JointState`] |
//! | 8 | session | u32 | chosen by the driver at start; the controller echoes it |
//! | 12 | flags | u32 | per kind, below; unknown bits must be 0 |
//! | 16 | seq | u64 | sender's sequence number, from 1, strictly increasing per session and direction |
//! | 24 | send_time_ns | u64 | sender's `CLOCK_MONOTONIC` at send (ns) |
//!
//! # JointCommand, driver -> controller (72 bytes)
//!
//! | offset | field | type | meaning |
//! |---|---|---|---|
//! | 0 | header | 32 bytes | kind 1 |
//! | 32 | episode_seed | u64 | with `RESET`: seed of the episode to start |
//! | 40 | action | [f32; 8] | 7 joint position deltas (rad) + gripper width delta (m), the task's action |
//!
//! Flags: bit 0 `RESET` (start an episode from `episode_seed`, clears a
//! safety stop; the action is ignored), bit 1 `SETPOINT` (apply `action` as
//! the new setpoint, then step). Neither: hold the setpoints and step. Both
//! at once is invalid. Bounds: every action value finite, joint deltas
//! within +-[`MAX_JOINT_DELTA`], gripper delta within
//! +-[`MAX_GRIPPER_DELTA`] (the controller clamps further to its limits).
//!
//! # JointState, controller -> driver (288 bytes)
//!
//! | offset | field | type | meaning |
//! |---|---|---|---|
//! | 0 | header | 32 bytes | kind 2 |
//! | 32 | command_seq | u64 | seq of the last command processed (applied, or refused under a safety stop) |
//! | 40 | command_send_time_ns | u64 | that command's `send_time_ns`, echoed (round-trip time) |
//! | 48 | episode_seed | u64 | seed of the running episode |
//! | 56 | episode_tick | u64 | control periods since its reset |
//! | 64 | reset_count | u32 | resets applied since the controller started (the reset ack) |
//! | 68 | status | u32 | 0 running, 1 succeeded, 2 timed out |
//! | 72 | task | u32 | `shared_types::TaskId` (3 = gripper-pick-place) |
//! | 76 | reserved | u32 | 0 |
//! | 80 | q | [f32; 7] | joint positions (rad) |
//! | 108 | qd | [f32; 7] | joint velocities (rad/s) |
//! | 136 | gripper_width | f32 | finger opening (m) |
//! | 140 | tcp_position | [f32; 3] | TCP position, base frame (m), as the controller computes it (FCI's `O_T_EE`) |
//! | 152 | tcp_orientation | [f32; 4] | TCP orientation, unit quaternion (x, y, z, w) |
//! | 168 | flange_position | [f32; 3] | flange position, base frame (m) |
//! | 180 | observation | [f32; 27] | the task observation of gripper-pick-place (`shared_types::tasks`) |
//!
//! Flags: bit 0 `SAFETY_STOP` (the controller halted: it holds position
//! and ignores motion commands until a `RESET`). The observation is
//! computed on the controller side, as a motion-capture or perception
//! system next to a real arm would report the cube and the target; the
//! emulator takes it from its own physics. Bounds: every float finite,
//! `q` within the Panda's joint limits +-[`Q_MARGIN`], `|qd|` within
//! [`QD_BOUND_FACTOR`] times the velocity limits, the gripper width within
//! [-0.005, 0.085] m, positions within +-[`MAX_POSITION`] m, a unit
//! quaternion (+-0.01), observation values within +-[`MAX_POSITION`],
//! `status` 0..=2, `task` 3, `reserved` 0.
//!
//! [`decode`] checks, in order: size at least the header, magic, version,
//! kind, exact size of the kind, then the body (non-finite before
//! out-of-range). Sequence numbers and source addresses are the
//! receiver's business ([`crate::validate`]).

use teleop_kinematics::panda::{DOF, GRIPPER_MAX_WIDTH, Q_MAX, Q_MIN, QD_MAX};

/// The first four bytes of every packet: `TLRC` (teleop robot controller).
pub const MAGIC: u32 = u32::from_le_bytes(*b"TLRC");
/// The format version this module speaks.
pub const VERSION: u16 = 1;
/// Bytes of the common header.
pub const HEADER_SIZE: usize = 32;
/// Bytes of a [`JointCommand`].
pub const COMMAND_SIZE: usize = 72;
/// Bytes of a [`JointState`].
pub const STATE_SIZE: usize = 288;
/// Action values per command: 7 joint deltas and the gripper delta.
pub const ACTION_DIM: usize = DOF + 1;
/// Task observation values per state (gripper-pick-place).
pub const OBS_DIM: usize = 27;
/// The task id a version-1 state carries (gripper-pick-place).
pub const TASK_GRIPPER_PICK_PLACE: u32 = 3;

/// Command flag: reset to `episode_seed`.
pub const FLAG_RESET: u32 = 1;
/// Command flag: `action` is a new setpoint.
pub const FLAG_SETPOINT: u32 = 2;
/// Command flag: take the controller over in the episode seeded
/// `episode_seed`, as it is, without a reset (a restarted driver).
pub const FLAG_ATTACH: u32 = 4;
/// State flag: the controller is in a safety stop.
pub const FLAG_SAFETY_STOP: u32 = 1;

/// Largest plausible joint delta in one command (rad): half a turn, more
/// than any joint moves in a second.
pub const MAX_JOINT_DELTA: f32 = core::f32::consts::PI;
/// Largest plausible gripper delta in one command (m): the full stroke.
pub const MAX_GRIPPER_DELTA: f32 = GRIPPER_MAX_WIDTH as f32;
/// How far a reported joint may lie outside its limit (rad) before the
/// state is implausible (physics overshoots a little).
pub const Q_MARGIN: f64 = 0.1;
/// Reported joint speeds may reach this multiple of the velocity limits.
pub const QD_BOUND_FACTOR: f64 = 3.0;
/// Bound on reported positions and observation values (m).
pub const MAX_POSITION: f32 = 10.0;

const KIND_COMMAND: u16 = 1;
const KIND_STATE: u16 = 2;

/// Why a datagram is not a valid packet.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    /// Shorter than the header, or not the size of its kind.
    #[error("packet of {got} bytes, expected {expected}")]
    Size {
        /// Bytes received.
        got: usize,
        /// Bytes the header or the kind needs.
        expected: usize,
    },
    /// The first four bytes are not [`MAGIC`].
    #[error("bad magic {0:#010x}")]
    Magic(u32),
    /// A version this module does not speak.
    #[error("unknown version {0}")]
    Version(u16),
    /// A packet kind this module does not know.
    #[error("unknown packet kind {0}")]
    Kind(u16),
    /// A float field is NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
    /// A field is outside its plausible range.
    #[error("{field} out of range: {value}")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// Its value (as f64).
        value: f64,
    },
}

/// The 32-byte header, less magic, version and kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Header {
    /// Session of the driver that started the exchange.
    pub session: u32,
    /// Kind-specific flags.
    pub flags: u32,
    /// Sender's sequence number.
    pub seq: u64,
    /// Sender's monotonic clock at send (ns).
    pub send_time_ns: u64,
}

/// A command from the driver.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointCommand {
    /// The header (`flags`: [`FLAG_RESET`], [`FLAG_SETPOINT`],
    /// [`FLAG_ATTACH`]).
    pub header: Header,
    /// With [`FLAG_RESET`] or [`FLAG_ATTACH`]: the episode seed.
    pub episode_seed: u64,
    /// Joint deltas (rad) and the gripper delta (m).
    pub action: [f32; ACTION_DIM],
}

impl JointCommand {
    /// Whether this is a reset.
    pub fn is_reset(&self) -> bool {
        self.header.flags & FLAG_RESET != 0
    }

    /// Whether this takes the controller over without a reset.
    pub fn is_attach(&self) -> bool {
        self.header.flags & FLAG_ATTACH != 0
    }

    /// Whether it opens a session: a reset or an attach.
    pub fn opens_session(&self) -> bool {
        self.is_reset() || self.is_attach()
    }

    /// Whether it carries a new setpoint.
    pub fn has_setpoint(&self) -> bool {
        self.header.flags & FLAG_SETPOINT != 0
    }

    /// The packet bytes.
    pub fn encode(&self) -> [u8; COMMAND_SIZE] {
        let mut b = [0u8; COMMAND_SIZE];
        put_header(&mut b, KIND_COMMAND, &self.header);
        put_u64(&mut b, 32, self.episode_seed);
        put_f32s(&mut b, 40, &self.action);
        b
    }
}

/// The episode status a state reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WireStatus {
    /// The episode goes on.
    #[default]
    Running = 0,
    /// The task is solved.
    Succeeded = 1,
    /// The episode ran out of time.
    TimedOut = 2,
}

/// The controller's state after a control period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// The header (`flags`: [`FLAG_SAFETY_STOP`]).
    pub header: Header,
    /// Seq of the last command processed.
    pub command_seq: u64,
    /// That command's send time, echoed.
    pub command_send_time_ns: u64,
    /// Seed of the running episode.
    pub episode_seed: u64,
    /// Control periods since the episode's reset.
    pub episode_tick: u64,
    /// Resets applied since the controller started.
    pub reset_count: u32,
    /// Episode status.
    pub status: WireStatus,
    /// Joint positions (rad).
    pub q: [f32; DOF],
    /// Joint velocities (rad/s).
    pub qd: [f32; DOF],
    /// Finger opening (m).
    pub gripper_width: f32,
    /// TCP position (m, base frame).
    pub tcp_position: [f32; 3],
    /// TCP orientation (x, y, z, w).
    pub tcp_orientation: [f32; 4],
    /// Flange position (m, base frame).
    pub flange_position: [f32; 3],
    /// The task observation.
    pub observation: [f32; OBS_DIM],
}

impl JointState {
    /// Whether the controller is in a safety stop.
    pub fn safety_stop(&self) -> bool {
        self.header.flags & FLAG_SAFETY_STOP != 0
    }

    /// The packet bytes.
    pub fn encode(&self) -> [u8; STATE_SIZE] {
        let mut b = [0u8; STATE_SIZE];
        put_header(&mut b, KIND_STATE, &self.header);
        put_u64(&mut b, 32, self.command_seq);
        put_u64(&mut b, 40, self.command_send_time_ns);
        put_u64(&mut b, 48, self.episode_seed);
        put_u64(&mut b, 56, self.episode_tick);
        put_u32(&mut b, 64, self.reset_count);
        put_u32(&mut b, 68, self.status as u32);
        put_u32(&mut b, 72, TASK_GRIPPER_PICK_PLACE);
        put_f32s(&mut b, 80, &self.q);
        put_f32s(&mut b, 108, &self.qd);
        put_f32s(&mut b, 136, &[self.gripper_width]);
        put_f32s(&mut b, 140, &self.tcp_position);
        put_f32s(&mut b, 152, &self.tcp_orientation);
        put_f32s(&mut b, 168, &self.flange_position);
        put_f32s(&mut b, 180, &self.observation);
        b
    }
}

/// A decoded, range-checked packet.
// Lives on the stack for one datagram; boxing would allocate per period.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Packet {
    /// Driver -> controller.
    Command(JointCommand),
    /// Controller -> driver.
    State(JointState),
}

/// Decodes and checks one datagram; see the module docs for the order of
/// the checks.
pub fn decode(bytes: &[u8]) -> Result<Packet, WireError> {
    if bytes.len() < HEADER_SIZE {
        return Err(WireError::Size {
            got: bytes.len(),
            expected: HEADER_SIZE,
        });
    }
    let magic = get_u32(bytes, 0);
    if magic != MAGIC {
        return Err(WireError::Magic(magic));
    }
    let version = get_u16(bytes, 4);
    if version != VERSION {
        return Err(WireError::Version(version));
    }
    let kind = get_u16(bytes, 6);
    let expected = match kind {
        KIND_COMMAND => COMMAND_SIZE,
        KIND_STATE => STATE_SIZE,
        other => return Err(WireError::Kind(other)),
    };
    if bytes.len() != expected {
        return Err(WireError::Size {
            got: bytes.len(),
            expected,
        });
    }
    let header = Header {
        session: get_u32(bytes, 8),
        flags: get_u32(bytes, 12),
        seq: get_u64(bytes, 16),
        send_time_ns: get_u64(bytes, 24),
    };
    match kind {
        KIND_COMMAND => decode_command(bytes, header).map(Packet::Command),
        _ => decode_state(bytes, header).map(Packet::State),
    }
}

fn decode_command(b: &[u8], header: Header) -> Result<JointCommand, WireError> {
    let action: [f32; ACTION_DIM] = get_f32s(b, 40);
    finite("action", &action)?;
    let flags = header.flags;
    // At most one of reset, setpoint and attach.
    if flags & !(FLAG_RESET | FLAG_SETPOINT | FLAG_ATTACH) != 0 || flags.count_ones() > 1 {
        return Err(out_of_range("flags", f64::from(flags)));
    }
    for (i, &d) in action[..DOF].iter().enumerate() {
        if d.abs() > MAX_JOINT_DELTA {
            return Err(out_of_range(JOINT_DELTA_NAMES[i], f64::from(d)));
        }
    }
    if action[DOF].abs() > MAX_GRIPPER_DELTA {
        return Err(out_of_range("gripper delta", f64::from(action[DOF])));
    }
    Ok(JointCommand {
        header,
        episode_seed: get_u64(b, 32),
        action,
    })
}

const JOINT_DELTA_NAMES: [&str; DOF] = [
    "joint 1 delta",
    "joint 2 delta",
    "joint 3 delta",
    "joint 4 delta",
    "joint 5 delta",
    "joint 6 delta",
    "joint 7 delta",
];

fn decode_state(b: &[u8], header: Header) -> Result<JointState, WireError> {
    let s = JointState {
        header,
        command_seq: get_u64(b, 32),
        command_send_time_ns: get_u64(b, 40),
        episode_seed: get_u64(b, 48),
        episode_tick: get_u64(b, 56),
        reset_count: get_u32(b, 64),
        status: WireStatus::Running,
        q: get_f32s(b, 80),
        qd: get_f32s(b, 108),
        gripper_width: get_f32(b, 136),
        tcp_position: get_f32s(b, 140),
        tcp_orientation: get_f32s(b, 152),
        flange_position: get_f32s(b, 168),
        observation: get_f32s(b, 180),
    };
    finite("q", &s.q)?;
    finite("qd", &s.qd)?;
    finite("gripper_width", &[s.gripper_width])?;
    finite("tcp_position", &s.tcp_position)?;
    finite("tcp_orientation", &s.tcp_orientation)?;
    finite("flange_position", &s.flange_position)?;
    finite("observation", &s.observation)?;
    let status = match get_u32(b, 68) {
        0 => WireStatus::Running,
        1 => WireStatus::Succeeded,
        2 => WireStatus::TimedOut,
        other => return Err(out_of_range("status", f64::from(other))),
    };
    let task = get_u32(b, 72);
    if task != TASK_GRIPPER_PICK_PLACE {
        return Err(out_of_range("task", f64::from(task)));
    }
    let reserved = get_u32(b, 76);
    if reserved != 0 {
        return Err(out_of_range("reserved", f64::from(reserved)));
    }
    if header.flags & !FLAG_SAFETY_STOP != 0 {
        return Err(out_of_range("flags", f64::from(header.flags)));
    }
    for i in 0..DOF {
        let q = f64::from(s.q[i]);
        if q < Q_MIN[i] - Q_MARGIN || q > Q_MAX[i] + Q_MARGIN {
            return Err(out_of_range("q", q));
        }
        let qd = f64::from(s.qd[i]);
        if qd.abs() > QD_MAX[i] * QD_BOUND_FACTOR {
            return Err(out_of_range("qd", qd));
        }
    }
    let w = f64::from(s.gripper_width);
    if !(-0.005..=GRIPPER_MAX_WIDTH + 0.005).contains(&w) {
        return Err(out_of_range("gripper_width", w));
    }
    for (field, values) in [
        ("tcp_position", &s.tcp_position[..]),
        ("flange_position", &s.flange_position[..]),
        ("observation", &s.observation[..]),
    ] {
        if let Some(v) = values.iter().find(|v| v.abs() > MAX_POSITION) {
            return Err(out_of_range(field, f64::from(*v)));
        }
    }
    let norm: f32 = s.tcp_orientation.iter().map(|v| v * v).sum::<f32>().sqrt();
    if (norm - 1.0).abs() > 0.01 {
        return Err(out_of_range("tcp_orientation", f64::from(norm)));
    }
    Ok(JointState { status, ..s })
}

fn finite(field: &'static str, values: &[f32]) -> Result<(), WireError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(WireError::NonFinite(field))
    }
}

fn out_of_range(field: &'static str, value: f64) -> WireError {
    WireError::OutOfRange { field, value }
}

fn put_header(b: &mut [u8], kind: u16, h: &Header) {
    put_u32(b, 0, MAGIC);
    b[4..6].copy_from_slice(&VERSION.to_le_bytes());
    b[6..8].copy_from_slice(&kind.to_le_bytes());
    put_u32(b, 8, h.session);
    put_u32(b, 12, h.flags);
    put_u64(b, 16, h.seq);
    put_u64(b, 24, h.send_time_ns);
}

fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

fn put_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}

fn put_f32s(b: &mut [u8], at: usize, values: &[f32]) {
    for (i, v) in values.iter().enumerate() {
        b[at + 4 * i..at + 4 * i + 4].copy_from_slice(&v.to_le_bytes());
    }
}

// The getters are only called after the size check, so the slices exist.
fn get_bytes<const N: usize>(b: &[u8], at: usize) -> [u8; N] {
    let mut out = [0u8; N];
    out.copy_from_slice(&b[at..at + N]);
    out
}

fn get_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes(get_bytes(b, at))
}

fn get_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(get_bytes(b, at))
}

fn get_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(get_bytes(b, at))
}

fn get_f32(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(get_bytes(b, at))
}

fn get_f32s<const N: usize>(b: &[u8], at: usize) -> [f32; N] {
    core::array::from_fn(|i| get_f32(b, at + 4 * i))
}

#[cfg(test)]
mod tests;
