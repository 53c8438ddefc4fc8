//! Forward diffusion statistics and gamma-0 behaviour on an untrained model.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use shared_types::TaskId;
use teleop_agent::{Agent, AgentMeta, NoiseSchedule, Normalizer, TrainingSummary, Weights};

/// An untrained agent for `task` with action / state ranges `[-1, 1]`.
fn untrained(task: TaskId, seed: u64) -> Agent {
    let spec = task.spec();
    let (s, a) = (spec.observation_dim, spec.action_dim);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let w = Weights::init(a, s, 128, 50, &mut rng);
    let meta = AgentMeta {
        task: spec.name.to_string(),
        state_dim: s,
        action_dim: a,
        hidden: 128,
        steps: 50,
        beta_min: 1e-4,
        beta_max: 0.1,
        noise_ratio: 0.1,
        training: TrainingSummary::default(),
        horizon: 1,
        previous_action: false,
        relative_positions: Vec::new(),
    };
    let sn = Normalizer::from_bounds(vec![-1.0; s], vec![1.0; s]).unwrap();
    let an = Normalizer::from_bounds(vec![-1.0; a], vec![1.0; a]).unwrap();
    Agent::new(meta, w, sn, an).unwrap()
}

#[test]
fn forward_diffusion_moments_match_the_schedule() {
    let agent = untrained(TaskId::GripperArticulated, 1);
    let sched = NoiseSchedule::paper();
    let a0 = [0.8f32, -0.5, 0.0, 0.3, -0.9, 0.1, 0.6];
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let n = 40_000;
    for k in [0usize, 12, 24, 36, 49] {
        let mut sum = [0.0f64; 7];
        let mut sq = [0.0f64; 7];
        let mut x = [0.0f32; 7];
        for _ in 0..n {
            x.copy_from_slice(&a0);
            agent.forward_diffuse(&mut x, k, &mut rng);
            for j in 0..7 {
                sum[j] += f64::from(x[j]);
                sq[j] += f64::from(x[j]) * f64::from(x[j]);
            }
        }
        let ab = sched.alpha_bars[k];
        let var_expected = 1.0 - ab;
        for j in 0..7 {
            let mean = sum[j] / n as f64;
            let var = sq[j] / n as f64 - mean * mean;
            let mean_expected = ab.sqrt() * f64::from(a0[j]);
            // Standard errors: sqrt(var / n) for the mean, var sqrt(2 / n) for the variance.
            let se_mean = (var_expected / n as f64).sqrt();
            let se_var = var_expected * (2.0 / n as f64).sqrt();
            assert!(
                (mean - mean_expected).abs() < 5.0 * se_mean,
                "k {k} dim {j}: mean {mean} vs {mean_expected}"
            );
            assert!(
                (var - var_expected).abs() < 5.0 * se_var,
                "k {k} dim {j}: var {var} vs {var_expected}"
            );
        }
    }
}

#[test]
fn gamma_zero_stays_near_the_human_action_untrained() {
    // One denoising step from k = 0: the change is at most
    // beta_0 / sqrt(1 - alpha_bar_0) |eps - eps_theta| ~ 0.019 |eps - eps_theta|.
    let agent = untrained(TaskId::GripperArticulated, 3);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let state = [0.1f32; 16];
    let human = [0.5f32, -0.5, 0.2, 0.0, -0.3, 0.9, -0.9];
    for _ in 0..200 {
        let a = agent.shared(&state, &human, 0.0, &mut rng).unwrap();
        for (x, h) in a.iter().zip(&human) {
            assert!((x - h).abs() < 0.1, "{a:?} vs {human:?}");
        }
    }
}

#[test]
fn larger_gamma_moves_further() {
    let agent = untrained(TaskId::GripperArticulated, 5);
    let state = [0.0f32; 16];
    let human = [0.5f32; 7];
    let mean_dev = |gamma: f32| {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let mut total = 0.0;
        for _ in 0..100 {
            let a = agent.shared(&state, &human, gamma, &mut rng).unwrap();
            total += a
                .iter()
                .zip(&human)
                .map(|(x, h)| (x - h).abs())
                .sum::<f32>();
        }
        total / 100.0
    };
    assert!(mean_dev(0.0) < mean_dev(0.5));
}

#[test]
fn bad_inputs_give_none_not_nan() {
    let agent = untrained(TaskId::GripperArticulated, 7);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let state = [0.0f32; 16];
    let human = [0.0f32; 7];
    assert!(agent.shared(&state[..15], &human, 0.5, &mut rng).is_none());
    assert!(agent.shared(&state, &human[..6], 0.5, &mut rng).is_none());
    let mut bad = state;
    bad[3] = f32::NAN;
    assert!(agent.shared(&bad, &human, 0.5, &mut rng).is_none());
    assert!(agent.autonomous(&bad, &mut rng).is_none());
    let mut bad_h = human;
    bad_h[0] = f32::INFINITY;
    assert!(agent.shared(&state, &bad_h, 0.5, &mut rng).is_none());
    // A NaN gamma is pure human control, not a NaN action.
    let a = agent.shared(&state, &human, f32::NAN, &mut rng).unwrap();
    assert!(a.iter().all(|v| v.is_finite()));
    // Weights that blow up give None.
    let mut w = agent.weights().clone();
    for v in w.biases[3].iter_mut() {
        *v = 1e38;
    }
    let blown = Agent::new(
        agent.meta().clone(),
        w,
        agent.state_normalizer().clone(),
        agent.action_normalizer().clone(),
    )
    .unwrap();
    assert!(blown.autonomous(&state, &mut rng).is_none());
}

#[test]
fn same_rng_seed_same_sample() {
    let agent = untrained(TaskId::GripperPickPlace, 9);
    let state = [0.2f32; 27];
    let human = [0.1f32; 8];
    let a = agent.shared(&state, &human, 0.75, &mut ChaCha8Rng::seed_from_u64(1));
    let b = agent.shared(&state, &human, 0.75, &mut ChaCha8Rng::seed_from_u64(1));
    assert_eq!(a, b);
}
