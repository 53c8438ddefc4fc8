//! The readers of files that come from outside the process: episode files
//! and model files, mutated byte by byte from valid ones. Each either reads
//! back a record whose arrays have the sizes its header claims, or refuses
//! the file with an error naming it; none panics.

use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared_types::TaskId;
use teleop_fuzz::{Tally, bytes_near, runner};
use teleop_recorder::format::Row;
use teleop_recorder::{EpisodeMeta, EpisodeRecord, read_episode, write_episode};

const TASK: TaskId = TaskId::GripperPickPlace;

fn valid_episode(dir: &Path) -> Vec<u8> {
    let spec = TASK.spec();
    let mut record = EpisodeRecord::new(
        EpisodeMeta::example(),
        spec.observation_dim,
        spec.action_dim,
    );
    for t in 0..4 {
        let mut row = Row::zeros(spec.observation_dim, spec.action_dim);
        row.tick = t;
        record.push_row(&row);
    }
    let path = write_episode(dir, &record).expect("write");
    std::fs::read(path).expect("read")
}

/// Feeds `read` files mutated from `valid`: each must be read (and pass
/// `check`) or refused with an error that names the file.
fn fuzz_reader<T, E: std::fmt::Display>(
    boundary: &str,
    valid: Vec<u8>,
    read: impl Fn(&Path) -> Result<T, E>,
    check: impl Fn(&T) -> Result<(), TestCaseError>,
) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let path = dir.path().join("fuzzed.safetensors");
    let tally = Tally::default();
    runner()
        .run(&bytes_near(valid, 2048), |bytes| {
            std::fs::write(&path, &bytes).expect("write");
            match read(&path) {
                Ok(value) => {
                    check(&value)?;
                    tally.record(false);
                }
                Err(e) => {
                    prop_assert!(e.to_string().contains("fuzzed.safetensors"), "{}", e);
                    tally.record(true);
                }
            }
            Ok(())
        })
        .expect("the reader survives every file");
    tally.report(boundary);
}

#[test]
fn the_episode_reader_refuses_damaged_files_and_never_panics() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let spec = TASK.spec();
    fuzz_reader(
        "episode files",
        valid_episode(dir.path()),
        read_episode,
        |r| {
            let t = r.len();
            prop_assert_eq!(r.observations.len(), t * spec.observation_dim);
            prop_assert_eq!(r.commands.len(), t * spec.action_dim);
            prop_assert_eq!(r.ticks.len(), t);
            Ok(())
        },
    );
}

fn valid_model(dir: &Path) -> Vec<u8> {
    let spec = TASK.spec();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut pairs =
        teleop_train::TrainingPairs::new(spec.name, spec.observation_dim, spec.action_dim);
    for _ in 0..64 {
        let s: Vec<f32> = (0..spec.observation_dim)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let a: Vec<f32> = (0..spec.action_dim)
            .map(|_| rng.random_range(-0.5..0.5))
            .collect();
        pairs.push(&s, &a).expect("pair");
    }
    pairs.episodes = 1;
    pairs.successes = 1;
    let config = teleop_train::TrainConfig {
        epochs: 1,
        batch_size: 64,
        hidden: 8,
        steps: 5,
        seed: 1,
        ..teleop_train::TrainConfig::default()
    };
    let agent = teleop_train::train(&pairs, &config, |_, _, _| {})
        .expect("train")
        .agent;
    let path = dir.join("valid.safetensors");
    teleop_agent::save(&agent, &path).expect("save");
    std::fs::read(path).expect("read")
}

#[test]
fn the_model_reader_refuses_damaged_files_and_never_panics() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let spec = TASK.spec();
    fuzz_reader(
        "model files",
        valid_model(dir.path()),
        |path| teleop_agent::load(path, TASK),
        |agent| {
            prop_assert_eq!(agent.meta().state_dim, spec.observation_dim);
            prop_assert_eq!(agent.meta().action_dim, spec.action_dim);
            Ok(())
        },
    );
}
