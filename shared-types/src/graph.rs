//! The process graph, declared once: every service of the group with its
//! message type, its publisher, its subscribers (buffer depth, whether the
//! message wakes them, and what they do with it), and the identity of every
//! process. The start order, the clock's readiness check, the launcher's
//! supervision and the in-process tick order are derived from here, so they
//! cannot drift apart.
//!
//! Three kinds of identity:
//!
//! - [`Process`]: one executable of the group (its log and iceoryx2 node
//!   name, its binary).
//! - [`Role`]: the part a process plays in the graph. Every role is played
//!   by one process, except the driver, played by [`Process::DriverSim`] or
//!   [`Process::DriverHw`] (one at a time; a swap replaces one by the other).
//!   Services name roles, so a swap changes nothing in the graph.
//! - [`ServiceId`]: one data service (plus its event service, see
//!   [`crate::services`]), described by its [`ServiceSpec`].
//!
//! ```
//! use shared_types::graph::{GroupOptions, Process, Role, ServiceId, Flow};
//!
//! // Who subscribes to ticks, and what the driver does with them.
//! let tick = ServiceId::Tick.spec();
//! assert_eq!(tick.publisher, Role::Clock);
//! let driver = tick.subscription(Role::Driver).expect("the driver reads ticks");
//! assert!(driver.wakes && driver.flow == Flow::SameTick);
//!
//! // Consumers start first, the clock last.
//! let order = GroupOptions { recorder: true, ..GroupOptions::default() }.start_order();
//! assert_eq!(order.first(), Some(&Role::Recorder));
//! assert_eq!(order.last(), Some(&Role::Clock));
//! assert_eq!(Process::driver(shared_types::DriverKind::Sim).name(), "driver-sim");
//! ```

use crate::DriverKind;
use crate::services;
use crate::stamps::{Stage as StampStage, StageStamps};

/// Largest subscriber buffer a service allows (the recorder's and the
/// launcher's).
pub const MAX_BUFFER: usize = 512;
/// Subscribers per service: stages, recorder, launcher, tools and probes.
pub const MAX_SUBSCRIBERS: usize = 8;
/// Publishers per service: two while a driver is swapped.
pub const MAX_PUBLISHERS: usize = 2;
/// Nodes per service.
pub const MAX_NODES: usize = 16;
/// Samples a publisher keeps of each service the recorder records, handed
/// to a recorder that (re)connects: a restarted recorder gets the ticks
/// it missed while it was down (at 1 kHz, the last half second).
pub const RECORDER_HISTORY: usize = 500;

/// One executable of the group, or one of the launcher's commands that
/// joins the group for a moment (`teleop set-gamma`, `teleop swap-driver`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Process {
    /// `teleop-clock`: paces the loop.
    Clock,
    /// `teleop-driver-sim`: the simulated robot.
    DriverSim,
    /// `teleop-driver-hw`: a robot controller over UDP.
    DriverHw,
    /// `teleop-operator`: the surrogate human operator.
    Operator,
    /// `teleop-ik-blend`: retargeting, IK, blend and safety limits.
    IkBlend,
    /// `teleop-assist`: the diffusion agent's shared action.
    Assist,
    /// `teleop-recorder`: writes the episodes.
    Recorder,
    /// `teleop-robot-emulator`: plays the robot controller on loopback (no
    /// iceoryx2 node; `teleop-driver-hw` talks to it over UDP).
    RobotEmulator,
    /// `teleop-console`: the operator's view and controls in a browser.
    Console,
    /// `teleop run`: starts, watches and supervises the group.
    Launcher,
    /// `teleop set-gamma`: changes gamma of a running group.
    SetGamma,
    /// `teleop swap-driver`: asks the launcher to swap the driver.
    SwapDriver,
    /// `teleop control`: pauses, resumes, resets or skips.
    RunControl,
}

impl Process {
    /// Every process.
    pub const ALL: [Process; 13] = [
        Process::Clock,
        Process::DriverSim,
        Process::DriverHw,
        Process::Operator,
        Process::IkBlend,
        Process::Assist,
        Process::Recorder,
        Process::RobotEmulator,
        Process::Console,
        Process::Launcher,
        Process::SetGamma,
        Process::SwapDriver,
        Process::RunControl,
    ];

    /// Its name: the iceoryx2 node name, the log file's name
    /// (`logs/<name>.log`) and the name in log lines and the status line.
    pub const fn name(self) -> &'static str {
        match self {
            Process::Clock => "clock",
            Process::DriverSim => "driver-sim",
            Process::DriverHw => "driver-hw",
            Process::Operator => "operator",
            Process::IkBlend => "ik-blend",
            Process::Assist => "assist",
            Process::Recorder => "recorder",
            Process::RobotEmulator => "robot-emulator",
            Process::Console => "console",
            Process::Launcher => "launcher",
            Process::SetGamma => "set-gamma",
            Process::SwapDriver => "swap-driver",
            Process::RunControl => "run-control",
        }
    }

    /// The binary that runs it (beside the launcher's own); the launcher's
    /// commands are all `teleop`.
    pub const fn binary(self) -> &'static str {
        match self {
            Process::Clock => "teleop-clock",
            Process::DriverSim => "teleop-driver-sim",
            Process::DriverHw => "teleop-driver-hw",
            Process::Operator => "teleop-operator",
            Process::IkBlend => "teleop-ik-blend",
            Process::Assist => "teleop-assist",
            Process::Recorder => "teleop-recorder",
            Process::RobotEmulator => "teleop-robot-emulator",
            Process::Console => "teleop-console",
            Process::Launcher | Process::SetGamma | Process::SwapDriver | Process::RunControl => {
                "teleop"
            }
        }
    }

    /// The role it plays in the graph.
    pub const fn role(self) -> Role {
        match self {
            Process::Clock => Role::Clock,
            Process::DriverSim | Process::DriverHw => Role::Driver,
            Process::Operator => Role::Operator,
            Process::IkBlend => Role::IkBlend,
            Process::Assist => Role::Assist,
            Process::Recorder => Role::Recorder,
            Process::RobotEmulator => Role::Robot,
            Process::Console => Role::Console,
            Process::Launcher => Role::Launcher,
            Process::SetGamma => Role::SetGamma,
            Process::SwapDriver => Role::SwapDriver,
            Process::RunControl => Role::RunControl,
        }
    }

    /// The driver process of driver kind `kind`.
    pub const fn driver(kind: DriverKind) -> Process {
        match kind {
            DriverKind::Sim => Process::DriverSim,
            DriverKind::Hardware => Process::DriverHw,
        }
    }

    /// The driver kind, if this is a driver.
    pub const fn driver_kind(self) -> Option<DriverKind> {
        match self {
            Process::DriverSim => Some(DriverKind::Sim),
            Process::DriverHw => Some(DriverKind::Hardware),
            _ => None,
        }
    }
}

