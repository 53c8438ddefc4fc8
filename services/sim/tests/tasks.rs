//! Every simulated task: its start is seeded inside its square, the same
//! seed and actions give the same episode bit for bit, and the observation
//! the sim computes matches the catalog's layout field by field.

use shared_types::TaskId;
use teleop_kinematics::panda::HOME;
use teleop_sim::tasks::{cube_push, drawer};
use teleop_sim::{CubePush, Drawer, SimConfig, SimTask};

const TASKS: [TaskId; 6] = [
    TaskId::GripperPickPlace,
    TaskId::GripperArticulated,
    TaskId::GripperCubePush,
    TaskId::HandPickPlace,
    TaskId::HandArticulated,
    TaskId::HandToolUse,
];

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn field<'a>(task: TaskId, obs: &'a [f32], name: &str) -> &'a [f32] {
    let f = task
        .spec()
        .observation_field(name)
        .unwrap_or_else(|| panic!("{name}"));
    &obs[f.range()]
}

#[test]
fn the_squares_are_the_catalogs() {
    let side = |t: TaskId| f64::from(t.spec().randomisation_side);
    let close = |a: f64, b: f64| (a - b).abs() < 1e-6;
    assert!(close(
        drawer::RANDOMISATION_SIDE,
        side(TaskId::GripperArticulated)
    ));
    assert!(close(
        cube_push::RANDOMISATION_SIDE,
        side(TaskId::GripperCubePush)
    ));
    assert!(close(
        2.0 * teleop_sim::tasks::pick_place::CUBE_START_HALF_RANGE,
        side(TaskId::GripperPickPlace)
    ));
}

#[test]
fn starts_are_seeded_inside_their_squares() {
    let mut drawers = Vec::new();
    let mut cubes = Vec::new();
    for seed in 0..200u64 {
        let f = drawer::front_for_seed(seed);
        let half = 0.5 * drawer::RANDOMISATION_SIDE;
        assert!((f[0] - drawer::FRONT_NOMINAL[0]).abs() <= half);
        assert!((f[1] - drawer::FRONT_NOMINAL[1]).abs() <= half);
        assert_eq!(f, drawer::front_for_seed(seed), "seeded");
        drawers.push(f);
        let c = cube_push::cube_start_for_seed(seed);
        let half = 0.5 * cube_push::RANDOMISATION_SIDE;
        assert!((c[0] - cube_push::CUBE_NOMINAL_START[0]).abs() <= half);
        assert!((c[1] - cube_push::CUBE_NOMINAL_START[1]).abs() <= half);
        cubes.push(c);
    }
    // They spread over the square, not a corner of it.
    let spread = |v: &[[f64; 3]], i: usize| {
        let (lo, hi) = v.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
            (lo.min(p[i]), hi.max(p[i]))
        });
        hi - lo
    };
    assert!(spread(&drawers, 0) > 0.09 && spread(&drawers, 1) > 0.09);
    assert!(spread(&cubes, 0) > 0.045 && spread(&cubes, 1) > 0.045);
    // The episode's world is built there.
    let mut d = Drawer::new(SimConfig::default()).expect("drawer");
    d.reset(5);
    assert_eq!(d.front_closed(), drawer::front_for_seed(5));
    assert!(d.opening().abs() < 1e-4);
    let mut p = CubePush::new(SimConfig::default()).expect("cube push");
    p.reset(5);
    assert_eq!(p.cube_start(), cube_push::cube_start_for_seed(5));
}

/// A slow sweep of every joint, so contacts and joints have work.
fn run(sim: &mut dyn SimTask, seed: u64, ticks: u64) -> Vec<u32> {
    sim.reset(seed);
    let dim = sim.task().spec().action_dim;
    let mut out = Vec::new();
    for t in 0..ticks {
        let mut action = vec![0.0f32; dim];
        for (i, a) in action.iter_mut().enumerate().take(7) {
            *a = 0.01 * ((t as f32) * 0.1 + i as f32).sin();
        }
        sim.apply_action(&action);
        sim.step();
        out.extend(sim.observation().into_iter().map(f32::to_bits));
        out.extend(sim.robot_state().arm_q().map(f32::to_bits));
    }
    out
}

#[test]
fn the_same_seed_gives_the_same_episode_bit_for_bit() {
    for task in TASKS {
        let mut a = teleop_sim::build(task, SimConfig::default()).expect("sim");
        let mut b = teleop_sim::build(task, SimConfig::default()).expect("sim");
        let ra = run(a.as_mut(), 9, 60);
        assert_eq!(ra, run(b.as_mut(), 9, 60), "{}", task.spec().name);
        assert_ne!(
            ra,
            run(b.as_mut(), 10, 60),
            "{}: seeds differ",
            task.spec().name
        );
    }
}

#[test]
fn every_catalog_task_is_simulated() {
    assert_eq!(TASKS.len(), shared_types::tasks::CATALOG.len());
    for task in TASKS {
        assert!(task.spec().simulated && teleop_sim::build(task, SimConfig::default()).is_ok());
    }
}

