//! Behaviour on a synthetic 2-D task with two separated action modes: the
//! state is constant and the actions cluster around (-0.6, -0.6) and
//! (0.6, 0.6). A short training must learn both modes; shared control must
//! pull a perturbed human action toward the nearer mode.

use std::sync::OnceLock;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use teleop_train::{TrainConfig, TrainedAgent, TrainingPairs, train};

const MODE: f32 = 0.6;
const SPREAD: f32 = 0.05;
const STATE: [f32; 2] = [0.3, -0.2];

fn pairs() -> TrainingPairs {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut p = TrainingPairs::new("synthetic-two-modes", 2, 2);
    for i in 0..1024 {
        let m = if i % 2 == 0 { MODE } else { -MODE };
        let a: Vec<f32> = (0..2)
            .map(|_| m + SPREAD * rng.sample::<f32, _>(StandardNormal))
            .collect();
        p.push(&STATE, &a).unwrap();
    }
    p.episodes = 1;
    p.successes = 1;
    p
}

fn config() -> TrainConfig {
    TrainConfig {
        epochs: 300,
        min_steps: 0,
        batch_size: 256,
        seed: 5,
        ..TrainConfig::default()
    }
}

fn trained() -> &'static TrainedAgent {
    static AGENT: OnceLock<TrainedAgent> = OnceLock::new();
    AGENT.get_or_init(|| {
        let t = train(&pairs(), &config(), |_, _, _| {}).unwrap();
        eprintln!(
            "synthetic training: {} epochs in {:.2} s, loss {:.4} -> {:.4}",
            t.epoch_losses.len(),
            t.elapsed.as_secs_f64(),
            t.epoch_losses[0],
            t.epoch_losses.last().unwrap()
        );
        t
    })
}

