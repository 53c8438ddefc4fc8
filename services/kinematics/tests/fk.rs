//! Forward kinematics against hand-derived poses and a naive re-composition
//! of the chain from the model table.

use core::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teleop_kinematics::fk::{FLANGE, HAND, LINK1, LINK7, TCP};
use teleop_kinematics::panda::{
    FLANGE_OFFSET_Z, HAND_YAW, HOME, JOINT_ORIGINS, Q_MAX, Q_MIN, TCP_OFFSET_Z,
};
use teleop_kinematics::{forward_kinematics, link_frames};

fn assert_vec(actual: &Vector3<f64>, expected: [f64; 3], tol: f64, what: &str) {
    let d = (actual - Vector3::from(expected)).amax();
    assert!(
        d < tol,
        "{what}: got {actual:?}, expected {expected:?} (off by {d:e})"
    );
}

fn axes(iso: &Isometry3<f64>) -> [Vector3<f64>; 3] {
    let m = iso.rotation.to_rotation_matrix();
    [
        m.matrix().column(0).into_owned(),
        m.matrix().column(1).into_owned(),
        m.matrix().column(2).into_owned(),
    ]
}

fn random_q(rng: &mut ChaCha8Rng) -> [f64; 7] {
    core::array::from_fn(|i| rng.random_range(Q_MIN[i]..Q_MAX[i]))
}

// q = 0, walking the chain (Rx(a) maps y -> (0, cos a, sin a), z -> (0, -sin a, cos a)):
//   link1: p = (0, 0, 0.333), R = I.
//   link2: R = Rx(-90): x = (1,0,0), y = (0,0,-1), z = (0,1,0); p unchanged.
//   link3: p += -0.316 * y2 = (0,0,0.316) -> (0, 0, 0.649); R = Rx(-90)Rx(90) = I.
//   link4: p += 0.0825 * x3 -> (0.0825, 0, 0.649); R = Rx(90): y = (0,0,1), z = (0,-1,0).
//   link5: p += -0.0825 * x4 + 0.384 * y4 = (-0.0825, 0, 0.384) -> (0, 0, 1.033); R = I.
//   link6: R = Rx(90): z = (0,-1,0); p unchanged.
//   link7: p += 0.088 * x6 -> (0.088, 0, 1.033); R = Rx(180): y = (0,-1,0), z = (0,0,-1).
//   flange: p += 0.107 * z7 -> (0.088, 0, 0.926).
//   hand: Rz(-45) about z7, p unchanged; TCP: p += 0.1034 * z7 -> (0.088, 0, 0.8226).
//   TCP axes: x = Rx(180) (c, s, 0) with c = cos(-45), s = sin(-45) = (c, -s, 0)
//   = (1/sqrt2, 1/sqrt2, 0); y = Rx(180) (-s, c, 0) = (-s, -c, 0) = (1/sqrt2, -1/sqrt2, 0);
//   z = (0, 0, -1): the gripper points straight down.
#[test]
fn zero_configuration_matches_hand_derivation() {
    let f = link_frames(&[0.0; 7]);
    let expected_pos = [
        [0.0, 0.0, 0.333],
        [0.0, 0.0, 0.333],
        [0.0, 0.0, 0.649],
        [0.0825, 0.0, 0.649],
        [0.0, 0.0, 1.033],
        [0.0, 0.0, 1.033],
        [0.088, 0.0, 1.033],
    ];
    let expected_z = [
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, -1.0],
    ];
    for i in LINK1..=LINK7 {
        assert_vec(
            &f[i].translation.vector,
            expected_pos[i],
            1e-12,
            &format!("link{} origin", i + 1),
        );
        assert_vec(
            &axes(&f[i])[2],
            expected_z[i],
            1e-12,
            &format!("link{} z", i + 1),
        );
    }
    assert_vec(
        &f[FLANGE].translation.vector,
        [0.088, 0.0, 0.926],
        1e-12,
        "flange",
    );
    assert_vec(
        &f[HAND].translation.vector,
        [0.088, 0.0, 0.926],
        1e-12,
        "hand",
    );
    let tcp = forward_kinematics(&[0.0; 7]);
    assert_vec(&tcp.translation.vector, [0.088, 0.0, 0.8226], 1e-12, "tcp");
    let [x, y, z] = axes(&tcp);
    assert_vec(&x, [FRAC_1_SQRT_2, FRAC_1_SQRT_2, 0.0], 1e-12, "tcp x");
    assert_vec(&y, [FRAC_1_SQRT_2, -FRAC_1_SQRT_2, 0.0], 1e-12, "tcp y");
    assert_vec(&z, [0.0, 0.0, -1.0], 1e-12, "tcp z");
}

