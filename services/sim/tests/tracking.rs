//! Joint tracking through delta actions and the action safety layer.

use teleop_kinematics::panda::{DOF, HOME, Q_MAX, Q_MIN, QD_MAX};
use teleop_sim::{PickPlace, SimConfig};

fn q_of(sim: &PickPlace) -> [f64; DOF] {
    sim.robot_state().arm_q().map(f64::from)
}

#[test]
fn deltas_toward_a_target_reach_it() {
    for period in [0.05, 0.1, 0.01] {
        let cfg = SimConfig {
            control_period: period,
            ..Default::default()
        };
        let mut sim = PickPlace::new(cfg).unwrap();
        sim.reset(0);
        let offsets = [0.4, 0.3, -0.3, 0.5, 0.4, -0.5, 0.6];
        let target: [f64; DOF] = core::array::from_fn(|i| HOME[i] + offsets[i]);
        let ticks = (2.0 / period) as usize;
        for _ in 0..ticks {
            let q = q_of(&sim);
            let mut a = [0.0f32; 8];
            for i in 0..DOF {
                a[i] = (target[i] - q[i]) as f32;
            }
            let rep = sim.apply_action(&a);
            assert!(!rep.rejected);
            sim.step();
            let q1 = q_of(&sim);
            let qd = sim.robot_state().qd;
            for i in 0..DOF {
                // Mean speed over the tick stays at the limit; the PD motor's
                // transient (velocity step from rest) may briefly exceed it.
                let mean = (q1[i] - q[i]).abs() / period;
                assert!(
                    mean <= QD_MAX[i] * 1.05,
                    "period {period} joint {i} mean speed {mean} over the limit"
                );
                assert!(
                    (qd[i] as f64).abs() <= QD_MAX[i] * 1.2,
                    "joint {i} speed {} over the limit",
                    qd[i]
                );
            }
        }
        let q = q_of(&sim);
        for i in 0..DOF {
            assert!(
                (q[i] - target[i]).abs() < 1e-2,
                "period {period} joint {i}: {} vs {}",
                q[i],
                target[i]
            );
        }
        // Holding (zero deltas) stays put.
        for _ in 0..10 {
            sim.apply_action(&[0.0; 8]);
            sim.step();
        }
        let q2 = q_of(&sim);
        for i in 0..DOF {
            assert!((q2[i] - target[i]).abs() < 1e-2);
        }
    }
}

#[test]
fn huge_delta_is_clamped_to_the_velocity_limit() {
    let cfg = SimConfig {
        control_period: 0.05,
        ..Default::default()
    };
    let mut sim = PickPlace::new(cfg).unwrap();
    sim.reset(0);
    let q0 = q_of(&sim);
    let a = [10.0, -10.0, 10.0, -10.0, 10.0, -10.0, 10.0, 0.0];
    let rep = sim.apply_action(&a);
    assert!(!rep.rejected);
    assert!(rep.clamped);
    assert!(rep.joints_clamped.iter().all(|&c| c));
    assert!(!rep.gripper_clamped);
    for i in 0..DOF {
        let step = QD_MAX[i] * 0.05;
        let want = (q0[i] + step * (a[i] as f64).signum()).clamp(Q_MIN[i], Q_MAX[i]);
        assert!((rep.joint_setpoint[i] - want).abs() < 1e-6, "joint {i}");
    }
    sim.step();
    let q1 = q_of(&sim);
    for i in 0..DOF {
        let moved = (q1[i] - q0[i]).abs();
        let limit = QD_MAX[i] * 0.05;
        let room = if a[i] > 0.0 {
            Q_MAX[i] - q0[i]
        } else {
            q0[i] - Q_MIN[i]
        };
        assert!(moved <= limit * 1.05, "joint {i} moved {moved} > {limit}");
        assert!(
            moved >= 0.9 * limit.min(room),
            "joint {i} barely moved: {moved}"
        );
    }
}

#[test]
fn setpoints_stay_inside_the_joint_limits() {
    let mut sim = PickPlace::new(SimConfig::default()).unwrap();
    sim.reset(0);
    // Joint 4 starts at -1.5708, its upper limit is -0.0698: push it up.
    let mut a = [0.0f32; 8];
    a[3] = 0.2;
    let mut clamped_at_limit = false;
    for _ in 0..40 {
        let rep = sim.apply_action(&a);
        assert!(rep.joint_setpoint[3] <= Q_MAX[3]);
        clamped_at_limit |= rep.joint_setpoint[3] == Q_MAX[3] && rep.joints_clamped[3];
        sim.step();
    }
    assert!(clamped_at_limit);
    let q = q_of(&sim);
    assert!(q[3] <= Q_MAX[3] + 5e-3, "joint 4 at {}", q[3]);
    assert!(q[3] > Q_MAX[3] - 2e-2);
}

#[test]
fn non_finite_action_is_rejected_and_setpoints_held() {
    let mut sim = PickPlace::new(SimConfig::default()).unwrap();
    sim.reset(0);
    let good = [0.05, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0, -0.004];
    let rep = sim.apply_action(&good);
    assert!(!rep.rejected && !rep.clamped);
    let sp = sim.joint_setpoint();
    let wsp = sim.gripper_setpoint();
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        for k in [0, 3, 7] {
            let mut a = [0.01f32; 8];
            a[k] = bad;
            let rep = sim.apply_action(&a);
            assert!(rep.rejected);
            assert_eq!(rep.joint_setpoint, sp);
            assert_eq!(rep.gripper_setpoint, wsp);
            assert_eq!(sim.joint_setpoint(), sp);
            assert_eq!(sim.gripper_setpoint(), wsp);
        }
    }
    // The held setpoints are still tracked.
    for _ in 0..10 {
        sim.step();
    }
    let q = q_of(&sim);
    assert!((q[0] - sp[0]).abs() < 1e-3 && (q[3] - sp[3]).abs() < 1e-3);
    let st = sim.robot_state();
    assert!((st.gripper_width as f64 - wsp).abs() < 1e-3);
    assert!(st.q.iter().all(|x| x.is_finite()));
}

#[test]
fn gripper_delta_is_clamped_and_tracked() {
    let cfg = SimConfig {
        control_period: 0.05,
        ..Default::default()
    };
    let mut sim = PickPlace::new(cfg).unwrap();
    sim.reset(0);
    let mut a = [0.0f32; 8];
    // Opening past the maximum is clamped at 0.08.
    a[7] = 0.004;
    let rep = sim.apply_action(&a);
    assert!((rep.gripper_setpoint - 0.08).abs() < 1e-6 && rep.gripper_clamped);
    a[7] = -1.0;
    let rep = sim.apply_action(&a);
    assert!(rep.gripper_clamped && rep.clamped);
    assert!(!rep.joints_clamped.iter().any(|&c| c));
    assert!((rep.gripper_setpoint - (0.08 - 0.1 * 0.05)).abs() < 1e-6);
    sim.step();
    let w = sim.robot_state().gripper_width as f64;
    assert!((w - 0.075).abs() < 1e-3, "width {w}");
    // Closing all the way on nothing.
    for _ in 0..25 {
        let w = sim.robot_state().gripper_width;
        sim.apply_action(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -w]);
        sim.step();
    }
    let st = sim.robot_state();
    assert!(st.gripper_width < 1e-3, "closed width {}", st.gripper_width);
    assert!((st.finger_positions[0] - st.finger_positions[1]).abs() < 1e-4);
}
