//! Cost of one control tick of each simulated task (the physics substeps
//! of one tick) at the rates the pipeline runs, one physics step of each
//! task, plus one ik-blend tick (retargeting, IK, safety) for scale, and
//! one physics step of the free dexterous hand.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use shared_types::OperatorInput;
use shared_types::TaskId;
use teleop_ik_blend::{IkBlend, MeasuredArm, Retargeting, SafetyLimits};
use teleop_kinematics::fk::forward_kinematics;
use teleop_kinematics::panda::HOME;
use teleop_sim::{PickPlace, SimConfig};

const TASKS: [TaskId; 3] = [
    TaskId::GripperPickPlace,
    TaskId::GripperArticulated,
    TaskId::GripperCubePush,
];

/// One physics step (a 240 Hz tick is one 1/240 s step) of each task.
fn physics_step_per_task(c: &mut Criterion) {
    for task in TASKS {
        let config = SimConfig {
            control_period: 1.0 / 240.0,
            ..SimConfig::default()
        };
        let mut sim = teleop_sim::build(task, config).expect("simulated task");
        sim.reset(1);
        let mut action = vec![0.0f32; task.spec().action_dim];
        action[0] = 0.0001;
        let mut n = 0u64;
        c.bench_function(&format!("physics_step_{}", task.spec().name), |b| {
            b.iter(|| {
                n += 1;
                if n.is_multiple_of(4000) {
                    sim.reset(n);
                }
                sim.apply_action(black_box(&action));
                black_box(sim.step())
            })
        });
    }
}

fn sim_ticks(c: &mut Criterion) {
    for hz in [10.0, 20.0, 100.0, 1000.0] {
        let control_period = 1.0 / hz;
        let defaults = SimConfig::default();
        let config = SimConfig {
            control_period,
            physics_dt: defaults.physics_dt.min(control_period),
            ..defaults
        };
        let mut sim = PickPlace::new(config).expect("valid config");
        sim.reset(1);
        // A slow joint motion so the solver has work but the arm stays in range.
        let mut action = [0.0f32; 8];
        action[0] = 0.0005;
        let mut n = 0u64;
        c.bench_function(&format!("sim_tick_{hz}hz"), |b| {
            b.iter(|| {
                n += 1;
                if n.is_multiple_of(2000) {
                    sim.reset(n);
                }
                sim.apply_action(black_box(&action));
                black_box(sim.step())
            })
        });
    }
}

fn sim_reset(c: &mut Criterion) {
    let mut sim = PickPlace::new(SimConfig::default()).expect("valid config");
    let mut seed = 0;
    c.bench_function("sim_reset", |b| {
        b.iter(|| {
            seed += 1;
            sim.reset(black_box(seed));
        })
    });
}

fn ik_blend_tick(c: &mut Criterion) {
    let mut ik_blend = IkBlend::new(
        Retargeting::default(),
        SafetyLimits::for_period(0.05, 0.5, 0.1),
    );
    let arm = MeasuredArm {
        q: HOME.map(|v| v as f32),
        gripper_width: 0.08,
    };
    let mut target = forward_kinematics(&HOME);
    target.translation.vector.z -= 0.01;
    let t = target.translation.vector;
    let q = target.rotation.into_inner();
    let input = OperatorInput {
        wrist_position: [t.x as f32, t.y as f32, t.z as f32],
        wrist_orientation: [q.i as f32, q.j as f32, q.k as f32, q.w as f32],
        grip: 1.0,
        valid: 1,
        ..OperatorInput::default()
    };
    c.bench_function("ik_blend_tick", |b| {
        b.iter(|| ik_blend.tick(black_box(&arm), black_box(&input), 0.0, None))
    });
}

/// One physics step (1/240 s, the hand tasks' solver settings) of the
/// free hand, its fingers moving between an open and a half-closed shape;
/// and one 20 Hz control tick of the hand pick-and-place task.
fn hand_step(c: &mut Criterion) {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use rapier3d::prelude::{PhysicsWorld, Vec3};
    use teleop_kinematics::hand::{FINGER_JOINTS, couple};
    use teleop_sim::hand::SimHand;

    let mut world = PhysicsWorld::new();
    world.gravity = Vec3::new(0.0, 0.0, -9.81);
    world.integration_parameters.dt = 1.0 / 240.0;
    world.integration_parameters.num_solver_iterations = teleop_sim::HAND_SOLVER_ITERATIONS;
    world.integration_parameters.num_internal_pgs_iterations = teleop_sim::HAND_PGS_ITERATIONS;
    let wrist = Isometry3::from_parts(
        Translation3::new(0.45, 0.0, 0.25),
        UnitQuaternion::identity(),
    );
    let hand = SimHand::build(
        &mut world,
        UnitQuaternion::identity(),
        &wrist,
        &[0.0; FINGER_JOINTS],
    )
    .expect("hand");
    let mut closed = [0.8; FINGER_JOINTS];
    couple(&mut closed);
    let open = [0.0; FINGER_JOINTS];
    let mut n = 0u64;
    c.bench_function("physics_step_hand_free", |b| {
        b.iter(|| {
            n += 1;
            if n.is_multiple_of(120) {
                let q = if (n / 120).is_multiple_of(2) {
                    &open
                } else {
                    &closed
                };
                hand.drive(&mut world, &wrist, q);
            }
            world.step();
        })
    });
    let mut sim = teleop_sim::build(
        shared_types::TaskId::HandPickPlace,
        teleop_sim::SimConfig::default(),
    )
    .expect("hand task");
    let mut action = [0.0f32; teleop_sim::HAND_ACTION_DIM];
    let mut t = 0u64;
    c.bench_function("hand_pick_place_tick_20hz", |b| {
        b.iter(|| {
            t += 1;
            // Fingers curl and open, the wrist sways 1 cm.
            let phase = (t % 40) as f32 / 40.0 * core::f32::consts::TAU;
            action[1] = 0.05 * phase.sin();
            action[23] = 0.01 * phase.cos();
            sim.apply_action(&action);
            if sim.step() != teleop_sim::EpisodeStatus::Running {
                sim.reset(t);
            }
        })
    });
}

criterion_group!(
    benches,
    physics_step_per_task,
    sim_ticks,
    sim_reset,
    ik_blend_tick,
    hand_step
);
criterion_main!(benches);
