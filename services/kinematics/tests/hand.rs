//! The hand's model, forward kinematics, Jacobians and IK.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teleop_kinematics::hand::{
    CHAINS, FINGER_JOINTS, FINGERS, Finger, HandIkConfig, HandTargets, couple, finger_frames,
    fingertip_jacobian, fingertips, joint_at, q_max, q_min, solve_hand,
};

const OPEN: [f64; FINGER_JOINTS] = [0.0; FINGER_JOINTS];

fn some_base() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.4, -0.1, 0.3),
        UnitQuaternion::from_euler_angles(0.3, -0.5, 1.1),
    )
}

/// A random configuration inside the limits, coupled.
fn random_q(rng: &mut ChaCha8Rng) -> [f64; FINGER_JOINTS] {
    let (lo, hi) = (q_min(), q_max());
    let mut q: [f64; FINGER_JOINTS] = core::array::from_fn(|i| rng.random_range(lo[i]..=hi[i]));
    couple(&mut q);
    q
}

#[test]
fn the_layout_is_22_joints_in_five_chains_with_the_reference_ranges() {
    let names: Vec<&str> = (0..FINGER_JOINTS)
        .map(|i| joint_at(i).expect("joint").name)
        .collect();
    assert_eq!(names[..4], ["FFJ4", "FFJ3", "FFJ2", "FFJ1"]);
    assert_eq!(names[12], "LFJ5");
    assert_eq!(names[17..], ["THJ5", "THJ4", "THJ3", "THJ2", "THJ1"]);
    assert!(joint_at(FINGER_JOINTS).is_none());
    let covered: usize = CHAINS.iter().map(|c| c.len).sum();
    assert_eq!(covered, FINGER_JOINTS);
    let (lo, hi) = (q_min(), q_max());
    assert_eq!((lo[1], hi[1]), (-0.262, 1.571)); // FFJ3
    assert_eq!((lo[12], hi[12]), (0.0, 0.785)); // LFJ5
    assert_eq!((lo[18], hi[18]), (0.0, 1.222)); // THJ4
}

#[test]
fn the_open_hand_matches_the_reference_geometry() {
    let tips = fingertips(&Isometry3::identity(), &OPEN);
    // First finger: knuckle (0.033, 0, 0.095) plus 0.045 + 0.025 + 0.026
    // straight up.
    let ff = tips[Finger::First as usize];
    assert!((ff - Point3::new(0.033, 0.0, 0.191)).norm() < 1e-12, "{ff}");
    let mf = tips[Finger::Middle as usize];
    assert!((mf.z - (0.099 + 0.096)).abs() < 1e-12, "{mf}");
    // The little finger's knuckle is 0.0658 beyond its metacarpal.
    let lf = finger_frames(&Isometry3::identity(), Finger::Little, &OPEN);
    let knuckle = lf.frames[1].translation.vector;
    assert!((knuckle - Vector3::new(-0.033, 0.0, 0.0865)).norm() < 1e-12);
    // The thumb points up and out at 45 degrees from its base.
    let th = tips[Finger::Thumb as usize];
    let base = Vector3::new(0.034, -0.0086, 0.029);
    let dir = (th.coords - base).normalize();
    assert!((dir - Vector3::new(1.0, 0.0, 1.0).normalize()).norm() < 1e-12);
}

#[test]
fn flexion_closes_toward_the_palm_and_the_thumb_opposes_the_first_finger() {
    let mut q = OPEN;
    q[1] = 1.0; // FFJ3
    let tip = fingertips(&Isometry3::identity(), &q)[0];
    assert!(tip.y < -0.05, "flexed first fingertip {tip}");
    // Some configuration within the limits brings the thumb's tip within
    // 2 cm of the first finger's: the hand can pinch.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let closest = (0..20_000)
        .map(|_| {
            let q = random_q(&mut rng);
            let t = fingertips(&Isometry3::identity(), &q);
            (t[0] - t[4]).norm()
        })
        .fold(f64::INFINITY, f64::min);
    assert!(
        closest < 0.02,
        "thumb and first finger never closer than {closest} m"
    );
}

#[test]
fn the_base_pose_moves_the_whole_hand_rigidly() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let q = random_q(&mut rng);
    let base = some_base();
    let local = fingertips(&Isometry3::identity(), &q);
    let world = fingertips(&base, &q);
    for (l, w) in local.iter().zip(&world) {
        assert!((base * l - w).norm() < 1e-12);
    }
}

