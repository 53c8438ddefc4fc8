//! Stage timestamps carried by every message, so latency is measured from
//! the data itself rather than from a side channel.

#[cfg(feature = "ipc")]
#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

/// One stage of the process graph a message can pass through.
///
/// The discriminant is the index into [`StageStamps::ns`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Stage {
    /// The clock published the tick.
    Tick = 0,
    /// The driver published the observation of the tick.
    Observation = 1,
    /// The operator published its input for the tick.
    OperatorInput = 2,
    /// ik-blend computed the human action `a_h`.
    HumanAction = 3,
    /// ik-blend sent the assist request.
    AssistRequest = 4,
    /// The assist process published its reply.
    AssistReply = 5,
    /// ik-blend published the command.
    Command = 6,
    /// The driver received the command.
    CommandReceived = 7,
}

impl Stage {
    /// Number of stages, the capacity of [`StageStamps`].
    pub const COUNT: usize = 8;

    /// All stages in graph order.
    pub const ALL: [Stage; Self::COUNT] = [
        Stage::Tick,
        Stage::Observation,
        Stage::OperatorInput,
        Stage::HumanAction,
        Stage::AssistRequest,
        Stage::AssistReply,
        Stage::Command,
        Stage::CommandReceived,
    ];

    /// Short snake-case name, used in datasets and reports.
    pub const fn name(self) -> &'static str {
        match self {
            Stage::Tick => "tick",
            Stage::Observation => "observation",
            Stage::OperatorInput => "operator_input",
            Stage::HumanAction => "human_action",
            Stage::AssistRequest => "assist_request",
            Stage::AssistReply => "assist_reply",
            Stage::Command => "command",
            Stage::CommandReceived => "command_received",
        }
    }
}

/// Monotonic timestamps (ns, `CLOCK_MONOTONIC`) of each stage a message
/// passed; 0 means the stage was not passed.
///
/// Layout: `ns: [u64; 8]`, 64 bytes, indexed by [`Stage`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[repr(C)]
pub struct StageStamps {
    /// Nanoseconds per stage, indexed by `Stage as usize`.
    pub ns: [u64; Stage::COUNT],
}

impl StageStamps {
    /// Records `now_ns` for `stage`.
    pub fn mark(&mut self, stage: Stage, now_ns: u64) {
        self.ns[stage as usize] = now_ns;
    }

    /// Takes every stamp of `other` that it lacks (a message carrying
    /// forward the path of the one it answers).
    pub fn fill_from(&mut self, other: &StageStamps) {
        for (mine, theirs) in self.ns.iter_mut().zip(other.ns) {
            if *mine == 0 {
                *mine = theirs;
            }
        }
    }

    /// Records the current monotonic time for `stage`.
    pub fn mark_now(&mut self, stage: Stage) {
        self.mark(stage, monotonic_ns());
    }

    /// The timestamp of `stage`, if it was passed.
    pub fn get(&self, stage: Stage) -> Option<u64> {
        match self.ns[stage as usize] {
            0 => None,
            t => Some(t),
        }
    }

    /// Nanoseconds from `from` to `to`, when both were passed in that order.
    pub fn between(&self, from: Stage, to: Stage) -> Option<u64> {
        let (a, b) = (self.get(from)?, self.get(to)?);
        b.checked_sub(a)
    }
}

/// The current `CLOCK_MONOTONIC` time in nanoseconds.
///
/// Shared by every process on the machine, so stamps from different processes
/// can be subtracted.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec and CLOCK_MONOTONIC exists on
    // every Linux; clock_gettime only writes through the pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    debug_assert_eq!(rc, 0);
    (ts.tv_sec as u64) * 1_000_000_000 + ts.tv_nsec as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn between_needs_both_stages_in_order() {
        let mut s = StageStamps::default();
        assert_eq!(s.between(Stage::Tick, Stage::Command), None);
        s.mark(Stage::Tick, 100);
        s.mark(Stage::Command, 350);
        assert_eq!(s.between(Stage::Tick, Stage::Command), Some(250));
        assert_eq!(s.between(Stage::Command, Stage::Tick), None);
    }

    #[test]
    fn monotonic_clock_advances() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0 && b >= a);
    }
}
