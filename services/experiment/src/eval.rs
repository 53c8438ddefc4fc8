//! The evaluation harness behind `teleop eval`: a grid of operator
//! profile x gamma (and, on request, the policy alone), N seeded episodes
//! per cell in the in-process runner, on episode seeds the model was not
//! trained on. Each cell reports the success rate with its Wilson 95%
//! interval, ticks and simulated seconds per successful episode, the
//! operator's hand path per success (effort) and the preference alignment
//! of the agent's output with the operator's action. Results go out as
//! CSV, JSON and a markdown table.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, ensure};
use shared_types::EpisodeEventKind;
use teleop_agent::Policy;
use teleop_profile::{OperatorSpec, Profile};

use crate::held_out::{self, HeldOutError};
use crate::metrics::{ALIGNMENT_BINS, AlignmentBin, wilson_95};
use crate::{AgentMode, EpisodeSummary, InProcessGroup};
use shared_types::seeds::SeedSet;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalSpec {
    /// The profile (task, rate, operator error model, limits).
    pub profile: Profile,
    /// The policy and its file, for cells with gamma > 0 or alone.
    pub policy: Option<(Policy, PathBuf)>,
    /// The operators, one row of cells each.
    pub operators: Vec<OperatorSpec>,
    /// Control ratios; 0 is the operator alone.
    pub gammas: Vec<f32>,
    /// Also a cell of the policy alone (gamma 1, the operator ignored).
    pub autonomous: bool,
    /// Episodes per cell.
    pub episodes: u64,
    /// The run seed of every cell: each cell sees the same episode seeds.
    pub seed: u64,
    /// Evaluate a model that records no training seeds anyway (its
    /// held-out episodes cannot be checked).
    pub allow_unrecorded_seeds: bool,
}

impl EvalSpec {
    /// The seed set of the run seed: what the figures may be used for.
    pub fn seed_set(&self) -> SeedSet {
        SeedSet::of(self.seed)
    }
}

/// One cell's results.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CellResult {
    /// `human`, `shared` or `autonomous`.
    pub mode: String,
    /// `diffusion`, `bc`, `bc-rnn` or `-` (no policy).
    pub policy: String,
    /// Operator profile.
    pub operator: String,
    /// Control ratio.
    pub gamma: f32,
    /// Episodes run.
    pub episodes: u64,
    /// Of those, succeeded.
    pub successes: u64,
    /// Success rate.
    pub success_rate: f64,
    /// Wilson 95% interval, lower end.
    pub ci95_low: f64,
    /// Wilson 95% interval, upper end.
    pub ci95_high: f64,
    /// Mean ticks per successful episode.
    pub ticks_per_success: Option<f64>,
    /// Mean simulated seconds per successful episode.
    pub seconds_per_success: Option<f64>,
    /// Mean length of the operator's hand path per successful episode (m).
    pub hand_path_per_success_m: Option<f64>,
    /// Mean preference alignment over the ticks the agent acted (alone:
    /// against the action of the operator it ignored).
    pub alignment: Option<f64>,
    /// Wall time of the cell (s).
    pub wall_s: f64,
    /// The alignment by tenth of the episode (Fig. 4's time axis).
    #[serde(default)]
    pub alignment_by_tenth: Vec<Option<f64>>,
    /// The alignment by the operator's phase, in the order of first
    /// appearance over the cell's episodes.
    #[serde(default)]
    pub alignment_by_phase: Vec<PhaseCell>,
    /// The run seed of its episodes.
    #[serde(default)]
    pub run_seed: u64,
    /// Its seed set (`training`, `tuning`, `test`): what the figure may be
    /// used for; empty in results written before the sets.
    #[serde(default)]
    pub seed_set: String,
    /// Which of several agents (models, in the order given) acted: `None`
    /// for the operator alone and for an evaluation of one model.
    #[serde(default)]
    pub agent: Option<usize>,
}

/// One phase's alignment in a cell.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseCell {
    /// The operator plan's phase.
    pub phase: String,
    /// Mean cosine over the phase's shared ticks.
    pub alignment: f64,
    /// Those ticks.
    pub ticks: u64,
}

impl CellResult {
    /// The policy and, for one of several agents, which: `diffusion`,
    /// `diffusion (agent 1)`, `-`.
    pub fn policy_label(&self) -> String {
        match self.agent {
            Some(a) => format!("{} (agent {a})", self.policy),
            None => self.policy.clone(),
        }
    }

