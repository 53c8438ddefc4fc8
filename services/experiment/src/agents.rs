//! An evaluation of several agents, each trained from its own training
//! seeds, on the same held-out episodes: the operator alone once, then
//! every agent's shared (and alone) cells. One agent is noise (a model
//! trained from other seeds can order the cells differently), so a reported
//! cell is the agents' mean with their spread, each agent's Wilson
//! interval beside it, and the team criterion: how often operator and
//! agent together beat the better of the operator alone and the agent
//! alone.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use teleop_agent::Policy;

use crate::eval::{self, CellResult, EvalSpec};
use crate::metrics::wilson_95;

/// Runs the operator-alone cells of `spec` once and every other cell once
/// per model in `models` (each checked against its training seeds);
/// `on_episode` gets `(cell index, cells, episodes done in it)` over the
/// whole run and `on_cell` each finished cell. The cells of model `i` carry
/// `agent == Some(i)`.
pub fn run(
    spec: &EvalSpec,
    models: &[(Policy, PathBuf)],
    mut on_episode: impl FnMut(usize, usize, u64),
    mut on_cell: impl FnMut(&CellResult),
) -> Result<Vec<CellResult>> {
    if models.is_empty() {
        return eval::run(spec, on_episode, on_cell);
    }
    let alone = EvalSpec {
        policy: None,
        gammas: spec.gammas.iter().copied().filter(|g| *g == 0.0).collect(),
        autonomous: false,
        ..spec.clone()
    };
    let assisted_gammas: Vec<f32> = spec.gammas.iter().copied().filter(|g| *g > 0.0).collect();
    let per_agent = spec.operators.len() * assisted_gammas.len() + usize::from(spec.autonomous);
    let total = spec.operators.len() * alone.gammas.len() + models.len() * per_agent;
    // Every model is checked before the first episode runs.
    for model in models {
        eval::check_held_out(&EvalSpec {
            policy: Some(model.clone()),
            ..spec.clone()
        })?;
    }
    let mut cells = Vec::with_capacity(total);
    if !alone.gammas.is_empty() {
        cells.extend(eval::run(
            &alone,
            |i, _, done| on_episode(i, total, done),
            &mut on_cell,
        )?);
    }
    for (agent, model) in models.iter().enumerate() {
        if per_agent == 0 {
            break;
        }
        let offset = cells.len();
        let one = EvalSpec {
            policy: Some(model.clone()),
            gammas: assisted_gammas.clone(),
            ..spec.clone()
        };
        let mut agent_cells = eval::run(
            &one,
            |i, _, done| on_episode(offset + i, total, done),
            |c| {
                let mut c = c.clone();
                c.agent = Some(agent);
                on_cell(&c);
            },
        )?;
        for c in &mut agent_cells {
            c.agent = Some(agent);
        }
        cells.extend(agent_cells);
    }
    Ok(cells)
}

/// One reported cell: a (mode, operator, gamma) over the agents that ran
/// it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpreadRow {
    /// `human`, `shared` or `autonomous`.
    pub mode: String,
    /// The operator.
    pub operator: String,
    /// Control ratio.
    pub gamma: f32,
    /// Agents (1 for the operator alone, who has none).
    pub agents: usize,
    /// The mean of the agents' success rates.
    pub mean_success: f64,
    /// The lowest agent's.
    pub min_success: f64,
    /// The highest agent's.
    pub max_success: f64,
    /// The sample standard deviation across agents (0 for one).
    pub sd_success: f64,
    /// Each agent's success rate and Wilson 95% interval, in model order.
    pub per_agent: Vec<AgentPoint>,
    /// The pooled episodes' Wilson 95% interval.
    pub pooled_ci95: (f64, f64),
    /// The mean alignment across the agents that have one.
    pub mean_alignment: Option<f64>,
    /// The team criterion, for a shared cell when the operator alone and
    /// the agent alone were both run: see [`Team`].
    pub team: Option<Team>,
}

/// One agent's figure in a [`SpreadRow`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentPoint {
    /// Success rate.
    pub success: f64,
    /// Wilson 95% interval, low end.
    pub ci95_low: f64,
    /// Wilson 95% interval, high end.
    pub ci95_high: f64,
}

/// Whether operator and agent together beat both of them alone.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Team {
    /// The mean over agents of shared success minus the larger of the
    /// operator alone and that agent alone (positive: the team is better).
    pub mean_margin: f64,
    /// Agents whose team beat both.
    pub agents_better: usize,
}

