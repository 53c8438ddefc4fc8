//! A person operates: the device bridge ([`DeviceBridge`]) checks what the
//! devices send and turns it into the operator's input each tick, and the
//! process loop (`teleop_processes::loops::device_bridge`) feeds it from the console (the
//! device-input service) and from external trackers over UDP ([`wire`]).

mod bridge;
pub mod wire;

pub use bridge::{
    BridgeCounters, DeviceBridge, DeviceDrop, MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED, MAX_POSE_SPEED,
    MAX_SAMPLES_PER_SECOND, OWNER_TIMEOUT_NS, STALE_NS, WORKSPACE,
};
