//! Forward kinematics of the hand: each finger's joint frames and
//! fingertip, and the fingertip's position Jacobian, from the base (wrist)
//! pose and the 22 finger joints. Stack values only, no allocation.

use nalgebra::{Isometry3, Matrix3x5, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use super::model::{CHAINS, FINGER_JOINTS, FINGERS, Finger, HandJoint, MAX_CHAIN};

/// One finger's frames at a configuration, in the frame the base pose was
/// given in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerFrames {
    /// Each joint's frame after it turned (the phalanx it carries); the
    /// chain's `len` first are used.
    pub frames: [Isometry3<f64>; MAX_CHAIN],
    /// Each joint's axis.
    pub axes: [Vector3<f64>; MAX_CHAIN],
    /// The fingertip (the massless fingertip frame's origin).
    pub tip: Point3<f64>,
}

fn unit(v: [f64; 3]) -> Unit<Vector3<f64>> {
    Unit::new_normalize(Vector3::new(v[0], v[1], v[2]))
}

/// The fixed part of a joint's placement: its translation and pre-turn.
fn placement(j: &HandJoint) -> Isometry3<f64> {
    let t = Translation3::new(j.translation[0], j.translation[1], j.translation[2]);
    let r = UnitQuaternion::from_axis_angle(&unit(j.pre_axis), j.pre_rotation);
    Isometry3::from_parts(t, r)
}

/// The wrist orientation of a side grasp approached along +x: the palm
/// vertical facing +x, the thumb up (+z), the fingers along -y (the hand
/// pick-and-place's working orientation, shared by its simulation and its
/// operator).
pub fn side_grasp_orientation() -> nalgebra::UnitQuaternion<f64> {
    let m = nalgebra::Matrix3::new(0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0);
    nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m))
}

/// The wrist orientation of a hook grasp on a lever in front of the hand:
/// the palm vertical facing +x, the fingers up (+z), the thumb toward +y
/// (the door task's working orientation, shared by its simulation and
/// its operator).
pub fn hook_orientation() -> nalgebra::UnitQuaternion<f64> {
    nalgebra::UnitQuaternion::from_axis_angle(
        &nalgebra::Vector3::z_axis(),
        core::f64::consts::FRAC_PI_2,
    )
}

/// `finger`'s frames with the hand's base at `base` and finger joints `q`.
pub fn finger_frames(
    base: &Isometry3<f64>,
    finger: Finger,
    q: &[f64; FINGER_JOINTS],
) -> FingerFrames {
    let chain = finger.chain();
    let mut frames = [Isometry3::identity(); MAX_CHAIN];
    let mut axes = [Vector3::zeros(); MAX_CHAIN];
    let mut t = *base;
    for (k, j) in chain.joints[..chain.len].iter().enumerate() {
        let placed = t * placement(j);
        let axis = unit(j.axis);
        axes[k] = placed.rotation * axis.into_inner();
        t = placed * UnitQuaternion::from_axis_angle(&axis, q[chain.first + k]);
        frames[k] = t;
    }
    FingerFrames {
        frames,
        axes,
        tip: t * Point3::new(0.0, 0.0, chain.tip),
    }
}

/// The five fingertips ([`FINGERS`] order) with the base at `base`.
pub fn fingertips(base: &Isometry3<f64>, q: &[f64; FINGER_JOINTS]) -> [Point3<f64>; 5] {
    FINGERS.map(|f| finger_frames(base, f, q).tip)
}

/// The fingertip's position Jacobian of `finger` with respect to its
/// chain's joints (column `k` for joint `k` of the chain, zero past its
/// length): `axis_k x (tip - origin_k)`, in the base pose's frame. The
/// coupling is not folded in: column J2 is J2's own.
pub fn fingertip_jacobian(
    base: &Isometry3<f64>,
    finger: Finger,
    q: &[f64; FINGER_JOINTS],
) -> Matrix3x5<f64> {
    jacobian_of(&finger_frames(base, finger, q), CHAINS[finger as usize].len)
}

/// [`fingertip_jacobian`] from frames already computed.
pub(crate) fn jacobian_of(f: &FingerFrames, len: usize) -> Matrix3x5<f64> {
    let mut j = Matrix3x5::zeros();
    for k in 0..len {
        let origin = f.frames[k].translation.vector;
        let col = f.axes[k].cross(&(f.tip.coords - origin));
        j.set_column(k, &col);
    }
    j
}
