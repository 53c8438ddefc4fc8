//! Damped-least-squares IK: convergence rates, joint limits, singular and
//! out-of-reach targets, non-finite inputs.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teleop_kinematics::panda::{HOME, Q_MAX, Q_MIN, clamp_to_limits};
use teleop_kinematics::{IkConfig, IkSolution, IkSolver, forward_kinematics};

fn random_q(rng: &mut ChaCha8Rng) -> [f64; 7] {
    core::array::from_fn(|i| rng.random_range(Q_MIN[i]..Q_MAX[i]))
}

fn perturbed(rng: &mut ChaCha8Rng, q: &[f64; 7], spread: f64) -> [f64; 7] {
    let mut out: [f64; 7] = core::array::from_fn(|i| q[i] + rng.random_range(-spread..spread));
    clamp_to_limits(&mut out);
    out
}

fn close_enough(s: &IkSolution) -> bool {
    s.position_error < 1e-3 && s.orientation_error < 1e-2
}

/// Every solution: finite, inside the limits, and its reported errors are those
/// of its own configuration.
fn check_solution(s: &IkSolution, target: &Isometry3<f64>) {
    for i in 0..7 {
        assert!(s.q[i].is_finite(), "non-finite q: {s:?}");
        assert!(
            s.q[i] >= Q_MIN[i] && s.q[i] <= Q_MAX[i],
            "joint {i} outside limits: {s:?}"
        );
    }
    let pose = forward_kinematics(&s.q);
    let dp = (target.translation.vector - pose.translation.vector).norm();
    let dr = target.rotation.angle_to(&pose.rotation);
    assert!(
        (dp - s.position_error).abs() < 1e-9,
        "position error misreported: {dp} vs {s:?}"
    );
    assert!(
        (dr - s.orientation_error).abs() < 1e-6,
        "orientation error misreported: {dr} vs {s:?}"
    );
    assert_eq!(
        s.converged,
        s.position_error < 1e-4 && s.orientation_error < 1e-3
    );
}

/// Runs `n` solves to FK(random q) from seeds drawn by `seed_of`; returns the
/// fraction within 1 mm / 0.01 rad and the mean iteration count.
fn success_rate(
    solver: &IkSolver,
    rng_seed: u64,
    n: usize,
    seed_of: impl Fn(&mut ChaCha8Rng, &[f64; 7]) -> [f64; 7],
) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(rng_seed);
    let (mut ok, mut iterations) = (0, 0);
    for _ in 0..n {
        let q_target = random_q(&mut rng);
        let seed = seed_of(&mut rng, &q_target);
        let target = forward_kinematics(&q_target);
        let s = solver.solve(&target, &seed);
        check_solution(&s, &target);
        // Best iterate: never worse than the (clamped) seed in the weighted error.
        let w = solver.config().orientation_weight;
        let seed_pose = forward_kinematics(&seed);
        let seed_cost = (target.translation.vector - seed_pose.translation.vector).norm_squared()
            + (w * target.rotation.angle_to(&seed_pose.rotation)).powi(2);
        let cost = s.position_error.powi(2) + (w * s.orientation_error).powi(2);
        assert!(cost <= seed_cost + 1e-12, "worse than the seed: {s:?}");
        ok += usize::from(close_enough(&s));
        iterations += s.iterations;
    }
    let (rate, mean) = (ok as f64 / n as f64, iterations as f64 / n as f64);
    eprintln!(
        "rng {rng_seed}: {:.1} % within 1 mm / 0.01 rad, {mean:.2} iterations",
        rate * 100.0
    );
    (rate, mean)
}

// Measured with these seeds: 100 % at 0.05 rad per joint (mean 3.6 iterations), 97.6 %
// at 0.5 rad per joint (mean 7.1).
#[test]
fn converges_from_nearby_seeds() {
    let solver = IkSolver::default();
    let (rate, mean_it) = success_rate(&solver, 1, 1000, |rng, q| perturbed(rng, q, 0.05));
    assert!(rate >= 0.99, "tracking-size moves: {rate}");
    assert!(
        mean_it <= 4.0,
        "tracking-size moves took {mean_it} iterations on average"
    );
    let (rate, _) = success_rate(&solver, 2, 1000, |rng, q| perturbed(rng, q, 0.5));
    assert!(rate >= 0.95, "seeds within 0.5 rad per joint: {rate}");
}

