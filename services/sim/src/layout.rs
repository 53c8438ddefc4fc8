//! Index ranges of the 27-dim pick-and-place observation
//! ([`crate::PickPlace::observation`]).
//!
//! All entries are world-frame (= robot base frame) vectors in metres:
//! `[0..15]` cube position minus the positions of link7, the hand (flange),
//! the left finger, the right finger and the TCP (3 each, in that order);
//! `[15..18]` left minus right finger; `[18..21]` cube position;
//! `[21..24]` target minus cube; `[24..27]` target minus flange. The target is
//! the container centre at cube-resting height.

use core::ops::Range;

/// Length of the observation vector.
pub const OBS_DIM: usize = 27;
/// Cube minus link7 origin.
pub const CUBE_MINUS_LINK7: Range<usize> = 0..3;
/// Cube minus hand origin (the hand frame sits at the flange).
pub const CUBE_MINUS_HAND: Range<usize> = 3..6;
/// Cube minus left finger body origin.
pub const CUBE_MINUS_LEFT_FINGER: Range<usize> = 6..9;
/// Cube minus right finger body origin.
pub const CUBE_MINUS_RIGHT_FINGER: Range<usize> = 9..12;
/// Cube minus tool centre point.
pub const CUBE_MINUS_TCP: Range<usize> = 12..15;
/// All five "cube minus gripper body" blocks together.
pub const CUBE_MINUS_GRIPPER_BODIES: Range<usize> = 0..15;
/// Left finger origin minus right finger origin.
pub const LEFT_MINUS_RIGHT_FINGER: Range<usize> = 15..18;
/// Cube centre position.
pub const CUBE_POSITION: Range<usize> = 18..21;
/// Target (container centre at cube-resting height) minus cube.
pub const TARGET_MINUS_CUBE: Range<usize> = 21..24;
/// Target minus flange position.
pub const TARGET_MINUS_FLANGE: Range<usize> = 24..27;
