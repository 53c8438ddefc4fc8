//! Clutched relative motion: the operator's hand displacement between
//! consecutive ticks of one episode, shared by the arm's and the hand's
//! retargeting. A new episode, a tick gap or a tracking jump re-clutches:
//! that tick moves nothing.

use nalgebra::Vector3;

/// A hand displacement larger than this between two consecutive inputs (m,
/// after scaling) is taken as a tracking jump (re-acquired tracker, a new
/// episode whose input does not carry its index), not as motion: the
/// mapping re-clutches and that tick moves nothing.
pub const CLUTCH_JUMP: f64 = 0.15;

/// The hand position of the last input used, and where it was.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Last {
    episode: u64,
    tick: u64,
    hand: Vector3<f64>,
}

/// The hand's motion since the previous input (see the module docs).
#[derive(Debug, Clone, Default)]
pub(crate) struct Clutch {
    last: Option<Last>,
}

impl Clutch {
    /// Forgets the previous hand position.
    pub(crate) fn release(&mut self) {
        self.last = None;
    }

    /// The hand's displacement since the previous input, remembering
    /// `hand` for the next call. Zero on the first input, on a new episode,
    /// after a tick gap and on a tracking jump.
    pub(crate) fn motion(&mut self, episode: u64, tick: u64, hand: Vector3<f64>) -> Vector3<f64> {
        // Only the motion between consecutive ticks of one episode counts:
        // after a gap (a missed tick, a restarted operator whose hand
        // starts elsewhere) the mapping re-clutches.
        let motion = match self.last {
            Some(prev) if prev.episode == episode && tick == prev.tick.wrapping_add(1) => {
                Some(hand - prev.hand).filter(|dp| dp.norm() <= CLUTCH_JUMP)
            }
            _ => None,
        };
        self.last = Some(Last {
            episode,
            tick,
            hand,
        });
        motion.unwrap_or_else(Vector3::zeros)
    }
}
