//! The agent's two ways of seeing more than one tick: conditioning on the
//! previous command, and predicting a chunk of actions. Each is trained on
//! a synthetic task only it can solve, and survives its model file.

use std::sync::OnceLock;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use teleop_agent::{Agent, Condition, load_any, save};
use teleop_train::{TrainConfig, TrainedAgent, TrainingPairs, train_runs};

/// The constant observation: nothing in it tells the runs apart.
const STATE: [f32; 2] = [0.3, -0.2];
const SPEED: f32 = 0.6;
const RUN: usize = 16;

fn config(previous_action: bool, horizon: usize) -> TrainConfig {
    TrainConfig {
        epochs: 400,
        min_steps: 0,
        batch_size: 128,
        seed: 7,
        previous_action,
        horizon,
        ..TrainConfig::default()
    }
}

/// 64 runs of `RUN` pairs; each run keeps one direction, `+SPEED` or
/// `-SPEED` on both axes (with a little noise), alternating by run.
fn constant_direction_runs() -> (TrainingPairs, Vec<(usize, usize)>) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut pairs = TrainingPairs::new("synthetic-keep-going", 2, 2);
    let mut runs = Vec::new();
    for r in 0..64 {
        let d = if r % 2 == 0 { SPEED } else { -SPEED };
        runs.push((pairs.len(), RUN));
        for _ in 0..RUN {
            let a: Vec<f32> = (0..2)
                .map(|_| d + 0.03 * rng.sample::<f32, _>(StandardNormal))
                .collect();
            pairs.push(&STATE, &a).unwrap();
        }
    }
    pairs.episodes = runs.len();
    pairs.successes = runs.len();
    (pairs, runs)
}

fn with_previous() -> &'static TrainedAgent {
    static AGENT: OnceLock<TrainedAgent> = OnceLock::new();
    AGENT.get_or_init(|| {
        let (pairs, runs) = constant_direction_runs();
        train_runs(&pairs, &runs, &config(true, 1), |_, _, _| {}).unwrap()
    })
}

/// Of `n` autonomous samples for `[STATE, previous]`, how many land
/// within 0.25 of `(d, d)`.
fn near(agent: &Agent, previous: [f32; 2], d: f32, n: usize) -> usize {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let input = [STATE[0], STATE[1], previous[0], previous[1]];
    (0..n)
        .filter(|_| {
            let a = agent.autonomous(&input, &mut rng).expect("finite sample");
            (a[0] - d).abs() < 0.25 && (a[1] - d).abs() < 0.25
        })
        .count()
}

#[test]
fn previous_action_pairs_carry_the_last_command_of_their_run() {
    let (pairs, runs) = constant_direction_runs();
    let with = pairs.with_previous_actions(&runs);
    assert_eq!((with.len(), with.state_dim), (pairs.len(), 4));
    // A run's first pair has no previous command; the others have the
    // pair before's action.
    assert_eq!(&with.state(RUN)[2..], &[0.0, 0.0]);
    assert_eq!(&with.state(RUN + 1)[2..], pairs.action(RUN));
    assert_eq!(&with.state(RUN + 1)[..2], &STATE);
}

#[test]
fn an_agent_conditioned_on_the_previous_command_keeps_its_direction() {
    let agent = &with_previous().agent;
    assert!(agent.meta().previous_action);
    assert_eq!(agent.meta().condition_dim(), 4);
    // The observation alone cannot tell the two directions apart; the
    // previous command can.
    let n = 40;
    let up = near(agent, [SPEED, SPEED], SPEED, n);
    let down = near(agent, [-SPEED, -SPEED], -SPEED, n);
    assert!(up >= 36, "after +{SPEED}: {up}/{n} samples kept going");
    assert!(down >= 36, "after -{SPEED}: {down}/{n} samples kept going");
    // The observation alone is refused: the input must have both parts.
    assert!(
        agent
            .autonomous(&STATE, &mut ChaCha8Rng::seed_from_u64(1))
            .is_none()
    );
}

#[test]
fn fed_its_own_commands_the_agent_keeps_the_operators_direction() {
    let agent = &with_previous().agent;
    let mut input = Condition::for_agent(agent.meta());
    let mut scratch = agent.scratch();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // The operator pushed down once; from then on the agent keeps going
    // down on its own commands alone.
    let mut previous = [-SPEED, -SPEED];
    for tick in 0..10 {
        let state = input.input(&STATE, Some(&previous)).unwrap();
        let mut out = [0.0f32; 2];
        assert!(agent.autonomous_into(state, &mut rng, &mut scratch, &mut out));
        assert!(out[0] < 0.0 && out[1] < 0.0, "tick {tick}: {out:?}");
        previous = out;
    }
}

#[test]
fn a_chunked_agent_predicts_its_run_ahead_and_round_trips() {
    // Within a run the action ramps up: a chunk is the next few of it,
    // repeated at the run's end.
    let mut pairs = TrainingPairs::new("synthetic-ramp", 2, 2);
    let mut runs = Vec::new();
    for r in 0..32 {
        runs.push((pairs.len(), 8));
        for t in 0..8 {
            let s = [t as f32 / 8.0, (r % 4) as f32];
            let a = [t as f32 / 8.0, 0.5];
            pairs.push(&s, &a).unwrap();
        }
    }
    pairs.episodes = runs.len();
    let trained = train_runs(&pairs, &runs, &config(false, 4), |_, _, _| {}).unwrap();
    let agent = &trained.agent;
    assert_eq!(agent.meta().horizon, 4);
    assert_eq!(agent.weights().action_dim, 8);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let state = [3.0 / 8.0, 1.0];
    let mean = (0..20)
        .map(|_| agent.autonomous(&state, &mut rng).expect("sample")[0])
        .sum::<f32>()
        / 20.0;
    assert!(
        (mean - 3.0 / 8.0).abs() < 0.1,
        "first action of the chunk {mean}, expected 0.375"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("chunked.safetensors");
    save(agent, &path).unwrap();
    let loaded = load_any(&path).unwrap();
    assert_eq!(loaded.meta(), agent.meta());
    let human = [0.2, 0.5];
    assert_eq!(
        loaded.shared(&state, &human, 0.5, &mut ChaCha8Rng::seed_from_u64(9)),
        agent.shared(&state, &human, 0.5, &mut ChaCha8Rng::seed_from_u64(9))
    );
}

#[test]
fn runs_that_do_not_cover_the_pairs_are_refused() {
    let (pairs, _) = constant_direction_runs();
    let short = [(0, 10)];
    let e = train_runs(&pairs, &short, &config(true, 1), |_, _, _| {}).unwrap_err();
    assert!(e.to_string().contains("cover"), "{e}");
    let gap = [(0, 10), (12, pairs.len() - 12)];
    let e = train_runs(&pairs, &gap, &config(true, 1), |_, _, _| {}).unwrap_err();
    assert!(e.to_string().contains("follow"), "{e}");
}
