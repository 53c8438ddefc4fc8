//! Offline fidelity: what the assist does to an operator's actions, from a
//! dataset alone, without the simulator.
//!
//! For every usable row of the episodes (the command was applied and the
//! human action arrived) the agent shares control of the row's state with
//! the row's human action at each gamma. Two measures per gamma:
//!
//! - **fidelity**: the mean cosine between the operator's action and the
//!   shared one, and the mean relative L2 change `|a_s - a_h| / |a_h|`;
//! - **repair**: each action replaced, with probability `noisy_rate`, by
//!   a random one (uniform over the range the agent was trained on, as the
//!   noisy pilot's), how far the shared action is moved back toward the
//!   demonstration: the mean cosine to the operator's true action of the
//!   corrupted one and of the shared one, over the corrupted rows.
//!
//! Rows whose action is (near) zero have no direction and are left out of
//! the cosines. Episodes a model was trained on are refused
//! ([`crate::held_out`]).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use teleop_agent::{Agent, Condition};
use teleop_recorder::EpisodeRecord;

use crate::metrics::cosine;

/// An action shorter than this has no direction (normalised units).
const NO_DIRECTION: f32 = 1e-6;

/// One gamma's figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FidelityRow {
    /// The control ratio.
    pub gamma: f32,
    /// The rows measured.
    pub rows: u64,
    /// Mean cosine of the operator's and the shared action.
    pub cosine: f64,
    /// Mean `|a_s - a_h| / |a_h|`.
    pub relative_change: f64,
    /// Rows corrupted for the repair measure.
    pub corrupted_rows: u64,
    /// Over those: mean cosine of the corrupted action to the operator's.
    pub corrupted_cosine: f64,
    /// Over those: mean cosine of the shared action (made from the
    /// corrupted one) to the operator's: above `corrupted_cosine`, the
    /// agent moved it back.
    pub repaired_cosine: f64,
}

/// Why a fidelity measure could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FidelityError {
    /// An episode of the data trained the model.
    #[error(
        "episode {episode} (seed {seed}) of the data trained the model: measure on held-out episodes"
    )]
    TrainedOn {
        /// The episode's number.
        episode: u64,
        /// Its seed.
        seed: u64,
    },
    /// The model records no training seeds, and that was not allowed.
    #[error(
        "the model records no training seeds, so the data cannot be checked against them (--allow-unrecorded-seeds)"
    )]
    Unrecorded,
    /// The data is for another task or has no usable row.
    #[error("{0}")]
    Data(String),
}

/// The usable rows of `records`: (state the agent conditions on, the
/// operator's action).
fn rows(agent: &Agent, records: &[EpisodeRecord]) -> Vec<(Vec<f32>, Vec<f32>)> {
    let mut condition = Condition::for_agent(agent.meta());
    let mut out = Vec::new();
    for r in records {
        for t in 0..r.len() {
            if !(r.command_applied(t) && r.human_action_known(t)) {
                continue;
            }
            // The command of the tick before, as ik-blend sends it.
            let previous = (t > 0 && r.command_applied(t - 1)).then(|| r.command(t - 1));
            if let Some(state) = condition.input(r.observation(t), previous) {
                out.push((state.to_vec(), r.human_action(t).to_vec()));
            }
        }
    }
    out
}

/// A random action, uniform over the range the agent was trained on.
fn random_action(agent: &Agent, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let norm = agent.action_normalizer();
    let unit: Vec<f32> = (0..agent.meta().action_dim)
        .map(|_| rng.random_range(-1.0f32..=1.0))
        .collect();
    norm.denormalize(&unit)
}

/// The relative L2 change from `from` to `to`.
fn relative_change(from: &[f32], to: &[f32]) -> Option<f64> {
    let norm: f32 = from.iter().map(|v| v * v).sum::<f32>().sqrt();
    (norm > NO_DIRECTION).then(|| {
        let d: f32 = from
            .iter()
            .zip(to)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f32>()
            .sqrt();
        f64::from(d / norm)
    })
}

