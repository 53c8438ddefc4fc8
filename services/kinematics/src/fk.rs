//! Forward kinematics of the Panda.
//!
//! The chain is evaluated with plain 3x3 rotation matrices and position
//! vectors on the stack: one `sin_cos` per joint, the fixed `rot_x` of every
//! joint origin folded in as exact cosine/sine constants, no heap. The
//! [`Isometry3`] results are converted from those matrices at the end.
//!
//! Frame `i` (for `i` in [`LINK1`]..=[`LINK7`]) is the frame of joint `i + 1`
//! *after* its rotation `q[i]` about the local z axis, so its z axis is the
//! joint axis and its origin lies on that axis.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::panda::{DOF, FLANGE_OFFSET_Z, JOINT_ORIGINS, TCP_OFFSET_Z};

/// Index of the link1 frame (joint 1) in [`link_frames`].
pub const LINK1: usize = 0;
/// Index of the link2 frame (joint 2) in [`link_frames`].
pub const LINK2: usize = 1;
/// Index of the link3 frame (joint 3) in [`link_frames`].
pub const LINK3: usize = 2;
/// Index of the link4 frame (joint 4) in [`link_frames`].
pub const LINK4: usize = 3;
/// Index of the link5 frame (joint 5) in [`link_frames`].
pub const LINK5: usize = 4;
/// Index of the link6 frame (joint 6) in [`link_frames`].
pub const LINK6: usize = 5;
/// Index of the link7 frame (joint 7) in [`link_frames`].
pub const LINK7: usize = 6;
/// Index of the flange frame (link7 moved [`FLANGE_OFFSET_Z`] along z).
pub const FLANGE: usize = 7;
/// Index of the hand frame (flange turned [`HAND_YAW`](crate::panda::HAND_YAW) about z).
pub const HAND: usize = 8;
/// Index of the tool centre point (hand moved [`TCP_OFFSET_Z`] along z).
pub const TCP: usize = 9;
/// Number of frames returned by [`link_frames`].
pub const FRAME_COUNT: usize = 10;

/// `(cos, sin)` of `JOINT_ORIGINS[i].rot_x`, written out exactly (0, +-1) so
/// the right angles introduce no rounding. A unit test checks them against
/// [`JOINT_ORIGINS`].
const ROT_X_COS_SIN: [(f64, f64); DOF] = [
    (1.0, 0.0),
    (0.0, -1.0),
    (0.0, 1.0),
    (0.0, 1.0),
    (0.0, -1.0),
    (0.0, 1.0),
    (0.0, 1.0),
];

/// `(cos, sin)` of [`HAND_YAW`](crate::panda::HAND_YAW) (-45 deg). Checked by a unit test.
const HAND_COS_SIN: (f64, f64) = (
    core::f64::consts::FRAC_1_SQRT_2,
    -core::f64::consts::FRAC_1_SQRT_2,
);

/// The evaluated chain: every joint frame plus the TCP, as matrices.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Chain {
    /// Orientation of the joint frames (after the joint rotation).
    pub rot: [Matrix3<f64>; DOF],
    /// Origin of the joint frames.
    pub pos: [Vector3<f64>; DOF],
    /// Orientation of the hand / TCP frame.
    pub tcp_rot: Matrix3<f64>,
    /// Position of the TCP.
    pub tcp_pos: Vector3<f64>,
}

/// Evaluates the whole chain for `q`.
#[inline]
pub(crate) fn chain(q: &[f64; DOF]) -> Chain {
    let mut rot = [Matrix3::identity(); DOF];
    let mut pos = [Vector3::zeros(); DOF];
    let mut r = Matrix3::identity();
    let mut p = Vector3::zeros();
    for i in 0..DOF {
        let t = JOINT_ORIGINS[i].translation;
        // p_i = p_{i-1} + R_{i-1} t_i
        p += r.column(0) * t[0] + r.column(1) * t[1] + r.column(2) * t[2];
        // R_i = R_{i-1} Rx(alpha_i) Rz(q_i). With the parent's columns
        // (x, y, z): Rx turns them into (x, u, w) with u = ca y + sa z,
        // w = ca z - sa y; Rz(q) then mixes x and u.
        let (ca, sa) = ROT_X_COS_SIN[i];
        let (s, c) = q[i].sin_cos();
        let x = r.column(0).into_owned();
        let y = r.column(1).into_owned();
        let z = r.column(2).into_owned();
        let u = y * ca + z * sa;
        let w = z * ca - y * sa;
        r = Matrix3::from_columns(&[x * c + u * s, u * c - x * s, w]);
        rot[i] = r;
        pos[i] = p;
    }
    // Hand: link7 turned by HAND_YAW about z; the TCP lies on link7's z axis.
    let (c, s) = HAND_COS_SIN;
    let x = r.column(0).into_owned();
    let y = r.column(1).into_owned();
    let z = r.column(2).into_owned();
    let tcp_rot = Matrix3::from_columns(&[x * c + y * s, y * c - x * s, z]);
    let tcp_pos = p + z * (FLANGE_OFFSET_Z + TCP_OFFSET_Z);
    Chain {
        rot,
        pos,
        tcp_rot,
        tcp_pos,
    }
}

/// Converts an (orthonormal) rotation matrix and a position to an isometry.
#[inline]
pub(crate) fn to_isometry(r: &Matrix3<f64>, p: &Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*p),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)),
    )
}

/// Base-to-frame poses of link1..link7, the flange, the hand and the TCP.
///
/// Index with [`LINK1`]..[`LINK7`], [`FLANGE`], [`HAND`] and [`TCP`]. The link
/// frames are the joint frames after the joint rotation `q[i]` about their
/// local z axis. Non-finite joint values give non-finite poses.
pub fn link_frames(q: &[f64; DOF]) -> [Isometry3<f64>; FRAME_COUNT] {
    let ch = chain(q);
    let mut out = [Isometry3::identity(); FRAME_COUNT];
    for ((frame, r), p) in out.iter_mut().zip(&ch.rot).zip(&ch.pos) {
        *frame = to_isometry(r, p);
    }
    let z7 = ch.rot[LINK7].column(2).into_owned();
    let flange_pos = ch.pos[LINK7] + z7 * FLANGE_OFFSET_Z;
    out[FLANGE] = to_isometry(&ch.rot[LINK7], &flange_pos);
    let hand_rot =
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(ch.tcp_rot));
    out[HAND] = Isometry3::from_parts(Translation3::from(flange_pos), hand_rot);
    out[TCP] = Isometry3::from_parts(Translation3::from(ch.tcp_pos), hand_rot);
    out
}

/// Base-to-TCP pose of the arm at joint angles `q` (rad).
///
/// Same as `link_frames(q)[TCP]`, without the intermediate conversions.
/// Non-finite joint values give a non-finite pose.
pub fn forward_kinematics(q: &[f64; DOF]) -> Isometry3<f64> {
    let ch = chain(q);
    to_isometry(&ch.tcp_rot, &ch.tcp_pos)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::HAND_YAW;

    #[test]
    fn exact_cos_sin_tables_match_the_model() {
        for (i, o) in JOINT_ORIGINS.iter().enumerate() {
            let (ca, sa) = ROT_X_COS_SIN[i];
            assert!((ca - o.rot_x.cos()).abs() < 1e-15, "joint {i}");
            assert!((sa - o.rot_x.sin()).abs() < 1e-15, "joint {i}");
        }
        assert!((HAND_COS_SIN.0 - HAND_YAW.cos()).abs() < 1e-15);
        assert!((HAND_COS_SIN.1 - HAND_YAW.sin()).abs() < 1e-15);
    }
}
