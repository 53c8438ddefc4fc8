//! Training throughput: 100 optimiser steps (batch 64) of the diffusion
//! agent, BC and BC-RNN (T = 10) on synthetic pairs with the gripper
//! pick-and-place dimensions (27 / 8), in the process settings the
//! trainers run with (one matmul thread, freed memory kept). Criterion
//! reports the time of 100 steps; steps per second is 100 over it.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teleop_train::{
    BcConfig, BcRnnConfig, SequencePairs, TrainConfig, TrainingPairs, train, train_bc, train_bc_rnn,
};

/// 6,400 pairs (100 batches of 64) in 64 runs of 100.
fn pairs() -> SequencePairs {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut pairs = TrainingPairs::new("gripper-pick-place", 27, 8);
    let mut runs = Vec::new();
    for r in 0..64 {
        runs.push((r * 100, 100));
        for _ in 0..100 {
            let s: Vec<f32> = (0..27).map(|_| rng.random_range(-1.0..1.0)).collect();
            let a: Vec<f32> = s[..8].iter().map(|v| 0.01 * v).collect();
            pairs.push(&s, &a).expect("pair");
        }
    }
    pairs.episodes = 64;
    SequencePairs { pairs, runs }
}

fn bench(c: &mut Criterion) {
    // SAFETY: before criterion or anything else starts a thread.
    unsafe { teleop_train::process::one_matmul_thread_by_default() };
    let data = pairs();
    let mut g = c.benchmark_group("training-100-steps");
    g.sample_size(10);
    g.bench_function("diffusion", |b| {
        let config = TrainConfig {
            epochs: 1,
            min_steps: 0,
            ..TrainConfig::default()
        };
        b.iter(|| black_box(train(&data.pairs, &config, |_, _, _| {}).expect("train")))
    });
    g.bench_function("bc", |b| {
        let config = BcConfig {
            epochs: 1,
            ..BcConfig::default()
        };
        b.iter(|| black_box(train_bc(&data.pairs, &config, |_, _, _| {}).expect("train")))
    });
    g.bench_function("bc-rnn", |b| {
        // 64 runs of 100 give 5,824 windows of 10: 91 steps.
        let config = BcRnnConfig {
            epochs: 1,
            ..BcRnnConfig::default()
        };
        b.iter(|| black_box(train_bc_rnn(&data, &config, |_, _, _| {}).expect("train")))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
