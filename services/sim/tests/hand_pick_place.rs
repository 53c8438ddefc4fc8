//! The hand pick-and-place task: a scripted operator that aims at the can
//! puts it into the tray; the observation's layout; the seeded start; bad
//! actions.

use nalgebra::Vector3;
use shared_types::TaskId;
use teleop_kinematics::hand::FINGER_JOINTS;
use teleop_sim::tasks::hand_pick_place::{
    CAN_NOMINAL, TRAY_POSITION, can_start_for_seed, side_grasp_orientation,
};
use teleop_sim::{EpisodeStatus, HAND_ACTION_DIM, HandPickPlace, SimConfig, SimTask};

/// The wrap grasp's finger shape: knuckles, then middle joints and thumb.
fn shape(knuckles: f64, middle: f64, thumb: bool) -> [f64; FINGER_JOINTS] {
    let mut q = [0.0; FINGER_JOINTS];
    for j in [1, 5, 9, 14] {
        q[j] = knuckles;
    }
    for j in [2, 6, 10, 15] {
        q[j] = middle;
        q[j + 1] = middle;
    }
    if thumb {
        q[18] = 1.0;
        q[21] = 0.6;
    }
    q
}

/// The action that moves the measured hand toward `wrist` and `q`.
fn action_toward(sim: &HandPickPlace, wrist: Vector3<f64>, q: &[f64; FINGER_JOINTS]) -> Vec<f32> {
    let st = sim.robot_state();
    let mut a = vec![0.0f32; HAND_ACTION_DIM];
    for i in 0..FINGER_JOINTS {
        a[i] = (q[i] - f64::from(st.q[i])) as f32;
    }
    // At most 0.15 m/s, as a careful operator moves.
    let p = Vector3::from(st.tcp_position.map(f64::from));
    let step = wrist - p;
    let step = step * (0.15 * 0.05 / step.norm()).min(1.0);
    for k in 0..3 {
        a[22 + k] = step[k] as f32;
    }
    // Hold the grasp orientation.
    let r = sim.hand().wrist(sim.physics_world()).rotation;
    let dw = (side_grasp_orientation() * r.inverse()).scaled_axis();
    for k in 0..3 {
        a[25 + k] = dw[k] as f32;
    }
    a
}

/// A scripted episode aimed at the can's start: waypoints for the wrist
/// relative to the can, each held for its ticks. Returns the outcome.
fn scripted(seed: u64) -> (EpisodeStatus, HandPickPlace) {
    let config = SimConfig {
        control_period: 0.05,
        episode_timeout: 20.0,
        ..SimConfig::default()
    };
    let mut sim = HandPickPlace::new(config).expect("sim");
    sim.reset(seed);
    let can = Vector3::from(sim.can_start());
    let tray = Vector3::from(TRAY_POSITION);
    let grasp = |c: Vector3<f64>, dz: f64| c + Vector3::new(-0.042, 0.06, dz);
    let open = shape(0.0, 0.0, false);
    let knuckles = shape(1.5, 0.0, false);
    let closed = shape(1.5, 0.7, true);
    let above_tray = Vector3::new(tray.x, tray.y, 0.08);
    let plan: [(Vector3<f64>, [f64; FINGER_JOINTS], u32); 9] = [
        (grasp(can, 0.0) + Vector3::new(-0.06, 0.0, 0.0), open, 40),
        (grasp(can, 0.0), open, 20),
        (grasp(can, 0.0), knuckles, 15),
        (grasp(can, 0.0), closed, 20),
        (grasp(can, 0.15), closed, 30),
        (grasp(above_tray, 0.12), closed, 60),
        (grasp(above_tray, 0.0), closed, 30),
        (grasp(above_tray, 0.0), open, 20),
        (
            grasp(above_tray, 0.0) + Vector3::new(-0.08, 0.0, 0.05),
            open,
            40,
        ),
    ];
    for (wrist, q, ticks) in plan {
        for _ in 0..ticks {
            let a = action_toward(&sim, wrist, &q);
            assert!(!sim.apply_action(&a).rejected);
            if sim.step() == EpisodeStatus::Success {
                return (EpisodeStatus::Success, sim);
            }
        }
    }
    (SimTask::status(&sim), sim)
}

