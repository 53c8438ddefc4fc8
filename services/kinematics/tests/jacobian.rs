//! The geometric Jacobian against central finite differences of FK.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teleop_kinematics::panda::{Q_MAX, Q_MIN};
use teleop_kinematics::{forward_kinematics, jacobian};

fn random_q(rng: &mut ChaCha8Rng) -> [f64; 7] {
    core::array::from_fn(|i| rng.random_range(Q_MIN[i]..Q_MAX[i]))
}

#[test]
fn jacobian_matches_central_differences_at_random_configurations() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let h = 1e-6;
    for _ in 0..200 {
        let q = random_q(&mut rng);
        let j = jacobian(&q);
        for i in 0..7 {
            let (mut qp, mut qm) = (q, q);
            qp[i] += h;
            qm[i] -= h;
            let (tp, tm) = (forward_kinematics(&qp), forward_kinematics(&qm));
            let lin = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            // R(q+h) R(q-h)^T = exp(2h [w]x) in the base frame.
            let ang = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
            let col = j.column(i);
            let jl = Vector3::new(col[0], col[1], col[2]);
            let ja = Vector3::new(col[3], col[4], col[5]);
            assert!(
                (jl - lin).amax() < 1e-6,
                "linear col {i} at {q:?}: {jl:?} vs {lin:?}"
            );
            assert!(
                (ja - ang).amax() < 1e-6,
                "angular col {i} at {q:?}: {ja:?} vs {ang:?}"
            );
        }
    }
}

// At q = 0 the axes of joints 1, 3 and 5 all lie on the base z axis (see the q = 0 walk
// in tests/fk.rs), so their columns coincide: [z x (p_tcp - p); z] with z = (0, 0, 1)
// and p_tcp - p = (0.088, 0, *) gives (0, 0.088, 0, 0, 0, 1). Joint 7's axis is
// (0, 0, -1) through the TCP: column (0, 0, 0, 0, 0, -1).
#[test]
fn jacobian_at_zero_shows_the_collinear_axes() {
    let j = jacobian(&[0.0; 7]);
    for i in [0, 2, 4] {
        let col: Vec<f64> = j.column(i).iter().copied().collect();
        let expected = [0.0, 0.088, 0.0, 0.0, 0.0, 1.0];
        for (a, b) in col.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12, "column {i}: {col:?}");
        }
    }
    let col7: Vec<f64> = j.column(6).iter().copied().collect();
    for (a, b) in col7.iter().zip([0.0, 0.0, 0.0, 0.0, 0.0, -1.0]) {
        assert!((a - b).abs() < 1e-12, "column 7: {col7:?}");
    }
    // Rank deficient: the smallest singular value vanishes.
    assert!(j.singular_values().min() < 1e-9);
}
