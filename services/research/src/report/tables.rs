//! The report's markdown: Tables I-III, the Fig. 1 and Fig. 4 figures as
//! tables, collection time, and what was trained on what. The paper's
//! figures (seed, `shared/REFERENCE.md`) stand beside ours where it has
//! them; its tasks are on a dexterous hand, ours on the gripper.

use std::fmt::Write as _;

use shared_types::TaskId;
use teleop_experiment::eval::CellResult;
use teleop_profile::OperatorSkill;

use super::plan::{
    ModelKind, NOISE_RATIOS, SHARED_GAMMAS, TABLE_III_GAMMA, TABLE_III_ROWS, alone_cell, dp_name,
    model_name, shared_cell,
};
use super::results::TaskResults;

/// The paper's Table II (autonomous success of DP per noise ratio r on its
/// pick-and-place, articulated and tool-use hand tasks).
const PAPER_TABLE_II: [(f32, [f64; 3]); 3] = [
    (0.0, [0.565, 0.661, 0.512]),
    (0.1, [0.620, 0.681, 0.547]),
    (0.3, [0.435, 0.216, 0.029]),
];

/// The paper's Table III (BC, DP on its articulated hand task).
const PAPER_TABLE_III: [(f64, f64); 3] = [(0.04, 0.10), (0.40, 0.30), (0.44, 0.63)];

/// `successes/episodes = rate% (low-high%)`, or `-` for a missing cell.
pub fn success(cell: Option<&CellResult>) -> String {
    match cell {
        Some(c) => format!(
            "{:.0}% ({:.0}-{:.0}) n={}",
            100.0 * c.success_rate,
            100.0 * c.ci95_low,
            100.0 * c.ci95_high,
            c.episodes
        ),
        None => "-".to_owned(),
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".to_owned(), |v| format!("{v:.digits$}"))
}

/// Table I: each kind trained on each operator's demonstrations, alone.
pub fn table_i(tasks: &[TaskResults]) -> String {
    let kinds = [
        ModelKind::Bc,
        ModelKind::BcRnn,
        ModelKind::Diffusion { noise_ratio: 0.1 },
    ];
    let mut out = String::from("| task |");
    for k in kinds {
        let _ = write!(out, " {0} skilled | {0} unskilled |", k.name());
    }
    out.push_str("\n|---|");
    out.push_str(&"---|".repeat(2 * kinds.len()));
    out.push('\n');
    for t in tasks {
        let _ = write!(out, "| {} |", t.task);
        for k in kinds {
            for data in ["skilled", "unskilled"] {
                let _ = write!(
                    out,
                    " {} |",
                    success(t.cell(&alone_cell(&model_name(k, data))))
                );
            }
        }
        out.push('\n');
    }
    out.push_str(
        "\nPaper (Table I, its dexterous-hand pick-and-place): DP 71% on skilled data, 1% on unskilled.\n",
    );
    out
}

/// Table II: the diffusion agent alone per state-noise ratio.
pub fn table_ii(tasks: &[TaskResults]) -> String {
    let mut out = String::from("| r |");
    for t in tasks {
        let _ = write!(out, " {} |", t.task);
    }
    out.push_str(" paper (hand pick-and-place / articulated / tool use) |\n|---|");
    out.push_str(&"---|".repeat(tasks.len() + 1));
    out.push('\n');
    for r in NOISE_RATIOS {
        let _ = write!(out, "| {r} |");
        for t in tasks {
            let _ = write!(
                out,
                " {} |",
                success(t.cell(&alone_cell(&dp_name("skilled", r))))
            );
        }
        let paper = PAPER_TABLE_II
            .iter()
            .find(|(pr, _)| (pr - r).abs() < 1e-6)
            .map_or("-".to_owned(), |(_, v)| {
                format!("{:.3} / {:.3} / {:.3}", v[0], v[1], v[2])
            });
        let _ = writeln!(out, " {paper} |");
    }
    out
}

/// Table III: BC and DP alone on 10H, 10H+30H and 10H+30S, per task (the
/// paper's figures are its articulated hand task's).
pub fn table_iii(tasks: &[TaskResults]) -> String {
    let mut out = format!(
        "S collected by the skilled operator with the 10H agent at gamma {TABLE_III_GAMMA}; the paper's figures are its articulated hand task's.\n\n| task | data | BC | DP | paper BC | paper DP |\n|---|---|---|---|---|---|\n"
    );
    for t in tasks {
        for ((row, data), (pbc, pdp)) in TABLE_III_ROWS.iter().zip(PAPER_TABLE_III) {
            let data = data.join("-");
            let _ = writeln!(
                out,
                "| {} | {row} | {} | {} | {pbc:.2} | {pdp:.2} |",
                t.task,
                success(t.cell(&alone_cell(&model_name(ModelKind::Bc, &data)))),
                success(t.cell(&alone_cell(&dp_name(&data, 0.1))))
            );
        }
    }
    out
}

/// The cells of Fig. 1 for `model` on `task`: gamma 0 (the unskilled
/// operator alone), the shared gammas, and 1 (the model alone).
pub fn fig1_series<'a>(task: &'a TaskResults, model: &str) -> Vec<(f32, Option<&'a CellResult>)> {
    let mut series = vec![(
        0.0,
        task.cell(&shared_cell(OperatorSkill::Unskilled, None, 0.0)),
    )];
    for g in SHARED_GAMMAS {
        series.push((
            g,
            task.cell(&shared_cell(OperatorSkill::Unskilled, Some(model), g)),
        ));
    }
    series.push((1.0, task.cell(&alone_cell(model))));
    series
}