impl core::fmt::Display for Process {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// The part a process plays in the graph; services name roles, not
/// processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// Paces the loop: one tick per period (or per receipt, in lockstep).
    Clock,
    /// Steps the robot: applies the last command, observes, runs episodes.
    Driver,
    /// Turns each observation into the operator's hand motion.
    Operator,
    /// Retargets and solves IK to the human action, blends it with the
    /// agent's, enforces the safety limits.
    IkBlend,
    /// Answers assist requests with the agent's shared action (optional:
    /// ik-blend falls back to the human action without it).
    Assist,
    /// Writes the episodes.
    Recorder,
    /// The robot controller the hardware driver talks to over UDP; in the
    /// group, the emulator. Not on iceoryx2.
    Robot,
    /// Shows the scene and the group's figures to a person and takes their
    /// controls (optional, outside the loop: nothing waits for it).
    Console,
    /// Supervises the group; reads its progress.
    Launcher,
    /// `teleop set-gamma`.
    SetGamma,
    /// `teleop swap-driver`.
    SwapDriver,
    /// `teleop control`.
    RunControl,
}

impl Role {
    /// Its bit in a role mask ([`role_mask`]).
    pub fn bit(self) -> u64 {
        let i = Role::ALL.iter().position(|&r| r == self).unwrap_or(63);
        1 << i
    }

    /// The role named `name` ([`Role::name`]), if there is one.
    pub fn named(name: &str) -> Option<Role> {
        Role::ALL.iter().copied().find(|r| r.name() == name)
    }

    /// Every role.
    pub const ALL: [Role; 12] = [
        Role::Clock,
        Role::Driver,
        Role::Operator,
        Role::IkBlend,
        Role::Assist,
        Role::Recorder,
        Role::Robot,
        Role::Console,
        Role::Launcher,
        Role::SetGamma,
        Role::SwapDriver,
        Role::RunControl,
    ];

    /// The name of the slot in the launcher's records (`summary.json`):
    /// its process's name, or `driver` whichever driver kind plays it.
    pub const fn name(self) -> &'static str {
        match self {
            Role::Driver => "driver",
            Role::Clock => Process::Clock.name(),
            Role::Operator => Process::Operator.name(),
            Role::IkBlend => Process::IkBlend.name(),
            Role::Assist => Process::Assist.name(),
            Role::Recorder => Process::Recorder.name(),
            Role::Robot => Process::RobotEmulator.name(),
            Role::Console => Process::Console.name(),
            Role::Launcher => Process::Launcher.name(),
            Role::SetGamma => Process::SetGamma.name(),
            Role::SwapDriver => Process::SwapDriver.name(),
            Role::RunControl => Process::RunControl.name(),
        }
    }

    /// The processes that can play it (one at a time).
    pub const fn processes(self) -> &'static [Process] {
        match self {
            Role::Clock => &[Process::Clock],
            Role::Driver => &[Process::DriverSim, Process::DriverHw],
            Role::Operator => &[Process::Operator],
            Role::IkBlend => &[Process::IkBlend],
            Role::Assist => &[Process::Assist],
            Role::Recorder => &[Process::Recorder],
            Role::Robot => &[Process::RobotEmulator],
            Role::Console => &[Process::Console],
            Role::Launcher => &[Process::Launcher],
            Role::SetGamma => &[Process::SetGamma],
            Role::SwapDriver => &[Process::SwapDriver],
            Role::RunControl => &[Process::RunControl],
        }
    }

    /// What the loop does while this role's process is down (after a death,
    /// until its replacement is up), as the launcher tells the user.
    pub const fn while_down(self) -> &'static str {
        match self {
            Role::Assist => "human-only control until it is back",
            Role::Recorder => "episodes in progress are not recorded",
            Role::Clock => "no ticks until it is back",
            Role::Operator | Role::IkBlend => "the robot holds its last command",
            Role::Driver | Role::Robot => "the loop waits for its driver",
            Role::Console => "the loop runs on without a view",
            Role::Launcher => "the group stops",
            Role::SetGamma | Role::SwapDriver | Role::RunControl => {
                "nothing: it is a one-off command"
            }
        }
    }

    /// Whether a replacement takes the group's progress (`--resume`): every
    /// iceoryx2 process of the group does; the robot has no group progress.
    pub const fn resumes(self) -> bool {
        !matches!(self, Role::Robot)
    }

    /// Its steps in the per-tick order ([`TICK_ORDER`]); empty for roles
    /// outside the loop (robot, launcher, commands).
    pub fn steps(self) -> impl Iterator<Item = (usize, Step)> {
        TICK_ORDER
            .iter()
            .copied()
            .enumerate()
            .filter(move |(_, s)| s.role() == self)
    }

    /// Whether it is a stage of the loop (has a step in [`TICK_ORDER`]).
    pub fn is_stage(self) -> bool {
        self.steps().next().is_some()
    }

    /// Whether the clock waits for it before the first tick: a stage that
    /// takes part in every tick, i.e. one that subscribes to something it
    /// does not only get on demand. The assist is not waited for (ik-blend
    /// asks it only while it is connected).
    pub fn is_waited_for(self) -> bool {
        self.is_stage()
            && ServiceId::ALL.iter().any(|s| {
                s.spec()
                    .subscription(self)
                    .is_some_and(|sub| sub.flow != Flow::OnDemand)
            })
    }

    /// The position of its first step in [`TICK_ORDER`], if it has one.
    fn first_step(self) -> Option<usize> {
        self.steps().next().map(|(i, _)| i)
    }
}

impl core::fmt::Display for Role {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// What a subscriber does with a service's messages, which says who must be
/// connected first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Flow {
    /// The subscriber acts on each message later in the same tick: it must
    /// be subscribed before the publisher starts (it starts first), and the
    /// clock waits for it.
    SameTick,
    /// The subscriber reads it for a later tick or for bookkeeping (the
    /// command applied at the next tick, the receipt that paces the next
    /// tick, the launcher's progress): it may start after the publisher.
    Later,
    /// The publisher sends only while a subscriber is connected (ik-blend
    /// asks the assist only then): neither waits for the other.
    OnDemand,
}

