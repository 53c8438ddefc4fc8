//! What an evaluation writes: the cells as CSV and markdown, and
//! `eval.json`, `eval.md`, `eval.csv` and `success.png` with the agents'
//! spread ([`crate::agents`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::agents;
use crate::eval::{CellResult, EvalSpec};

/// The results as CSV, a header line and a row per cell (empty fields
/// where a figure does not exist).
pub fn to_csv(cells: &[CellResult]) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
    let mut out = String::from(
        "mode,policy,operator,gamma,episodes,successes,success_rate,ci95_low,ci95_high,ticks_per_success,seconds_per_success,hand_path_per_success_m,alignment,wall_s,run_seed,seed_set,agent\n",
    );
    for c in cells {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{:.6},{:.6},{:.6},{},{},{},{},{:.3},{},{},{}",
            c.mode,
            c.policy,
            c.operator,
            c.gamma,
            c.episodes,
            c.successes,
            c.success_rate,
            c.ci95_low,
            c.ci95_high,
            opt(c.ticks_per_success),
            opt(c.seconds_per_success),
            opt(c.hand_path_per_success_m),
            opt(c.alignment),
            c.wall_s,
            c.run_seed,
            c.seed_set,
            c.agent.map_or(String::new(), |a| a.to_string())
        );
    }
    out
}

/// The results as a markdown table.
pub fn to_markdown(cells: &[CellResult]) -> String {
    let opt = |v: Option<f64>, digits: usize| v.map_or("-".to_owned(), |v| format!("{v:.digits$}"));
    let mut out = String::from(
        "| mode | policy | operator | gamma | success (95% CI) | ticks / success | s / success | hand path / success (m) | alignment | seeds |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for c in cells {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.2} | {}/{} = {:.0}% ({:.0}-{:.0}%) | {} | {} | {} | {} | {} {} |",
            c.mode,
            c.policy_label(),
            c.operator,
            c.gamma,
            c.successes,
            c.episodes,
            100.0 * c.success_rate,
            100.0 * c.ci95_low,
            100.0 * c.ci95_high,
            opt(c.ticks_per_success, 1),
            opt(c.seconds_per_success, 2),
            opt(c.hand_path_per_success_m, 3),
            opt(c.alignment, 3),
            c.seed_set,
            c.run_seed
        );
    }
    out
}

/// Writes `eval.csv`, `eval.json` and `eval.md` (the cells, then the
/// agents' spread and the team criterion) and `success.png` into `dir`
/// (created if needed); `models` are the agents' files, in agent order.
/// Returns the paths.
pub fn write_results(
    dir: &Path,
    spec: &EvalSpec,
    models: &[PathBuf],
    cells: &[CellResult],
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let rows = agents::spread(cells);
    let json = serde_json::json!({
        "task": spec.profile.task.spec().name,
        "rate_hz": spec.profile.clock.rate_hz,
        "seed": spec.seed,
        "seed_set": spec.seed_set().name(),
        "episodes_per_cell": spec.episodes,
        "models": models.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "cells": cells,
        "spread": rows,
    });
    let markdown = format!(
        "{}\nAcross agents (mean, spread, each agent's 95% interval; team: shared success minus the better of the operator alone and the agent alone):\n\n{}",
        to_markdown(cells),
        agents::to_markdown(&rows)
    );
    let files = [
        ("eval.csv", to_csv(cells)),
        (
            "eval.json",
            serde_json::to_string_pretty(&json).context("encoding the results")?,
        ),
        ("eval.md", markdown),
    ];
    let mut paths = Vec::new();
    for (name, text) in files {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        paths.push(path);
    }
    let plot = dir.join("success.png");
    success_plot(&plot, spec, &rows)?;
    paths.push(plot);
    Ok(paths)
}

/// `success.png`: each operator's success against gamma (0: the operator
/// alone), the policy alone at gamma 1: the agents' mean, the pooled 95%
/// interval and, with several agents, each agent's point.
fn success_plot(path: &Path, spec: &EvalSpec, rows: &[agents::SpreadRow]) -> Result<()> {
    let mut series: Vec<teleop_plots::Series> = Vec::new();
    let agents = rows.iter().map(|r| r.agents).max().unwrap_or(1);
    for row in rows {
        let label = if row.mode == "autonomous" {
            "the policy alone".to_owned()
        } else {
            format!("{} operator", row.operator)
        };
        let x = if row.mode == "autonomous" {
            1.0
        } else {
            f64::from(row.gamma)
        };
        let i = match series.iter().position(|s| s.label == label) {
            Some(i) => i,
            None => {
                series.push(teleop_plots::Series {
                    label,
                    ..Default::default()
                });
                series.len() - 1
            }
        };
        let s = &mut series[i];
        s.points.push((x, row.mean_success));
        s.intervals.push((x, row.pooled_ci95.0, row.pooled_ci95.1));
        if row.agents > 1 {
            s.scatter
                .extend(row.per_agent.iter().map(|a| (x, a.success)));
        }
    }
    for s in &mut series {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let axes = teleop_plots::Axes {
        caption: format!(
            "{} at {} Hz: success against gamma ({} episodes a cell, {} agent{}, {} seeds)",
            spec.profile.task,
            spec.profile.clock.rate_hz,
            spec.episodes,
            agents,
            if agents == 1 { "" } else { "s" },
            spec.seed_set()
        ),
        x: "gamma".into(),
        y: "success".into(),
        y_range: Some((0.0, 1.0)),
    };
    teleop_plots::line_chart(path, &axes, &series)?;
    Ok(())
}
