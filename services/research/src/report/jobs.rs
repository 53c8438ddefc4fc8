//! The report's work as jobs over files: collecting a dataset, training a
//! model, evaluating a cell. Each job writes one artefact under its
//! task's directory, atomically (a temporary name, then a rename), and a
//! job whose artefact exists is done: a run killed or interrupted goes on
//! where it stopped. Jobs whose inputs exist run on a few threads.

use std::path::{Path, PathBuf};
use std::sync::{Condvar, Mutex};
use std::time::Instant;

use anyhow::{Context, Result};
use shared_types::TaskId;
use teleop_experiment::eval::{self, CellResult, EvalSpec};

/// The run seed of every evaluated cell of the report: its figures are
/// reported, so a test seed ([`shared_types::seeds`]).
pub const REPORT_SEED: u64 = shared_types::seeds::DEFAULT_TEST_SEED;
use teleop_experiment::{AgentMode, InProcessGroup};
use teleop_profile::{SharedControl, stages};
use teleop_recorder::{Dataset, EpisodeRecord};
use teleop_train::{BcConfig, BcRnnConfig, TrainConfig};

use super::plan::{CellSpec, DatasetSpec, MAX_DEMO_BATCHES, ModelKind, ModelSpec, Sizes, TaskPlan};
use teleop_launcher::training::{Recipe, TrainingData, train_and_save};

/// The seed every model of the report is trained with.
const TRAINING_SEED: u64 = 0;

/// Where one task's artefacts live.
#[derive(Debug, Clone)]
pub struct Store {
    root: PathBuf,
}

impl Store {
    /// The store of `task` under `out`.
    pub fn new(out: &Path, task: &str) -> Self {
        Self {
            root: out.join(task),
        }
    }

    /// A dataset's directory.
    pub fn dataset(&self, name: &str) -> PathBuf {
        self.root.join("data").join(name)
    }

    /// The summary written last into a complete dataset.
    pub fn dataset_info(&self, name: &str) -> PathBuf {
        self.dataset(name).join("collection.json")
    }

    /// A model's file.
    pub fn model(&self, name: &str) -> PathBuf {
        self.root.join("models").join(format!("{name}.safetensors"))
    }

    /// What its training did.
    pub fn model_info(&self, name: &str) -> PathBuf {
        self.root.join("models").join(format!("{name}.json"))
    }

    /// A cell's results.
    pub fn cell(&self, name: &str) -> PathBuf {
        self.root.join("cells").join(format!("{name}.json"))
    }

    /// Why model `name` was left untrained, once its training has ended
    /// that way.
    pub fn untrained(&self, name: &str) -> Option<String> {
        read_json::<TrainingInfo>(&self.model_info(name))
            .ok()
            .and_then(|info| info.untrained)
    }
}

/// How a dataset's collection went (`collection.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CollectionInfo {
    /// Episodes run.
    pub episodes_run: u64,
    /// Of those, succeeded.
    pub successes: u64,
    /// Episodes kept in the dataset.
    pub kept: u64,
    /// Wall time (s).
    pub wall_s: f64,
    /// Why nothing was collected (the assisting model was not trained).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skipped: Option<String>,
}

/// What a model's training did (`<model>.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrainingInfo {
    /// Successful episodes learnt from.
    pub episodes: usize,
    /// Training pairs.
    pub pairs: usize,
    /// Epochs.
    pub epochs: usize,
    /// The last epoch's mean loss.
    pub final_loss: f32,
    /// Wall time of the training loop (s).
    pub train_s: f64,
    /// Why no model was trained (no successful episode in its data); its
    /// cells and the collections it would assist are then left out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub untrained: Option<String>,
}

impl TrainingInfo {
    /// The record of a model left untrained for `reason`.
    fn untrained(reason: String) -> Self {
        Self {
            episodes: 0,
            pairs: 0,
            epochs: 0,
            final_loss: 0.0,
            train_s: 0.0,
            untrained: Some(reason),
        }
    }
}