/// One subscriber of a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Subscription {
    /// Who subscribes.
    pub role: Role,
    /// Samples its subscriber buffers (1..=[`MAX_BUFFER`]).
    pub buffer: usize,
    /// Whether the message wakes it (its listener is on the subscriber's
    /// WaitSet); otherwise it reads the samples when something else wakes it.
    pub wakes: bool,
    /// What it does with the messages.
    pub flow: Flow,
    /// Samples of the publisher's history it takes when it connects (0:
    /// only what is sent after; see [`RECORDER_HISTORY`]).
    pub history: usize,
}

/// A data service of the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ServiceId {
    /// [`crate::Tick`].
    Tick,
    /// [`crate::Observation`].
    Observation,
    /// [`crate::OperatorInput`].
    OperatorInput,
    /// [`crate::HumanAction`].
    HumanAction,
    /// [`crate::AssistRequest`].
    AssistRequest,
    /// [`crate::AssistReply`].
    AssistReply,
    /// [`crate::Command`].
    Command,
    /// [`crate::CommandReceipt`].
    CommandReceipt,
    /// [`crate::EpisodeEvent`].
    EpisodeEvent,
    /// [`crate::RecorderStatus`].
    RecorderStatus,
    /// [`crate::ControlUpdate`].
    Control,
    /// [`crate::DriverSwap`].
    DriverSwap,
    /// [`crate::SceneShapes`].
    SceneShapes,
    /// [`crate::ScenePoses`].
    ScenePoses,
    /// [`crate::GroupStatus`].
    GroupStatus,
    /// [`crate::DeviceSample`].
    DeviceInput,
    /// [`crate::RunControl`].
    RunControl,
    /// [`crate::HostReady`].
    HostReady,
}

/// How a data service is wired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ServiceSpec {
    /// Which service.
    pub id: ServiceId,
    /// Its iceoryx2 name ([`crate::services`]).
    pub name: &'static str,
    /// The iceoryx2 `type_name` of its message.
    pub type_name: &'static str,
    /// Who publishes it.
    pub publisher: Role,
    /// Roles outside the loop that may publish it too (the console's gamma
    /// beside `teleop set-gamma`); no start order derives from them.
    pub co_publishers: &'static [Role],
    /// Whether the publisher notifies the event service after each send
    /// (otherwise no subscriber can be woken by it).
    pub notifies: bool,
    /// Who subscribes, in no particular order.
    pub subscribers: &'static [Subscription],
}

impl ServiceSpec {
    /// The subscription of `role`, if it subscribes.
    pub fn subscription(&self, role: Role) -> Option<&'static Subscription> {
        self.subscribers.iter().find(|s| s.role == role)
    }

    /// Samples its publishers keep for subscribers that connect later: the
    /// largest history any subscription takes.
    pub fn history_size(&self) -> usize {
        self.subscribers
            .iter()
            .map(|s| s.history)
            .max()
            .unwrap_or(0)
    }

    /// Whether `role` may publish it.
    pub fn published_by(&self, role: Role) -> bool {
        self.publisher == role || self.co_publishers.contains(&role)
    }

    /// The spec of the data service named `name`, if the graph has one.
    pub fn named(name: &str) -> Option<&'static ServiceSpec> {
        SPECS.iter().find(|s| s.name == name)
    }
}

const fn sub(role: Role, buffer: usize, wakes: bool, flow: Flow) -> Subscription {
    Subscription {
        role,
        buffer,
        wakes,
        flow,
        history: 0,
    }
}

/// The recorder's subscription: every sample, including the publisher's
/// history when it (re)connects.
const fn recorder(wakes: bool) -> Subscription {
    Subscription {
        history: RECORDER_HISTORY,
        ..sub(Role::Recorder, MAX_BUFFER, wakes, SameTick)
    }
}

use Flow::{Later, OnDemand, SameTick};

