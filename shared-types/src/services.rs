//! Names of the iceoryx2 services of the process graph.
//!
//! Each data service `X` (publish-subscribe) has a companion event service
//! `X` + [`EVENT_SUFFIX`] on which the publisher notifies after each send,
//! so subscribers block on a WaitSet instead of polling. Who publishes and
//! subscribes to each is declared in [`crate::graph`].

/// Suffix of the event service that accompanies each data service.
pub const EVENT_SUFFIX: &str = ".event";

/// [`crate::Tick`], clock -> driver (and recorder, launcher).
pub const TICK: &str = "teleop/tick";
/// [`crate::Observation`], driver -> operator, ik-blend, recorder.
pub const OBSERVATION: &str = "teleop/observation";
/// [`crate::OperatorInput`], operator -> ik-blend, recorder.
pub const OPERATOR_INPUT: &str = "teleop/operator_input";
/// [`crate::HumanAction`], ik-blend -> recorder.
pub const HUMAN_ACTION: &str = "teleop/human_action";
/// [`crate::AssistRequest`], ik-blend -> assist.
pub const ASSIST_REQUEST: &str = "teleop/assist_request";
/// [`crate::AssistReply`], assist -> ik-blend.
pub const ASSIST_REPLY: &str = "teleop/assist_reply";
/// [`crate::Command`], ik-blend -> driver, recorder.
pub const COMMAND: &str = "teleop/command";
/// [`crate::CommandReceipt`], driver -> clock (lockstep), launcher.
pub const COMMAND_RECEIPT: &str = "teleop/command_receipt";
/// [`crate::EpisodeEvent`], driver -> recorder, clock, launcher.
pub const EPISODE_EVENT: &str = "teleop/episode_event";
/// [`crate::RecorderStatus`], recorder -> launcher.
pub const RECORDER_STATUS: &str = "teleop/recorder_status";

/// [`crate::ControlUpdate`], `teleop set-gamma` -> ik-blend, launcher.
pub const CONTROL: &str = "teleop/control";

/// [`crate::DriverSwap`], `teleop swap-driver` -> launcher.
pub const DRIVER_SWAP: &str = "teleop/driver_swap";

/// [`crate::SceneShapes`], driver -> console (once per episode).
pub const SCENE_SHAPES: &str = "teleop/scene_shapes";
/// [`crate::ScenePoses`], driver -> console (at display rate).
pub const SCENE_POSES: &str = "teleop/scene_poses";
/// [`crate::GroupStatus`], launcher -> console (with each status line).
pub const GROUP_STATUS: &str = "teleop/group_status";

/// [`crate::DeviceSample`], console -> operator (the device bridge).
pub const DEVICE_INPUT: &str = "teleop/device_input";

/// [`crate::RunControl`], `teleop control` and the console -> clock,
/// driver, launcher.
pub const RUN_CONTROL: &str = "teleop/run_control";

/// [`crate::HostReady`], each host's launcher -> clock (a group over
/// several hosts).
pub const HOST_READY: &str = "teleop/host_ready";

/// Every data service, in graph order.
pub const ALL: [&str; 18] = [
    TICK,
    OBSERVATION,
    OPERATOR_INPUT,
    HUMAN_ACTION,
    ASSIST_REQUEST,
    ASSIST_REPLY,
    COMMAND,
    COMMAND_RECEIPT,
    EPISODE_EVENT,
    RECORDER_STATUS,
    CONTROL,
    DRIVER_SWAP,
    SCENE_SHAPES,
    SCENE_POSES,
    GROUP_STATUS,
    DEVICE_INPUT,
    RUN_CONTROL,
    HOST_READY,
];

/// The event service that accompanies data service `name`.
pub fn event_of(name: &str) -> String {
    format!("{name}{EVENT_SUFFIX}")
}