#[test]
fn an_operator_aiming_at_the_can_puts_it_into_the_tray() {
    let mut ok = 0;
    for seed in 0..3 {
        let (status, sim) = scripted(seed);
        eprintln!("seed {seed}: {status:?}, can at {:?}", sim.can_position());
        ok += usize::from(status == EpisodeStatus::Success);
    }
    assert_eq!(ok, 3, "{ok} of 3 scripted episodes succeeded");
}

#[test]
fn the_observation_has_the_catalog_layout() {
    let mut sim = HandPickPlace::new(SimConfig::default()).expect("sim");
    sim.reset(4);
    let spec = TaskId::HandPickPlace.spec();
    let obs = sim.observation();
    assert_eq!(obs.len(), spec.observation_dim);
    let field = |n: &str| &obs[spec.observation_field(n).expect(n).range()];
    let tips = sim.hand().fingertips(sim.physics_world());
    for (k, tip) in tips.iter().enumerate() {
        for (i, v) in tip.iter().enumerate() {
            assert!((f64::from(field("fingertips")[3 * k + i]) - v).abs() < 1e-6);
        }
    }
    assert_eq!(field("wrist_position"), &sim.robot_state().tcp_position[..]);
    assert_eq!(field("object_position"), &sim.can_position()[..]);
    assert_eq!(
        field("container_position"),
        &TRAY_POSITION.map(|v| v as f32)[..]
    );
    assert_eq!(sim.robot_state().joint_count, FINGER_JOINTS);
}

#[test]
fn the_can_starts_inside_its_square_from_the_seed() {
    let half = 0.5 * f64::from(TaskId::HandPickPlace.spec().randomisation_side);
    let starts: Vec<[f64; 3]> = (0..200).map(can_start_for_seed).collect();
    for s in &starts {
        assert!((s[0] - CAN_NOMINAL[0]).abs() <= half && (s[1] - CAN_NOMINAL[1]).abs() <= half);
    }
    let spread = |k: usize| {
        let v: Vec<f64> = starts.iter().map(|s| s[k]).collect();
        v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
    };
    assert!(spread(0) > 1.6 * half && spread(1) > 1.6 * half);
    let mut sim = HandPickPlace::new(SimConfig::default()).expect("sim");
    sim.reset(17);
    assert_eq!(sim.can_start(), can_start_for_seed(17));
    let c = sim.can_position();
    assert!((f64::from(c[0]) - can_start_for_seed(17)[0]).abs() < 1e-6);
}

#[test]
fn bad_actions_hold_the_hand_and_big_ones_are_clamped() {
    let mut sim = HandPickPlace::new(SimConfig::default()).expect("sim");
    let before = sim.wrist_setpoint();
    assert!(sim.apply_action(&[0.0; 27]).rejected);
    let mut nan = [0.0f32; HAND_ACTION_DIM];
    nan[24] = f32::NAN;
    assert!(sim.apply_action(&nan).rejected);
    assert_eq!(sim.wrist_setpoint(), before);
    // A 1 m wrist jump and a 3 rad finger jump are limited to one tick.
    let mut big = [0.0f32; HAND_ACTION_DIM];
    big[1] = 3.0;
    big[22] = 1.0;
    let rep = sim.apply_action(&big);
    assert!(rep.clamped && !rep.rejected);
    let t = sim.physics_world().integration_parameters.dt as f64 * 12.0;
    let moved = sim.wrist_setpoint().translation.vector - before.translation.vector;
    assert!((moved.norm() - 0.5 * t).abs() < 1e-6, "{}", moved.norm());
    assert!((sim.finger_setpoint()[1] - 2.0 * t).abs() < 1e-6);
}
