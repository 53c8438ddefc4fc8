//! The report's artefacts read back: every cell's results, every model's
//! training and every dataset's collection, per task.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Result;
use teleop_experiment::eval::CellResult;

use super::jobs::{CollectionInfo, Store, TrainingInfo, read_json};
use super::plan::TaskPlan;

/// One task's results.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TaskResults {
    /// The task.
    pub task: String,
    /// Its control rate (Hz).
    pub rate_hz: f64,
    /// Cells by name.
    pub cells: BTreeMap<String, CellResult>,
    /// Trainings by model name, in the plan's order.
    pub models: Vec<(String, TrainingInfo)>,
    /// Collections by dataset name, in the plan's order.
    pub datasets: Vec<(String, CollectionInfo)>,
}

impl TaskResults {
    /// Reads every artefact of `plan` under `out`.
    pub fn read(plan: &TaskPlan, out: &Path) -> Result<Self> {
        let store = Store::new(out, &plan.task);
        let mut cells = BTreeMap::new();
        for c in &plan.cells {
            if c.model
                .as_ref()
                .is_some_and(|m| store.untrained(m).is_some())
            {
                continue;
            }
            cells.insert(c.name.clone(), read_json(&store.cell(&c.name))?);
        }
        let models = plan
            .models
            .iter()
            .map(|m| Ok((m.name.clone(), read_json(&store.model_info(&m.name))?)))
            .collect::<Result<_>>()?;
        let datasets = plan
            .datasets
            .iter()
            .map(|d| Ok((d.name.clone(), read_json(&store.dataset_info(&d.name))?)))
            .collect::<Result<_>>()?;
        Ok(Self {
            task: plan.task.clone(),
            rate_hz: plan.profile.clock.rate_hz,
            cells,
            models,
            datasets,
        })
    }

    /// A cell by name.
    pub fn cell(&self, name: &str) -> Option<&CellResult> {
        self.cells.get(name)
    }
}
