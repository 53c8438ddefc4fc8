//! What `teleop report` computes, as data: per task the datasets it
//! collects, the models it trains on them and the evaluation cells it
//! runs, each named, with the names of what it needs. Nothing here runs.

use teleop_profile::{OperatorSkill, Profile};

/// The run seed of the skilled demonstrations (Tables I, II, Fig. 1).
pub const SKILLED_SEED: u64 = 101;
/// The run seed of the unskilled demonstrations (Table I).
pub const UNSKILLED_SEED: u64 = 202;
/// The run seeds of Table III's 10H, +30H and +30S collections.
pub const TABLE_III_SEEDS: [u64; 3] = [303, 304, 305];
/// How many batches of `demos` episodes a demonstration set may take to
/// reach `demos` successes.
pub const MAX_DEMO_BATCHES: u64 = 6;
/// Table II's state-noise ratios; 0.1 is the default agent's.
pub const NOISE_RATIOS: [f32; 3] = [0.0, 0.1, 0.3];
/// Fig. 1's and Fig. 4's shared-control ratios.
pub const SHARED_GAMMAS: [f32; 3] = [0.25, 0.5, 0.75];
/// The gamma of Table III's shared-control collection (the first rung of
/// the joint-learning ladder).
pub const TABLE_III_GAMMA: f32 = 0.25;

/// The sizes of a report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sizes {
    /// Successful demonstrations per operator (Tables I, II).
    pub demos: u64,
    /// Evaluation episodes per cell.
    pub eval_episodes: u64,
    /// Table III's first human-only episodes (10H).
    pub base_episodes: u64,
    /// Table III's further episodes (+30H, +30S).
    pub extra_episodes: u64,
    /// Training epochs of every model (None: each kind's default).
    pub epochs: Option<usize>,
}

/// How a dataset is collected.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetSpec {
    /// Its name (the directory under `data/`).
    pub name: String,
    /// Who operates.
    pub operator: OperatorSkill,
    /// The run seed (of its first batch).
    pub seed: u64,
    /// Episodes to run (a demonstration set: successes to keep).
    pub episodes: u64,
    /// A demonstration set: batches of `episodes` until that many
    /// succeeded; only those are kept. Otherwise every episode is.
    pub demonstrations: bool,
    /// Collected with this model (a diffusion agent) at this gamma.
    pub assist: Option<(String, f32)>,
}

/// The kind of a model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModelKind {
    /// The diffusion agent with this state-noise ratio r.
    Diffusion {
        /// r = u / v (seed Table II).
        noise_ratio: f32,
    },
    /// The BC baseline.
    Bc,
    /// The BC-RNN baseline.
    BcRnn,
}

impl ModelKind {
    /// Its name in tables.
    pub fn name(&self) -> &'static str {
        match self {
            ModelKind::Diffusion { .. } => "DP",
            ModelKind::Bc => "BC",
            ModelKind::BcRnn => "BC-RNN",
        }
    }
}

/// A model to train.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSpec {
    /// Its name (the file under `models/`).
    pub name: String,
    /// What it is.
    pub kind: ModelKind,
    /// The datasets whose successful episodes it learns from.
    pub datasets: Vec<String>,
}

/// An evaluation cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSpec {
    /// Its name (the file under `cells/`).
    pub name: String,
    /// The model that acts (None: the operator alone).
    pub model: Option<String>,
    /// Who operates (ignored by an autonomous cell).
    pub operator: OperatorSkill,
    /// The control ratio (1 when autonomous).
    pub gamma: f32,
    /// The model alone.
    pub autonomous: bool,
}

/// One task's share of the report.
#[derive(Debug, Clone)]
pub struct TaskPlan {
    /// The profile of the task (lockstep; its rate).
    pub profile: Profile,
    /// Its task name (the directory of its artefacts).
    pub task: String,
    /// Datasets to collect.
    pub datasets: Vec<DatasetSpec>,
    /// Models to train.
    pub models: Vec<ModelSpec>,
    /// Cells to evaluate.
    pub cells: Vec<CellSpec>,
}

