//! The observation layout holds what it claims, and the simulated arm
//! agrees with the kinematics crate.

mod common;

use nalgebra::{Point3, UnitQuaternion, Vector3};
use teleop_kinematics::fk::{FLANGE, HAND, LINK7, TCP, forward_kinematics, link_frames};
use teleop_kinematics::panda::{DOF, FINGER_BASE_Z, HOME, TCP_OFFSET_Z};
use teleop_sim::layout::*;
use teleop_sim::tasks::pick_place::TARGET_POSITION;
use teleop_sim::{PickPlace, SimConfig};

fn v(a: &[f32]) -> Vector3<f64> {
    Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

fn close(a: &[f32], b: &[f32]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-6)
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn check_layout(sim: &PickPlace) {
    let obs = sim.observation();
    let cube = sim.cube_position();
    let st = sim.robot_state();
    let target = TARGET_POSITION.map(|x| x as f32);
    assert_eq!(&obs[CUBE_POSITION], &cube[..]);
    assert!(close(&obs[TARGET_MINUS_CUBE], &sub(target, cube)));
    assert!(close(
        &obs[TARGET_MINUS_FLANGE],
        &sub(target, st.flange_position)
    ));
    assert!(close(&obs[CUBE_MINUS_TCP], &sub(cube, st.tcp_position)));
    assert!(close(&obs[CUBE_MINUS_HAND], &sub(cube, st.flange_position)));
    // Left minus right finger is the difference of the two cube-minus-finger blocks.
    let l = v(&obs[CUBE_MINUS_LEFT_FINGER]);
    let r = v(&obs[CUBE_MINUS_RIGHT_FINGER]);
    let lr = v(&obs[LEFT_MINUS_RIGHT_FINGER]);
    assert!((lr - (r - l)).norm() < 1e-5);
    // The finger bodies are as far apart as the gripper is open.
    assert!(
        (lr.norm() - st.gripper_width as f64).abs() < 1e-4,
        "{lr:?} vs {}",
        st.gripper_width
    );
    // The fingers straddle the TCP axis: their base midpoint lies on it,
    // TCP_OFFSET_Z - FINGER_BASE_Z behind the TCP.
    let mid_minus_tcp = v(&obs[CUBE_MINUS_TCP]) - (l + r) * 0.5;
    let q = st.tcp_orientation;
    let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[3] as f64,
        q[0] as f64,
        q[1] as f64,
        q[2] as f64,
    ));
    let z = rot * Vector3::z();
    let along = mid_minus_tcp.dot(&z);
    assert!(
        (mid_minus_tcp - z * along).norm() < 1e-4,
        "finger midpoint off the TCP axis"
    );
    assert!(
        (along + (TCP_OFFSET_Z - FINGER_BASE_Z)).abs() < 1e-4,
        "finger bases {along} m along the TCP z"
    );
    assert_eq!(obs.len(), OBS_DIM);
    assert_eq!(TARGET_MINUS_FLANGE.end, OBS_DIM);
}

fn check_against_fk(sim: &PickPlace, tol: f64) {
    let st = sim.robot_state();
    let obs = sim.observation();
    let q: [f64; DOF] = st.arm_q().map(f64::from);
    let frames = link_frames(&q);
    let fk = forward_kinematics(&q);
    let tcp = v(&st.tcp_position);
    assert!(
        (tcp - fk.translation.vector).norm() < tol,
        "TCP {tcp:?} vs FK {:?}",
        fk.translation
    );
    let qs = st.tcp_orientation;
    let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        qs[3] as f64,
        qs[0] as f64,
        qs[1] as f64,
        qs[2] as f64,
    ));
    assert!(
        rot.angle_to(&fk.rotation) < 2e-3,
        "TCP orientation off by {}",
        rot.angle_to(&fk.rotation)
    );
    let cube = v(&sim.cube_position());
    let link7 = cube - v(&obs[CUBE_MINUS_LINK7]);
    assert!((link7 - frames[LINK7].translation.vector).norm() < tol);
    let hand = cube - v(&obs[CUBE_MINUS_HAND]);
    assert!((hand - frames[HAND].translation.vector).norm() < tol);
    assert!((v(&st.flange_position) - frames[FLANGE].translation.vector).norm() < tol);
    let tcp_obs = cube - v(&obs[CUBE_MINUS_TCP]);
    assert!((tcp_obs - frames[TCP].transform_point(&Point3::origin()).coords).norm() < tol);
}

#[test]
fn layout_after_reset() {
    let mut sim = PickPlace::new(SimConfig::default()).unwrap();
    for seed in [0, 7, 123] {
        sim.reset(seed);
        check_layout(&sim);
        let st = sim.robot_state();
        assert_eq!(st.joints(), HOME.map(|x| x as f32));
        assert!(st.qd.iter().all(|&x| x == 0.0));
        assert!((st.gripper_width - 0.08).abs() < 1e-6);
        assert_eq!(st.finger_positions, [0.04, 0.04]);
        let c = sim.cube_start();
        let cube = sim.cube_position();
        for i in 0..3 {
            assert!((cube[i] as f64 - c[i]).abs() < 1e-6);
        }
        check_against_fk(&sim, 2e-3);
        // HOME points the TCP straight down.
        let fk = forward_kinematics(&HOME);
        assert!((fk.rotation * Vector3::z() + Vector3::z()).norm() < 1e-3);
    }
}

#[test]
fn layout_and_fk_agree_after_motion() {
    let mut sim = PickPlace::new(SimConfig::default()).unwrap();
    sim.reset(1);
    let a = [0.05, 0.04, -0.03, 0.06, 0.05, -0.04, 0.08, -0.002];
    for _ in 0..15 {
        sim.apply_action(&a);
        sim.step();
    }
    for _ in 0..10 {
        sim.apply_action(&[0.0; 8]);
        sim.step();
    }
    check_layout(&sim);
    check_against_fk(&sim, 2e-3);
    let st = sim.robot_state();
    assert!((st.q[0] as f64 - HOME[0]).abs() > 0.5, "the arm did move");
}

#[test]
fn target_is_container_centre_at_resting_height() {
    let sim = PickPlace::new(SimConfig::default()).unwrap();
    let c = sim.container_position();
    let t = sim.target_position();
    assert_eq!([c[0], c[1]], [t[0], t[1]]);
    assert!((t[2] as f64 - (0.01 + 0.025)).abs() < 1e-6);
}