/// Offline fidelity and repair of `agent` on `records` at each of
/// `gammas`, the sampler and the corruption seeded by `seed`. Refuses
/// records the agent was trained on, and an agent that records no training
/// seeds unless `allow_unrecorded`.
pub fn measure(
    agent: &Agent,
    records: &[EpisodeRecord],
    gammas: &[f32],
    noisy_rate: f64,
    seed: u64,
    allow_unrecorded: bool,
) -> Result<Vec<FidelityRow>, FidelityError> {
    let trained = &agent.meta().training.episode_seeds;
    if trained.is_empty() && !allow_unrecorded {
        return Err(FidelityError::Unrecorded);
    }
    for r in records {
        if r.meta.task != agent.meta().task {
            return Err(FidelityError::Data(format!(
                "episode {} is of task {}, the model of {}",
                r.meta.episode,
                r.meta.task,
                agent.meta().task
            )));
        }
        if trained.contains(&r.meta.seed) {
            return Err(FidelityError::TrainedOn {
                episode: r.meta.episode,
                seed: r.meta.seed,
            });
        }
    }
    let rows = rows(agent, records);
    if rows.is_empty() {
        return Err(FidelityError::Data(
            "no row has both an applied command and the operator's action".to_owned(),
        ));
    }
    let mut out = Vec::with_capacity(gammas.len());
    for &gamma in gammas {
        // The same corrupted rows and random actions for every gamma (the
        // sampler's noise has a stream of its own, whose use depends on k).
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut corruption = ChaCha8Rng::seed_from_u64(seed ^ 0x6e6f_6973_7921);
        let mut scratch = agent.scratch();
        let mut shared = vec![0.0; agent.meta().action_dim];
        let (mut n, mut cos_sum, mut change_sum, mut changes) = (0u64, 0.0, 0.0, 0u64);
        let (mut corrupted, mut corrupted_sum, mut repaired_sum) = (0u64, 0.0, 0.0);
        for (state, human) in &rows {
            if agent.shared_into(state, human, gamma, &mut rng, &mut scratch, &mut shared) {
                if let Some(c) = cosine(human, &shared) {
                    cos_sum += c;
                    n += 1;
                }
                if let Some(d) = relative_change(human, &shared) {
                    change_sum += d;
                    changes += 1;
                }
            }
            if corruption.random_bool(noisy_rate.clamp(0.0, 1.0)) {
                let noisy = random_action(agent, &mut corruption);
                if agent.shared_into(state, &noisy, gamma, &mut rng, &mut scratch, &mut shared)
                    && let (Some(before), Some(after)) =
                        (cosine(human, &noisy), cosine(human, &shared))
                {
                    corrupted_sum += before;
                    repaired_sum += after;
                    corrupted += 1;
                }
            }
        }
        let mean = |sum: f64, n: u64| if n == 0 { f64::NAN } else { sum / n as f64 };
        out.push(FidelityRow {
            gamma,
            rows: n,
            cosine: mean(cos_sum, n),
            relative_change: mean(change_sum, changes),
            corrupted_rows: corrupted,
            corrupted_cosine: mean(corrupted_sum, corrupted),
            repaired_cosine: mean(repaired_sum, corrupted),
        });
    }
    Ok(out)
}

/// The rows as a markdown table.
pub fn to_markdown(rows: &[FidelityRow]) -> String {
    use std::fmt::Write as _;
    let mut out = String::from(
        "| gamma | rows | cosine (operator, shared) | relative change | corrupted rows | cosine corrupted -> operator | cosine shared -> operator |\n|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            out,
            "| {:.2} | {} | {:.3} | {:.3} | {} | {:.3} | {:.3} |",
            r.gamma,
            r.rows,
            r.cosine,
            r.relative_change,
            r.corrupted_rows,
            r.corrupted_cosine,
            r.repaired_cosine
        );
    }
    out
}
