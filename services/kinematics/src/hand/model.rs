//! A Shadow-Dexterous-Hand-like model without its arm and wrist joints:
//! 22 finger joints on a 6-DoF floating base (the wrist), with the public
//! joint layout, segment lengths and ranges of `shared/REFERENCE.md`. The
//! axes are this project's own choice (documented per joint).
//!
//! Palm frame (the base's): z along the fingers, x toward the thumb's
//! side (the first finger's knuckle is at +x), the palm facing -y. Every
//! flexion turns about its frame's x axis, positive toward the palm.
//!
//! Joint order (the seed's 22 finger-joint deltas): FFJ4..FFJ1,
//! MFJ4..MFJ1, RFJ4..RFJ1, LFJ5..LFJ1, THJ5..THJ1. As on the real hand,
//! J1 and J2 of the four fingers are coupled (one tendon drives both):
//! here the distal joint J1 follows the middle joint J2 exactly
//! ([`couple`]), so each of those fingers has 3 (little: 4) independent
//! joints.

/// Finger joints of the hand (the wrist's two are left out: the floating
/// base moves the wrist).
pub const FINGER_JOINTS: usize = 22;

/// Fastest finger joint motion commanded (rad/s): the Shadow hand's
/// joints turn about this fast.
pub const FINGER_MAX_SPEED: f64 = 2.0;
/// Fastest wrist (floating base) translation commanded (m/s).
pub const WRIST_MAX_SPEED: f64 = 0.5;
/// Fastest wrist rotation commanded (rad/s).
pub const WRIST_MAX_TURN_SPEED: f64 = 2.0;

/// Largest number of joints in one finger chain (little finger, thumb).
pub const MAX_CHAIN: usize = 5;

/// The five fingers, in the order of the joints and of the fingertips.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Finger {
    /// First (index) finger.
    First,
    /// Middle finger.
    Middle,
    /// Ring finger.
    Ring,
    /// Little finger (with its metacarpal joint J5).
    Little,
    /// Thumb.
    Thumb,
}

/// Every finger, in joint and fingertip order.
pub const FINGERS: [Finger; 5] = [
    Finger::First,
    Finger::Middle,
    Finger::Ring,
    Finger::Little,
    Finger::Thumb,
];

/// One revolute joint of a finger chain. Its frame is reached from the
/// previous joint's frame (the palm's, for a chain's first joint) by
/// `translation`, then a fixed turn of `pre_rotation` (angle, rad) about
/// the unit axis `pre_axis`; the joint then turns about `axis` (a unit
/// vector in its own frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandJoint {
    /// Shadow's name of the joint (e.g. `FFJ3`).
    pub name: &'static str,
    /// Offset from the previous frame (m).
    pub translation: [f64; 3],
    /// Axis of the fixed turn before the joint.
    pub pre_axis: [f64; 3],
    /// Angle of the fixed turn (rad).
    pub pre_rotation: f64,
    /// The joint's axis in its frame.
    pub axis: [f64; 3],
    /// Lower limit (rad).
    pub min: f64,
    /// Upper limit (rad).
    pub max: f64,
}

const X: [f64; 3] = [1.0, 0.0, 0.0];
const Y: [f64; 3] = [0.0, 1.0, 0.0];
const Z: [f64; 3] = [0.0, 0.0, 1.0];

/// Proximal phalanx: knuckle (J3) to middle joint (J2) (m).
pub const PROXIMAL: f64 = 0.045;
/// Middle phalanx: J2 to the distal joint J1 (m).
pub const MIDDLE: f64 = 0.025;
/// Distal phalanx: J1 to the fingertip (m).
pub const DISTAL: f64 = 0.026;
/// Thumb proximal phalanx: THJ3 to THJ2 (m).
pub const THUMB_PROXIMAL: f64 = 0.038;
/// Thumb middle phalanx: THJ2 to THJ1 (m).
pub const THUMB_MIDDLE: f64 = 0.032;
/// Thumb distal phalanx: THJ1 to the tip (m; the reference gives none:
/// the fingers' distal length).
pub const THUMB_DISTAL: f64 = DISTAL;
/// The little finger's knuckle beyond its metacarpal joint (m).
pub const LITTLE_METACARPAL: f64 = 0.0658;

const fn joint(
    name: &'static str,
    translation: [f64; 3],
    axis: [f64; 3],
    min: f64,
    max: f64,
) -> HandJoint {
    HandJoint {
        name,
        translation,
        pre_axis: Z,
        pre_rotation: 0.0,
        axis,
        min,
        max,
    }
}

/// Knuckle abduction J4: about the palm's y axis, positive toward the
/// thumb's side.
const KNUCKLE: (f64, f64) = (-0.349, 0.349);
/// Proximal flexion J3.
const PROXIMAL_RANGE: (f64, f64) = (-0.262, 1.571);
/// Middle and distal flexion J2, J1.
const FLEX: (f64, f64) = (0.0, 1.571);