/// Fig. 1 as a table: the unskilled operator's success with the diffusion
/// assist and with BC blending at each gamma.
pub fn fig1(tasks: &[TaskResults]) -> String {
    let dp = dp_name("skilled", 0.1);
    let bc = model_name(ModelKind::Bc, "skilled");
    let mut out =
        String::from("| task | gamma | diffusion assist | BC blending |\n|---|---|---|---|\n");
    for t in tasks {
        for ((g, d), (_, b)) in fig1_series(t, &dp).into_iter().zip(fig1_series(t, &bc)) {
            let label = if g == 0.0 {
                "0 (operator alone)".to_owned()
            } else if g == 1.0 {
                "1 (policy alone)".to_owned()
            } else {
                format!("{g}")
            };
            let _ = writeln!(
                out,
                "| {} | {label} | {} | {} |",
                t.task,
                success(d),
                success(b)
            );
        }
    }
    out
}

/// Fig. 4 as tables: the alignment of the diffusion assist with the
/// unskilled operator by tenth of the episode and by the operator's phase.
pub fn fig4(tasks: &[TaskResults]) -> String {
    let dp = dp_name("skilled", 0.1);
    let mut out = String::new();
    for t in tasks {
        let _ = writeln!(
            out,
            "{}, by tenth of the episode:\n\n| gamma | {} |\n|---|{}",
            t.task,
            (1..=10)
                .map(|i| format!("{}%", i * 10))
                .collect::<Vec<_>>()
                .join(" | "),
            "---|".repeat(10)
        );
        for g in SHARED_GAMMAS {
            let cell = t.cell(&shared_cell(OperatorSkill::Unskilled, Some(&dp), g));
            let tenths = cell.map_or_else(Vec::new, |c| c.alignment_by_tenth.clone());
            let values: Vec<_> = (0..10)
                .map(|i| opt(tenths.get(i).copied().flatten(), 2))
                .collect();
            let _ = writeln!(out, "| {g} | {} |", values.join(" | "));
        }
        let mut phases: Vec<String> = Vec::new();
        for g in SHARED_GAMMAS {
            if let Some(c) = t.cell(&shared_cell(OperatorSkill::Unskilled, Some(&dp), g)) {
                for p in &c.alignment_by_phase {
                    if !phases.contains(&p.phase) {
                        phases.push(p.phase.clone());
                    }
                }
            }
        }
        // In the order the operator goes through them (the catalog's);
        // a phase the catalog does not name goes last.
        let order = TaskId::from_name(&t.task).map_or(&[][..], |id| id.spec().phases);
        phases.sort_by_key(|p| order.iter().position(|o| o == p).unwrap_or(order.len()));
        let _ = writeln!(
            out,
            "\n{}, by the operator's phase (mean cosine, ticks):\n\n| gamma | {} |\n|---|{}",
            t.task,
            phases.join(" | "),
            "---|".repeat(phases.len())
        );
        for g in SHARED_GAMMAS {
            let cell = t.cell(&shared_cell(OperatorSkill::Unskilled, Some(&dp), g));
            let values: Vec<_> = phases
                .iter()
                .map(|name| {
                    cell.and_then(|c| c.alignment_by_phase.iter().find(|p| &p.phase == name))
                        .map_or("-".to_owned(), |p| {
                            format!("{:.2} ({})", p.alignment, p.ticks)
                        })
                })
                .collect();
            let _ = writeln!(out, "| {g} | {} |", values.join(" | "));
        }
        out.push('\n');
    }
    out
}

