//! A LeRobot v3.0 dataset read back into our episode files.
//!
//! Our own exports come back whole (the task observation from
//! `teleop.observation`, the robot state from `observation.state`, the
//! other `teleop.*` columns and the episodes' `teleop/*` metadata). A
//! dataset another tool wrote (or one of our exports from before
//! `observation.environment_state`) needs only `observation.state` of our
//! task observation's width and `action` of its action's; what it
//! lacks is filled in and said so in [`ImportSummary::filled`]: the human
//! action is the action, the command source `human`, the robot state,
//! operator input, phase, gaps and stamps 0, the outcome `succeeded` (LeRobot
//! datasets hold demonstrations).

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::{Array, ArrayRef, RecordBatch};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde_json::Value;
use shared_types::{Stage, TaskId};
use teleop_dataset::{EpisodeMeta, EpisodeRecord, OPERATOR_INPUT_DIM, RecordError, Row};

use crate::columns::{self, ColumnError};
use crate::features;
use crate::layout;

/// How to read a dataset.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImportOptions {
    /// The task, for a dataset that does not name one of ours.
    pub task: Option<TaskId>,
}

/// What an import wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportSummary {
    /// The episode files written.
    pub files: Vec<PathBuf>,
    /// Frames read.
    pub frames: usize,
    /// Our task name.
    pub task: String,
    /// The columns the dataset lacked, filled with defaults.
    pub filled: Vec<&'static str>,
}

/// A dataset could not be read, or its episodes not written.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// `meta/info.json` is not JSON.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        source: serde_json::Error,
    },
    /// A parquet file could not be read.
    #[error("{path}: {source}")]
    Parquet {
        /// The file.
        path: PathBuf,
        /// The reader's error.
        source: parquet::errors::ParquetError,
    },
    /// A parquet file's row groups could not be decoded.
    #[error("{path}: {source}")]
    Arrow {
        /// The file.
        path: PathBuf,
        /// Arrow's error.
        source: arrow_schema::ArrowError,
    },
    /// Not a LeRobot v3 dataset.
    #[error("{path}: codebase_version {found:?}; this reads LeRobot v3.x datasets")]
    Version {
        /// `meta/info.json`.
        path: PathBuf,
        /// Its version.
        found: String,
    },
    /// Something the dataset must have is missing.
    #[error("{path}: no {what}")]
    Missing {
        /// The file.
        path: PathBuf,
        /// What.
        what: String,
    },
    /// A column does not hold what its feature says.
    #[error("{path}: column {column:?} {source}")]
    Column {
        /// The file.
        path: PathBuf,
        /// The column.
        column: String,
        /// What is wrong.
        source: ColumnError,
    },
    /// A value is out of its range (a negative tick, say).
    #[error("{path}: column {column:?}: {what}")]
    Value {
        /// The file.
        path: PathBuf,
        /// The column.
        column: String,
        /// What is wrong.
        what: String,
    },
    /// The dataset does not say which of our tasks it is.
    #[error(
        "{path}: the task {found:?} is none of ours; name it with --task ({})",
        task_names()
    )]
    NoTask {
        /// `meta/tasks.parquet`.
        path: PathBuf,
        /// The dataset's task.
        found: String,
    },
    /// A feature's width is not the task's.
    #[error("{path}: {feature} has {found} values per frame; task {task} has {expected}")]
    Shape {
        /// `meta/info.json`.
        path: PathBuf,
        /// The feature.
        feature: &'static str,
        /// Its width.
        found: usize,
        /// The task's.
        expected: usize,
        /// The task.
        task: &'static str,
    },
    /// `observation.state` is not the task observation's width (it is a
    /// robot state) and no `teleop.observation` holds the task observation.
    #[error(
        "{path}: observation.state has {found} values per frame, not the {expected} of task {task}'s observation, and there is no teleop.observation: an import needs the task observation our agents read"
    )]
    NoTaskObservation {
        /// `meta/info.json`.
        path: PathBuf,
        /// `observation.state`'s width.
        found: usize,
        /// The task observation's.
        expected: usize,
        /// The task.
        task: &'static str,
    },
    /// An episode file of the same run and number exists in the output.
    #[error("{0}: exists; import into another directory, or remove it")]
    Exists(PathBuf),
    /// An episode file could not be written.
    #[error(transparent)]
    Write(#[from] RecordError),
}

fn task_names() -> String {
    shared_types::tasks::CATALOG
        .iter()
        .map(|t| t.name)
        .collect::<Vec<_>>()
        .join(", ")
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ImportError + '_ {
    move |source| ImportError::Io {
        path: path.to_owned(),
        source,
    }
}