/// J4..J1 of a finger whose knuckle is at `knuckle` (palm frame, or the
/// metacarpal's frame for the little finger).
const fn finger(names: [&'static str; 4], knuckle: [f64; 3]) -> [HandJoint; 4] {
    [
        joint(names[0], knuckle, Y, KNUCKLE.0, KNUCKLE.1),
        joint(names[1], [0.0; 3], X, PROXIMAL_RANGE.0, PROXIMAL_RANGE.1),
        joint(names[2], [0.0, 0.0, PROXIMAL], X, FLEX.0, FLEX.1),
        joint(names[3], [0.0, 0.0, MIDDLE], X, FLEX.0, FLEX.1),
    ]
}

const FIRST: [HandJoint; 4] = finger(["FFJ4", "FFJ3", "FFJ2", "FFJ1"], [0.033, 0.0, 0.095]);
const MIDDLE_FINGER: [HandJoint; 4] = finger(["MFJ4", "MFJ3", "MFJ2", "MFJ1"], [0.011, 0.0, 0.099]);
const RING: [HandJoint; 4] = finger(["RFJ4", "RFJ3", "RFJ2", "RFJ1"], [-0.011, 0.0, 0.095]);
const LITTLE: [HandJoint; 4] = finger(
    ["LFJ4", "LFJ3", "LFJ2", "LFJ1"],
    [0.0, 0.0, LITTLE_METACARPAL],
);

/// LFJ5, the little finger's metacarpal: about an axis tilted 35 deg from
/// the palm's z toward x, so that it cups the palm (the knuckle moves
/// toward -y).
const LITTLE_METACARPAL_JOINT: HandJoint = joint(
    "LFJ5",
    [-0.033, 0.0, 0.0207],
    [0.573_576_436, 0.0, 0.819_152_044],
    0.0,
    0.785,
);

/// The thumb's base frame is turned 45 deg about the palm's y axis, so its
/// z (the thumb at rest) points up and out toward +x. THJ5 turns the thumb
/// about that direction, THJ4 brings it over the palm (opposition), THJ3
/// and THJ1 flex about x, THJ2 bends it sideways about y.
const THUMB: [HandJoint; 5] = [
    HandJoint {
        name: "THJ5",
        translation: [0.034, -0.0086, 0.029],
        pre_axis: Y,
        pre_rotation: core::f64::consts::FRAC_PI_4,
        axis: Z,
        min: -1.047,
        max: 1.047,
    },
    joint("THJ4", [0.0; 3], X, 0.0, 1.222),
    joint("THJ3", [0.0; 3], X, -0.209, 0.209),
    joint("THJ2", [0.0, 0.0, THUMB_PROXIMAL], Y, -0.698, 0.698),
    joint("THJ1", [0.0, 0.0, THUMB_MIDDLE], X, -0.262, 1.571),
];

/// A finger's chain: its joints from the palm out, where they sit in the
/// 22 finger joints, and its fingertip beyond the last joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chain {
    /// The joints, palm first (`len` of them are used).
    pub joints: [HandJoint; MAX_CHAIN],
    /// Number of joints.
    pub len: usize,
    /// Index of the first joint in the 22 finger joints.
    pub first: usize,
    /// The fingertip from the last joint's frame, along its z (m).
    pub tip: f64,
    /// Whether J1 follows J2 (the four fingers; not the thumb).
    pub coupled: bool,
}

const UNUSED: HandJoint = joint("", [0.0; 3], X, 0.0, 0.0);

const fn four(j: [HandJoint; 4], first: usize) -> Chain {
    Chain {
        joints: [j[0], j[1], j[2], j[3], UNUSED],
        len: 4,
        first,
        tip: DISTAL,
        coupled: true,
    }
}

/// The five chains, in [`FINGERS`] order.
pub const CHAINS: [Chain; 5] = [
    four(FIRST, 0),
    four(MIDDLE_FINGER, 4),
    four(RING, 8),
    Chain {
        joints: [
            LITTLE_METACARPAL_JOINT,
            LITTLE[0],
            LITTLE[1],
            LITTLE[2],
            LITTLE[3],
        ],
        len: 5,
        first: 12,
        tip: DISTAL,
        coupled: true,
    },
    Chain {
        joints: THUMB,
        len: 5,
        first: 17,
        tip: THUMB_DISTAL,
        coupled: false,
    },
];

impl Finger {
    /// The finger's chain.
    pub fn chain(self) -> &'static Chain {
        &CHAINS[self as usize]
    }
}

/// The joint at index `i` of the 22 finger joints, or `None` past them.
pub fn joint_at(i: usize) -> Option<&'static HandJoint> {
    CHAINS
        .iter()
        .find(|c| (c.first..c.first + c.len).contains(&i))
        .map(|c| &c.joints[i - c.first])
}

/// Lower limits of the 22 finger joints (rad).
pub fn q_min() -> [f64; FINGER_JOINTS] {
    core::array::from_fn(|i| joint_at(i).map_or(0.0, |j| j.min))
}

/// Upper limits of the 22 finger joints (rad).
pub fn q_max() -> [f64; FINGER_JOINTS] {
    core::array::from_fn(|i| joint_at(i).map_or(0.0, |j| j.max))
}

/// Clamps `q` into the joint limits and applies the J1 = J2 coupling of
/// the four fingers.
pub fn couple(q: &mut [f64; FINGER_JOINTS]) {
    for (i, v) in q.iter_mut().enumerate() {
        if let Some(j) = joint_at(i) {
            *v = v.clamp(j.min, j.max);
        }
    }
    for c in CHAINS.iter().filter(|c| c.coupled) {
        let j2 = c.first + c.len - 2;
        q[j2 + 1] = q[j2];
    }
}