/// One unit of work.
#[derive(Debug, Clone, Copy)]
pub enum Job<'a> {
    /// Collect a dataset.
    Collect(&'a TaskPlan, &'a DatasetSpec),
    /// Train a model.
    Train(&'a TaskPlan, &'a ModelSpec),
    /// Evaluate a cell.
    Eval(&'a TaskPlan, &'a CellSpec),
}

impl Job<'_> {
    /// Every job of `plans`, collections first, then training, then cells.
    pub fn all(plans: &[TaskPlan]) -> Vec<Job<'_>> {
        let mut jobs = Vec::new();
        for p in plans {
            jobs.extend(p.datasets.iter().map(|d| Job::Collect(p, d)));
        }
        for p in plans {
            jobs.extend(p.models.iter().map(|m| Job::Train(p, m)));
        }
        for p in plans {
            jobs.extend(p.cells.iter().map(|c| Job::Eval(p, c)));
        }
        jobs
    }

    fn plan(&self) -> &TaskPlan {
        match self {
            Job::Collect(p, _) | Job::Train(p, _) | Job::Eval(p, _) => p,
        }
    }

    /// What it does, for progress lines.
    pub fn describe(&self) -> String {
        let task = &self.plan().task;
        match self {
            Job::Collect(_, d) => format!("{task}: collect {}", d.name),
            Job::Train(_, m) => format!("{task}: train {}", m.name),
            Job::Eval(_, c) => format!("{task}: evaluate {}", c.name),
        }
    }

    /// Its artefact exists.
    pub fn done(&self, out: &Path) -> bool {
        let store = Store::new(out, &self.plan().task);
        match self {
            Job::Collect(_, d) => store.dataset_info(&d.name).is_file(),
            Job::Train(_, m) => store.model_info(&m.name).is_file(),
            // A cell of an untrained model has nothing to evaluate.
            Job::Eval(_, c) => {
                store.cell(&c.name).is_file()
                    || c.model
                        .as_ref()
                        .is_some_and(|m| store.untrained(m).is_some())
            }
        }
    }

    /// Its inputs exist.
    pub fn ready(&self, out: &Path) -> bool {
        let store = Store::new(out, &self.plan().task);
        match self {
            Job::Collect(_, d) => d.assist.iter().all(|(m, _)| store.model_info(m).is_file()),
            Job::Train(_, m) => m.datasets.iter().all(|d| store.dataset_info(d).is_file()),
            Job::Eval(_, c) => c.model.iter().all(|m| store.model_info(m).is_file()),
        }
    }

    /// Does it; returns a line on what came out.
    pub fn run(&self, out: &Path, sizes: &Sizes) -> Result<String> {
        let store = Store::new(out, &self.plan().task);
        match self {
            Job::Collect(p, d) => collect(p, d, &store),
            Job::Train(p, m) => train_model(p, m, &store, sizes),
            Job::Eval(p, c) => evaluate(p, c, &store, sizes),
        }
    }
}