static SPECS: [ServiceSpec; 18] = [
    ServiceSpec {
        id: ServiceId::Tick,
        name: services::TICK,
        type_name: "teleop.Tick.v1",
        publisher: Role::Clock,
        notifies: true,
        co_publishers: &[],
        subscribers: &[
            sub(Role::Driver, 8, true, SameTick),
            sub(Role::Launcher, MAX_BUFFER, false, Later),
            // `teleop control` sees the ticks stop and start again.
            sub(Role::RunControl, 16, true, Later),
        ],
    },
    ServiceSpec {
        id: ServiceId::Observation,
        name: services::OBSERVATION,
        type_name: "teleop.Observation.v1",
        publisher: Role::Driver,
        notifies: true,
        co_publishers: &[],
        subscribers: &[
            sub(Role::Operator, 8, true, SameTick),
            sub(Role::IkBlend, 8, false, SameTick),
            recorder(false),
            sub(Role::SwapDriver, 16, true, Later),
            sub(Role::Console, 8, false, Later),
        ],
    },
    ServiceSpec {
        id: ServiceId::OperatorInput,
        name: services::OPERATOR_INPUT,
        type_name: "teleop.OperatorInput.v1",
        publisher: Role::Operator,
        notifies: true,
        co_publishers: &[],
        subscribers: &[sub(Role::IkBlend, 8, true, SameTick), recorder(false)],
    },
    ServiceSpec {
        id: ServiceId::HumanAction,
        name: services::HUMAN_ACTION,
        type_name: "teleop.HumanAction.v1",
        publisher: Role::IkBlend,
        // Read with the command of the same tick, which wakes the recorder.
        notifies: false,
        co_publishers: &[],
        // The console polls every few ms: a 1 kHz loop's worth.
        subscribers: &[recorder(false), sub(Role::Console, 64, false, Later)],
    },
    ServiceSpec {
        id: ServiceId::AssistRequest,
        name: services::ASSIST_REQUEST,
        type_name: "teleop.AssistRequest.v2",
        publisher: Role::IkBlend,
        notifies: true,
        co_publishers: &[],
        // `teleop set-gamma` confirms a new ceiling by the requests made at
        // it: with adaptive gamma a command's gamma is the agent's choice.
        subscribers: &[
            sub(Role::Assist, 8, true, OnDemand),
            sub(Role::SetGamma, 16, true, Later),
        ],
    },
    ServiceSpec {
        id: ServiceId::AssistReply,
        name: services::ASSIST_REPLY,
        type_name: "teleop.AssistReply.v2",
        publisher: Role::Assist,
        notifies: true,
        co_publishers: &[],
        // The recorder keeps each proposal beside the command made of it;
        // read with the command of the same tick, which wakes it.
        subscribers: &[sub(Role::IkBlend, 8, true, SameTick), recorder(false)],
    },
    ServiceSpec {
        id: ServiceId::Command,
        name: services::COMMAND,
        type_name: "teleop.Command.v1",
        publisher: Role::IkBlend,
        notifies: true,
        co_publishers: &[],
        subscribers: &[
            // Applied at the next tick.
            sub(Role::Driver, 8, true, Later),
            recorder(true),
            sub(Role::SetGamma, 16, true, Later),
            sub(Role::Console, 64, false, Later),
        ],
    },
    ServiceSpec {
        id: ServiceId::CommandReceipt,
        name: services::COMMAND_RECEIPT,
        type_name: "teleop.CommandReceipt.v1",
        publisher: Role::Driver,
        notifies: true,
        co_publishers: &[],
        subscribers: &[
            // Lockstep: the receipt of tick n starts tick n + 1.
            sub(Role::Clock, 64, true, Later),
            sub(Role::Launcher, MAX_BUFFER, false, Later),
        ],
    },
    ServiceSpec {
        id: ServiceId::EpisodeEvent,
        name: services::EPISODE_EVENT,
        type_name: "teleop.EpisodeEvent.v2",
        publisher: Role::Driver,
        notifies: true,
        co_publishers: &[],
        subscribers: &[
            sub(Role::Clock, 64, true, Later),
            recorder(true),
            sub(Role::Launcher, MAX_BUFFER, true, Later),
            sub(Role::Console, 16, false, Later),
            // `teleop control` sees the episode it reset or skipped end.
            sub(Role::RunControl, 16, true, Later),
        ],
    },
    ServiceSpec {
        id: ServiceId::RecorderStatus,
        name: services::RECORDER_STATUS,
        type_name: "teleop.RecorderStatus.v2",
        publisher: Role::Recorder,
        notifies: true,
        co_publishers: &[],
        subscribers: &[sub(Role::Launcher, 16, true, Later)],
    },
    ServiceSpec {
        id: ServiceId::Control,
        name: services::CONTROL,
        type_name: "teleop.ControlUpdate.v1",
        publisher: Role::SetGamma,
        notifies: true,
        co_publishers: &[Role::Console],
        subscribers: &[
            sub(Role::IkBlend, 4, false, Later),
            sub(Role::Launcher, 4, false, Later),
        ],
    },
    ServiceSpec {
        id: ServiceId::DriverSwap,
        name: services::DRIVER_SWAP,
        type_name: "teleop.DriverSwap.v1",
        publisher: Role::SwapDriver,
        notifies: true,
        co_publishers: &[],
        subscribers: &[sub(Role::Launcher, 4, true, Later)],
    },
    ServiceSpec {
        id: ServiceId::SceneShapes,
        name: services::SCENE_SHAPES,
        type_name: "teleop.SceneShapes.v1",
        publisher: Role::Driver,
        // Viewers poll; a console that connects late gets the episode's.
        notifies: false,
        co_publishers: &[],
        subscribers: &[Subscription {
            history: 1,
            ..sub(Role::Console, 2, false, Later)
        }],
    },
    ServiceSpec {
        id: ServiceId::ScenePoses,
        name: services::SCENE_POSES,
        type_name: "teleop.ScenePoses.v1",
        publisher: Role::Driver,
        notifies: false,
        co_publishers: &[],
        subscribers: &[sub(Role::Console, 4, false, Later)],
    },
    ServiceSpec {
        id: ServiceId::GroupStatus,
        name: services::GROUP_STATUS,
        type_name: "teleop.GroupStatus.v2",
        publisher: Role::Launcher,
        notifies: false,
        co_publishers: &[],
        subscribers: &[
            Subscription {
                history: 1,
                ..sub(Role::Console, 4, false, Later)
            },
            // `teleop control` waits until the launcher shows its pause
            // or resume (the request lives in its memory until read).
            sub(Role::RunControl, 4, false, Later),
        ],
    },
    ServiceSpec {
        id: ServiceId::DeviceInput,
        name: services::DEVICE_INPUT,
        type_name: "teleop.DeviceSample.v1",
        publisher: Role::Console,
        // The operator reads the latest samples when an observation wakes it.
        notifies: false,
        co_publishers: &[],
        subscribers: &[sub(Role::Operator, 32, false, Later)],
    },
    ServiceSpec {
        id: ServiceId::RunControl,
        name: services::RUN_CONTROL,
        type_name: "teleop.RunControl.v1",
        publisher: Role::RunControl,
        notifies: true,
        // The console's buttons beside `teleop control`.
        co_publishers: &[Role::Console],
        subscribers: &[
            // Pause and resume at once, also between ticks.
            sub(Role::Clock, 8, true, Later),
            // Reset and skip: taken at once, done at its next tick.
            sub(Role::Driver, 8, true, Later),
            sub(Role::Launcher, 8, false, Later),
        ],
    },
    ServiceSpec {
        id: ServiceId::HostReady,
        name: services::HOST_READY,
        type_name: "teleop.HostReady.v1",
        publisher: Role::Launcher,
        // The clock polls it while it waits for the pipeline.
        notifies: false,
        co_publishers: &[],
        subscribers: &[sub(Role::Clock, 8, false, OnDemand)],
    },
];

impl ServiceId {
    /// Every data service, in graph order (the order of
    /// [`crate::services::ALL`]).
    pub const ALL: [ServiceId; 18] = [
        ServiceId::Tick,
        ServiceId::Observation,
        ServiceId::OperatorInput,
        ServiceId::HumanAction,
        ServiceId::AssistRequest,
        ServiceId::AssistReply,
        ServiceId::Command,
        ServiceId::CommandReceipt,
        ServiceId::EpisodeEvent,
        ServiceId::RecorderStatus,
        ServiceId::Control,
        ServiceId::DriverSwap,
        ServiceId::SceneShapes,
        ServiceId::ScenePoses,
        ServiceId::GroupStatus,
        ServiceId::DeviceInput,
        ServiceId::RunControl,
        ServiceId::HostReady,
    ];

    /// How it is wired.
    pub fn spec(self) -> &'static ServiceSpec {
        &SPECS[self as usize]
    }

    /// Its iceoryx2 name.
    pub fn name(self) -> &'static str {
        self.spec().name
    }
}

impl core::fmt::Display for ServiceId {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// A message type, bound to the one data service of the graph that carries
/// it. Ports are opened by type (`ctx.subscribe::<Observation>(role)` in
/// the runtime), so the service's name, buffer depth and history come from
/// its [`ServiceSpec`] and nowhere else.
#[cfg(feature = "ipc")]
pub trait Topic: iceoryx2::prelude::ZeroCopySend + Copy + core::fmt::Debug + 'static {
    /// The service that carries it.
    const SERVICE: ServiceId;
    /// It, as a [`Message`].
    fn into_message(self) -> Message;
    /// The message of this topic that `message` holds, if it is one.
    fn from_message(message: &Message) -> Option<&Self>;
}