// With q1 = q2 = q3 = q5 = 0 the arm is planar (x-z plane). From the q = 0 walk, the
// link4 frame before its rotation has x = (1,0,0), y = (0,0,1), z = (0,-1,0) at
// (0.0825, 0, 0.649). Turning q4 about z: x4 = (c4, 0, s4), y4 = (-s4, 0, c4), so
//   p5 = p4 - 0.0825 x4 + 0.384 y4
//      = (0.0825 - 0.0825 c4 - 0.384 s4, 0, 0.649 - 0.0825 s4 + 0.384 c4).
// link5 (Rx(-90), q5 = 0): x5 = x4, y5 = -z4 = (0,1,0), z5 = y4.
// link6 before q6 (Rx(90)): x = x4, y = z5 = y4, z = -y5 = (0,-1,0); turning q6 gives,
// with a = q4 + q6: x6 = (cos a, 0, sin a), y6 = (-sin a, 0, cos a), z6 = (0,-1,0).
// link7: p7 = p5 + 0.088 x6; before q7 its axes are x6, z6 = (0,-1,0), -y6; so
// z7 = (sin a, 0, -cos a) and TCP = p7 + (0.107 + 0.1034) z7. About z7 the TCP frame is
// turned by b = q7 + HAND_YAW from (x6, (0,-1,0)): x_tcp = cos b x6 - sin b (0,1,0).
// (At q = 0 this gives (0.088, 0, 0.8226), the pose above.)
// HOME: q4 = -1.5708, q6 = 1.5708 -> a = 0: TCP = p5 + (0.088, 0, -0.2104) with
// c4 = cos(1.5708) ~ -3.67e-6, s4 ~ -1: TCP ~ (0.5545, 0, 0.5211), pointing down,
// x_tcp ~ (cos b, -sin b, 0) with b = -0.7854 - pi/4 ~ -pi/2: ~ (0, 1, 0).
#[test]
fn home_matches_planar_hand_derivation() {
    let (q4, q6, q7) = (HOME[3], HOME[5], HOME[6]);
    let (s4, c4) = q4.sin_cos();
    let a = q4 + q6;
    let b = q7 + HAND_YAW;
    let p5 = Vector3::new(
        0.0825 - 0.0825 * c4 - 0.384 * s4,
        0.0,
        0.649 - 0.0825 * s4 + 0.384 * c4,
    );
    let x6 = Vector3::new(a.cos(), 0.0, a.sin());
    let z7 = Vector3::new(a.sin(), 0.0, -a.cos());
    let tcp = p5 + 0.088 * x6 + (FLANGE_OFFSET_Z + TCP_OFFSET_Z) * z7;
    let x_tcp = b.cos() * x6 - b.sin() * Vector3::y();

    let pose = forward_kinematics(&HOME);
    assert_vec(
        &pose.translation.vector,
        [tcp.x, tcp.y, tcp.z],
        1e-9,
        "home tcp (formula)",
    );
    assert_vec(
        &pose.translation.vector,
        [0.5545, 0.0, 0.5211],
        1e-5,
        "home tcp (numbers)",
    );
    let [x, _, z] = axes(&pose);
    assert_vec(&z, [z7.x, z7.y, z7.z], 1e-9, "home z");
    assert_vec(&z, [0.0, 0.0, -1.0], 1e-6, "home points down");
    assert_vec(&x, [x_tcp.x, x_tcp.y, x_tcp.z], 1e-9, "home x (formula)");
    assert_vec(&x, [0.0, 1.0, 0.0], 1e-5, "home x (numbers)");
}

// The planar formula at a general elbow / wrist angle (q4 = -2.0, q6 = 1.2, q7 = 0.3).
#[test]
fn planar_elbow_pose_matches_hand_derivation() {
    let (q4, q6, q7) = (-2.0_f64, 1.2_f64, 0.3_f64);
    let (s4, c4) = q4.sin_cos();
    let a = q4 + q6;
    let b = q7 + HAND_YAW;
    let p5 = Vector3::new(
        0.0825 - 0.0825 * c4 - 0.384 * s4,
        0.0,
        0.649 - 0.0825 * s4 + 0.384 * c4,
    );
    let x6 = Vector3::new(a.cos(), 0.0, a.sin());
    let z7 = Vector3::new(a.sin(), 0.0, -a.cos());
    let tcp = p5 + 0.088 * x6 + (FLANGE_OFFSET_Z + TCP_OFFSET_Z) * z7;
    let x_tcp = b.cos() * x6 - b.sin() * Vector3::y();
    let pose = forward_kinematics(&[0.0, 0.0, 0.0, q4, 0.0, q6, q7]);
    assert_vec(
        &pose.translation.vector,
        [tcp.x, tcp.y, tcp.z],
        1e-12,
        "tcp",
    );
    let [x, _, z] = axes(&pose);
    assert_vec(&z, [z7.x, z7.y, z7.z], 1e-12, "z");
    assert_vec(&x, [x_tcp.x, x_tcp.y, x_tcp.z], 1e-12, "x");
}