fn dist(a: &[f32], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

#[test]
fn training_reduces_loss() {
    let t = trained();
    let first = t.epoch_losses[0];
    let tail = &t.epoch_losses[t.epoch_losses.len() - 10..];
    let last = tail.iter().sum::<f32>() / tail.len() as f32;
    assert!(
        last < first,
        "loss did not drop: first {first}, last {last}"
    );
    assert_eq!(t.agent.meta().training.pairs, 1024);
    assert_eq!(t.agent.meta().training.success_rate, 1.0);
}

#[test]
fn autonomous_sampling_finds_both_modes() {
    let agent = &trained().agent;
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let n = 400;
    let (mut hi, mut lo, mut between) = (0, 0, 0);
    for _ in 0..n {
        let a = agent.autonomous(&STATE, &mut rng).expect("finite sample");
        if dist(&a, [MODE, MODE]) < 0.3 {
            hi += 1;
        } else if dist(&a, [-MODE, -MODE]) < 0.3 {
            lo += 1;
        }
        // Between the modes: the projection on the diagonal is near 0.
        if ((a[0] + a[1]) / 2.0).abs() < 0.3 {
            between += 1;
        }
    }
    eprintln!("autonomous: {hi} near +mode, {lo} near -mode, {between} elsewhere");
    assert!(hi * 5 >= n, "+mode only {hi}/{n}");
    assert!(lo * 5 >= n, "-mode only {lo}/{n}");
    assert!(between * 10 <= n, "{between}/{n} samples between the modes");
}

#[test]
fn shared_control_moves_toward_nearer_mode() {
    let agent = &trained().agent;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let human = [0.45, 0.5];
    let start = dist(&human, [MODE, MODE]);
    let n = 200;
    let mut sum = [0.0f32; 2];
    let mut closer = 0;
    for _ in 0..n {
        let a = agent
            .shared(&STATE, &human, 0.5, &mut rng)
            .expect("finite sample");
        sum[0] += a[0];
        sum[1] += a[1];
        if dist(&a, [MODE, MODE]) < start {
            closer += 1;
        }
    }
    let mean = [sum[0] / n as f32, sum[1] / n as f32];
    let end = dist(&mean, [MODE, MODE]);
    eprintln!("shared gamma 0.5: human {human:?} -> mean {mean:?}; {closer}/{n} closer");
    assert!(
        end < start,
        "mean shared action {mean:?} is not closer than {human:?}"
    );
    assert!(
        closer * 10 >= n * 7,
        "only {closer}/{n} samples moved closer"
    );
}

#[test]
fn gamma_zero_keeps_the_human_action_on_a_trained_model() {
    // k = 0: one denoising step from a barely noised a_h. The change is
    // beta_0 / sqrt(1 - alpha_bar_0) (eps - eps_theta) ~ 0.019 (eps - eps_theta)
    // in normalised units; allow 0.1 (about 5 x the step-0 noise scale), also
    // off the data's support where eps_theta is large.
    let agent = &trained().agent;
    let norm = agent.action_normalizer();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for human in [[0.45f32, 0.5], [-0.1, 0.2], [0.6, -0.6]] {
        let hn = norm.normalize(&human);
        for _ in 0..50 {
            let a = agent.shared(&STATE, &human, 0.0, &mut rng).unwrap();
            let an = norm.normalize(&a);
            for (x, y) in an.iter().zip(&hn) {
                assert!((x - y).abs() < 0.1, "{human:?} -> {a:?}");
            }
        }
    }
}

#[test]
fn fast_path_matches_candle_on_trained_weights() {
    use candle_core::{Device, Tensor};
    let agent = &trained().agent;
    let net = teleop_train::CandleNet::from_weights(agent.weights(), &Device::Cpu).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut worst = 0.0f32;
    for k in 0..50usize {
        let x: Vec<f32> = (0..4).map(|_| rng.random_range(-1.2f32..1.2)).collect();
        let xt = Tensor::from_slice(&x, (1, 4), &Device::Cpu).unwrap();
        let kt = Tensor::from_slice(&[k as u32], 1, &Device::Cpu).unwrap();
        let r = net.forward(&xt, &kt).unwrap().to_vec2::<f32>().unwrap();
        let f = agent.fast_net().eps(&x[..2], k, &x[2..]).unwrap();
        for (a, b) in f.iter().zip(&r[0]) {
            worst = worst.max((a - b).abs());
        }
    }
    assert!(worst < 1e-4, "fast path differs by {worst}");
}

#[test]
fn same_seed_gives_identical_weights() {
    let cfg = TrainConfig {
        epochs: 3,
        ..config()
    };
    let p = pairs();
    let mut seen = Vec::new();
    let a = train(&p, &cfg, |epoch, loss, _| seen.push((epoch, loss))).unwrap();
    assert_eq!(seen.iter().map(|e| e.0).collect::<Vec<_>>(), vec![0, 1, 2]);
    assert_eq!(seen.iter().map(|e| e.1).collect::<Vec<_>>(), a.epoch_losses);
    let b = train(&p, &cfg, |_, _, _| {}).unwrap();
    assert_eq!(a.agent.weights(), b.agent.weights());
    assert_eq!(a.epoch_losses, b.epoch_losses);
    let c = train(&p, &TrainConfig { seed: 6, ..cfg }, |_, _, _| {}).unwrap();
    assert_ne!(a.agent.weights(), c.agent.weights());
}

/// The trained agent with the few-step deterministic sampler.
fn ddim(steps: usize) -> teleop_agent::Agent {
    let mut agent = trained().agent.clone();
    agent.set_sampler(teleop_agent::Sampler::Ddim { steps });
    agent
}

#[test]
fn few_step_ddim_finds_both_modes_from_noise() {
    let agent = ddim(4);
    let mut rng = ChaCha8Rng::seed_from_u64(98);
    let n = 400;
    let (mut hi, mut lo) = (0, 0);
    for _ in 0..n {
        let a = agent.autonomous(&STATE, &mut rng).expect("finite sample");
        if dist(&a, [MODE, MODE]) < 0.3 {
            hi += 1;
        } else if dist(&a, [-MODE, -MODE]) < 0.3 {
            lo += 1;
        }
    }
    eprintln!("ddim-4 autonomous: {hi} near +mode, {lo} near -mode of {n}");
    assert!(hi * 5 >= n && lo * 5 >= n, "+mode {hi}, -mode {lo} of {n}");
    // Four evaluations from pure noise blur a little more than DDPM's 50
    // (measured: 354 of 400 on a mode, DDPM's between-modes share < 10%).
    assert!(
        (hi + lo) * 10 >= n * 8,
        "{} of {n} off both modes",
        n - hi - lo
    );
}

#[test]
fn few_step_ddim_pulls_the_human_action_to_the_nearer_mode_as_ddpm_does() {
    let human = [0.45, 0.5];
    let start = dist(&human, [MODE, MODE]);
    for steps in [1, 2, 4] {
        let agent = ddim(steps);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 200;
        let closer = (0..n)
            .filter(|_| {
                let a = agent.shared(&STATE, &human, 0.5, &mut rng).expect("finite");
                dist(&a, [MODE, MODE]) < start
            })
            .count();
        eprintln!("ddim-{steps} shared gamma 0.5: {closer}/{n} closer to the mode");
        assert!(
            closer * 10 >= n * 7,
            "ddim-{steps}: only {closer}/{n} closer"
        );
    }
}

#[test]
fn a_trained_model_records_its_fit_and_adaptive_gamma_tells_on_mode_from_off_mode() {
    let agent = &trained().agent;
    let fit = agent
        .meta()
        .training
        .fit
        .as_ref()
        .expect("a fit calibration");
    assert_eq!(fit.k, agent.fit_step());
    assert_eq!(fit.pairs, 1024);
    let mut scratch = agent.scratch();
    let d = |a: [f32; 2], scratch: &mut teleop_agent::Scratch| {
        agent
            .fit_distance_into(&STATE, &a, fit.k, scratch)
            .expect("finite")
    };
    let low = fit.percentile(90.0);
    // An action like the demonstrations' (either mode) fits; one off both
    // does not. (The exact midpoint of two symmetric modes reads as
    // fitting: the smoothed density's gradient vanishes there, 0.03
    // against a p90 of 0.05 here. A measure of the gradient cannot see a
    // saddle; see teleop_agent::fit.)
    let on = [
        d([MODE, MODE], &mut scratch),
        d([-MODE, -MODE], &mut scratch),
    ];
    let off = [
        d([MODE, -MODE], &mut scratch),
        d([-MODE, MODE], &mut scratch),
    ];
    eprintln!("fit: p90 {low}, on-mode {on:?}, off-mode {off:?}");
    for v in on {
        assert!(v <= low, "on-mode distance {v} above p90 {low}");
        assert_eq!(teleop_agent::adaptive_gamma(0.75, v, low, 3.0), 0.0);
    }
    for v in off {
        assert!(
            v > 3.0 * low,
            "off-mode distance {v} not above 3 x p90 {low}"
        );
        assert_eq!(teleop_agent::adaptive_gamma(0.75, v, low, 3.0), 0.75);
    }
}