#[test]
fn wrong_sized_and_non_finite_actions_are_rejected() {
    for task in TASKS {
        let mut sim = teleop_sim::build(task, SimConfig::default()).expect("sim");
        let dim = task.spec().action_dim;
        assert!(sim.apply_action(&vec![0.0; dim + 1]).rejected);
        assert!(sim.apply_action(&vec![0.0; dim - 1]).rejected);
        let mut nan = vec![0.0; dim];
        nan[2] = f32::NAN;
        assert!(sim.apply_action(&nan).rejected);
        assert!(!sim.apply_action(&vec![0.0; dim]).rejected);
    }
}

#[test]
fn the_drawer_observation_is_the_catalog_layout() {
    let task = TaskId::GripperArticulated;
    let mut sim = Drawer::new(SimConfig::default()).expect("drawer");
    sim.reset(3);
    for _ in 0..5 {
        sim.apply_action(&[0.01, -0.01, 0.0, 0.01, 0.0, 0.0, 0.0]);
        sim.step();
    }
    let obs = sim.observation();
    assert_eq!(obs.len(), task.spec().observation_dim);
    let g = sim.gripper_bodies();
    let h = sim.handle_position();
    for (name, body) in [
        ("handle_from_link7", g.link7),
        ("handle_from_hand", g.hand),
        ("handle_from_left_finger", g.left_finger),
        ("handle_from_right_finger", g.right_finger),
        ("handle_from_tcp", g.tcp),
    ] {
        assert_eq!(field(task, &obs, name), &sub(h, body), "{name}");
    }
    let remaining = field(task, &obs, "remaining_opening")[0];
    assert!((f64::from(remaining) - (drawer::TARGET_OPENING - sim.opening())).abs() < 1e-6);
    // The TCP is the robot state's, the hand's origin its flange.
    let st = sim.robot_state();
    assert_eq!((g.tcp, g.hand), (st.tcp_position, st.flange_position));
    // The gripper is held closed: the action has no gripper value.
    assert!(st.gripper_width < 1e-3, "{}", st.gripper_width);
}

#[test]
fn the_cube_push_observation_is_the_catalog_layout() {
    let task = TaskId::GripperCubePush;
    let mut sim = CubePush::new(SimConfig::default()).expect("cube push");
    sim.reset(4);
    for _ in 0..5 {
        sim.apply_action(&[0.01, 0.01, 0.0, -0.01, 0.0, 0.0, 0.0]);
        sim.step();
    }
    let obs = sim.observation();
    assert_eq!(obs.len(), task.spec().observation_dim);
    let g = sim.gripper_bodies();
    let c = sim.cube_position();
    let target = cube_push::TARGET_POSITION.map(|x| x as f32);
    for (name, body) in [
        ("cube_from_left_finger", g.left_finger),
        ("cube_from_right_finger", g.right_finger),
        ("cube_from_tcp", g.tcp),
    ] {
        assert_eq!(field(task, &obs, name), &sub(c, body), "{name}");
    }
    assert_eq!(field(task, &obs, "flange_position"), &g.hand);
    assert_eq!(field(task, &obs, "flange_orientation"), &g.orientation);
    assert_eq!(field(task, &obs, "target_from_cube"), &sub(target, c));
    assert_eq!(
        field(task, &obs, "target_from_flange"),
        &sub(target, g.hand)
    );
    assert!(sim.robot_state().gripper_width < 1e-3);
}

#[test]
fn every_world_simulates_from_its_first_step_with_the_arm_at_home() {
    for task in &TASKS[..3] {
        let task = *task;
        let mut sim = teleop_sim::build(task, SimConfig::default()).expect("sim");
        sim.reset(1);
        let q0 = sim.robot_state().q;
        for (q, h) in q0.iter().zip(HOME) {
            assert!((f64::from(*q) - h).abs() < 1e-5, "{}", task.spec().name);
        }
        let mut poses = Vec::new();
        sim.snapshot(&mut poses);
        assert!(poses.len() >= 11, "links, fingers and the task's objects");
        assert!(poses.iter().any(|p| p.name == "link7"));
    }
    // The hand starts open at its start pose, every body in the snapshot.
    let mut hand = teleop_sim::build(TaskId::HandPickPlace, SimConfig::default()).expect("sim");
    hand.reset(1);
    assert!(hand.robot_state().joints().iter().all(|q| q.abs() < 1e-5));
    let mut poses = Vec::new();
    hand.snapshot(&mut poses);
    assert_eq!(poses.len(), 1 + 22 + 2, "palm, finger bodies, can, tray");
    assert!(poses.iter().any(|p| p.name == "THJ1") && poses.iter().any(|p| p.name == "can"));
    // Every body is simulated from the first step (the dropped-cube
    // regression is a unit test of pick_place), and a cube at rest on the
    // table stays there.
    let mut sim = CubePush::new(SimConfig::default()).expect("cube push");
    sim.reset(2);
    let z0 = sim.cube_position()[2];
    sim.apply_action(&[0.0; 7]);
    sim.step();
    assert!(sim.physics_world().active_bodies().count() >= 10);
    assert!(
        (sim.cube_position()[2] - z0).abs() < 2e-3,
        "resting cube stays"
    );
}