/// All row groups of a parquet file.
fn read_table(path: &Path) -> Result<Vec<RecordBatch>, ImportError> {
    let file = File::open(path).map_err(io(path))?;
    let parquet = |source| ImportError::Parquet {
        path: path.to_owned(),
        source,
    };
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .map_err(parquet)?;
    reader
        .collect::<Result<Vec<_>, _>>()
        .map_err(|source| ImportError::Arrow {
            path: path.to_owned(),
            source,
        })
}

/// The strings of a string column (of any of arrow's string types).
fn strings(array: &dyn Array) -> Option<Vec<Option<String>>> {
    let owned =
        |it: &mut dyn Iterator<Item = Option<&str>>| it.map(|s| s.map(str::to_owned)).collect();
    if let Some(a) = array.as_string_opt::<i32>() {
        Some(owned(&mut a.iter()))
    } else if let Some(a) = array.as_string_opt::<i64>() {
        Some(owned(&mut a.iter()))
    } else {
        array.as_string_view_opt().map(|a| owned(&mut a.iter()))
    }
}

/// A table's columns by name, all its row groups concatenated.
struct Table {
    path: PathBuf,
    columns: BTreeMap<String, Vec<ArrayRef>>,
    rows: usize,
}

impl Table {
    fn read(path: &Path) -> Result<Self, ImportError> {
        let mut columns: BTreeMap<String, Vec<ArrayRef>> = BTreeMap::new();
        let mut rows = 0;
        for batch in read_table(path)? {
            rows += batch.num_rows();
            for (field, array) in batch.schema().fields().iter().zip(batch.columns()) {
                columns
                    .entry(field.name().clone())
                    .or_default()
                    .push(array.clone());
            }
        }
        Ok(Self {
            path: path.to_owned(),
            columns,
            rows,
        })
    }

    fn has(&self, name: &str) -> bool {
        self.columns.contains_key(name)
    }

    fn column_error(&self, name: &str, source: ColumnError) -> ImportError {
        ImportError::Column {
            path: self.path.clone(),
            column: name.to_owned(),
            source,
        }
    }

    /// Column `name` read by `read`, `width` per row, its row groups
    /// concatenated; `None` when absent.
    fn values<T>(
        &self,
        name: &str,
        width: usize,
        read: fn(&dyn Array, usize) -> Result<Vec<T>, ColumnError>,
    ) -> Result<Option<Vec<T>>, ImportError> {
        let Some(parts) = self.columns.get(name) else {
            return Ok(None);
        };
        let mut out = Vec::with_capacity(self.rows * width);
        for part in parts {
            out.extend(read(part.as_ref(), width).map_err(|e| self.column_error(name, e))?);
        }
        Ok(Some(out))
    }

    /// Column `name` as f64, `width` per row; `None` when absent.
    fn f64s(&self, name: &str, width: usize) -> Result<Option<Vec<f64>>, ImportError> {
        self.values(name, width, columns::read_f64)
    }

    /// Column `name` as i64, `width` per row; `None` when absent.
    fn i64s(&self, name: &str, width: usize) -> Result<Option<Vec<i64>>, ImportError> {
        self.values(name, width, columns::read_i64)
    }

