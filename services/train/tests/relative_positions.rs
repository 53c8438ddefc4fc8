//! The relative positions the agent reads (the task catalog's
//! `relative_positions`): trained into the agent's state for a task that
//! declares them, recorded in its model file, built the same way when it
//! samples, and absent when switched off or for a task without them.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared_types::TaskId;
use teleop_agent::{Condition, RelativePosition, load_any, save};
use teleop_train::{TrainConfig, TrainedAgent, TrainingPairs, train_runs};

fn random_pairs(task: TaskId, n: usize) -> TrainingPairs {
    let spec = task.spec();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut pairs = TrainingPairs::new(spec.name, spec.observation_dim, spec.action_dim);
    for _ in 0..n {
        let s: Vec<f32> = (0..spec.observation_dim)
            .map(|_| rng.random_range(-0.5..0.5))
            .collect();
        let a: Vec<f32> = (0..spec.action_dim)
            .map(|_| rng.random_range(-0.01..0.01))
            .collect();
        pairs.push(&s, &a).unwrap();
    }
    pairs.episodes = 1;
    pairs
}

fn trained(task: TaskId, relative_positions: bool) -> TrainedAgent {
    let pairs = random_pairs(task, 64);
    let config = TrainConfig {
        epochs: 1,
        min_steps: 0,
        hidden: 8,
        steps: 4,
        relative_positions,
        ..TrainConfig::default()
    };
    let runs = [(0, pairs.len())];
    train_runs(&pairs, &runs, &config, |_, _, _| {}).unwrap()
}

#[test]
fn the_hammer_agent_reads_the_hammer_from_the_wrist_and_the_nail_from_the_hammer() {
    let spec = TaskId::HandToolUse.spec();
    let at = |name: &str| spec.observation_field(name).unwrap().start;
    let agent = trained(TaskId::HandToolUse, true).agent;
    let meta = agent.meta();
    assert_eq!(
        meta.relative_positions,
        [
            RelativePosition {
                to: at("hammer_position"),
                from: at("wrist_position")
            },
            RelativePosition {
                to: at("nail_position"),
                from: at("hammer_position")
            },
        ]
    );
    assert_eq!(meta.condition_dim(), 32 + 6);
    // The sampler's state: the observation, then the two differences.
    let mut obs = vec![0.0f32; 32];
    obs[at("wrist_position")..][..3].copy_from_slice(&[0.3, 0.1, 0.2]);
    obs[at("hammer_position")..][..3].copy_from_slice(&[0.45, 0.0, 0.05]);
    obs[at("nail_position")..][..3].copy_from_slice(&[0.4, -0.2, 0.05]);
    let mut condition = Condition::for_agent(meta);
    let state = condition.input(&obs, None).unwrap().to_vec();
    let close =
        |got: &[f32], want: [f32; 3]| got.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-6);
    assert!(
        close(&state[32..35], [0.15, -0.1, -0.15]),
        "{:?}",
        &state[32..]
    );
    assert!(
        close(&state[35..38], [-0.05, -0.2, 0.0]),
        "{:?}",
        &state[32..]
    );
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    assert!(agent.autonomous(&state, &mut rng).is_some());
    // The observation alone is not the network's state.
    assert!(agent.autonomous(&obs, &mut rng).is_none());
    // The model file keeps them.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("agent.safetensors");
    save(&agent, &path).unwrap();
    let loaded = load_any(&path).unwrap();
    assert_eq!(loaded.meta().relative_positions, meta.relative_positions);
}

#[test]
fn switched_off_or_for_a_task_without_them_the_agent_reads_the_observation() {
    let off = trained(TaskId::HandToolUse, false).agent;
    assert!(off.meta().relative_positions.is_empty());
    assert_eq!(off.meta().condition_dim(), 32);
    let gripper = trained(TaskId::GripperPickPlace, true).agent;
    assert!(gripper.meta().relative_positions.is_empty());
    assert_eq!(gripper.meta().condition_dim(), 27);
}
