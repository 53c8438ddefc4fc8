//! Model files and training pairs from recorded datasets.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use shared_types::TaskId;
use teleop_agent::{AgentError, load, load_any, save};
use teleop_dataset::Row;
use teleop_dataset::{Dataset, EpisodeMeta, EpisodeRecord, write_episode};
use teleop_train::{
    ActionLabel, Recipe, TrainConfig, TrainingData, TrainingPairs, train, train_and_save,
};

fn record(task: TaskId, episode: u64, outcome: &str, rows: usize) -> EpisodeRecord {
    let spec = task.spec();
    let mut meta = EpisodeMeta::example();
    meta.task = spec.name.to_string();
    meta.episode = episode;
    meta.outcome = outcome.to_string();
    let mut r = EpisodeRecord::new(meta, spec.observation_dim, spec.action_dim);
    for t in 0..rows {
        let mut row = Row::zeros(spec.observation_dim, spec.action_dim);
        row.tick = t as u64;
        for (i, v) in row.observation.iter_mut().enumerate() {
            *v = (t as f32 * 0.1 + i as f32).sin();
        }
        for (i, v) in row.command.iter_mut().enumerate() {
            *v = (t as f32 * 0.07 - i as f32).cos() * 0.5;
        }
        r.push_row(&row);
    }
    r
}

fn quick_config() -> TrainConfig {
    TrainConfig {
        epochs: 2,
        min_steps: 0,
        batch_size: 64,
        seed: 3,
        ..TrainConfig::default()
    }
}

#[test]
fn pairs_from_a_dataset_directory() {
    let dir = tempfile::tempdir().unwrap();
    let task = TaskId::GripperArticulated;
    write_episode(dir.path(), &record(task, 0, "succeeded", 30)).unwrap();
    write_episode(dir.path(), &record(task, 1, "failed", 20)).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    let pairs = TrainingPairs::from_dataset(&ds, task).unwrap();
    assert_eq!(pairs.len(), 50);
    assert_eq!(pairs.episodes, 2);
    assert_eq!(pairs.success_rate(), 0.5);
    assert_eq!(pairs.state_dim, 16);
    assert_eq!(pairs.action_dim, 7);
    let records = ds.load_all().unwrap();
    let first = records.iter().find(|r| r.meta.episode == 0).unwrap();
    assert!(
        (0..pairs.len())
            .any(|i| pairs.state(i) == first.observation(3) && pairs.action(i) == first.command(3))
    );
    // Records of another task are refused.
    let other = record(TaskId::GripperCubePush, 2, "succeeded", 5);
    let err = TrainingPairs::from_records(&[other], task).unwrap_err();
    assert!(err.to_string().contains("gripper-cube-push"), "{err}");
}

#[test]
fn rows_the_driver_held_in_are_not_training_pairs() {
    // The operator was down for rows 3..8: the robot held, nobody
    // demonstrated anything there.
    let task = TaskId::GripperArticulated;
    let mut r = record(task, 0, "succeeded", 20);
    for t in 3..8 {
        r.command_sources[t] = shared_types::CommandSource::Held as u32;
    }
    let pairs = TrainingPairs::from_records(&[r], task).unwrap();
    assert_eq!((pairs.len(), pairs.held_rows), (15, 5));
}

#[test]
fn model_file_round_trip() {
    let task = TaskId::GripperArticulated;
    let pairs = TrainingPairs::from_records(&[record(task, 0, "succeeded", 100)], task).unwrap();
    let trained = train(&pairs, &quick_config(), |_, _, _| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("agent.safetensors");
    save(&trained.agent, &path).unwrap();
    let loaded = load(&path, task).unwrap();
    assert_eq!(loaded.meta(), trained.agent.meta());
    assert_eq!(loaded.weights(), trained.agent.weights());
    assert_eq!(loaded.state_normalizer(), trained.agent.state_normalizer());
    assert_eq!(
        loaded.action_normalizer(),
        trained.agent.action_normalizer()
    );
    assert_eq!(loaded.meta().training.pairs, 100);
    assert_eq!(loaded.meta().training.episodes, 1);
    assert_eq!(loaded.meta().training.success_rate, 1.0);
    let state = pairs.state(10);
    let human = pairs.action(10);
    let a = trained
        .agent
        .shared(state, human, 0.5, &mut ChaCha8Rng::seed_from_u64(4));
    let b = loaded.shared(state, human, 0.5, &mut ChaCha8Rng::seed_from_u64(4));
    assert!(a.is_some());
    assert_eq!(a, b);
}

#[test]
fn a_model_file_says_which_action_its_pairs_taught() {
    let task = TaskId::GripperArticulated;
    let records = [record(task, 0, "succeeded", 100)];
    let recipe = Recipe::Diffusion(quick_config());
    let label_of = |data: TrainingData| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("agent.safetensors");
        train_and_save(&recipe, &data, &path, |_, _, _| {}).unwrap();
        load(&path, task).unwrap().meta().training.label.clone()
    };
    let executed = TrainingData::new(&recipe, &records, task).unwrap();
    assert_eq!(label_of(executed).as_deref(), Some("command"));
    let relabelled = TrainingData::new(&recipe, &records, task)
        .unwrap()
        .labelled(ActionLabel::HumanAction);
    assert_eq!(label_of(relabelled).as_deref(), Some("human-action"));
}