#[test]
fn the_fingertip_jacobian_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let base = some_base();
    for _ in 0..20 {
        let q = random_q(&mut rng);
        for finger in FINGERS {
            let chain = finger.chain();
            let j = fingertip_jacobian(&base, finger, &q);
            for k in 0..chain.len {
                let h = 1e-6;
                let (mut plus, mut minus) = (q, q);
                plus[chain.first + k] += h;
                minus[chain.first + k] -= h;
                let d = (finger_frames(&base, finger, &plus).tip
                    - finger_frames(&base, finger, &minus).tip)
                    / (2.0 * h);
                assert!(
                    (d - j.column(k)).norm() < 1e-7,
                    "{finger:?} joint {k}: {d} vs {}",
                    j.column(k)
                );
            }
            for k in chain.len..5 {
                assert_eq!(j.column(k).norm(), 0.0);
            }
        }
    }
}

#[test]
fn ik_reaches_reachable_fingertips_and_the_wrist() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let config = HandIkConfig::default();
    let mut worst = 0.0f64;
    for _ in 0..200 {
        let goal = random_q(&mut rng);
        let wrist = some_base();
        let targets = HandTargets {
            wrist,
            tips: fingertips(&wrist, &goal),
        };
        // From the open hand, as after a reset.
        let s = solve_hand(&targets, &OPEN, &config);
        assert_eq!(s.base, wrist);
        let reached = fingertips(&s.base, &s.q);
        for ((r, t), err) in reached.iter().zip(&targets.tips).zip(&s.tip_errors) {
            let e = (r - t).norm();
            assert!((e - err).abs() < 1e-9);
            worst = worst.max(e);
        }
        // Within the limits and coupled.
        let (lo, hi) = (q_min(), q_max());
        for i in 0..FINGER_JOINTS {
            assert!(s.q[i] >= lo[i] && s.q[i] <= hi[i]);
        }
        for c in CHAINS.iter().filter(|c| c.coupled) {
            assert_eq!(s.q[c.first + c.len - 1], s.q[c.first + c.len - 2]);
        }
    }
    // Random targets can sit in another branch than the open hand's (a
    // finger bent back at J3, a thumb turned over): the restart from the
    // middle of the ranges must find them too.
    assert!(worst < 1e-3, "worst fingertip error {worst} m");
}

#[test]
fn ik_tracks_small_motions_to_a_tenth_of_a_millimetre() {
    // Tracking as from a hand tracker: each target a small step from the
    // last, solved from the last solution.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let config = HandIkConfig::default();
    let mut goal = random_q(&mut rng);
    let mut q = goal;
    let wrist = some_base();
    for _ in 0..200 {
        for v in goal.iter_mut() {
            *v += rng.random_range(-0.02..0.02);
        }
        couple(&mut goal);
        let targets = HandTargets {
            wrist,
            tips: fingertips(&wrist, &goal),
        };
        let s = solve_hand(&targets, &q, &config);
        assert!(s.converged(1e-4), "errors {:?}", s.tip_errors);
        q = s.q;
    }
}

#[test]
fn unreachable_and_non_finite_targets_fail_gracefully() {
    let config = HandIkConfig::default();
    let wrist = Isometry3::identity();
    let mut tips = fingertips(&wrist, &OPEN);
    // Far beyond the first finger's reach: it stretches toward it, within
    // its limits, and says how far it stayed.
    tips[0] = Point3::new(0.033, -0.3, 0.5);
    tips[1] = Point3::new(f64::NAN, 0.0, 0.0);
    let s = solve_hand(&HandTargets { wrist, tips }, &OPEN, &config);
    assert!(s.tip_errors[0] > 0.3 && s.tip_errors[0].is_finite());
    assert!(s.tip_errors[1].is_nan());
    assert!(s.q.iter().all(|v| v.is_finite()));
    // The middle finger stayed where it was.
    assert_eq!(s.q[4..8], OPEN[4..8]);
    // The others reached their (unchanged) tips at once.
    assert!(s.tip_errors[2..].iter().all(|&e| e < 1e-9));
}

#[test]
fn the_side_grasp_orientation_faces_the_palm_along_x_with_the_thumb_up() {
    let r = teleop_kinematics::hand::side_grasp_orientation();
    let close =
        |a: nalgebra::Vector3<f64>, b: [f64; 3]| (a - nalgebra::Vector3::from(b)).norm() < 1e-12;
    // Palm frame: the palm faces -y, the thumb is toward +x, the fingers along +z.
    assert!(close(r * -nalgebra::Vector3::y(), [1.0, 0.0, 0.0]));
    assert!(close(r * nalgebra::Vector3::x(), [0.0, 0.0, 1.0]));
    assert!(close(r * nalgebra::Vector3::z(), [0.0, -1.0, 0.0]));
}