// Joint 1 turns about the base z axis: q1 = pi/2 turns the q = 0 pose by 90 deg about z,
// TCP (0.088, 0, 0.8226) -> (0, 0.088, 0.8226), x (1, 1, 0)/sqrt2 -> (-1, 1, 0)/sqrt2.
#[test]
fn joint1_quarter_turn_rotates_about_base_z() {
    let pose = forward_kinematics(&[FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_vec(&pose.translation.vector, [0.0, 0.088, 0.8226], 1e-12, "tcp");
    let [x, y, z] = axes(&pose);
    assert_vec(&x, [-FRAC_1_SQRT_2, FRAC_1_SQRT_2, 0.0], 1e-12, "x");
    assert_vec(&y, [FRAC_1_SQRT_2, FRAC_1_SQRT_2, 0.0], 1e-12, "y");
    assert_vec(&z, [0.0, 0.0, -1.0], 1e-12, "z");
}

// Joint 2's axis at q = 0 is the base y axis through (0, 0, 0.333). Turning it by t
// rotates the TCP offset (0.088, 0, 0.8226 - 0.333) about +y:
// x = 0.088 cos t + 0.4896 sin t, z = 0.333 - 0.088 sin t + 0.4896 cos t; the tool axis
// (0, 0, -1) becomes (-sin t, 0, -cos t).
#[test]
fn joint2_swings_the_arm_about_base_y() {
    let t = 0.7_f64;
    let (s, c) = t.sin_cos();
    let pose = forward_kinematics(&[0.0, t, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_vec(
        &pose.translation.vector,
        [0.088 * c + 0.4896 * s, 0.0, 0.333 - 0.088 * s + 0.4896 * c],
        1e-12,
        "tcp",
    );
    assert_vec(&axes(&pose)[2], [-s, 0.0, -c], 1e-12, "z");
}

// Joint 7 spins the hand about the tool axis: the TCP stays put, x turns about z7.
#[test]
fn joint7_spins_the_hand_in_place() {
    let t = 1.1_f64;
    let pose = forward_kinematics(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, t]);
    assert_vec(&pose.translation.vector, [0.088, 0.0, 0.8226], 1e-12, "tcp");
    // x = Rx(180) (cos b, sin b, 0) = (cos b, -sin b, 0) with b = t + HAND_YAW.
    let b = t + HAND_YAW;
    assert_vec(&axes(&pose)[0], [b.cos(), -b.sin(), 0.0], 1e-12, "x");
}

/// Re-composes the chain with nalgebra isometries straight from the model table.
fn naive_frames(q: &[f64; 7]) -> Vec<Isometry3<f64>> {
    let mut out = Vec::new();
    let mut t = Isometry3::identity();
    for (i, o) in JOINT_ORIGINS.iter().enumerate() {
        let [x, y, z] = o.translation;
        t = t
            * Translation3::new(x, y, z)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), o.rot_x)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q[i]);
        out.push(t);
    }
    let flange = t * Translation3::new(0.0, 0.0, FLANGE_OFFSET_Z);
    let hand = flange * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), HAND_YAW);
    let tcp = hand * Translation3::new(0.0, 0.0, TCP_OFFSET_Z);
    out.extend([flange, hand, tcp]);
    out
}

#[test]
fn frames_match_naive_composition_at_random_configurations() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..200 {
        let q = random_q(&mut rng);
        let fast = link_frames(&q);
        let naive = naive_frames(&q);
        for (i, (a, b)) in fast.iter().zip(&naive).enumerate() {
            let dp = (a.translation.vector - b.translation.vector).norm();
            let dr = a.rotation.angle_to(&b.rotation);
            assert!(
                dp < 1e-12 && dr < 1e-12,
                "frame {i} at {q:?}: {dp:e} m, {dr:e} rad"
            );
        }
        let tcp = forward_kinematics(&q);
        assert!((tcp.translation.vector - fast[TCP].translation.vector).norm() < 1e-15);
        assert!(tcp.rotation.angle_to(&fast[TCP].rotation) < 1e-12);
    }
}

#[test]
fn non_finite_joints_give_non_finite_pose_without_panicking() {
    let pose = forward_kinematics(&[f64::NAN, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0]);
    assert!(!pose.translation.vector.iter().all(|v| v.is_finite()));
}