#[test]
fn wrong_task_wrong_dims_and_malformed_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let task = TaskId::GripperArticulated;
    let pairs = TrainingPairs::from_records(&[record(task, 0, "succeeded", 40)], task).unwrap();
    let agent = train(&pairs, &quick_config(), |_, _, _| {}).unwrap().agent;
    let path = dir.path().join("drawer.safetensors");
    save(&agent, &path).unwrap();

    // Wrong task.
    let err = load(&path, TaskId::GripperCubePush).unwrap_err();
    assert!(matches!(err, AgentError::WrongTask { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("drawer.safetensors") && msg.contains("gripper-cube-push"),
        "{msg}"
    );

    // Right task name, wrong dimensions.
    let mut odd = TrainingPairs::new(task.spec().name, 3, 2);
    for i in 0..20 {
        let x = i as f32;
        odd.push(&[x, -x, 1.0], &[x.sin(), x.cos()]).unwrap();
    }
    let odd_agent = train(&odd, &quick_config(), |_, _, _| {}).unwrap().agent;
    let odd_path = dir.path().join("odd.safetensors");
    save(&odd_agent, &odd_path).unwrap();
    let err = load(&odd_path, task).unwrap_err();
    assert!(matches!(err, AgentError::WrongDims { .. }), "{err}");
    assert!(err.to_string().contains("odd.safetensors"), "{err}");
    assert!(load_any(&odd_path).is_ok());

    // Not a safetensors file.
    let junk = dir.path().join("junk.safetensors");
    std::fs::write(&junk, b"definitely not a model").unwrap();
    let err = load(&junk, task).unwrap_err();
    assert!(matches!(err, AgentError::Malformed { .. }), "{err}");
    assert!(err.to_string().contains("junk.safetensors"), "{err}");

    // Truncated file.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.safetensors");
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
    let err = load(&cut, task).unwrap_err();
    assert!(matches!(err, AgentError::Malformed { .. }), "{err}");

    // A safetensors file that is not an agent (no metadata).
    let plain = dir.path().join("plain.safetensors");
    let data = vec![0u8; 16];
    let view =
        safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![4], &data).unwrap();
    safetensors::serialize_to_file([("x", view)], None, &plain).unwrap();
    let err = load(&plain, task).unwrap_err();
    assert!(matches!(err, AgentError::Malformed { .. }), "{err}");

    // Missing file.
    let err = load(&dir.path().join("missing.safetensors"), task).unwrap_err();
    assert!(matches!(err, AgentError::Io { .. }), "{err}");
    assert!(err.to_string().contains("missing.safetensors"));
}

#[test]
fn a_model_remembers_its_control_rate_and_refuses_another() {
    let task = TaskId::GripperPickPlace;
    let mut fast = record(task, 0, "succeeded", 40);
    fast.meta.rate_hz = 20.0;
    let pairs = TrainingPairs::from_records(std::slice::from_ref(&fast), task).unwrap();
    assert_eq!(pairs.rate_hz, Some(20.0));
    let trained = train(&pairs, &quick_config(), |_, _, _| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("agent.safetensors");
    save(&trained.agent, &path).unwrap();
    assert!(teleop_agent::load_for_rate(&path, task, 20.0).is_ok());
    let e = teleop_agent::load_for_rate(&path, task, 10.0).unwrap_err();
    assert!(matches!(e, AgentError::WrongRate { .. }), "{e}");
    assert!(
        e.to_string().contains("20 Hz") && e.to_string().contains("10 Hz"),
        "{e}"
    );

    // Episodes of two rates do not make one model.
    let mut slow = record(task, 1, "succeeded", 40);
    slow.meta.rate_hz = 10.0;
    let e = TrainingPairs::from_records(&[fast, slow], task).unwrap_err();
    assert!(e.to_string().contains("one control rate"), "{e}");
}