    /// The cell's figures from its episodes.
    fn from_summaries(
        mode: &str,
        policy: &str,
        operator: &OperatorSpec,
        gamma: f32,
        period_s: f64,
        summaries: &[EpisodeSummary],
        wall_s: f64,
    ) -> Self {
        let ok: Vec<_> = summaries
            .iter()
            .filter(|s| s.outcome == EpisodeEventKind::Succeeded)
            .collect();
        let n = summaries.len() as u64;
        let k = ok.len() as u64;
        let mean = |f: &dyn Fn(&EpisodeSummary) -> f64| {
            (!ok.is_empty()).then(|| ok.iter().map(|s| f(s)).sum::<f64>() / ok.len() as f64)
        };
        let ticks = mean(&|s| s.steps as f64);
        let aligned: u64 = summaries.iter().map(|s| s.metrics.aligned_ticks).sum();
        let alignment = (aligned > 0).then(|| {
            summaries
                .iter()
                .map(|s| s.metrics.alignment_sum)
                .sum::<f64>()
                / aligned as f64
        });
        let mut tenths = [AlignmentBin::default(); ALIGNMENT_BINS];
        let mut phases: Vec<(&'static str, AlignmentBin)> = Vec::new();
        for s in summaries {
            for (t, b) in tenths.iter_mut().zip(&s.metrics.by_tenth) {
                t.merge(b);
            }
            for p in s.metrics.by_phase.iter().filter(|p| !p.phase.is_empty()) {
                match phases.iter_mut().find(|(name, _)| *name == p.phase) {
                    Some((_, bin)) => bin.merge(&p.bin),
                    None => phases.push((p.phase, p.bin)),
                }
            }
        }
        let (lo, hi) = wilson_95(k, n);
        Self {
            mode: mode.to_owned(),
            policy: policy.to_owned(),
            operator: operator.name(),
            gamma,
            episodes: n,
            successes: k,
            success_rate: if n == 0 { 0.0 } else { k as f64 / n as f64 },
            ci95_low: lo,
            ci95_high: hi,
            ticks_per_success: ticks,
            seconds_per_success: ticks.map(|t| t * period_s),
            hand_path_per_success_m: mean(&|s| s.metrics.hand_path_m),
            alignment,
            wall_s,
            alignment_by_tenth: tenths.iter().map(AlignmentBin::mean).collect(),
            alignment_by_phase: phases
                .into_iter()
                .filter_map(|(phase, bin)| {
                    Some(PhaseCell {
                        phase: phase.to_owned(),
                        alignment: bin.mean()?,
                        ticks: bin.ticks,
                    })
                })
                .collect(),
            run_seed: 0,
            seed_set: String::new(),
            agent: None,
        }
    }
}

/// The policy's kind for the tables.
fn policy_name(policy: &Policy) -> &'static str {
    match policy {
        Policy::Diffusion(_) => "diffusion",
        Policy::Bc(_) => "bc",
        Policy::BcRnn(_) => "bc-rnn",
    }
}

/// Refuses an evaluation whose episodes trained its model, or whose model
/// records no training seeds (unless the spec allows it).
pub fn check_held_out(spec: &EvalSpec) -> Result<(), HeldOutError> {
    if let Some((policy, path)) = &spec.policy {
        held_out::check(
            policy,
            path,
            spec.seed,
            spec.episodes,
            spec.allow_unrecorded_seeds,
        )?;
    }
    Ok(())
}

/// Runs every cell of `spec`; `progress` gets each finished cell and
/// `(cell index, cells, episodes done in it)` as episodes end.
pub fn run(
    spec: &EvalSpec,
    mut on_episode: impl FnMut(usize, usize, u64),
    mut on_cell: impl FnMut(&CellResult),
) -> Result<Vec<CellResult>> {
    ensure!(
        spec.episodes > 0,
        "an evaluation needs at least 1 episode per cell"
    );
    ensure!(
        !spec.operators.is_empty(),
        "no operator profile to evaluate"
    );
    for &g in &spec.gammas {
        ensure!(
            shared_types::is_valid_gamma(g),
            "gamma {g} is outside [0, 1]"
        );
    }
    let needs_policy = spec.autonomous || spec.gammas.iter().any(|g| *g > 0.0);
    ensure!(
        !needs_policy || spec.policy.is_some(),
        "gamma > 0 and --autonomous need a model (--model)"
    );
    check_held_out(spec)?;
    let mut cells: Vec<(OperatorSpec, f32, Option<AgentMode>)> = Vec::new();
    for &op in &spec.operators {
        for &g in &spec.gammas {
            cells.push((op, g, (g > 0.0).then_some(AgentMode::Shared)));
        }
    }
    if spec.autonomous {
        cells.push((spec.operators[0], 1.0, Some(AgentMode::Autonomous)));
    }
    let total = cells.len();
    let mut results = Vec::with_capacity(total);
    for (i, (op, gamma, mode)) in cells.into_iter().enumerate() {
        let mut profile = spec.profile.clone();
        profile.seed = spec.seed;
        profile.episodes = spec.episodes;
        op.apply(&mut profile.operator);
        profile.agent.gamma = gamma;
        profile.validate().context("the evaluation profile")?;
        let start = Instant::now();
        let mut group = InProcessGroup::new(&profile, false)?;
        let mut policy = "-";
        if let (Some(mode), Some((p, _))) = (mode, &spec.policy) {
            policy = policy_name(p);
            group = group.with_policy(p.clone(), mode)?;
        }
        let mut done = 0;
        let (summaries, _) = group.run(|_| {
            done += 1;
            on_episode(i, total, done);
        })?;
        let name = match mode {
            None => "human",
            Some(AgentMode::Shared) => "shared",
            Some(AgentMode::Autonomous) => "autonomous",
        };
        let mut cell = CellResult::from_summaries(
            name,
            policy,
            &op,
            gamma,
            profile.tick_period_s(),
            &summaries,
            start.elapsed().as_secs_f64(),
        );
        cell.run_seed = spec.seed;
        cell.seed_set = spec.seed_set().name().to_owned();
        on_cell(&cell);
        results.push(cell);
    }
    Ok(results)
}
