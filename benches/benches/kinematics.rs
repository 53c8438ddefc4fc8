//! Timings of forward kinematics, the Jacobian and IK solves.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use teleop_kinematics::hand::{
    FINGER_JOINTS, Finger, HandIkConfig, HandTargets, couple, fingertip_jacobian, fingertips,
    solve_hand,
};
use teleop_kinematics::panda::{HOME, clamp_to_limits};
use teleop_kinematics::{IkSolver, forward_kinematics, jacobian, link_frames};

/// A configuration away from HOME so nothing is trivially zero.
const Q: [f64; 7] = [0.3, -0.4, 0.2, -2.0, 0.25, 1.9, 0.4];

fn bench(c: &mut Criterion) {
    c.bench_function("forward_kinematics", |b| {
        b.iter(|| forward_kinematics(black_box(&Q)))
    });
    c.bench_function("link_frames", |b| b.iter(|| link_frames(black_box(&Q))));
    c.bench_function("jacobian", |b| b.iter(|| jacobian(black_box(&Q))));

    let solver = IkSolver::default();

    // Tracking: the target is 1 cm and 0.02 rad away from the seed's pose.
    let seed_pose = forward_kinematics(&Q);
    let track = Isometry3::from_parts(
        (seed_pose.translation.vector + Vector3::new(0.006, -0.005, 0.006)).into(),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.01, 0.012, -0.012)) * seed_pose.rotation,
    );
    let s = solver.solve(&track, &Q);
    println!(
        "tracking: converged {} in {} iterations ({:.1e} m, {:.1e} rad)",
        s.converged, s.iterations, s.position_error, s.orientation_error
    );
    c.bench_function("ik_tracking_1cm", |b| {
        b.iter(|| solver.solve(black_box(&track), black_box(&Q)))
    });

    // Large move: the target configuration is 0.3 rad per joint away.
    let mut q_far = Q;
    for (i, qi) in q_far.iter_mut().enumerate() {
        *qi += if i % 2 == 0 { 0.3 } else { -0.3 };
    }
    clamp_to_limits(&mut q_far);
    let far = forward_kinematics(&q_far);
    let s = solver.solve(&far, &Q);
    println!(
        "far: converged {} in {} iterations ({:.1e} m, {:.1e} rad)",
        s.converged, s.iterations, s.position_error, s.orientation_error
    );
    c.bench_function("ik_far_0.3rad", |b| {
        b.iter(|| solver.solve(black_box(&far), black_box(&Q)))
    });

    // Out of reach: arm nearly stretched (joint 4 on its limit), target 5 cm
    // above its TCP with the same orientation; the solver runs until it stalls.
    let q_stretched = [0.0, 0.0, 0.0, -0.0698, 0.0, 0.0, 0.0];
    let p = forward_kinematics(&q_stretched);
    let unreachable = Isometry3::from_parts(
        (p.translation.vector + Vector3::new(0.0, 0.0, 0.05)).into(),
        p.rotation,
    );
    let s = solver.solve(&unreachable, &q_stretched);
    println!(
        "out of reach: converged {} in {} iterations ({:.1e} m, {:.1e} rad)",
        s.converged, s.iterations, s.position_error, s.orientation_error
    );
    c.bench_function("ik_out_of_reach", |b| {
        b.iter(|| solver.solve(black_box(&unreachable), black_box(&q_stretched)))
    });

    let home_pose = forward_kinematics(&HOME);
    c.bench_function("ik_at_target", |b| {
        b.iter(|| solver.solve(black_box(&home_pose), black_box(&HOME)))
    });
}

/// A half-closed hand: every joint at 40% of its range.
fn hand_q() -> [f64; FINGER_JOINTS] {
    let (lo, hi) = (
        teleop_kinematics::hand::q_min(),
        teleop_kinematics::hand::q_max(),
    );
    let mut q: [f64; FINGER_JOINTS] = core::array::from_fn(|i| lo[i] + 0.4 * (hi[i] - lo[i]));
    couple(&mut q);
    q
}

fn bench_hand(c: &mut Criterion) {
    let q = hand_q();
    let wrist = Isometry3::from_parts(
        Vector3::new(0.4, 0.0, 0.3).into(),
        UnitQuaternion::from_euler_angles(0.2, -0.3, 0.5),
    );
    c.bench_function("hand_fingertips", |b| {
        b.iter(|| fingertips(black_box(&wrist), black_box(&q)))
    });
    c.bench_function("hand_fingertip_jacobian_thumb", |b| {
        b.iter(|| fingertip_jacobian(black_box(&wrist), Finger::Thumb, black_box(&q)))
    });
    let config = HandIkConfig::default();
    // Tracking: every joint of the target 0.03 rad from the start, as a
    // hand tracker's frame-to-frame change.
    let mut goal = q;
    for (i, v) in goal.iter_mut().enumerate() {
        *v += if i % 2 == 0 { 0.03 } else { -0.03 };
    }
    couple(&mut goal);
    let track = HandTargets {
        wrist,
        tips: fingertips(&wrist, &goal),
    };
    let s = solve_hand(&track, &q, &config);
    println!(
        "hand tracking: errors {:?} m in {} iterations",
        s.tip_errors, s.iterations
    );
    c.bench_function("hand_ik_tracking", |b| {
        b.iter(|| solve_hand(black_box(&track), black_box(&q), &config))
    });
    // From the open hand to the half-closed one.
    let open = [0.0; FINGER_JOINTS];
    let close = HandTargets {
        wrist,
        tips: fingertips(&wrist, &q),
    };
    let s = solve_hand(&close, &open, &config);
    println!(
        "hand open -> half closed: errors {:?} m in {} iterations",
        s.tip_errors, s.iterations
    );
    c.bench_function("hand_ik_open_to_half_closed", |b| {
        b.iter(|| solve_hand(black_box(&close), black_box(&open), &config))
    });
}

criterion_group!(benches, bench, bench_hand);
criterion_main!(benches);