/// The name of the diffusion agent trained on `data` with noise ratio `r`.
pub fn dp_name(data: &str, r: f32) -> String {
    if (r - 0.1).abs() < 1e-6 {
        format!("dp-{data}")
    } else {
        format!("dp-r{r}-{data}")
    }
}

/// The name of a model of `kind` trained on `data`.
pub fn model_name(kind: ModelKind, data: &str) -> String {
    match kind {
        ModelKind::Diffusion { noise_ratio } => dp_name(data, noise_ratio),
        ModelKind::Bc => format!("bc-{data}"),
        ModelKind::BcRnn => format!("bc-rnn-{data}"),
    }
}

/// The name of the cell of `model` alone.
pub fn alone_cell(model: &str) -> String {
    format!("alone-{model}")
}

/// The name of the cell of `operator` with `model` (None: alone) at `gamma`.
pub fn shared_cell(operator: OperatorSkill, model: Option<&str>, gamma: f32) -> String {
    match model {
        Some(m) => format!("{}-{m}-g{gamma}", operator.name()),
        None => format!("{}-human", operator.name()),
    }
}

/// The datasets of Table III's rows, by name.
pub const TABLE_III_ROWS: [(&str, &[&str]); 3] = [
    ("10H", &["10h"]),
    ("10H+30H", &["10h", "30h"]),
    ("10H+30S", &["10h", "30s"]),
];

/// The plan for one task; `table_iii` adds Table III's collections and
/// models (the articulated task's).
pub fn task_plan(profile: Profile, sizes: &Sizes, table_iii: bool) -> TaskPlan {
    let task = profile.task.to_string();
    let mut datasets = vec![
        demonstrations("skilled", OperatorSkill::Skilled, SKILLED_SEED, sizes.demos),
        demonstrations(
            "unskilled",
            OperatorSkill::Unskilled,
            UNSKILLED_SEED,
            sizes.demos,
        ),
    ];
    let mut models = Vec::new();
    let mut cells = Vec::new();
    let model = |kind: ModelKind, data: &[&str]| ModelSpec {
        name: model_name(kind, &data.join("-")),
        kind,
        datasets: data.iter().map(|d| (*d).to_owned()).collect(),
    };
    // Table I: each kind on each operator's demonstrations.
    for data in ["skilled", "unskilled"] {
        for kind in [
            ModelKind::Bc,
            ModelKind::BcRnn,
            ModelKind::Diffusion { noise_ratio: 0.1 },
        ] {
            models.push(model(kind, &[data]));
        }
    }
    // Table II: the other noise ratios on the skilled demonstrations.
    for r in NOISE_RATIOS.into_iter().filter(|r| (r - 0.1).abs() > 1e-6) {
        models.push(model(ModelKind::Diffusion { noise_ratio: r }, &["skilled"]));
    }
    if table_iii {
        let [h10, h30, s30] = TABLE_III_SEEDS;
        let dp10 = dp_name("10h", 0.1);
        datasets.push(collection("10h", h10, sizes.base_episodes, None));
        datasets.push(collection("30h", h30, sizes.extra_episodes, None));
        datasets.push(collection(
            "30s",
            s30,
            sizes.extra_episodes,
            Some((dp10, TABLE_III_GAMMA)),
        ));
        for (_, data) in TABLE_III_ROWS {
            for kind in [ModelKind::Bc, ModelKind::Diffusion { noise_ratio: 0.1 }] {
                models.push(model(kind, data));
            }
        }
    }
    for m in &models {
        cells.push(CellSpec {
            name: alone_cell(&m.name),
            model: Some(m.name.clone()),
            operator: OperatorSkill::Skilled,
            gamma: 1.0,
            autonomous: true,
        });
    }
    // Fig. 1 and Fig. 4: the unskilled operator alone, with the diffusion
    // assist and with BC blending; the skilled operator alone and with
    // the assist at 0.5 (collection time).
    let human = |operator| CellSpec {
        name: shared_cell(operator, None, 0.0),
        model: None,
        operator,
        gamma: 0.0,
        autonomous: false,
    };
    let shared = |operator, model: String, gamma| CellSpec {
        name: shared_cell(operator, Some(&model), gamma),
        model: Some(model),
        operator,
        gamma,
        autonomous: false,
    };
    cells.push(human(OperatorSkill::Unskilled));
    for model in [
        dp_name("skilled", 0.1),
        model_name(ModelKind::Bc, "skilled"),
    ] {
        for g in SHARED_GAMMAS {
            cells.push(shared(OperatorSkill::Unskilled, model.clone(), g));
        }
    }
    cells.push(human(OperatorSkill::Skilled));
    cells.push(shared(OperatorSkill::Skilled, dp_name("skilled", 0.1), 0.5));
    TaskPlan {
        profile,
        task,
        datasets,
        models,
        cells,
    }
}

