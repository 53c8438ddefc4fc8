//! Sampling latency of the agent: one shared-control sample at gamma 0.25,
//! 0.5, 0.75 and 1, and one autonomous sample; batch 1, one thread, on an
//! untrained network with the gripper pick-and-place dimensions (27 / 8),
//! plus gamma 1 with the hand articulated (32 / 28) and the hand
//! pick-and-place (24 / 28) dimensions; and the few-step DDIM sampler
//! (1, 2, 4 evaluations) at gamma 0.5 and 1, allocation-free, against
//! DDPM's allocation-free sample at the same gammas; and what the
//! adaptive and confidence gamma modes add each tick before the sample:
//! the fit at k = 5 (one evaluation) and the spread score of 8 samples of
//! the agent alone (8 reverse passes).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use shared_types::TaskId;
use teleop_agent::{Agent, AgentMeta, Normalizer, Sampler, TrainingSummary, Weights};

fn make_agent(task: TaskId, horizon: usize) -> Agent {
    let spec = task.spec();
    let (s, a) = (spec.observation_dim, spec.action_dim);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let w = Weights::init(a * horizon, s, 128, 50, &mut rng);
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
        horizon,
        previous_action: false,
        relative_positions: Vec::new(),
    };
    let sn = Normalizer::from_bounds(vec![-1.0; s], vec![1.0; s]).expect("bounds");
    let an = Normalizer::from_bounds(vec![-1.0; a], vec![1.0; a]).expect("bounds");
    Agent::new(meta, w, sn, an).expect("agent")
}

fn bench(c: &mut Criterion) {
    let agent = make_agent(TaskId::GripperPickPlace, 1);
    let state = vec![0.1f32; agent.meta().state_dim];
    let human = vec![0.2f32; agent.meta().action_dim];
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut g = c.benchmark_group("sampling");
    for gamma in [0.25f32, 0.5, 0.75, 1.0] {
        g.bench_function(format!("shared_gamma_{gamma}"), |b| {
            b.iter(|| agent.shared(black_box(&state), black_box(&human), gamma, &mut rng))
        });
    }
    g.bench_function("autonomous", |b| {
        b.iter(|| agent.autonomous(black_box(&state), &mut rng))
    });
    let mut scratch = agent.scratch();
    let mut out = vec![0.0f32; agent.meta().action_dim];
    g.bench_function("shared_into_gamma_1.0_no_alloc", |b| {
        b.iter(|| {
            agent.shared_into(
                black_box(&state),
                black_box(&human),
                1.0,
                &mut rng,
                &mut scratch,
                &mut out,
            )
        })
    });
    let mut few = agent.clone();
    for sampler in [
        Sampler::Ddpm,
        Sampler::Ddim { steps: 1 },
        Sampler::Ddim { steps: 2 },
        Sampler::Ddim { steps: 4 },
    ] {
        few.set_sampler(sampler);
        for gamma in [0.5f32, 1.0] {
            g.bench_function(format!("{}_gamma_{gamma}_no_alloc", sampler.label()), |b| {
                b.iter(|| {
                    few.shared_into(
                        black_box(&state),
                        black_box(&human),
                        gamma,
                        &mut rng,
                        &mut scratch,
                        &mut out,
                    )
                })
            });
        }
    }
    // The gamma modes' per-tick decision, with the profile's defaults.
    g.bench_function("adaptive_fit_k5_no_alloc", |b| {
        b.iter(|| agent.fit_distance_into(black_box(&state), black_box(&human), 5, &mut scratch))
    });
    let mut samples = vec![0.0f32; 8 * agent.meta().action_dim];
    g.bench_function("confidence_spread_8_samples_no_alloc", |b| {
        b.iter(|| {
            agent.spread_score_into(
                black_box(&state),
                black_box(&human),
                &mut rng,
                &mut scratch,
                &mut samples,
            )
        })
    });
    let chunked = make_agent(TaskId::GripperPickPlace, 8);
    g.bench_function("chunk_8_shared_gamma_1.0", |b| {
        b.iter(|| chunked.shared(black_box(&state), black_box(&human), 1.0, &mut rng))
    });
    let hand = make_agent(TaskId::HandArticulated, 1);
    let hstate = vec![0.1f32; hand.meta().state_dim];
    let hhuman = vec![0.2f32; hand.meta().action_dim];
    g.bench_function("hand_32x28_shared_gamma_1.0", |b| {
        b.iter(|| hand.shared(black_box(&hstate), black_box(&hhuman), 1.0, &mut rng))
    });
    let pick = make_agent(TaskId::HandPickPlace, 1);
    let pstate = vec![0.1f32; pick.meta().state_dim];
    let phuman = vec![0.2f32; pick.meta().action_dim];
    g.bench_function("hand_24x28_shared_gamma_1.0", |b| {
        b.iter(|| pick.shared(black_box(&pstate), black_box(&phuman), 1.0, &mut rng))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