    /// Column `name` as non-negative integers.
    fn u64s(&self, name: &str, width: usize) -> Result<Option<Vec<u64>>, ImportError> {
        let Some(values) = self.i64s(name, width)? else {
            return Ok(None);
        };
        values
            .into_iter()
            .map(|v| {
                u64::try_from(v).map_err(|_| ImportError::Value {
                    path: self.path.clone(),
                    column: name.to_owned(),
                    what: format!("{v} is negative"),
                })
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    /// Column `name` as strings; `None` when absent.
    fn strings(&self, name: &str) -> Result<Option<Vec<Option<String>>>, ImportError> {
        let Some(parts) = self.columns.get(name) else {
            return Ok(None);
        };
        let mut out = Vec::with_capacity(self.rows);
        for part in parts {
            out.extend(strings(part.as_ref()).ok_or_else(|| {
                self.column_error(name, ColumnError::Type(part.data_type().to_string()))
            })?);
        }
        Ok(Some(out))
    }

    fn require<T>(&self, name: &str, column: Option<T>) -> Result<T, ImportError> {
        column.ok_or_else(|| ImportError::Missing {
            path: self.path.clone(),
            what: format!("column {name:?}"),
        })
    }
}

/// `meta/info.json`'s facts this reader needs.
struct Info {
    path: PathBuf,
    fps: f64,
    widths: BTreeMap<String, usize>,
}

impl Info {
    fn read(root: &Path) -> Result<Self, ImportError> {
        let path = root.join(layout::INFO_PATH);
        let text = std::fs::read_to_string(&path).map_err(io(&path))?;
        let info: Value = serde_json::from_str(&text).map_err(|source| ImportError::Json {
            path: path.clone(),
            source,
        })?;
        let missing = |what: &str| ImportError::Missing {
            path: path.clone(),
            what: what.to_owned(),
        };
        let version = info["codebase_version"]
            .as_str()
            .ok_or_else(|| missing("codebase_version"))?;
        if !version.starts_with("v3.") {
            return Err(ImportError::Version {
                path,
                found: version.to_owned(),
            });
        }
        let fps = info["fps"]
            .as_f64()
            .filter(|f| *f > 0.0)
            .ok_or_else(|| missing("fps"))?;
        let features = info["features"]
            .as_object()
            .ok_or_else(|| missing("features"))?;
        let widths = features
            .iter()
            .filter_map(|(k, f)| {
                let shape = f["shape"].as_array()?;
                let width = shape
                    .iter()
                    .map(|d| d.as_u64().unwrap_or(0) as usize)
                    .product();
                Some((k.clone(), width))
            })
            .collect();
        Ok(Self { path, fps, widths })
    }

    /// The width of `feature`, which must be the task's `expected`.
    fn width(
        &self,
        feature: &'static str,
        expected: usize,
        task: &'static str,
    ) -> Result<Option<usize>, ImportError> {
        match self.widths.get(feature) {
            None => Ok(None),
            Some(&found) if found == expected => Ok(Some(found)),
            Some(&found) => Err(ImportError::Shape {
                path: self.path.clone(),
                feature,
                found,
                expected,
                task,
            }),
        }
    }
}

/// The task of a dataset: our own name in the episodes table, the option,
/// or a task string that is one of our names or instructions.
fn find_task(
    root: &Path,
    episodes: &Table,
    options: &ImportOptions,
) -> Result<TaskId, ImportError> {
    let ours = episodes
        .strings("teleop/task")?
        .and_then(|v| v.into_iter().next().flatten())
        .and_then(|name| TaskId::from_name(&name));
    if let Some(id) = ours {
        return Ok(id);
    }
    if let Some(id) = options.task {
        return Ok(id);
    }
    let path = root.join(layout::TASKS_PATH);
    let tasks = Table::read(&path)?;
    let found = ["task", "__index_level_0__"]
        .iter()
        .find_map(|c| tasks.strings(c).ok().flatten())
        .and_then(|v| v.into_iter().flatten().next())
        .unwrap_or_default();
    shared_types::tasks::CATALOG
        .iter()
        .find(|s| s.name == found || features::instruction(s) == found)
        .map(|s| s.id)
        .ok_or(ImportError::NoTask { path, found })
}

/// Reads the LeRobot v3 dataset at `root` into episodes, in episode order.
pub fn read(
    root: &Path,
    options: &ImportOptions,
) -> Result<(Vec<EpisodeRecord>, Vec<&'static str>), ImportError> {
    let info = Info::read(root)?;
    let episodes_dir = root.join(layout::EPISODES_DIR);
    let episode_files = layout::table_files(&episodes_dir).map_err(io(&episodes_dir))?;
    let tables = episode_files
        .iter()
        .map(|f| Table::read(f))
        .collect::<Result<Vec<_>, _>>()?;
    let Some(first) = tables.first() else {
        return Err(ImportError::Missing {
            path: episodes_dir,
            what: "episodes table (chunk-*/file-*.parquet)".to_owned(),
        });
    };
    let mut metas = BTreeMap::new();
    let task = find_task(root, first, options)?;
    for table in &tables {
        read_metas(table, task, &info, root, &mut metas)?;
    }
    let data_dir = root.join(layout::DATA_DIR);
    let data_files = layout::table_files(&data_dir).map_err(io(&data_dir))?;
    if data_files.is_empty() {
        return Err(ImportError::Missing {
            path: data_dir,
            what: "data files (chunk-*/file-*.parquet)".to_owned(),
        });
    }
    let mut records: BTreeMap<i64, EpisodeRecord> = BTreeMap::new();
    let mut filled = Vec::new();
    for file in &data_files {
        let table = Table::read(file)?;
        read_rows(&table, task, &info, &metas, &mut records, &mut filled)?;
    }
    filled.sort_unstable();
    filled.dedup();
    Ok((records.into_values().collect(), filled))
}

/// The episodes table's rows into `metas` by episode index.
fn read_metas(
    table: &Table,
    task: TaskId,
    info: &Info,
    root: &Path,
    metas: &mut BTreeMap<i64, EpisodeMeta>,
) -> Result<(), ImportError> {
    let index = table.require("episode_index", table.i64s("episode_index", 1)?)?;
    let text = |name| table.strings(name);
    let (runs, outcomes, profiles, clocks, drivers, profile_toml, personas) = (
        text("teleop/run_id")?,
        text("teleop/outcome")?,
        text("teleop/operator_profile")?,
        text("teleop/clock_mode")?,
        text("teleop/driver")?,
        text("teleop/profile")?,
        text("teleop/persona")?,
    );
    let (numbers, seeds, assist_seeds) = (
        table.u64s("teleop/episode", 1)?,
        table.u64s("teleop/seed", 1)?,
        table.u64s("teleop/assist_seed", 1)?,
    );
    let (gammas, rates) = (
        table.f64s("teleop/gamma", 1)?,
        table.f64s("teleop/rate_hz", 1)?,
    );
    let dir_name = root
        .file_name()
        .map_or_else(|| "dataset".into(), |n| n.to_string_lossy().into_owned());
    let pick = |col: &Option<Vec<Option<String>>>, i: usize, default: &str| {
        col.as_ref()
            .and_then(|v| v.get(i).cloned().flatten())
            .unwrap_or_else(|| default.to_owned())
    };
    for (i, &e) in index.iter().enumerate() {
        let meta = EpisodeMeta {
            task: task.spec().name.to_owned(),
            episode: numbers.as_ref().map_or(e.max(0) as u64, |v| v[i]),
            seed: seeds.as_ref().map_or(0, |v| v[i]),
            outcome: pick(&outcomes, i, "succeeded"),
            operator_profile: pick(&profiles, i, "lerobot"),
            gamma: gammas.as_ref().map_or(0.0, |v| v[i] as f32),
            rate_hz: rates.as_ref().map_or(info.fps, |v| v[i]),
            clock_mode: pick(&clocks, i, "fixed-rate"),
            driver: pick(&drivers, i, "lerobot"),
            run_id: pick(&runs, i, &format!("lerobot-{dir_name}")),
            profile: pick(&profile_toml, i, ""),
            persona: pick(&personas, i, ""),
            assist_seed: assist_seeds.as_ref().map_or(0, |v| v[i]),
        };
        metas.insert(e, meta);
    }
    Ok(())
}

/// The data table's frames appended to their episodes in `records`.
fn read_rows(
    table: &Table,
    task: TaskId,
    info: &Info,
    metas: &BTreeMap<i64, EpisodeMeta>,
    records: &mut BTreeMap<i64, EpisodeRecord>,
    filled: &mut Vec<&'static str>,
) -> Result<(), ImportError> {
    let spec = task.spec();
    let robot_dim = teleop_dataset::robot_state_dim(task);
    // Ours: the task observation is `teleop.observation` and LeRobot's
    // state the robot's. Another tool's (or an export before the split):
    // `observation.state` is the task observation, the robot state ours.
    let (obs_key, robot_key) = if info.widths.contains_key("teleop.observation") {
        ("teleop.observation", "observation.state")
    } else {
        ("observation.state", "teleop.robot_state")
    };
    let obs_w = info
        .width(obs_key, spec.observation_dim, spec.name)
        .map_err(|e| match e {
            ImportError::Shape {
                path,
                feature: "observation.state",
                found,
                expected,
                task,
            } => ImportError::NoTaskObservation {
                path,
                found,
                expected,
                task,
            },
            e => e,
        })?;
    let act_w = info.width("action", spec.action_dim, spec.name)?;
    for (name, w) in [(obs_key, obs_w), ("action", act_w)] {
        if w.is_none() {
            return Err(ImportError::Missing {
                path: info.path.clone(),
                what: format!("feature {name:?}"),
            });
        }
    }
    info.width("teleop.human_action", spec.action_dim, spec.name)?;
    info.width(robot_key, robot_dim, spec.name)?;
    let obs = table.require(obs_key, table.f64s(obs_key, spec.observation_dim)?)?;
    let action = table.require("action", table.f64s("action", spec.action_dim)?)?;
    let episode = table.require("episode_index", table.i64s("episode_index", 1)?)?;
    let frame = table.require("frame_index", table.u64s("frame_index", 1)?)?;
    let mut optional = |name: &'static str, got: Option<Vec<f64>>| {
        if got.is_none() {
            filled.push(name);
        }
        got
    };
    let human = optional(
        "teleop.human_action",
        table.f64s("teleop.human_action", spec.action_dim)?,
    );
    let robot = optional(robot_key, table.f64s(robot_key, robot_dim)?);
    let input = optional(
        "teleop.operator_input",
        table.f64s("teleop.operator_input", OPERATOR_INPUT_DIM)?,
    );
    let source = optional(
        "teleop.command_source",
        table.f64s("teleop.command_source", 1)?,
    );
    let phase = optional("teleop.phase", table.f64s("teleop.phase", 1)?);
    let gaps = optional("teleop.gaps", table.f64s("teleop.gaps", 1)?);
    let agent = optional(
        "teleop.agent_action",
        table.f64s("teleop.agent_action", spec.action_dim)?,
    );
    let proposals = optional("teleop.proposal", table.f64s("teleop.proposal", 1)?);
    let denoise = optional(
        "teleop.denoise_steps",
        table.f64s("teleop.denoise_steps", 1)?,
    );
    let gammas = optional("teleop.gamma", table.f64s("teleop.gamma", 1)?);
    let flags = optional(
        "teleop.command_flags",
        table.f64s("teleop.command_flags", 1)?,
    );
    for name in ["teleop.tick", "teleop.stamps_ns"] {
        if !table.has(name) {
            filled.push(name);
        }
    }
    let ticks = table.u64s("teleop.tick", 1)?;
    let stamps = table.u64s("teleop.stamps_ns", Stage::COUNT)?;
    let f32s = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let wire = |v: &Option<Vec<f64>>, t: usize| {
        v.as_ref()
            .map_or(0, |v| v[t].clamp(0.0, u32::MAX as f64) as u32)
    };
    for t in 0..table.rows {
        let e = episode[t];
        let Some(meta) = metas.get(&e) else {
            return Err(ImportError::Value {
                path: table.path.clone(),
                column: "episode_index".to_owned(),
                what: format!("episode {e} is not in meta/episodes"),
            });
        };
        let record = records.entry(e).or_insert_with(|| {
            EpisodeRecord::new(meta.clone(), spec.observation_dim, spec.action_dim)
        });
        let slice = |v: &[f64], w: usize| f32s(&v[t * w..(t + 1) * w]);
        let mut operator_input = [0.0; OPERATOR_INPUT_DIM];
        if let Some(v) = &input {
            operator_input.copy_from_slice(&slice(v, OPERATOR_INPUT_DIM));
        }
        let mut row_stamps = [0; Stage::COUNT];
        if let Some(v) = &stamps {
            row_stamps.copy_from_slice(&v[t * Stage::COUNT..(t + 1) * Stage::COUNT]);
        }
        let command = slice(&action, spec.action_dim);
        record.push_row(&Row {
            tick: ticks.as_ref().map_or(frame[t], |v| v[t]),
            observation: slice(&obs, spec.observation_dim),
            robot_state: robot
                .as_ref()
                .map_or_else(Vec::new, |v| slice(v, robot_dim)),
            operator_input,
            human_action: human
                .as_ref()
                .map_or_else(|| command.clone(), |v| slice(v, spec.action_dim)),
            command,
            command_source: wire(&source, t),
            phase: wire(&phase, t),
            stamps: row_stamps,
            gaps: wire(&gaps, t),
            agent_action: agent
                .as_ref()
                .map_or_else(Vec::new, |v| slice(v, spec.action_dim)),
            proposal: wire(&proposals, t),
            denoise_steps: wire(&denoise, t),
            gamma: gammas.as_ref().map_or(meta.gamma, |v| v[t] as f32),
            command_flags: wire(&flags, t),
        });
    }
    Ok(())
}

/// Reads the LeRobot v3 dataset at `root` and writes its episodes into
/// `out` (our episode files); refuses before writing anything when an
/// episode's file exists there.
pub fn import(
    root: &Path,
    out: &Path,
    options: &ImportOptions,
) -> Result<ImportSummary, ImportError> {
    let (records, filled) = read(root, options)?;
    let Some(first) = records.first() else {
        return Err(ImportError::Missing {
            path: root.join(layout::DATA_DIR),
            what: "frames".to_owned(),
        });
    };
    let task = first.meta.task.clone();
    for r in &records {
        let path = out.join(r.file_name());
        if path.exists() {
            return Err(ImportError::Exists(path));
        }
    }
    let mut files = Vec::with_capacity(records.len());
    let mut frames = 0;
    for r in &records {
        frames += r.len();
        files.push(teleop_dataset::write_episode(out, r)?);
    }
    Ok(ImportSummary {
        files,
        frames,
        task,
        filled,
    })
}