/// A message type, bound to the one data service of the graph that carries
/// it (without the `ipc` feature: the binding alone).
#[cfg(not(feature = "ipc"))]
pub trait Topic: Copy + core::fmt::Debug + 'static {
    /// The service that carries it.
    const SERVICE: ServiceId;
    /// It, as a [`Message`].
    fn into_message(self) -> Message;
    /// The message of this topic that `message` holds, if it is one.
    fn from_message(message: &Message) -> Option<&Self>;
}

/// Something done with the message type of a service whose id is known
/// only at run time ([`ServiceId::visit`]).
pub trait TopicVisitor {
    /// What it gives.
    type Output;
    /// Does it with the service's message type.
    fn visit<T: Topic>(self) -> Self::Output;
}

/// The one table of topics: each message type and its service, and the
/// run-time dispatch from a service id to its type.
macro_rules! topics {
    ($($ty:ty => $id:ident),* $(,)?) => {
        $(impl Topic for $ty {
            const SERVICE: ServiceId = ServiceId::$id;
            fn into_message(self) -> Message {
                Message::$id(Box::new(self))
            }
            fn from_message(message: &Message) -> Option<&Self> {
                match message {
                    Message::$id(m) => Some(m),
                    #[allow(unreachable_patterns)]
                    _ => None,
                }
            }
        })*

        impl ServiceId {
            /// Runs `visitor` with this service's message type.
            pub fn visit<V: TopicVisitor>(self, visitor: V) -> V::Output {
                match self {
                    $(ServiceId::$id => visitor.visit::<$ty>(),)*
                }
            }
        }

        /// One message of any topic, owned: what a stage is handed and
        /// sends through a runner that is not iceoryx2 (the in-process
        /// runner). Boxed, so a queue of small messages does not take the
        /// size of the largest.
        #[derive(Debug, Clone, PartialEq)]
        pub enum Message {
            $(
                #[doc = concat!("A message of [`ServiceId::", stringify!($id), "`].")]
                $id(Box<$ty>),
            )*
        }

        impl Message {
            /// The service that carries it.
            pub fn service(&self) -> ServiceId {
                match self {
                    $(Message::$id(_) => ServiceId::$id,)*
                }
            }
        }

        $(impl From<$ty> for Message {
            fn from(message: $ty) -> Self {
                message.into_message()
            }
        })*
    };
}

topics! {
    crate::Tick => Tick,
    crate::Observation => Observation,
    crate::OperatorInput => OperatorInput,
    crate::HumanAction => HumanAction,
    crate::AssistRequest => AssistRequest,
    crate::AssistReply => AssistReply,
    crate::Command => Command,
    crate::CommandReceipt => CommandReceipt,
    crate::EpisodeEvent => EpisodeEvent,
    crate::RecorderStatus => RecorderStatus,
    crate::ControlUpdate => Control,
    crate::DriverSwap => DriverSwap,
    crate::SceneShapes => SceneShapes,
    crate::ScenePoses => ScenePoses,
    crate::GroupStatus => GroupStatus,
    crate::DeviceSample => DeviceInput,
    crate::RunControl => RunControl,
    crate::HostReady => HostReady,
}

/// The one table of hop stamps: which messages carry them and which hop
/// each one's sender marks.
macro_rules! stamped {
    ($($id:ident => $hop:ident),* $(,)?) => {
        impl Message {
            /// The hop stamps it carries and the stage its sender marks, if
            /// it carries any.
            fn stamped_mut(&mut self) -> Option<(&mut StageStamps, StampStage)> {
                match self {
                    $(Message::$id(m) => Some((&mut m.stamps, StampStage::$hop)),)*
                    _ => None,
                }
            }

            /// The hop stamps it carries, if any.
            pub fn stamps(&self) -> Option<&StageStamps> {
                match self {
                    $(Message::$id(m) => Some(&m.stamps),)*
                    _ => None,
                }
            }
        }
    };
}

stamped! {
    Tick => Tick,
    Observation => Observation,
    OperatorInput => OperatorInput,
    HumanAction => HumanAction,
    AssistRequest => AssistRequest,
    AssistReply => AssistReply,
    Command => Command,
    CommandReceipt => CommandReceived,
}

impl Message {
    /// What a process runner does as it sends it: it takes the stamps of
    /// the messages that led to it (`carried`, those it lacks) and marks
    /// its own hop at `now_ns`, so a command carries its whole tick's path.
    pub fn stamp_sent(&mut self, carried: &StageStamps, now_ns: u64) {
        if let Some((stamps, stage)) = self.stamped_mut() {
            stamps.fill_from(carried);
            stamps.mark(stage, now_ns);
        }
    }

    /// What a process runner does as it takes it in: the hop its receiver
    /// marks on arrival, if it has one (a command's arrival at the driver,
    /// which the receipt reports as the tick-to-command latency).
    pub fn stamp_received(&mut self, now_ns: u64) {
        if let Message::Command(m) = self {
            m.stamps.mark(StampStage::CommandReceived, now_ns);
        }
    }

    /// Sets the deadline of a message that has one (the assist's request:
    /// the runner's, as the stage has no clock); others are left alone.
    pub fn set_deadline(&mut self, deadline_ns: u64) {
        if let Message::AssistRequest(m) = self {
            m.deadline_ns = deadline_ns;
        }
    }
}

/// One step of a tick, in the order the stages act on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Step {
    /// The clock emits tick `n`.
    Tick,
    /// The driver applies command `n - 1`, steps the robot and observes.
    Observe,
    /// The operator answers the observation with its hand motion.
    Operate,
    /// ik-blend retargets and solves IK to the human action `a_h(n)` (and
    /// asks the agent, when gamma > 0 and an assist is connected).
    HumanAction,
    /// The assist answers with the shared action `a_s(n)`.
    Assist,
    /// ik-blend blends, enforces the safety limits and sends command `n`.
    Blend,
    /// The recorder files the tick's rows (and finished episodes).
    Record,
}

impl Step {
    /// The role that performs it.
    pub const fn role(self) -> Role {
        match self {
            Step::Tick => Role::Clock,
            Step::Observe => Role::Driver,
            Step::Operate => Role::Operator,
            Step::HumanAction | Step::Blend => Role::IkBlend,
            Step::Assist => Role::Assist,
            Step::Record => Role::Recorder,
        }
    }
}

/// The steps of one tick in order: what the stages do through the
/// services, in a process group or delivered in one process. Which roles
/// are stages, their start order and whom the clock waits for follow from
/// it.
pub const TICK_ORDER: [Step; 7] = [
    Step::Tick,
    Step::Observe,
    Step::Operate,
    Step::HumanAction,
    Step::Assist,
    Step::Blend,
    Step::Record,
];