/// The reported rows of `cells` (as [`run`] returns them), in their first
/// appearance's order.
pub fn spread(cells: &[CellResult]) -> Vec<SpreadRow> {
    let key = |c: &CellResult| (c.mode.clone(), c.operator.clone(), c.gamma.to_bits());
    let mut keys: Vec<(String, String, u32)> = Vec::new();
    for c in cells {
        if !keys.contains(&key(c)) {
            keys.push(key(c));
        }
    }
    let human = |operator: &str| {
        cells
            .iter()
            .find(|c| c.mode == "human" && c.operator == operator)
            .map(|c| c.success_rate)
    };
    let autonomous = |agent: Option<usize>| {
        cells
            .iter()
            .find(|c| c.mode == "autonomous" && c.agent == agent)
            .map(|c| c.success_rate)
    };
    keys.into_iter()
        .map(|k| {
            let group: Vec<&CellResult> = cells.iter().filter(|c| key(c) == k).collect();
            let rates: Vec<f64> = group.iter().map(|c| c.success_rate).collect();
            let n = rates.len() as f64;
            let mean = rates.iter().sum::<f64>() / n;
            let sd = if rates.len() > 1 {
                (rates.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
            } else {
                0.0
            };
            let successes = group.iter().map(|c| c.successes).sum();
            let episodes = group.iter().map(|c| c.episodes).sum();
            let alignments: Vec<f64> = group.iter().filter_map(|c| c.alignment).collect();
            let team = (k.0 == "shared")
                .then(|| {
                    let alone = human(&k.1)?;
                    let margins = group
                        .iter()
                        .map(|c| Some(c.success_rate - alone.max(autonomous(c.agent)?)))
                        .collect::<Option<Vec<f64>>>()?;
                    Some(Team {
                        mean_margin: margins.iter().sum::<f64>() / margins.len() as f64,
                        agents_better: margins.iter().filter(|m| **m > 0.0).count(),
                    })
                })
                .flatten();
            SpreadRow {
                mode: k.0,
                operator: k.1,
                gamma: f32::from_bits(k.2),
                agents: group.len(),
                mean_success: mean,
                min_success: rates.iter().copied().fold(f64::INFINITY, f64::min),
                max_success: rates.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                sd_success: sd,
                per_agent: group
                    .iter()
                    .map(|c| AgentPoint {
                        success: c.success_rate,
                        ci95_low: c.ci95_low,
                        ci95_high: c.ci95_high,
                    })
                    .collect(),
                pooled_ci95: wilson_95(successes, episodes),
                mean_alignment: (!alignments.is_empty())
                    .then(|| alignments.iter().sum::<f64>() / alignments.len() as f64),
                team,
            }
        })
        .collect()
}

/// The rows as a markdown table.
pub fn to_markdown(rows: &[SpreadRow]) -> String {
    let pct = |x: f64| format!("{:.0}%", 100.0 * x);
    let mut out = String::from(
        "| mode | operator | gamma | agents | mean success | spread (min-max, sd) | each agent (95% CI) | alignment | team: margin over the better alone (agents better) |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let each: Vec<String> = r
            .per_agent
            .iter()
            .map(|a| {
                format!(
                    "{} ({}-{})",
                    pct(a.success),
                    pct(a.ci95_low),
                    pct(a.ci95_high)
                )
            })
            .collect();
        let _ = writeln!(
            out,
            "| {} | {} | {:.2} | {} | {} | {}-{}, sd {:.0} pts | {} | {} | {} |",
            r.mode,
            r.operator,
            r.gamma,
            r.agents,
            pct(r.mean_success),
            pct(r.min_success),
            pct(r.max_success),
            100.0 * r.sd_success,
            each.join(", "),
            r.mean_alignment
                .map_or("-".to_owned(), |a| format!("{a:.3}")),
            r.team.map_or("-".to_owned(), |t| format!(
                "{:+.0} pts ({}/{})",
                100.0 * t.mean_margin,
                t.agents_better,
                r.agents
            )),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(mode: &str, gamma: f32, agent: Option<usize>, successes: u64) -> CellResult {
        let (lo, hi) = wilson_95(successes, 10);
        CellResult {
            mode: mode.to_owned(),
            policy: if mode == "human" { "-" } else { "diffusion" }.to_owned(),
            operator: "noisy-0.8".to_owned(),
            gamma,
            episodes: 10,
            successes,
            success_rate: successes as f64 / 10.0,
            ci95_low: lo,
            ci95_high: hi,
            ticks_per_success: None,
            seconds_per_success: None,
            hand_path_per_success_m: None,
            alignment: (mode != "human").then_some(0.5),
            wall_s: 0.0,
            alignment_by_tenth: Vec::new(),
            alignment_by_phase: Vec::new(),
            run_seed: 2_000_003,
            seed_set: "test".to_owned(),
            agent,
        }
    }

    #[test]
    fn the_spread_is_over_agents_and_the_team_beats_the_better_alone() {
        let cells = [
            cell("human", 0.0, None, 2),
            cell("shared", 0.5, Some(0), 6),
            cell("autonomous", 1.0, Some(0), 4),
            cell("shared", 0.5, Some(1), 3),
            cell("autonomous", 1.0, Some(1), 5),
            cell("shared", 0.5, Some(2), 9),
            cell("autonomous", 1.0, Some(2), 1),
        ];
        let rows = spread(&cells);
        let modes: Vec<_> = rows.iter().map(|r| r.mode.as_str()).collect();
        assert_eq!(modes, ["human", "shared", "autonomous"]);
        let shared = &rows[1];
        assert_eq!(shared.agents, 3);
        assert!((shared.mean_success - 0.6).abs() < 1e-12);
        assert_eq!((shared.min_success, shared.max_success), (0.3, 0.9));
        assert!(
            (shared.sd_success - 0.3).abs() < 1e-12,
            "{}",
            shared.sd_success
        );
        assert_eq!(shared.pooled_ci95, wilson_95(18, 30));
        assert_eq!(shared.per_agent[2].success, 0.9);
        // Margins over max(0.2, alone): 0.6-0.4, 0.3-0.5, 0.9-0.2.
        let team = shared.team.expect("team");
        assert!((team.mean_margin - (0.2 - 0.2 + 0.7) / 3.0).abs() < 1e-12);
        assert_eq!(team.agents_better, 2);
        assert_eq!(rows[0].team, None);
        assert_eq!(rows[0].sd_success, 0.0);
        let md = to_markdown(&rows);
        assert!(
            md.contains("| shared | noisy-0.8 | 0.50 | 3 | 60% | 30%-90%, sd 30 pts |"),
            "{md}"
        );
        assert!(md.contains("+23 pts (2/3)"), "{md}");
    }

    #[test]
    fn without_the_agent_alone_there_is_no_team_criterion() {
        let cells = [cell("human", 0.0, None, 2), cell("shared", 0.5, Some(0), 6)];
        assert_eq!(spread(&cells)[1].team, None);
    }
}