/// The collection rows: each operator alone and with the diffusion assist.
pub fn collection_rows(task: &TaskResults) -> Vec<(String, Option<&CellResult>)> {
    let dp = dp_name("skilled", 0.1);
    let mut rows = vec![(
        "unskilled alone".to_owned(),
        task.cell(&shared_cell(OperatorSkill::Unskilled, None, 0.0)),
    )];
    for g in SHARED_GAMMAS {
        rows.push((
            format!("unskilled, assist at {g}"),
            task.cell(&shared_cell(OperatorSkill::Unskilled, Some(&dp), g)),
        ));
    }
    rows.push((
        "skilled alone".to_owned(),
        task.cell(&shared_cell(OperatorSkill::Skilled, None, 0.0)),
    ));
    rows.push((
        "skilled, assist at 0.5".to_owned(),
        task.cell(&shared_cell(OperatorSkill::Skilled, Some(&dp), 0.5)),
    ));
    rows
}

/// Assisted against human-only collection: time and effort per success.
pub fn collection(tasks: &[TaskResults]) -> String {
    let mut out = String::from(
        "| task | operator | success | s per success | hand path per success (m) | alignment |\n|---|---|---|---|---|---|\n",
    );
    for t in tasks {
        for (label, c) in collection_rows(t) {
            let _ = writeln!(
                out,
                "| {} | {label} | {} | {} | {} | {} |",
                t.task,
                success(c),
                opt(c.and_then(|c| c.seconds_per_success), 1),
                opt(c.and_then(|c| c.hand_path_per_success_m), 2),
                opt(c.and_then(|c| c.alignment), 2)
            );
        }
    }
    out
}

/// The data and the training of every model.
pub fn training(tasks: &[TaskResults]) -> String {
    let mut out = String::from(
        "| task | dataset | episodes run | succeeded | kept |\n|---|---|---|---|---|\n",
    );
    for t in tasks {
        for (name, d) in &t.datasets {
            match &d.skipped {
                Some(why) => {
                    let _ = writeln!(out, "| {} | {name} | {why} | - | - |", t.task);
                }
                None => {
                    let _ = writeln!(
                        out,
                        "| {} | {name} | {} | {} | {} |",
                        t.task, d.episodes_run, d.successes, d.kept
                    );
                }
            }
        }
    }
    out.push_str(
        "\n| task | model | successful episodes | pairs | epochs | final loss | training (s) |\n|---|---|---|---|---|---|---|\n",
    );
    for t in tasks {
        for (name, m) in &t.models {
            match &m.untrained {
                Some(why) => {
                    let _ = writeln!(
                        out,
                        "| {} | {name} | not trained: {why} | - | - | - | - |",
                        t.task
                    );
                }
                None => {
                    let _ = writeln!(
                        out,
                        "| {} | {name} | {} | {} | {} | {:.4} | {:.1} |",
                        t.task, m.episodes, m.pairs, m.epochs, m.final_loss, m.train_s
                    );
                }
            }
        }
    }
    out
}