fn demonstrations(name: &str, operator: OperatorSkill, seed: u64, demos: u64) -> DatasetSpec {
    DatasetSpec {
        name: name.to_owned(),
        operator,
        seed,
        episodes: demos,
        demonstrations: true,
        assist: None,
    }
}

fn collection(name: &str, seed: u64, episodes: u64, assist: Option<(String, f32)>) -> DatasetSpec {
    DatasetSpec {
        name: name.to_owned(),
        operator: OperatorSkill::Skilled,
        seed,
        episodes,
        demonstrations: false,
        assist,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(table_iii: bool) -> TaskPlan {
        let profile = Profile::from_toml_str("task = \"gripper-articulated\"").expect("profile");
        let sizes = Sizes {
            demos: 5,
            eval_episodes: 2,
            base_episodes: 3,
            extra_episodes: 4,
            epochs: None,
        };
        task_plan(profile, &sizes, table_iii)
    }

    #[test]
    fn every_input_is_produced_by_the_plan_and_every_name_is_unique() {
        for table_iii in [false, true] {
            let p = plan(table_iii);
            let data: Vec<_> = p.datasets.iter().map(|d| d.name.as_str()).collect();
            let models: Vec<_> = p.models.iter().map(|m| m.name.as_str()).collect();
            let cells: Vec<_> = p.cells.iter().map(|c| c.name.as_str()).collect();
            for names in [&data, &models, &cells] {
                let mut sorted = names.to_vec();
                sorted.sort_unstable();
                sorted.dedup();
                assert_eq!(sorted.len(), names.len(), "{names:?}");
            }
            for m in &p.models {
                assert!(
                    m.datasets.iter().all(|d| data.contains(&d.as_str())),
                    "{m:?}"
                );
            }
            for c in &p.cells {
                assert!(
                    c.model.iter().all(|m| models.contains(&m.as_str())),
                    "{c:?}"
                );
            }
            for d in &p.datasets {
                assert!(d.assist.iter().all(|(m, _)| models.contains(&m.as_str())));
            }
            // Every model is evaluated alone.
            for m in &models {
                assert!(cells.contains(&alone_cell(m).as_str()), "{m}");
            }
        }
    }

    #[test]
    fn table_iii_collects_its_shared_data_with_the_10h_agent() {
        let p = plan(true);
        let s = p.datasets.iter().find(|d| d.name == "30s").expect("30s");
        assert_eq!(s.assist, Some(("dp-10h".to_owned(), TABLE_III_GAMMA)));
        assert_eq!(s.episodes, 4);
        assert!(p.models.iter().any(|m| m.name == "bc-10h-30s"));
        assert!(!plan(false).datasets.iter().any(|d| d.name == "30s"));
    }
}