/// Links outside iceoryx2: (server, client), the server started first.
/// The robot controller must answer before its driver resets it.
pub const EXTERNAL_LINKS: [(Role, Role); 1] = [(Role::Robot, Role::Driver)];

/// Which optional members a group has (the clock, a driver, the operator
/// and ik-blend always run).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GroupOptions {
    /// The robot emulator (hardware driver against an emulated robot).
    pub robot_emulator: bool,
    /// The recorder.
    pub recorder: bool,
    /// The assist.
    pub assist: bool,
    /// The console.
    pub console: bool,
}

impl GroupOptions {
    /// The roles of the group, in no particular order.
    pub fn roles(self) -> Vec<Role> {
        let mut roles = vec![Role::Clock, Role::Driver, Role::Operator, Role::IkBlend];
        if self.robot_emulator {
            roles.push(Role::Robot);
        }
        if self.recorder {
            roles.push(Role::Recorder);
        }
        if self.assist {
            roles.push(Role::Assist);
        }
        if self.console {
            roles.push(Role::Console);
        }
        roles
    }

    /// The order the launcher starts the group in: see [`start_order`].
    pub fn start_order(self) -> Vec<Role> {
        start_order(&self.roles())
    }

    /// What the clock waits for before the first tick: see [`readiness`].
    pub fn readiness(self) -> Vec<Requirement> {
        readiness(&self.roles())
    }

    /// What one host of the group, where the roles `local` admits play,
    /// waits for: see [`readiness_on_host`].
    pub fn readiness_on_host(self, local: impl Fn(Role) -> bool) -> Vec<Requirement> {
        readiness_on_host(&self.roles(), local)
    }
}

/// Whether `first` must be started before `then` when both are in the
/// group: `first` subscribes to a service of `then` for use in the same
/// tick, or serves it outside iceoryx2.
fn must_start_before(first: Role, then: Role) -> bool {
    ServiceId::ALL.iter().any(|s| {
        let spec = s.spec();
        spec.publisher == then
            && spec
                .subscription(first)
                .is_some_and(|sub| sub.flow == Flow::SameTick)
    }) || EXTERNAL_LINKS.contains(&(first, then))
}

/// The start order of a group of `roles`: every role after those that must
/// be connected before it publishes (its [`Flow::SameTick`] subscribers,
/// the robot before its driver). Among roles free to start, those outside
/// the loop (the robot) go first, then the latest in the tick: so the
/// consumers start first and the clock last. The launcher stops the group
/// in the reverse order (the clock first, the recorder after every stage
/// that feeds it).
pub fn start_order(roles: &[Role]) -> Vec<Role> {
    let mut left: Vec<Role> = Vec::new();
    for &r in roles {
        if !left.contains(&r) {
            left.push(r);
        }
    }
    // Outside the loop first, then the latest first step.
    let rank = |r: Role| r.first_step().map_or(usize::MAX, |i| i + 1);
    let mut order = Vec::with_capacity(left.len());
    while !left.is_empty() {
        let ready = left
            .iter()
            .copied()
            .filter(|&r| {
                !left
                    .iter()
                    .any(|&other| other != r && must_start_before(other, r))
            })
            .max_by_key(|&r| rank(r));
        // A cycle cannot happen (a test checks the graph); should it, the
        // rest starts in rank order rather than never.
        let next = ready.unwrap_or_else(|| {
            left.iter()
                .copied()
                .max_by_key(|&r| rank(r))
                .unwrap_or(Role::Clock)
        });
        order.push(next);
        left.retain(|&r| r != next);
    }
    order
}

/// The order the launcher stops a group of `roles`: the reverse of
/// [`start_order`].
pub fn stop_order(roles: &[Role]) -> Vec<Role> {
    let mut order = start_order(roles);
    order.reverse();
    order
}

/// One condition of the clock's readiness check: at least `publishers`
/// publishers and `subscribers` subscribers connected to `service`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Requirement {
    /// The service.
    pub service: ServiceId,
    /// Publishers needed.
    pub publishers: usize,
    /// Subscribers needed.
    pub subscribers: usize,
}

/// What must be connected before the first tick in a group of `roles`, so
/// no stage misses the start of the first episode: for every service a
/// waited-for role publishes ([`Role::is_waited_for`]), its publisher and
/// every waited-for role that subscribes to it (not on demand). The
/// launcher and the commands are not counted: the launcher subscribes
/// before it starts anything.
pub fn readiness(roles: &[Role]) -> Vec<Requirement> {
    readiness_on_host(roles, |_| true)
}

/// [`readiness`] as one host of a group spread over several sees it, the
/// roles for which `local` is true playing here and the others elsewhere,
/// joined by a link tunnel that holds one publisher and one subscriber on
/// every service it carries. Here, a service must have its publisher (or
/// the tunnel's, for one published elsewhere) and every local subscriber,
/// plus the tunnel's subscriber when a subscriber elsewhere waits for it.
/// A service no local role publishes or waits for is not checked. The
/// roles elsewhere are known ready from their host's [`crate::HostReady`].
pub fn readiness_on_host(roles: &[Role], local: impl Fn(Role) -> bool) -> Vec<Requirement> {
    let waited = |r: Role| roles.contains(&r) && r.is_waited_for();
    let mut needs: Vec<Requirement> = ServiceId::ALL
        .iter()
        .map(|s| s.spec())
        .filter(|spec| waited(spec.publisher))
        .filter_map(|spec| {
            let waiting = || {
                spec.subscribers
                    .iter()
                    .filter(|sub| sub.flow != Flow::OnDemand && waited(sub.role))
            };
            let here = waiting().filter(|sub| local(sub.role)).count();
            let elsewhere = waiting().any(|sub| !local(sub.role));
            let published_here = local(spec.publisher);
            (published_here || here > 0).then_some(Requirement {
                service: spec.id,
                publishers: 1,
                subscribers: here + usize::from(published_here && elsewhere),
            })
        })
        .collect();
    // An assist the group runs is connected before the first tick: ik-blend
    // decides a tick human-only while none is, so a lockstep run would not
    // be the seed's run (the in-process runner asks its agent from tick 0).
    if roles.contains(&Role::Assist) && (local(Role::Assist) || local(Role::IkBlend)) {
        match needs
            .iter_mut()
            .find(|n| n.service == ServiceId::AssistRequest)
        {
            Some(need) => need.subscribers = need.subscribers.max(1),
            None => needs.push(Requirement {
                service: ServiceId::AssistRequest,
                publishers: 1,
                subscribers: 1,
            }),
        }
    }
    needs
}