// From arbitrary seeds over the whole joint range a local method often ends in
// a joint limit or a different, unreachable-by-descent branch. Measured: about
// 34 % with the default 20 iterations, about 50 % with 100.
#[test]
fn converges_often_enough_from_arbitrary_seeds() {
    let (rate, _) = success_rate(&IkSolver::default(), 3, 1000, |rng, _| random_q(rng));
    assert!(rate >= 0.25, "arbitrary seeds, 20 iterations: {rate}");
    let long = IkSolver::new(IkConfig {
        max_iterations: 100,
        ..IkConfig::default()
    });
    let (rate, _) = success_rate(&long, 4, 1000, |rng, _| random_q(rng));
    assert!(rate >= 0.4, "arbitrary seeds, 100 iterations: {rate}");
}

#[test]
fn seed_at_the_target_returns_it_unchanged() {
    let solver = IkSolver::default();
    let target = forward_kinematics(&HOME);
    let s = solver.solve(&target, &HOME);
    assert_eq!(s.q, HOME);
    assert_eq!(s.iterations, 0);
    assert!(s.converged);
}

#[test]
fn seed_outside_the_limits_is_clamped_and_solved() {
    let solver = IkSolver::default();
    let q_target = [0.2, 0.3, -0.1, -0.2, 0.1, 0.6, 0.4];
    let target = forward_kinematics(&q_target);
    // Joint 4 above its upper limit (-0.0698), joint 1 beyond +2.8973.
    let seed = [3.5, 0.3, -0.1, 0.3, 0.1, 0.6, 0.4];
    let s = solver.solve(&target, &seed);
    check_solution(&s, &target);
    assert!(s.converged, "{s:?}");
}

#[test]
fn targets_needing_a_joint_past_its_limit_stay_inside_the_limits() {
    // Targets from configurations beyond the limits are generally unreachable
    // within them; the result must still respect every limit.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let solver = IkSolver::default();
    for _ in 0..300 {
        let q_out: [f64; 7] =
            core::array::from_fn(|i| rng.random_range(Q_MIN[i] - 0.5..Q_MAX[i] + 0.5));
        let seed = perturbed(&mut rng, &q_out, 0.3);
        let target = forward_kinematics(&q_out);
        check_solution(&solver.solve(&target, &seed), &target);
    }
}

// The arm nearly stretched (joint 4 on its upper limit -0.0698, joints 1, 3, 5 almost
// collinear): a tracked target ramps 1 mm per tick up to 5 cm past the seed pose
// (straight up is beyond reach), then holds. The joints must move smoothly, stay finite
// and inside the limits; once the target holds, the error never grows again (the seed
// is the last result and the solver never returns worse than its seed) and the motion
// dies out.
#[test]
fn stretched_arm_tracking_out_of_reach_is_smooth_and_settles() {
    let solver = IkSolver::default();
    let w = solver.config().orientation_weight;
    let q0 = [0.0, 0.0, 0.0, -0.0698, 0.0, 0.0, 0.0];
    let p0 = forward_kinematics(&q0);
    for dir in [
        Vector3::z(),
        Vector3::x(),
        Vector3::y(),
        Vector3::new(1.0, 1.0, 1.0).normalize(),
    ] {
        let mut q = q0;
        let mut last_cost = f64::INFINITY;
        let mut last = None;
        for tick in 0..200 {
            let offset = (tick as f64 * 0.001).min(0.05);
            let target =
                Isometry3::from_parts((p0.translation.vector + dir * offset).into(), p0.rotation);
            let s = solver.solve(&target, &q);
            check_solution(&s, &target);
            let step =
                s.q.iter()
                    .zip(&q)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
            assert!(
                step < 0.1,
                "jump of {step} rad at tick {tick} towards {dir:?}: {s:?}"
            );
            assert!(
                s.position_error < 0.05 + 1e-9,
                "moved away from {dir:?}: {s:?}"
            );
            let cost = s.position_error.powi(2) + (w * s.orientation_error).powi(2);
            if tick > 50 {
                assert!(
                    cost <= last_cost + 1e-15,
                    "error grew at tick {tick} towards {dir:?}"
                );
            }
            if tick >= 190 {
                assert!(
                    step < 1e-3,
                    "still moving {step} rad at tick {tick} towards {dir:?}"
                );
            }
            last_cost = cost;
            q = s.q;
            last = Some(s);
        }
        let s = last.expect("ran");
        eprintln!(
            "towards {dir:?}: settled at {:.2e} m, {:.2e} rad",
            s.position_error, s.orientation_error
        );
        if dir == Vector3::z() {
            // Really out of reach: the TCP cannot rise 5 cm with this orientation.
            assert!(s.position_error > 0.01, "{s:?}");
        }
    }
}

