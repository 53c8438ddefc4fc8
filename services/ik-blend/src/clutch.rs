//! Clutched relative motion: the operator's hand displacement and turn
//! between consecutive ticks of one episode, shared by the arm's and the
//! hand's retargeting. A new episode, a tick gap or a tracking jump
//! re-clutches: that tick moves nothing.

use nalgebra::{UnitQuaternion, Vector3};

/// A hand displacement larger than this between two consecutive inputs (m,
/// after scaling) is taken as a tracking jump (re-acquired tracker, a new
/// episode whose input does not carry its index), not as motion: the
/// mapping re-clutches and that tick moves nothing.
pub const CLUTCH_JUMP: f64 = 0.15;

/// A hand turn larger than this between two consecutive inputs (rad) is a
/// tracking jump too (a tracker that flips its frame): no hand turns half
/// a radian in one tick on purpose.
pub const CLUTCH_TURN_JUMP: f64 = 0.5;

/// The hand pose of the last input used, and where it was.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Last {
    episode: u64,
    tick: u64,
    hand: Vector3<f64>,
    turn: UnitQuaternion<f64>,
}

/// The hand's motion of one tick, in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Motion {
    /// The displacement (m).
    pub(crate) translation: Vector3<f64>,
    /// The turn: the hand's orientation now is `rotation * before`.
    pub(crate) rotation: UnitQuaternion<f64>,
}

impl Motion {
    fn none() -> Self {
        Self {
            translation: Vector3::zeros(),
            rotation: UnitQuaternion::identity(),
        }
    }
}

/// The hand's motion since the previous input (see the module docs).
#[derive(Debug, Clone, Default)]
pub(crate) struct Clutch {
    last: Option<Last>,
}

impl Clutch {
    /// Forgets the previous hand pose.
    pub(crate) fn release(&mut self) {
        self.last = None;
    }

    /// The hand's displacement and turn since the previous input,
    /// remembering this pose for the next call. None on the first input,
    /// on a new episode, after a tick gap and on a tracking jump. A `turn`
    /// of None (orientation mapped absolutely) is no turn and no turn jump.
    pub(crate) fn motion(
        &mut self,
        episode: u64,
        tick: u64,
        hand: Vector3<f64>,
        turn: Option<UnitQuaternion<f64>>,
    ) -> Motion {
        let turn = turn.unwrap_or_else(UnitQuaternion::identity);
        // Only the motion between consecutive ticks of one episode counts:
        // after a gap (a missed tick, a restarted operator whose hand
        // starts elsewhere) the mapping re-clutches.
        let motion = match self.last {
            Some(prev) if prev.episode == episode && tick == prev.tick.wrapping_add(1) => {
                let m = Motion {
                    translation: hand - prev.hand,
                    rotation: turn * prev.turn.inverse(),
                };
                Some(m).filter(|m| {
                    m.translation.norm() <= CLUTCH_JUMP && m.rotation.angle() <= CLUTCH_TURN_JUMP
                })
            }
            _ => None,
        };
        self.last = Some(Last {
            episode,
            tick,
            hand,
            turn,
        });
        motion.unwrap_or_else(Motion::none)
    }
}
