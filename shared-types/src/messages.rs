//! Every message of the process graph.
//!
//! Byte layouts are little-endian, `#[repr(C)]`, with the offsets given in
//! each type's docs (checked by the tests at the bottom of this file).
//! Variable-length vectors are fixed-capacity arrays plus a length field;
//! readers must clamp the length to the capacity (the accessors do).

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use crate::stamps::StageStamps;

/// Capacity of a state (observation) vector: the largest task uses 32.
pub const STATE_CAPACITY: usize = 64;
/// Capacity of an action vector: the largest task uses 28.
pub const ACTION_CAPACITY: usize = 32;
/// Capacity of the joint arrays of [`RobotState`].
pub const JOINT_CAPACITY: usize = 32;
/// Number of fingertip coordinates in [`OperatorInput`] (5 tips x 3).
pub const FINGERTIP_VALUES: usize = 15;

/// Error of a conversion from a wire `u32` to one of the enums here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownDiscriminant {
    /// Name of the enum.
    pub kind: &'static str,
    /// The value that was read.
    pub value: u32,
}

impl core::fmt::Display for UnknownDiscriminant {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "unknown {} value {}", self.kind, self.value)
    }
}

impl std::error::Error for UnknownDiscriminant {}

/// Declares a `#[repr(u32)]` wire enum with `TryFrom<u32>` and `name()`.
macro_rules! wire_enum {
    ($(#[$meta:meta])* $name:ident { $($(#[$vmeta:meta])* $variant:ident = $value:literal => $text:literal,)+ }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name {
            $($(#[$vmeta])* $variant = $value,)+
        }

        impl TryFrom<u32> for $name {
            type Error = UnknownDiscriminant;
            fn try_from(value: u32) -> Result<Self, Self::Error> {
                match value {
                    $($value => Ok($name::$variant),)+
                    _ => Err(UnknownDiscriminant { kind: stringify!($name), value }),
                }
            }
        }

        impl $name {
            /// Stable kebab-case name, as used in profiles and datasets.
            pub const fn name(self) -> &'static str {
                match self { $($name::$variant => $text,)+ }
            }
        }
    };
}

wire_enum! {
    /// How the clock paces ticks.
    ClockMode {
        /// Ticks on wall time at a fixed rate.
        FixedRate = 0 => "fixed-rate",
        /// Next tick as soon as the previous command reached the driver.
        Lockstep = 1 => "lockstep",
    }
}

wire_enum! {
    /// Which driver produced an observation.
    DriverKind {
        /// The rapier3d simulation.
        Sim = 0 => "sim",
        /// A hardware driver (real robot or emulator).
        Hardware = 1 => "hardware",
    }
}

wire_enum! {
    /// Where an operator input came from.
    OperatorSource {
        /// The surrogate (scripted) operator.
        Surrogate = 0 => "surrogate",
        /// A replay of recorded inputs.
        Replay = 1 => "replay",
        /// A real device bridge (hand tracker, VR, haptic device).
        Device = 2 => "device",
    }
}

wire_enum! {
    /// What a command was made from.
    CommandSource {
        /// The human action `a_h` (gamma 0, or no agent).
        Human = 0 => "human",
        /// The shared action `a_s` from the assist reply.
        Shared = 1 => "shared",
        /// `a_h`, because the assist reply was late, missing or invalid.
        FallbackHuman = 2 => "fallback-human",
        /// A zero action: the operator input was invalid or missing.
        Hold = 3 => "hold",
        /// Recorded only (never sent): no command was applied in this
        /// control period (none came in time, or it was refused), so the
        /// driver held its setpoints; the row's command is zero.
        Held = 4 => "held",
    }
}

wire_enum! {
    /// What happened to an episode.
    EpisodeEventKind {
        /// The episode was reset and started.
        Started = 0 => "started",
        /// The task was solved.
        Succeeded = 1 => "succeeded",
        /// The episode ran out of time.
        TimedOut = 2 => "timed-out",
        /// The episode was cut short (shutdown, driver swap).
        Aborted = 3 => "aborted",
    }
}

impl EpisodeEventKind {
    /// Whether this event ends an episode.
    pub const fn is_end(self) -> bool {
        !matches!(self, EpisodeEventKind::Started)
    }

    /// Whether this event ends an episode that counts toward the episode
    /// budget: succeeded or timed out. An aborted episode (its driver
    /// stopped) is run again under the next number.
    pub const fn counts_as_completed(self) -> bool {
        matches!(
            self,
            EpisodeEventKind::Succeeded | EpisodeEventKind::TimedOut
        )
    }
}

/// Copies `src` into the front of `dst` (truncating to the capacity) and
/// returns the stored length.
fn store(dst: &mut [f32], src: &[f32]) -> u32 {
    let n = src.len().min(dst.len());
    dst[..n].copy_from_slice(&src[..n]);
    dst[n..].fill(0.0);
    n as u32
}

/// The first `len` values of `src`, with `len` clamped to the capacity.
fn view(src: &[f32], len: u32) -> &[f32] {
    &src[..(len as usize).min(src.len())]
}

/// One clock tick.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | tick | u64 |
/// | 8 | period_ns | u64 |
/// | 16 | deadline_misses | u64 |
/// | 24 | mode | u32 ([`ClockMode`]) |
/// | 28 | _reserved | u32 |
/// | 32 | stamps | [`StageStamps`] (64) |
///
/// Size 96, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.Tick.v1"))]
#[repr(C)]
pub struct Tick {
    /// Tick number, from 0, strictly increasing.
    pub tick: u64,
    /// Nominal period of the loop (ns); in lockstep the simulated period.
    pub period_ns: u64,
    /// Ticks so far whose command did not reach the driver in time.
    pub deadline_misses: u64,
    /// [`ClockMode`] as u32.
    pub mode: u32,
    /// Always 0.
    pub _reserved: u32,
    /// Stage timestamps.
    pub stamps: StageStamps,
}

/// The robot's full state, as measured by the driver.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | joint_positions | [f32; 32] (rad or m) |
/// | 128 | joint_velocities | [f32; 32] |
/// | 256 | joint_count | u32 |
/// | 260 | gripper_width | f32 (m) |
/// | 264 | tcp_position | [f32; 3] (m, base frame) |
/// | 276 | tcp_orientation | [f32; 4] (x, y, z, w) |
/// | 292 | flange_position | [f32; 3] |
///
/// Size 304, alignment 4.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[repr(C)]
pub struct RobotState {
    /// Joint positions; the first `joint_count` are valid.
    pub joint_positions: [f32; JOINT_CAPACITY],
    /// Joint velocities; the first `joint_count` are valid.
    pub joint_velocities: [f32; JOINT_CAPACITY],
    /// Number of valid joints.
    pub joint_count: u32,
    /// Opening between the gripper fingers (m); 0 for a hand.
    pub gripper_width: f32,
    /// Tool centre point position in the base frame (m).
    pub tcp_position: [f32; 3],
    /// Tool centre point orientation, unit quaternion (x, y, z, w).
    pub tcp_orientation: [f32; 4],
    /// Flange (or wrist) position in the base frame (m).
    pub flange_position: [f32; 3],
}

impl Default for RobotState {
    fn default() -> Self {
        Self {
            joint_positions: [0.0; JOINT_CAPACITY],
            joint_velocities: [0.0; JOINT_CAPACITY],
            joint_count: 0,
            gripper_width: 0.0,
            tcp_position: [0.0; 3],
            tcp_orientation: [0.0, 0.0, 0.0, 1.0],
            flange_position: [0.0; 3],
        }
    }
}

impl RobotState {
    /// The valid joint positions.
    pub fn joints(&self) -> &[f32] {
        view(&self.joint_positions, self.joint_count)
    }
}

/// The observation of one tick, published by the driver after stepping.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | tick | u64 |
/// | 8 | episode | u64 |
/// | 16 | episode_step | u64 |
/// | 24 | episode_seed | u64 |
/// | 32 | task | u32 ([`crate::TaskId`]) |
/// | 36 | driver | u32 ([`DriverKind`]) |
/// | 40 | len | u32 |
/// | 44 | flags | u32 ([`Observation::HELD_BEFORE`]) |
/// | 48 | values | [f32; 64], the task's observation layout |
/// | 304 | robot | [`RobotState`] (304) |
/// | 608 | stamps | [`StageStamps`] (64) |
///
/// Size 672, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.Observation.v1"))]
#[repr(C)]
pub struct Observation {
    /// Tick this observation belongs to.
    pub tick: u64,
    /// Episode index, from 0.
    pub episode: u64,
    /// Ticks since the episode started (0 on the first observation).
    pub episode_step: u64,
    /// Seed the episode was reset with.
    pub episode_seed: u64,
    /// [`crate::TaskId`] as u32.
    pub task: u32,
    /// [`DriverKind`] as u32: the only field that says which driver runs.
    pub driver: u32,
    /// Number of valid entries of `values`.
    pub len: u32,
    /// Bit set of [`Observation::HELD_BEFORE`].
    pub flags: u32,
    /// The task observation `s` (see [`crate::tasks`]).
    pub values: [f32; STATE_CAPACITY],
    /// The robot's full state.
    pub robot: RobotState,
    /// Stage timestamps.
    pub stamps: StageStamps,
}

impl Default for Observation {
    fn default() -> Self {
        Self {
            tick: 0,
            episode: 0,
            episode_step: 0,
            episode_seed: 0,
            task: 0,
            driver: 0,
            len: 0,
            flags: 0,
            values: [0.0; STATE_CAPACITY],
            robot: RobotState::default(),
            stamps: StageStamps::default(),
        }
    }
}

impl Observation {
    /// `flags` bit: the control period that ended at this observation (the
    /// one after the episode's previous step) ran on held setpoints, because
    /// no command for it came in time or it was refused. Never set at an
    /// episode's step 0 (the end event carries it for an episode's last
    /// period: [`EpisodeEvent::LAST_PERIOD_HELD`]).
    pub const HELD_BEFORE: u32 = 1;

    /// Whether [`Self::HELD_BEFORE`] is set.
    pub fn held_before(&self) -> bool {
        self.flags & Self::HELD_BEFORE != 0
    }

    /// The valid observation values.
    pub fn values(&self) -> &[f32] {
        view(&self.values, self.len)
    }

    /// Stores `values` (truncated to the capacity).
    pub fn set_values(&mut self, values: &[f32]) {
        self.len = store(&mut self.values, values);
    }
}

/// What an operator (surrogate, replay or device bridge) produces each tick:
/// what a hand tracker would report.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | tick | u64 |
/// | 8 | episode | u64 |
/// | 16 | wrist_position | [f32; 3] (m, robot base frame after retargeting) |
/// | 28 | wrist_orientation | [f32; 4] (x, y, z, w) |
/// | 44 | grip | f32 (0 open .. 1 closed) |
/// | 48 | fingertips | [f32; 15] (hand tasks; m) |
/// | 108 | source | u32 ([`OperatorSource`]) |
/// | 112 | valid | u32 (1 when the tracker sees the hand) |
/// | 116 | phase | u32 (1 + index into the task's `phases`; 0 unknown) |
/// | 120 | stamps | [`StageStamps`] |
///
/// Size 184, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.OperatorInput.v1"))]
#[repr(C)]
pub struct OperatorInput {
    /// Tick of the observation this input answers.
    pub tick: u64,
    /// Episode of that observation.
    pub episode: u64,
    /// Wrist position (m).
    pub wrist_position: [f32; 3],
    /// Wrist orientation, unit quaternion (x, y, z, w).
    pub wrist_orientation: [f32; 4],
    /// Hand closure: 0 open, 1 closed.
    pub grip: f32,
    /// Fingertip positions for hand tasks (5 x 3: first, middle, ring,
    /// little finger, thumb), in the frame of `wrist_position`, zero
    /// otherwise. For the hand tasks the wrist orientation follows the
    /// robot palm's convention: z along the fingers, x toward the thumb,
    /// the palm facing -y.
    pub fingertips: [f32; FINGERTIP_VALUES],
    /// [`OperatorSource`] as u32.
    pub source: u32,
    /// 1 when the input is valid (hand tracked), 0 otherwise.
    pub valid: u32,
    /// The operator's phase of the task this tick: 1 + its index in the
    /// catalog's [`crate::TaskSpec::phases`]; 0 when unknown (a device, a
    /// replay).
    pub phase: u32,
    /// Stage timestamps.
    pub stamps: StageStamps,
}

impl Default for OperatorInput {
    fn default() -> Self {
        Self {
            tick: 0,
            episode: 0,
            wrist_position: [0.0; 3],
            wrist_orientation: [0.0, 0.0, 0.0, 1.0],
            grip: 0.0,
            fingertips: [0.0; FINGERTIP_VALUES],
            source: OperatorSource::Surrogate as u32,
            valid: 0,
            phase: 0,
            stamps: StageStamps::default(),
        }
    }
}

/// An action vector message: shared layout of [`HumanAction`] and
/// [`Command`] payloads is the task's action layout.
macro_rules! action_accessors {
    ($ty:ty) => {
        impl $ty {
            /// The valid action values.
            pub fn action(&self) -> &[f32] {
                view(&self.values, self.len)
            }

            /// Stores `action` (truncated to the capacity).
            pub fn set_action(&mut self, action: &[f32]) {
                self.len = store(&mut self.values, action);
            }
        }
    };
}

/// The human action `a_h` computed by ik-blend from the operator input.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | tick | u64 |
/// | 8 | episode | u64 |
/// | 16 | len | u32 |
/// | 20 | ik_converged | u32 (1 when the IK met its tolerance) |
/// | 24 | values | [f32; 32], the task's action layout |
/// | 152 | stamps | [`StageStamps`] |
///
/// Size 216, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.HumanAction.v1"))]
#[repr(C)]
pub struct HumanAction {
    /// Tick.
    pub tick: u64,
    /// Episode.
    pub episode: u64,
    /// Number of valid entries of `values`.
    pub len: u32,
    /// 1 when the IK converged to the operator's target.
    pub ik_converged: u32,
    /// `a_h` in the task's action layout.
    pub values: [f32; ACTION_CAPACITY],
    /// Stage timestamps.
    pub stamps: StageStamps,
}

impl Default for HumanAction {
    fn default() -> Self {
        Self {
            tick: 0,
            episode: 0,
            len: 0,
            ik_converged: 0,
            values: [0.0; ACTION_CAPACITY],
            stamps: StageStamps::default(),
        }
    }
}

action_accessors!(HumanAction);

/// The command sent to the driver: the action it applies.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | tick | u64 |
/// | 8 | episode | u64 |
/// | 16 | len | u32 |
/// | 20 | source | u32 ([`CommandSource`]) |
/// | 24 | gamma | f32 (control ratio in force) |
/// | 28 | flags | u32 ([`Command::FLAG_CLAMPED`], ...) |
/// | 32 | values | [f32; 32], the task's action layout |
/// | 160 | stamps | [`StageStamps`] |
///
/// Size 224, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.Command.v1"))]
#[repr(C)]
pub struct Command {
    /// Tick this command answers.
    pub tick: u64,
    /// Episode.
    pub episode: u64,
    /// Number of valid entries of `values`.
    pub len: u32,
    /// [`CommandSource`] as u32.
    pub source: u32,
    /// Control ratio gamma the command was made at: for a shared action the
    /// assist reply's (with adaptive gamma the agent's own choice, up to
    /// the operator's ceiling), otherwise the ceiling in force.
    pub gamma: f32,
    /// Bit set of `FLAG_*` values.
    pub flags: u32,
    /// The action in the task's action layout.
    pub values: [f32; ACTION_CAPACITY],
    /// Stage timestamps.
    pub stamps: StageStamps,
}

impl Command {
    /// A safety limit (joint limit or per-tick delta) clamped the action.
    pub const FLAG_CLAMPED: u32 = 1;
    /// A non-finite value was found and replaced.
    pub const FLAG_NON_FINITE: u32 = 2;
}

impl Default for Command {
    fn default() -> Self {
        Self {
            tick: 0,
            episode: 0,
            len: 0,
            source: CommandSource::Hold as u32,
            gamma: 0.0,
            flags: 0,
            values: [0.0; ACTION_CAPACITY],
            stamps: StageStamps::default(),
        }
    }
}

action_accessors!(Command);

/// ik-blend's request to the assist process for tick `tick`.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | tick | u64 |
/// | 8 | episode | u64 |
/// | 16 | gamma | f32 |
/// | 20 | state_len | u32 |
/// | 24 | action_len | u32 |
/// | 28 | previous_len | u32 (0: no previous command) |
/// | 32 | state | [f32; 64] |
/// | 288 | human_action | [f32; 32] |
/// | 416 | previous_command | [f32; 32] |
/// | 544 | deadline_ns | u64 (monotonic; a reply after it is ignored) |
/// | 552 | stamps | [`StageStamps`] |
///
/// Size 616, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.AssistRequest.v2"))]
#[repr(C)]
pub struct AssistRequest {
    /// Tick.
    pub tick: u64,
    /// Episode.
    pub episode: u64,
    /// Control ratio gamma in [0, 1].
    pub gamma: f32,
    /// Valid entries of `state`.
    pub state_len: u32,
    /// Valid entries of `human_action`.
    pub action_len: u32,
    /// Valid entries of `previous_command`: 0 when ik-blend sent no
    /// command for the tick before in this episode.
    pub previous_len: u32,
    /// The observation `s`.
    pub state: [f32; STATE_CAPACITY],
    /// The human action `a_h`.
    pub human_action: [f32; ACTION_CAPACITY],
    /// The command ik-blend sent for the tick before (after the blend and
    /// the safety limits): what an agent conditioned on the previous
    /// command learned from.
    pub previous_command: [f32; ACTION_CAPACITY],
    /// Monotonic time after which ik-blend no longer waits for the reply.
    pub deadline_ns: u64,
    /// Stage timestamps.
    pub stamps: StageStamps,
}

impl Default for AssistRequest {
    fn default() -> Self {
        Self {
            tick: 0,
            episode: 0,
            gamma: 0.0,
            state_len: 0,
            action_len: 0,
            previous_len: 0,
            state: [0.0; STATE_CAPACITY],
            human_action: [0.0; ACTION_CAPACITY],
            previous_command: [0.0; ACTION_CAPACITY],
            deadline_ns: 0,
            stamps: StageStamps::default(),
        }
    }
}

impl AssistRequest {
    /// The valid state values.
    pub fn state(&self) -> &[f32] {
        view(&self.state, self.state_len)
    }

    /// The valid human-action values.
    pub fn human_action(&self) -> &[f32] {
        view(&self.human_action, self.action_len)
    }

    /// Stores the state and the human action.
    pub fn set(&mut self, state: &[f32], human_action: &[f32]) {
        self.state_len = store(&mut self.state, state);
        self.action_len = store(&mut self.human_action, human_action);
    }

    /// The previous command, when there is one.
    pub fn previous_command(&self) -> Option<&[f32]> {
        (self.previous_len > 0).then(|| view(&self.previous_command, self.previous_len))
    }

    /// Stores the previous command.
    pub fn set_previous_command(&mut self, command: &[f32]) {
        self.previous_len = store(&mut self.previous_command, command);
    }
}

/// The assist process's shared action `a_s` for one request.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | tick | u64 |
/// | 8 | episode | u64 |
/// | 16 | len | u32 |
/// | 20 | status | u32 (0 ok, else an error code) |
/// | 24 | denoise_steps | u32 |
/// | 28 | gamma | f32 |
/// | 32 | values | [f32; 32] |
/// | 160 | stamps | [`StageStamps`] |
///
/// Size 224, alignment 8. v2: `gamma` in the slot v1 reserved.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.AssistReply.v2"))]
#[repr(C)]
pub struct AssistReply {
    /// Tick of the request.
    pub tick: u64,
    /// Episode of the request.
    pub episode: u64,
    /// Valid entries of `values`.
    pub len: u32,
    /// 0 when `values` holds a valid shared action.
    pub status: u32,
    /// Network evaluations spent.
    pub denoise_steps: u32,
    /// The gamma the shared action was made at: the request's with
    /// `agent.gamma-mode = "fixed"`, the agent's own choice up to it with
    /// `"adaptive"` (0: the operator's action was returned as it was).
    pub gamma: f32,
    /// The shared action `a_s`.
    pub values: [f32; ACTION_CAPACITY],
    /// Stage timestamps.
    pub stamps: StageStamps,
}

impl Default for AssistReply {
    fn default() -> Self {
        Self {
            tick: 0,
            episode: 0,
            len: 0,
            status: 0,
            denoise_steps: 0,
            gamma: 0.0,
            values: [0.0; ACTION_CAPACITY],
            stamps: StageStamps::default(),
        }
    }
}

action_accessors!(AssistReply);

/// The driver's receipt of a command: closes the loop for the clock
/// (lockstep) and carries the end-to-end latency.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | tick | u64 |
/// | 8 | episode | u64 |
/// | 16 | tick_to_command_ns | u64 |
/// | 24 | rejected_commands | u64 (total so far) |
/// | 32 | held_ticks | u64 (total ticks stepped on a held setpoint) |
/// | 40 | source | u32 ([`CommandSource`] of the command) |
/// | 44 | driver | u32 ([`DriverKind`]) |
/// | 48 | stamps | [`StageStamps`] (of the command, plus CommandReceived) |
///
/// Size 112, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.CommandReceipt.v1"))]
#[repr(C)]
pub struct CommandReceipt {
    /// Tick of the command.
    pub tick: u64,
    /// Episode of the command.
    pub episode: u64,
    /// From the clock's tick stamp to the command's arrival at the driver.
    pub tick_to_command_ns: u64,
    /// Commands the driver rejected so far (non-finite, wrong size, stale).
    pub rejected_commands: u64,
    /// Ticks so far that stepped on a held setpoint (no fresh command).
    pub held_ticks: u64,
    /// [`CommandSource`] of the command.
    pub source: u32,
    /// [`DriverKind`] of the driver.
    pub driver: u32,
    /// The command's stamps with `CommandReceived` added.
    pub stamps: StageStamps,
}

/// An episode's start or end.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | episode | u64 |
/// | 8 | seed | u64 |
/// | 16 | tick | u64 (tick of the event) |
/// | 24 | steps | u64 (control periods the episode lasted, at its end) |
/// | 32 | kind | u32 ([`EpisodeEventKind`]) |
/// | 36 | task | u32 ([`crate::TaskId`]) |
/// | 40 | time_ns | u64 (monotonic) |
/// | 48 | flags | u32 ([`EpisodeEvent::LAST_PERIOD_HELD`], [`EpisodeEvent::ON_REQUEST`]) |
/// | 52 | _reserved | u32 |
///
/// Size 56, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.EpisodeEvent.v2"))]
#[repr(C)]
pub struct EpisodeEvent {
    /// Episode index.
    pub episode: u64,
    /// The episode's seed.
    pub seed: u64,
    /// Tick at which it happened.
    pub tick: u64,
    /// Control periods the episode lasted, one per observation it
    /// published (0 for `Started`): its ticks, less any tick the driver
    /// missed (it was stalled), when the physics did not step.
    pub steps: u64,
    /// [`EpisodeEventKind`] as u32.
    pub kind: u32,
    /// [`crate::TaskId`] as u32.
    pub task: u32,
    /// Monotonic time of the event (ns).
    pub time_ns: u64,
    /// Bit set of [`EpisodeEvent::LAST_PERIOD_HELD`] and
    /// [`EpisodeEvent::ON_REQUEST`].
    pub flags: u32,
    /// Always 0.
    pub _reserved: u32,
}

impl EpisodeEvent {
    /// `flags` bit of an end: the episode's last control period ran on
    /// held setpoints (see [`Observation::HELD_BEFORE`]).
    pub const LAST_PERIOD_HELD: u32 = 1;
    /// `flags` bit of an aborted end: a person ended the episode (a reset
    /// or a skip, [`RunAction`]), not a driver that stopped.
    pub const ON_REQUEST: u32 = 1 << 1;

    /// Whether [`Self::LAST_PERIOD_HELD`] is set.
    pub fn last_period_held(&self) -> bool {
        self.flags & Self::LAST_PERIOD_HELD != 0
    }
}

/// The recorder's progress, published when it starts and after each
/// episode it handles. Counts are this recorder's (a replacement starts
/// from 0).
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | episodes_written | u64 |
/// | 8 | episodes_discarded | u64 (completed, could not be written) |
/// | 16 | episodes_skipped | u64 (on disk already) |
/// | 24 | episodes_aborted | u64 (not completed, not recorded) |
/// | 32 | last_episode | u64 |
/// | 40 | samples_lost | u64 |
/// | 48 | rows_with_gaps | u64 |
///
/// Size 56, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.RecorderStatus.v2"))]
#[repr(C)]
pub struct RecorderStatus {
    /// Episodes this recorder wrote to the dataset.
    pub episodes_written: u64,
    /// Completed episodes it could not write (its first ticks were never
    /// seen, an observation was lost, or the write failed).
    pub episodes_discarded: u64,
    /// Completed episodes an earlier recorder of the run had written: seen
    /// again in the journal or the publishers' history, not written twice.
    pub episodes_skipped: u64,
    /// Episodes that ended aborted (their driver stopped, or a person reset
    /// or skipped them): not completed, so not recorded.
    pub episodes_aborted: u64,
    /// The highest episode number handled so far: written, discarded,
    /// skipped or aborted at its end (a launcher waits for this to reach
    /// the last episode that ended before it stops the group). Meaningful
    /// once [`Self::episodes_handled`] is above 0.
    pub last_episode: u64,
    /// Rows of discarded episodes (steps whose observation was lost).
    pub samples_lost: u64,
    /// Rows written with a part missing (an operator input, human action or
    /// command the recorder never received: its sender was down, stalled
    /// or restarting, held periods included), marked in the episode's
    /// `gaps`.
    pub rows_with_gaps: u64,
}

impl RecorderStatus {
    /// Episodes handled so far: written, discarded, skipped or aborted.
    pub fn episodes_handled(&self) -> u64 {
        self.episodes_written
            + self.episodes_discarded
            + self.episodes_skipped
            + self.episodes_aborted
    }
}

/// Whether `gamma` is a valid control ratio: finite and in [0, 1]. The
/// contract of every `gamma` field and setting.
pub fn is_valid_gamma(gamma: f32) -> bool {
    gamma.is_finite() && (0.0..=1.0).contains(&gamma)
}

/// A change of the run's settings while it runs (`teleop set-gamma`),
/// applied by ik-blend from its next tick.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | sequence | u64 (increasing per sender) |
/// | 8 | gamma | f32 (control ratio, [0, 1]) |
/// | 12 | _reserved | u32 |
///
/// Size 16, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.ControlUpdate.v1"))]
#[repr(C)]
pub struct ControlUpdate {
    /// Sequence number of the update.
    pub sequence: u64,
    /// The new control ratio gamma.
    pub gamma: f32,
    /// Always 0.
    pub _reserved: u32,
}

/// A request to the launcher to replace the running driver by another
/// kind (`teleop swap-driver`), keeping every other process running.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | sequence | u64 (increasing per sender) |
/// | 8 | driver | u32 ([`DriverKind`] to run from now on) |
/// | 12 | _reserved | u32 |
///
/// Size 16, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.DriverSwap.v1"))]
#[repr(C)]
pub struct DriverSwap {
    /// Sequence number of the request.
    pub sequence: u64,
    /// The [`DriverKind`] (as u32) to swap to.
    pub driver: u32,
    /// Always 0.
    pub _reserved: u32,
}

/// A host's launcher says that the roles it plays are connected (its
/// part of the group's readiness holds), for a group spread over hosts by
/// the link tunnel: port counts do not cross hosts, so the clock waits for
/// this before the first tick. Republished with every status line.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | roles | u64 (bit i: [`crate::graph::Role::ALL`]\[i\] is played and connected) |
/// | 8 | stamp_ns | u64 (CLOCK_MONOTONIC when sent) |
///
/// Size 16, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.HostReady.v1"))]
#[repr(C)]
pub struct HostReady {
    /// The roles the host plays, as a [`crate::graph::Role::ALL`] bitmask.
    pub roles: u64,
    /// When it was sent (CLOCK_MONOTONIC, ns).
    pub stamp_ns: u64,
}

wire_enum! {
    /// What a [`RunControl`] asks of the running group.
    RunAction {
        /// The clock stops ticking: the robot holds where it is, nothing
        /// steps, and no deadline is missed while paused.
        Pause = 1 => "pause",
        /// The clock ticks again from the next period.
        Resume = 2 => "resume",
        /// The driver ends the episode in progress (aborted, on request:
        /// not recorded, not counted) and starts it again from its first
        /// state: the same seed, under the next episode number.
        ResetEpisode = 3 => "reset",
        /// The driver ends the episode in progress (aborted, on request)
        /// and starts the next one.
        SkipEpisode = 4 => "skip",
    }
}

/// A person's request to pause, resume, reset or skip (the console's
/// buttons, `teleop control`). The clock takes pause and resume, the
/// driver reset and skip (at its next tick), the launcher notes the pause.
/// A zeroed message (action 0) asks nothing and is dropped.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | sequence | u64 (increasing per sender) |
/// | 8 | action | u32 ([`RunAction`]) |
/// | 12 | _reserved | u32 |
///
/// Size 16, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.RunControl.v1"))]
#[repr(C)]
pub struct RunControl {
    /// Sequence number of the request.
    pub sequence: u64,
    /// The [`RunAction`] as u32.
    pub action: u32,
    /// Always 0.
    pub _reserved: u32,
}

impl RunControl {
    /// The request, if its action is known.
    pub fn action(&self) -> Option<RunAction> {
        RunAction::try_from(self.action).ok()
    }
}

/// The launcher's figures of the running group, the ones its status line
/// prints, sent with each status line (about once a second) for viewers
/// (the console).
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | elapsed_ns | u64 (since the first tick) |
/// | 8 | ticks | u64 |
/// | 16 | deadline_misses | u64 |
/// | 24 | latency_p50_ns | u64 (tick to command) |
/// | 32 | latency_p99_ns | u64 |
/// | 40 | latency_p999_ns | u64 |
/// | 48 | latency_max_ns | u64 |
/// | 56 | episodes_ended | u64 (completed) |
/// | 64 | successes | u64 |
/// | 72 | episodes_budget | u64 (0: none) |
/// | 80 | episode | u64 (the latest episode seen) |
/// | 88 | commands_human | u64 |
/// | 96 | commands_shared | u64 |
/// | 104 | commands_fallback | u64 |
/// | 112 | restarts | u64 |
/// | 120 | tick_rate | f32 (ticks per second) |
/// | 124 | gamma | f32 |
/// | 128 | down | u32 (processes down right now) |
/// | 132 | assist_lost | u32 (1: the optional assist was lost) |
/// | 136 | paused | u32 (1: paused on request) |
/// | 140 | _reserved | u32 |
///
/// Size 144, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.GroupStatus.v2"))]
#[repr(C)]
pub struct GroupStatus {
    /// Time since the first tick (ns).
    pub elapsed_ns: u64,
    /// Ticks so far.
    pub ticks: u64,
    /// Deadline misses the clock reported.
    pub deadline_misses: u64,
    /// Tick-to-command median (ns).
    pub latency_p50_ns: u64,
    /// Tick-to-command 99th percentile (ns).
    pub latency_p99_ns: u64,
    /// Tick-to-command 99.9th percentile (ns).
    pub latency_p999_ns: u64,
    /// Tick-to-command largest (ns).
    pub latency_max_ns: u64,
    /// Episodes completed.
    pub episodes_ended: u64,
    /// Of those, succeeded.
    pub successes: u64,
    /// Episodes the run is to complete (0: until stopped).
    pub episodes_budget: u64,
    /// The latest episode seen.
    pub episode: u64,
    /// Commands made from the human action.
    pub commands_human: u64,
    /// Commands made from the agent's shared action.
    pub commands_shared: u64,
    /// Commands that fell back to the human action (assist late).
    pub commands_fallback: u64,
    /// Processes the launcher restarted.
    pub restarts: u64,
    /// Ticks per second over the last second.
    pub tick_rate: f32,
    /// The control ratio in force.
    pub gamma: f32,
    /// Processes down right now.
    pub down: u32,
    /// 1 when the optional assist was lost.
    pub assist_lost: u32,
    /// 1 while the group is paused on request ([`RunAction::Pause`]).
    pub paused: u32,
    /// Always 0.
    pub _reserved: u32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};
    #[cfg(feature = "ipc")]
    use iceoryx2::prelude::ZeroCopySend;

    #[test]
    fn sizes_and_alignment_are_stable() {
        assert_eq!(
            (size_of::<StageStamps>(), align_of::<StageStamps>()),
            (64, 8)
        );
        assert_eq!((size_of::<Tick>(), align_of::<Tick>()), (96, 8));
        assert_eq!(
            (size_of::<RobotState>(), align_of::<RobotState>()),
            (304, 4)
        );
        assert_eq!(
            (size_of::<Observation>(), align_of::<Observation>()),
            (672, 8)
        );
        assert_eq!(
            (size_of::<OperatorInput>(), align_of::<OperatorInput>()),
            (184, 8)
        );
        assert_eq!(
            (size_of::<HumanAction>(), align_of::<HumanAction>()),
            (216, 8)
        );
        assert_eq!((size_of::<Command>(), align_of::<Command>()), (224, 8));
        assert_eq!(
            (size_of::<AssistRequest>(), align_of::<AssistRequest>()),
            (616, 8)
        );
        assert_eq!(
            (size_of::<AssistReply>(), align_of::<AssistReply>()),
            (224, 8)
        );
        assert_eq!(
            (size_of::<CommandReceipt>(), align_of::<CommandReceipt>()),
            (112, 8)
        );
        assert_eq!(
            (size_of::<EpisodeEvent>(), align_of::<EpisodeEvent>()),
            (56, 8)
        );
        assert_eq!(
            (size_of::<RecorderStatus>(), align_of::<RecorderStatus>()),
            (56, 8)
        );
        assert_eq!(
            (size_of::<ControlUpdate>(), align_of::<ControlUpdate>()),
            (16, 8)
        );
        assert_eq!(offset_of!(ControlUpdate, gamma), 8);
        assert_eq!((size_of::<DriverSwap>(), align_of::<DriverSwap>()), (16, 8));
        assert_eq!(
            (size_of::<GroupStatus>(), align_of::<GroupStatus>()),
            (144, 8)
        );
        assert_eq!(offset_of!(GroupStatus, paused), 136);
        assert_eq!((size_of::<RunControl>(), align_of::<RunControl>()), (16, 8));
        assert_eq!(offset_of!(RunControl, action), 8);
        assert_eq!(offset_of!(GroupStatus, tick_rate), 120);
        assert_eq!(offset_of!(GroupStatus, assist_lost), 132);
        assert_eq!(offset_of!(DriverSwap, driver), 8);
        assert_eq!((size_of::<HostReady>(), align_of::<HostReady>()), (16, 8));
        assert_eq!(offset_of!(HostReady, stamp_ns), 8);
    }

    #[test]
    fn documented_offsets_hold() {
        assert_eq!(offset_of!(Tick, mode), 24);
        assert_eq!(offset_of!(Tick, stamps), 32);
        assert_eq!(offset_of!(RobotState, joint_count), 256);
        assert_eq!(offset_of!(RobotState, tcp_orientation), 276);
        assert_eq!(offset_of!(RobotState, flange_position), 292);
        assert_eq!(offset_of!(Observation, task), 32);
        assert_eq!(offset_of!(Observation, values), 48);
        assert_eq!(offset_of!(Observation, robot), 304);
        assert_eq!(offset_of!(Observation, stamps), 608);
        assert_eq!(offset_of!(OperatorInput, grip), 44);
        assert_eq!(offset_of!(OperatorInput, fingertips), 48);
        assert_eq!(offset_of!(OperatorInput, source), 108);
        assert_eq!(offset_of!(OperatorInput, phase), 116);
        assert_eq!(offset_of!(OperatorInput, stamps), 120);
        assert_eq!(offset_of!(HumanAction, values), 24);
        assert_eq!(offset_of!(HumanAction, stamps), 152);
        assert_eq!(offset_of!(Command, gamma), 24);
        assert_eq!(offset_of!(Command, values), 32);
        assert_eq!(offset_of!(Command, stamps), 160);
        assert_eq!(offset_of!(AssistRequest, state), 32);
        assert_eq!(offset_of!(AssistRequest, human_action), 288);
        assert_eq!(offset_of!(AssistRequest, previous_command), 416);
        assert_eq!(offset_of!(AssistRequest, deadline_ns), 544);
        assert_eq!(offset_of!(AssistRequest, stamps), 552);
        assert_eq!(offset_of!(AssistReply, values), 32);
        assert_eq!(offset_of!(CommandReceipt, source), 40);
        assert_eq!(offset_of!(CommandReceipt, stamps), 48);
        assert_eq!(offset_of!(EpisodeEvent, kind), 32);
        assert_eq!(offset_of!(EpisodeEvent, time_ns), 40);
    }

    #[test]
    #[cfg(feature = "ipc")]
    fn type_names_are_versioned() {
        // SAFETY: type_name only returns a static string.
        let names = unsafe {
            [
                Tick::type_name(),
                Observation::type_name(),
                OperatorInput::type_name(),
                HumanAction::type_name(),
                Command::type_name(),
                AssistRequest::type_name(),
                AssistReply::type_name(),
                CommandReceipt::type_name(),
                EpisodeEvent::type_name(),
                RecorderStatus::type_name(),
                ControlUpdate::type_name(),
                DriverSwap::type_name(),
                GroupStatus::type_name(),
                RunControl::type_name(),
                HostReady::type_name(),
                crate::SceneShapes::type_name(),
                crate::ScenePoses::type_name(),
            ]
        };
        for name in names {
            let version = name
                .rsplit_once(".v")
                .and_then(|(_, v)| v.parse::<u32>().ok());
            assert!(
                name.starts_with("teleop.") && version.is_some_and(|v| v >= 1),
                "{name}"
            );
        }
    }

    #[test]
    fn lengths_from_the_wire_are_clamped() {
        let mut c = Command {
            len: 10_000,
            ..Command::default()
        };
        assert_eq!(c.action().len(), ACTION_CAPACITY);
        c.set_action(&[1.0; 40]);
        assert_eq!(c.len as usize, ACTION_CAPACITY);
        c.set_action(&[2.0; 3]);
        assert_eq!(c.action(), &[2.0; 3]);
        assert_eq!(c.values[3], 0.0);
    }

    #[test]
    fn gamma_must_be_a_finite_ratio() {
        for ok in [0.0, 0.25, 1.0] {
            assert!(is_valid_gamma(ok), "{ok}");
        }
        for bad in [-0.01, 1.01, f32::NAN, f32::INFINITY] {
            assert!(!is_valid_gamma(bad), "{bad}");
        }
    }

    #[test]
    fn wire_enums_reject_unknown_values() {
        assert_eq!(CommandSource::try_from(1), Ok(CommandSource::Shared));
        let err = CommandSource::try_from(99).unwrap_err();
        assert_eq!(err.to_string(), "unknown CommandSource value 99");
        assert!(EpisodeEventKind::TimedOut.is_end());
        assert!(!EpisodeEventKind::Started.is_end());
    }
}