/// The bitmask of `roles` in [`crate::HostReady::roles`]: bit i for
/// [`Role::ALL`]\[i\].
pub fn role_mask(roles: &[Role]) -> u64 {
    roles.iter().fold(0, |mask, &r| mask | r.bit())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::*;

    #[test]
    fn a_sent_message_takes_the_chains_stamps_it_lacks_and_marks_its_own_hop() {
        let mut carried = StageStamps::default();
        carried.mark(crate::Stage::Tick, 1);
        carried.mark(crate::Stage::HumanAction, 4);
        let mut own = StageStamps::default();
        own.mark(crate::Stage::Tick, 2);
        let mut request = AssistRequest {
            stamps: own,
            ..AssistRequest::default()
        }
        .into_message();
        request.stamp_sent(&carried, 9);
        request.set_deadline(99);
        let Message::AssistRequest(r) = &request else {
            unreachable!()
        };
        assert_eq!(
            r.stamps.get(crate::Stage::Tick),
            Some(2),
            "its own stamp wins"
        );
        assert_eq!(r.stamps.get(crate::Stage::HumanAction), Some(4));
        assert_eq!(r.stamps.get(crate::Stage::AssistRequest), Some(9));
        assert_eq!(r.deadline_ns, 99);
        assert_eq!(AssistRequest::from_message(&request), Some(&**r));
        assert_eq!(Command::from_message(&request), None);
        // A command is stamped as it arrives.
        let mut command = Command::default().into_message();
        command.stamp_received(5);
        assert_eq!(
            command
                .stamps()
                .and_then(|s| s.get(crate::Stage::CommandReceived)),
            Some(5)
        );
        // A message without stamps or deadline is left as it is.
        let mut control = ControlUpdate::default().into_message();
        control.stamp_sent(&carried, 9);
        control.stamp_received(9);
        control.set_deadline(99);
        assert_eq!(control, ControlUpdate::default().into_message());
        assert!(control.stamps().is_none());
    }

    #[test]
    fn a_host_waits_for_its_own_ports_and_the_tunnels_not_for_the_other_hosts() {
        let group = GroupOptions {
            recorder: true,
            ..GroupOptions::default()
        };
        let need = |needs: &[Requirement], id: ServiceId| {
            needs
                .iter()
                .find(|n| n.service == id)
                .map(|n| (n.publishers, n.subscribers))
        };
        let one_host = group.readiness();
        let main = group.readiness_on_host(|r| r != Role::Driver);
        let robot = group.readiness_on_host(|r| r == Role::Driver);
        // The tick: the clock here; the driver's subscriber is the tunnel's.
        assert_eq!(
            need(&main, ServiceId::Tick),
            need(&one_host, ServiceId::Tick)
        );
        // The robot's host: the tunnel publishes the tick, the driver takes it.
        assert_eq!(need(&robot, ServiceId::Tick), Some((1, 1)));
        // Observations: published there, every subscriber here.
        assert_eq!(
            need(&main, ServiceId::Observation),
            need(&one_host, ServiceId::Observation)
        );
        // There: the driver and the tunnel's subscriber that carries them here.
        assert_eq!(need(&robot, ServiceId::Observation), Some((1, 1)));
        // The operator's input is nothing to the robot's host.
        assert_eq!(need(&robot, ServiceId::OperatorInput), None);
        assert_eq!(role_mask(&[Role::Clock, Role::Driver]), 0b11);
        assert_eq!(Role::named("ik-blend"), Some(Role::IkBlend));
        assert_eq!(Role::named("driver"), Some(Role::Driver));
        assert_eq!(Role::named("nobody"), None);
    }

    fn full() -> GroupOptions {
        GroupOptions {
            robot_emulator: true,
            recorder: true,
            assist: true,
            console: true,
        }
    }

    #[test]
    fn the_specs_are_in_id_order_and_name_every_service_once() {
        for (i, id) in ServiceId::ALL.iter().enumerate() {
            assert_eq!(*id as usize, i);
            assert_eq!(id.spec().id, *id);
            assert_eq!(id.name(), services::ALL[i], "graph order is services::ALL");
        }
        assert_eq!(ServiceId::ALL.len(), services::ALL.len());
    }

    #[test]
    fn each_service_has_one_topic_whose_type_name_is_its_messages() {
        struct Binding;
        impl TopicVisitor for Binding {
            type Output = (ServiceId, &'static str);
            fn visit<T: Topic>(self) -> Self::Output {
                #[cfg(feature = "ipc")]
                // SAFETY: type_name only returns a static string.
                let name = unsafe { <T as iceoryx2::prelude::ZeroCopySend>::type_name() };
                #[cfg(not(feature = "ipc"))]
                let name = T::SERVICE.spec().type_name;
                (T::SERVICE, name)
            }
        }
        for id in ServiceId::ALL {
            // The type the table gives the service is bound back to it (a
            // type listed for two services would fail here), and its
            // iceoryx2 type name is the spec's.
            let (bound, name) = id.visit(Binding);
            assert_eq!(bound, id);
            assert_eq!(id.spec().type_name, name, "{id}");
        }
    }

    #[test]
    fn every_service_has_one_publisher_and_distinct_existing_subscribers() {
        for id in ServiceId::ALL {
            let spec = id.spec();
            assert!(!spec.publisher.processes().is_empty(), "{id}");
            assert!(!spec.subscribers.is_empty(), "{id}: nobody subscribes");
            assert!(
                spec.publisher.processes().len() <= MAX_PUBLISHERS,
                "{id}: more publishers than a swap needs"
            );
            let processes: usize = spec
                .subscribers
                .iter()
                .map(|s| s.role.processes().len())
                .sum();
            assert!(
                processes <= MAX_SUBSCRIBERS,
                "{id}: {processes} subscribers"
            );
            for (i, s) in spec.subscribers.iter().enumerate() {
                assert!(!s.role.processes().is_empty(), "{id}: {:?}", s.role);
                assert_ne!(s.role, spec.publisher, "{id}: subscribes to itself");
                assert!(
                    spec.subscribers[..i].iter().all(|o| o.role != s.role),
                    "{id}: {} subscribes twice",
                    s.role
                );
                assert!((1..=MAX_BUFFER).contains(&s.buffer), "{id}: {}", s.role);
                assert!(
                    !s.wakes || spec.notifies,
                    "{id}: {} waits for a wake-up that never comes",
                    s.role
                );
            }
        }
    }

    #[test]
    fn processes_and_roles_agree() {
        for p in Process::ALL {
            assert!(p.role().processes().contains(&p), "{p}");
            assert_eq!(
                p.driver_kind().map(Process::driver),
                p.driver_kind().map(|_| p)
            );
        }
        for r in Role::ALL {
            for p in r.processes() {
                assert_eq!(p.role(), r);
            }
        }
        for kind in [DriverKind::Sim, DriverKind::Hardware] {
            assert_eq!(Process::driver(kind).role(), Role::Driver);
            assert_eq!(Process::driver(kind).driver_kind(), Some(kind));
        }
        let mut names: Vec<_> = Process::ALL.iter().map(|p| p.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Process::ALL.len(), "process names are unique");
        let mut role_names: Vec<_> = Role::ALL.iter().map(|r| r.name()).collect();
        role_names.sort_unstable();
        role_names.dedup();
        assert_eq!(role_names.len(), Role::ALL.len(), "role names are unique");
    }

    #[test]
    fn same_tick_messages_flow_forward_and_later_ones_back() {
        for id in ServiceId::ALL {
            let spec = id.spec();
            let Some(first_pub) = spec.publisher.first_step() else {
                continue;
            };
            for s in spec.subscribers {
                let steps: Vec<usize> = s.role.steps().map(|(i, _)| i).collect();
                if steps.is_empty() {
                    assert_eq!(s.flow, Flow::Later, "{id}: {} is outside the loop", s.role);
                    continue;
                }
                match s.flow {
                    Flow::SameTick | Flow::OnDemand => assert!(
                        steps
                            .iter()
                            .any(|&i| spec.publisher.steps().any(|(p, _)| p < i)),
                        "{id}: {} acts before {} published",
                        s.role,
                        spec.publisher
                    ),
                    Flow::Later => assert!(
                        steps[0] < first_pub,
                        "{id}: {} comes after {} in the tick: not a later-tick message",
                        s.role,
                        spec.publisher
                    ),
                }
            }
        }
    }

    #[test]
    fn every_stage_is_woken_by_something() {
        for r in Role::ALL.into_iter().filter(|r| r.is_stage()) {
            assert!(
                ServiceId::ALL
                    .iter()
                    .any(|s| s.spec().subscription(r).is_some_and(|sub| sub.wakes)),
                "{r} would never run"
            );
        }
    }

    #[test]
    fn the_start_order_starts_subscribers_first_and_the_clock_last() {
        let order = full().start_order();
        assert_eq!(
            order,
            [
                Role::Console,
                Role::Robot,
                Role::Recorder,
                Role::IkBlend,
                Role::Assist,
                Role::Operator,
                Role::Driver,
                Role::Clock
            ]
        );
        let pos = |r: Role| order.iter().position(|&o| o == r).expect("in the order");
        for id in ServiceId::ALL {
            let spec = id.spec();
            if !order.contains(&spec.publisher) {
                continue;
            }
            for s in spec.subscribers.iter().filter(|s| order.contains(&s.role)) {
                if s.flow == Flow::SameTick {
                    assert!(pos(s.role) < pos(spec.publisher), "{id}: {}", s.role);
                }
            }
        }
        for (server, client) in EXTERNAL_LINKS {
            assert!(pos(server) < pos(client));
        }
        assert_eq!(stop_order(&full().roles()).first(), Some(&Role::Clock));
    }

    #[test]
    fn the_start_order_of_every_group_holds_each_role_once() {
        for bits in 0..16u8 {
            let options = GroupOptions {
                robot_emulator: bits & 1 != 0,
                recorder: bits & 2 != 0,
                assist: bits & 4 != 0,
                console: bits & 8 != 0,
            };
            let mut order = options.start_order();
            assert_eq!(order.last(), Some(&Role::Clock), "{options:?}");
            assert_eq!(order.len(), options.roles().len(), "{options:?}");
            order.sort();
            order.dedup();
            assert_eq!(order.len(), options.roles().len(), "{options:?}");
        }
        let minimal = GroupOptions::default().start_order();
        assert_eq!(
            minimal,
            [Role::IkBlend, Role::Operator, Role::Driver, Role::Clock]
        );
    }

    #[test]
    fn the_clock_waits_for_every_stage_and_a_running_assist() {
        let need = |options: GroupOptions, id: ServiceId| {
            options
                .readiness()
                .into_iter()
                .find(|r| r.service == id)
                .map(|r| (r.publishers, r.subscribers))
        };
        let with = full();
        let without = GroupOptions::default();
        assert_eq!(need(with, ServiceId::Tick), Some((1, 1)));
        assert_eq!(need(with, ServiceId::Observation), Some((1, 3)));
        assert_eq!(need(without, ServiceId::Observation), Some((1, 2)));
        assert_eq!(need(with, ServiceId::OperatorInput), Some((1, 2)));
        assert_eq!(need(with, ServiceId::HumanAction), Some((1, 1)));
        assert_eq!(need(without, ServiceId::HumanAction), Some((1, 0)));
        assert_eq!(need(with, ServiceId::Command), Some((1, 2)));
        assert_eq!(need(with, ServiceId::CommandReceipt), Some((1, 1)));
        assert_eq!(need(with, ServiceId::EpisodeEvent), Some((1, 2)));
        assert_eq!(need(without, ServiceId::EpisodeEvent), Some((1, 1)));
        // A group that runs the assist waits for it to take requests (a
        // tick decided before it did would be human-only); one that does
        // not never waits for it.
        assert_eq!(need(with, ServiceId::AssistRequest), Some((1, 1)));
        assert_eq!(need(without, ServiceId::AssistRequest), Some((1, 0)));
        assert_eq!(
            need(with, ServiceId::AssistReply),
            None,
            "its replies are on demand"
        );
        assert_eq!(need(without, ServiceId::RecorderStatus), None);
        assert_eq!(need(with, ServiceId::Control), None, "a command's service");
        assert!(!Role::Assist.is_waited_for() && !Role::Launcher.is_waited_for());
    }

    #[test]
    fn the_tick_order_runs_each_stage_after_its_same_tick_inputs() {
        assert_eq!(TICK_ORDER.first().map(|s| s.role()), Some(Role::Clock));
        assert_eq!(TICK_ORDER.last().map(|s| s.role()), Some(Role::Recorder));
        for r in [
            Role::Clock,
            Role::Driver,
            Role::Operator,
            Role::IkBlend,
            Role::Assist,
            Role::Recorder,
        ] {
            assert!(r.is_stage(), "{r}");
        }
        for r in [
            Role::Robot,
            Role::Launcher,
            Role::SetGamma,
            Role::SwapDriver,
            Role::RunControl,
        ] {
            assert!(!r.is_stage(), "{r}");
        }
    }
}