#[test]
fn far_out_of_reach_target_stays_bounded() {
    let solver = IkSolver::default();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for _ in 0..100 {
        let seed = random_q(&mut rng);
        let dir = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
        .normalize();
        let target = Isometry3::from_parts(
            Translation3::from(dir * 3.0),
            UnitQuaternion::from_scaled_axis(dir * 1.0),
        );
        let s = solver.solve(&target, &seed);
        check_solution(&s, &target);
        assert!(!s.converged);
        // Reach is about 1.2 m from the origin, so at least 1.5 m must remain.
        assert!(s.position_error > 1.5 && s.position_error < 4.5, "{s:?}");
        let step =
            s.q.iter()
                .zip(&seed)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        assert!(step <= 20.0 * 0.2 + 1e-9, "{s:?}");
    }
}

#[test]
fn non_finite_inputs_return_the_clamped_seed() {
    let solver = IkSolver::default();
    let good_target = forward_kinematics(&HOME);
    let seed = [0.1, 0.2, 0.3, -1.0, 0.2, 1.0, 0.1];
    let bad_targets = [
        Isometry3::from_parts(Translation3::new(f64::NAN, 0.0, 0.5), good_target.rotation),
        Isometry3::from_parts(
            Translation3::new(0.3, f64::INFINITY, 0.5),
            good_target.rotation,
        ),
        Isometry3::from_parts(
            good_target.translation,
            UnitQuaternion::new_unchecked(Quaternion::new(f64::NAN, 0.0, 0.0, 0.0)),
        ),
    ];
    for target in &bad_targets {
        let s = solver.solve(target, &seed);
        assert_eq!(s.q, seed);
        assert!(!s.converged);
        assert_eq!(s.iterations, 0);
        assert!(!s.position_error.is_nan() && !s.orientation_error.is_nan());
    }
    // Non-finite seed entries are replaced by HOME's, the rest clamped.
    let bad_seed = [
        f64::NAN,
        0.2,
        f64::INFINITY,
        0.5,
        f64::NEG_INFINITY,
        1.0,
        0.1,
    ];
    for target in bad_targets.iter().chain([&good_target]) {
        let s = solver.solve(target, &bad_seed);
        assert_eq!(s.q, [HOME[0], 0.2, HOME[2], Q_MAX[3], HOME[4], 1.0, 0.1]);
        assert!(!s.converged);
        assert!(!s.position_error.is_nan() && !s.orientation_error.is_nan());
    }
    let s = solver.solve(&good_target, &bad_seed);
    assert!(s.position_error.is_finite() && s.orientation_error.is_finite());
}

#[test]
fn degenerate_configs_do_not_produce_nan() {
    let target = forward_kinematics(&[0.2, 0.3, -0.1, -1.2, 0.1, 1.6, 0.4]);
    let seed = [0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0];
    for config in [
        IkConfig {
            damping: f64::NAN,
            ..IkConfig::default()
        },
        IkConfig {
            damping: 0.0,
            ..IkConfig::default()
        },
        IkConfig {
            orientation_weight: f64::INFINITY,
            ..IkConfig::default()
        },
        IkConfig {
            orientation_weight: 0.0,
            ..IkConfig::default()
        },
        IkConfig {
            max_step: f64::NAN,
            ..IkConfig::default()
        },
        IkConfig {
            max_step: -1.0,
            ..IkConfig::default()
        },
        IkConfig {
            max_iterations: 0,
            ..IkConfig::default()
        },
    ] {
        let s = IkSolver::new(config).solve(&target, &seed);
        check_solution(&s, &target);
    }
}

#[test]
fn default_config_is_as_documented() {
    let c = IkConfig::default();
    assert_eq!(c.max_iterations, 20);
    assert_eq!(c.damping, 0.05);
    assert_eq!(c.position_tolerance, 1e-4);
    assert_eq!(c.orientation_tolerance, 1e-3);
    assert_eq!(c.orientation_weight, 0.5);
    assert_eq!(c.max_step, 0.2);
    assert_eq!(*IkSolver::default().config(), c);
}