/// Writes `text` to `path` by way of a temporary file.
fn write_atomically(path: &Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

/// Reads a JSON artefact.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

fn collect(plan: &TaskPlan, spec: &DatasetSpec, store: &Store) -> Result<String> {
    let start = Instant::now();
    let dir = store.dataset(&spec.name);
    if dir.exists() {
        // An unfinished collection: start it again.
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut profile = plan.profile.clone();
    profile.operator.profile = spec.operator;
    profile.episodes = spec.episodes;
    profile.agent.bootstrap_episodes = 0;
    profile.agent.gamma = 0.0;
    profile.agent.model = None;
    let mut info = CollectionInfo {
        episodes_run: 0,
        successes: 0,
        kept: 0,
        wall_s: 0.0,
        skipped: None,
    };
    if let Some(reason) = spec.assist.as_ref().and_then(|(m, _)| store.untrained(m)) {
        let line = format!("not collected: its assisting model is untrained ({reason})");
        info.skipped = Some(line.clone());
        write_atomically(
            &store.dataset_info(&spec.name),
            &serde_json::to_string_pretty(&info)?,
        )?;
        return Ok(line);
    }
    let policy = match &spec.assist {
        Some((model, gamma)) => {
            profile.agent.model = Some(store.model(model));
            profile.agent.mode = SharedControl::Diffusion;
            profile.agent.gamma = *gamma;
            Some(stages::policy(&profile)?)
        }
        None => None,
    };
    let batches = if spec.demonstrations {
        MAX_DEMO_BATCHES
    } else {
        1
    };
    for batch in 0..batches {
        profile.seed = spec.seed.wrapping_add(1000 * batch);
        let mut group = InProcessGroup::new(&profile, true)?;
        if let Some(p) = &policy {
            group = group.with_policy(p.clone(), AgentMode::Shared)?;
        }
        let (_, records) = group.run(|_| {})?;
        for r in &records {
            info.episodes_run += 1;
            info.successes += u64::from(r.meta.success());
            let keep = !spec.demonstrations || (r.meta.success() && info.kept < spec.episodes);
            if keep {
                teleop_recorder::write_episode(&dir, r)
                    .with_context(|| format!("writing into {}", dir.display()))?;
                info.kept += 1;
            }
        }
        if !spec.demonstrations || info.kept >= spec.episodes {
            break;
        }
    }
    info.wall_s = start.elapsed().as_secs_f64();
    write_atomically(
        &store.dataset_info(&spec.name),
        &serde_json::to_string_pretty(&info)?,
    )?;
    let short = if spec.demonstrations && info.kept < spec.episodes {
        format!(
            " (short of the {} asked for after {MAX_DEMO_BATCHES} batches)",
            spec.episodes
        )
    } else {
        String::new()
    };
    Ok(format!(
        "{} of {} episodes succeeded, {} kept{short}",
        info.successes, info.episodes_run, info.kept
    ))
}

/// The recipe of `kind` for `task`'s episodes at `rate_hz`, seeded, with
/// the report's epochs.
fn recipe(kind: ModelKind, task: TaskId, rate_hz: f64, epochs: Option<usize>) -> Recipe {
    let seed = TRAINING_SEED;
    let recipe = match kind {
        ModelKind::Diffusion { noise_ratio } => Recipe::Diffusion(TrainConfig {
            seed,
            noise_ratio,
            ..TrainConfig::for_task(task, rate_hz)
        }),
        ModelKind::Bc => Recipe::Bc(BcConfig {
            seed,
            ..BcConfig::default()
        }),
        ModelKind::BcRnn => Recipe::BcRnn(BcRnnConfig {
            seed,
            ..BcRnnConfig::default()
        }),
    };
    recipe.with_epochs(epochs)
}

fn train_model(plan: &TaskPlan, spec: &ModelSpec, store: &Store, sizes: &Sizes) -> Result<String> {
    let mut records: Vec<EpisodeRecord> = Vec::new();
    for d in &spec.datasets {
        let dir = store.dataset(d);
        let all = Dataset::open(&dir)
            .and_then(|ds| ds.load_all())
            .with_context(|| format!("reading {}", dir.display()))?;
        records.extend(all.into_iter().filter(|r| r.meta.success()));
    }
    if records.is_empty() {
        let reason = format!(
            "no successful episode in {} (more episodes: --demos, --base-episodes)",
            spec.datasets.join(" + ")
        );
        write_atomically(
            &store.model_info(&spec.name),
            &serde_json::to_string_pretty(&TrainingInfo::untrained(reason.clone()))?,
        )?;
        return Ok(format!("not trained: {reason}"));
    }
    let recipe = recipe(
        spec.kind,
        plan.profile.task,
        plan.profile.clock.rate_hz,
        sizes.epochs,
    );
    let data = TrainingData::new(&recipe, &records, plan.profile.task)?;
    let path = store.model(&spec.name);
    let tmp = path.with_extension("safetensors.tmp");
    let trained = train_and_save(&recipe, &data, &tmp, true)?;
    std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    let info = TrainingInfo {
        episodes: records.len(),
        pairs: data.pairs().len(),
        epochs: trained.epochs,
        final_loss: trained.final_loss,
        train_s: trained.elapsed.as_secs_f64(),
        untrained: None,
    };
    write_atomically(
        &store.model_info(&spec.name),
        &serde_json::to_string_pretty(&info)?,
    )?;
    Ok(format!(
        "{} episodes, {} pairs, {} epochs in {:.1} s, loss {:.4}",
        info.episodes, info.pairs, info.epochs, info.train_s, info.final_loss
    ))
}

fn evaluate(plan: &TaskPlan, spec: &CellSpec, store: &Store, sizes: &Sizes) -> Result<String> {
    if let Some(reason) = spec.model.as_ref().and_then(|m| store.untrained(m)) {
        return Ok(format!("left out: its model is untrained ({reason})"));
    }
    let mut profile = plan.profile.clone();
    profile.agent.bootstrap_episodes = 0;
    profile.agent.model = None;
    let policy = match &spec.model {
        Some(m) => {
            let path = store.model(m);
            profile.agent.model = Some(path.clone());
            let kind = plan
                .models
                .iter()
                .find(|spec| &spec.name == m)
                .map(|spec| spec.kind)
                .with_context(|| format!("cell {}: no model {m} in the plan", spec.name))?;
            profile.agent.mode = match kind {
                ModelKind::Diffusion { .. } => SharedControl::Diffusion,
                ModelKind::Bc | ModelKind::BcRnn => SharedControl::BcBlend,
            };
            Some((stages::policy(&profile)?, path))
        }
        None => None,
    };
    let spec_eval = EvalSpec {
        profile,
        policy,
        operators: vec![spec.operator.into()],
        gammas: if spec.autonomous {
            Vec::new()
        } else {
            vec![spec.gamma]
        },
        autonomous: spec.autonomous,
        episodes: sizes.eval_episodes,
        seed: REPORT_SEED,
        allow_unrecorded_seeds: false,
    };
    let cells = eval::run(&spec_eval, |_, _, _| {}, |_| {})?;
    let cell: &CellResult = cells.first().context("the evaluation gave no cell")?;
    write_atomically(
        &store.cell(&spec.name),
        &serde_json::to_string_pretty(cell)?,
    )?;
    Ok(format!(
        "{}/{} succeeded in {:.1} s",
        cell.successes, cell.episodes, cell.wall_s
    ))
}

/// Runs every job of `jobs` not done yet on `threads` threads, each as soon
/// as its inputs exist, printing a line as each ends; stops at the first
/// failure (after the running ones end) or at Ctrl-C.
pub fn run_all(jobs: &[Job<'_>], out: &Path, sizes: &Sizes, threads: usize) -> Result<()> {
    struct State {
        /// Per job: not started, running, finished.
        started: Vec<bool>,
        running: usize,
        finished: usize,
        failure: Option<anyhow::Error>,
    }
    let todo: Vec<usize> = (0..jobs.len()).filter(|&i| !jobs[i].done(out)).collect();
    let total = todo.len();
    if total < jobs.len() {
        eprintln!(
            "teleop report: {} of {} jobs done earlier in {}; going on",
            jobs.len() - total,
            jobs.len(),
            out.display()
        );
    }
    let state = Mutex::new(State {
        started: vec![false; todo.len()],
        running: 0,
        finished: 0,
        failure: None,
    });
    let wake = Condvar::new();
    let worker = || {
        loop {
            let mut s = state.lock().unwrap_or_else(|e| e.into_inner());
            let next = loop {
                if s.failure.is_some() || s.finished == total {
                    return;
                }
                if teleop_runtime::ipc::stop_requested() {
                    s.failure.get_or_insert_with(|| {
                        anyhow::anyhow!("interrupted; run the same command again to go on")
                    });
                    wake.notify_all();
                    return;
                }
                let ready = (0..todo.len()).find(|&k| !s.started[k] && jobs[todo[k]].ready(out));
                match ready {
                    Some(k) => break k,
                    None if s.running == 0 => {
                        s.failure = Some(anyhow::anyhow!(
                            "no job can start: an input is missing (a bug in the report's plan)"
                        ));
                        wake.notify_all();
                        return;
                    }
                    None => {
                        s = wake.wait(s).unwrap_or_else(|e| e.into_inner());
                    }
                }
            };
            s.started[next] = true;
            s.running += 1;
            drop(s);
            let job = jobs[todo[next]];
            let start = Instant::now();
            let result = job.run(out, sizes);
            let mut s = state.lock().unwrap_or_else(|e| e.into_inner());
            s.running -= 1;
            s.finished += 1;
            match result {
                Ok(line) => eprintln!(
                    "  [{}/{total}] {} ({:.0} s): {line}",
                    s.finished,
                    job.describe(),
                    start.elapsed().as_secs_f64()
                ),
                Err(e) => {
                    s.failure
                        .get_or_insert(e.context(format!("{} failed", job.describe())));
                }
            }
            wake.notify_all();
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(worker);
        }
    });
    let s = state.into_inner().unwrap_or_else(|e| e.into_inner());
    match s.failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use teleop_profile::Profile;

    use super::*;
    use crate::report::plan::{alone_cell, dp_name, task_plan};

    /// A task whose operator never succeeds leaves its models untrained,
    /// their cells out and the collections they would assist empty, and
    /// the report goes on instead of failing.
    #[test]
    fn a_model_without_successful_episodes_is_left_untrained_and_its_dependants_out() {
        let out = tempfile::tempdir().expect("tempdir");
        let profile = Profile::from_toml_str("task = \"gripper-articulated\"").expect("profile");
        let sizes = Sizes {
            demos: 2,
            eval_episodes: 2,
            base_episodes: 2,
            extra_episodes: 2,
            epochs: Some(1),
        };
        let plan = task_plan(profile, &sizes, true);
        let store = Store::new(out.path(), &plan.task);
        // The 10H collection ran and nothing succeeded.
        std::fs::create_dir_all(store.dataset("10h")).expect("dataset dir");
        let empty = CollectionInfo {
            episodes_run: 2,
            successes: 0,
            kept: 0,
            wall_s: 0.0,
            skipped: None,
        };
        write_atomically(
            &store.dataset_info("10h"),
            &serde_json::to_string(&empty).expect("json"),
        )
        .expect("write");
        let dp10 = dp_name("10h", 0.1);
        let model = plan.models.iter().find(|m| m.name == dp10).expect("model");
        let line = Job::Train(&plan, model)
            .run(out.path(), &sizes)
            .expect("training an empty dataset is not an error");
        assert!(line.starts_with("not trained"), "{line}");
        assert!(!store.model(&dp10).exists(), "no model file");
        assert!(store.untrained(&dp10).is_some());

        let cell = plan
            .cells
            .iter()
            .find(|c| c.name == alone_cell(&dp10))
            .expect("cell");
        assert!(
            Job::Eval(&plan, cell).done(out.path()),
            "nothing to evaluate"
        );
        let line = Job::Eval(&plan, cell)
            .run(out.path(), &sizes)
            .expect("eval");
        assert!(line.starts_with("left out"), "{line}");
        assert!(!store.cell(&cell.name).exists());

        let assisted = plan.datasets.iter().find(|d| d.name == "30s").expect("30s");
        let job = Job::Collect(&plan, assisted);
        assert!(job.ready(out.path()));
        let line = job.run(out.path(), &sizes).expect("collect");
        assert!(line.starts_with("not collected"), "{line}");
        let info: CollectionInfo = read_json(&store.dataset_info("30s")).expect("info");
        assert_eq!(info.kept, 0);
        assert!(info.skipped.is_some());
    }
}
