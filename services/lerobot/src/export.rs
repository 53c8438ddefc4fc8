//! Our episodes as a LeRobot v3.0 dataset.
//!
//! ```text
//! OUT/meta/info.json                            the schema, fps, totals, paths
//! OUT/meta/stats.json                           per-feature statistics
//! OUT/meta/tasks.parquet                        task (index) -> task_index
//! OUT/meta/episodes/chunk-000/file-000.parquet  one row per episode
//! OUT/data/chunk-000/file-000.parquet           one row per frame
//! ```
//!
//! The whole export is written into a hidden sibling directory and renamed
//! into place at the end, so a failure leaves no half dataset.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{ListBuilder, StringBuilder};
use arrow_array::types::{Float64Type, Int64Type};
use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, Int64Array, ListArray, RecordBatch, StringArray,
    UInt64Array,
};
use arrow_schema::{Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use serde_json::{Value, json};
use shared_types::{TaskId, TaskSpec};
use teleop_dataset::{Dataset, EpisodeRecord, RecordError};

use crate::columns::{self, Values};
use crate::features::{self, Feature, Source};
use crate::layout;
use crate::stats::{self, FeatureStats};

/// What to export.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExportOptions {
    /// Only the episodes that succeeded (LeRobot datasets are usually
    /// demonstrations); otherwise every episode, with `teleop/success`.
    pub successful_only: bool,
    /// Replace an earlier LeRobot export at the output path.
    pub overwrite: bool,
}

/// What an export wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportSummary {
    /// The dataset directory.
    pub out: PathBuf,
    /// Our task name.
    pub task: String,
    /// Frames per second (the tick rate).
    pub fps: u32,
    /// Episodes written.
    pub episodes: usize,
    /// Frames written.
    pub frames: usize,
    /// Episodes left out (not successful, with `successful_only`).
    pub skipped: usize,
    /// Data files written.
    pub data_files: usize,
}

/// An export failed; nothing was left at the output path.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// An episode file could not be read.
    #[error(transparent)]
    Read(#[from] RecordError),
    /// Nothing to export.
    #[error("{dir}: no episodes to export{why}")]
    Empty {
        /// The dataset directory.
        dir: PathBuf,
        /// Why none (the filter), or empty.
        why: &'static str,
    },
    /// An episode does not fit the first one's schema.
    #[error(
        "{file}: {what} is {found}, the first episode's is {expected}: a LeRobot dataset has one schema and one fps"
    )]
    Mixed {
        /// The episode file.
        file: PathBuf,
        /// What differs.
        what: &'static str,
        /// This episode's.
        found: String,
        /// The first episode's.
        expected: String,
    },
    /// The episode's task is not in this build's catalog.
    #[error("{file}: unknown task {task:?}")]
    UnknownTask {
        /// The episode file.
        file: PathBuf,
        /// Its task name.
        task: String,
    },
    /// LeRobot's fps is an integer.
    #[error("{file}: tick rate {rate_hz} Hz is not a whole number of frames per second")]
    Rate {
        /// The episode file.
        file: PathBuf,
        /// Its rate.
        rate_hz: f64,
    },
    /// The output path holds something that is not an earlier export.
    #[error("{0}: exists and is not empty (pass --overwrite to replace an earlier LeRobot export)")]
    Exists(PathBuf),
    /// The output path holds something that is not a LeRobot dataset.
    #[error("{0}: exists and is not a LeRobot dataset (no meta/info.json); not replacing it")]
    NotLerobot(PathBuf),
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A parquet file could not be written.
    #[error("{path}: {source}")]
    Parquet {
        /// The file.
        path: PathBuf,
        /// The writer's error.
        source: parquet::errors::ParquetError,
    },
    /// A table could not be assembled (a bug, not bad input).
    #[error("{what}: {source}")]
    Arrow {
        /// The table.
        what: &'static str,
        /// Arrow's error.
        source: arrow_schema::ArrowError,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ExportError + '_ {
    move |source| ExportError::Io {
        path: path.to_owned(),
        source,
    }
}

/// The first episode's schema, which every other must match.
struct Schema0 {
    spec: &'static TaskSpec,
    robot_state_dim: usize,
    fps: u32,
    rate_hz: f64,
    features: Vec<Feature>,
}

impl Schema0 {
    fn of(file: &Path, record: &EpisodeRecord) -> Result<Self, ExportError> {
        let task = &record.meta.task;
        let id = TaskId::from_name(task).ok_or_else(|| ExportError::UnknownTask {
            file: file.to_owned(),
            task: task.clone(),
        })?;
        let rate_hz = record.meta.rate_hz;
        let fps = rate_hz.round();
        if !(1.0..=u32::MAX as f64).contains(&fps) || (rate_hz - fps).abs() > 1e-9 {
            return Err(ExportError::Rate {
                file: file.to_owned(),
                rate_hz,
            });
        }
        let spec = id.spec();
        Ok(Self {
            spec,
            robot_state_dim: record.robot_state_dim,
            fps: fps as u32,
            rate_hz,
            features: features::features(spec, record.robot_state_dim),
        })
    }

    fn check(&self, file: &Path, r: &EpisodeRecord) -> Result<(), ExportError> {
        let mixed = |what, found: String, expected: String| {
            Err(ExportError::Mixed {
                file: file.to_owned(),
                what,
                found,
                expected,
            })
        };
        if r.meta.task != self.spec.name {
            return mixed("the task", r.meta.task.clone(), self.spec.name.to_owned());
        }
        if r.meta.rate_hz != self.rate_hz {
            return mixed(
                "the tick rate",
                format!("{} Hz", r.meta.rate_hz),
                format!("{} Hz", self.rate_hz),
            );
        }
        let dims = [
            (
                "the observation width",
                r.observation_dim,
                self.spec.observation_dim,
            ),
            ("the action width", r.action_dim, self.spec.action_dim),
            (
                "the robot state width",
                r.robot_state_dim,
                self.robot_state_dim,
            ),
        ];
        for (what, found, expected) in dims {
            if found != expected {
                return mixed(what, found.to_string(), expected.to_string());
            }
        }
        Ok(())
    }
}

/// Where an episode is and what it held.
struct EpisodeEntry {
    length: usize,
    data_file: (usize, usize),
    from: usize,
    stats: Vec<FeatureStats>,
    meta: teleop_dataset::EpisodeMeta,
}

/// The data file being written and where the next one goes.
struct DataFiles {
    root: PathBuf,
    schema: Arc<Schema>,
    writer: Option<(PathBuf, ArrowWriter<File>)>,
    next: (usize, usize),
    written: usize,
}

impl DataFiles {
    fn properties() -> WriterProperties {
        // Snappy, as LeRobot's (pyarrow's) writer.
        WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .build()
    }

    /// Writes `batch` and returns the (chunk, file) it went to; starts the
    /// next file once this one holds `data_files_size_in_mb`.
    fn write(&mut self, batch: &RecordBatch) -> Result<(usize, usize), ExportError> {
        if self.writer.is_none() {
            let (chunk, file) = self.next;
            let path = self.root.join(layout::data_path(chunk, file));
            let parent = path.parent().unwrap_or(&self.root);
            std::fs::create_dir_all(parent).map_err(io(parent))?;
            let f = File::create(&path).map_err(io(&path))?;
            let w = ArrowWriter::try_new(f, self.schema.clone(), Some(Self::properties()))
                .map_err(|source| ExportError::Parquet {
                    path: path.clone(),
                    source,
                })?;
            self.writer = Some((path, w));
            self.written += 1;
        }
        let at = self.next;
        let Some((path, w)) = self.writer.as_mut() else {
            unreachable!("a writer was just made")
        };
        w.write(batch).map_err(|source| ExportError::Parquet {
            path: path.clone(),
            source,
        })?;
        if w.bytes_written() + w.in_progress_size() >= layout::DATA_FILES_SIZE_IN_MB << 20 {
            self.close()?;
            self.next = layout::next_file(self.next);
        }
        Ok(at)
    }

    fn close(&mut self) -> Result<(), ExportError> {
        if let Some((path, w)) = self.writer.take() {
            w.close()
                .map_err(|source| ExportError::Parquet { path, source })?;
        }
        Ok(())
    }
}

/// The values of `feature` over `record`'s rows (`episode_index` and the
/// export's running `index` from `first_index`).
fn values_of(
    feature: &Feature,
    record: &EpisodeRecord,
    episode_index: usize,
    first_index: usize,
) -> Values {
    let n = record.len();
    let tick0 = record.ticks.first().copied().unwrap_or(0);
    let ints = |f: &dyn Fn(usize) -> i64| Values::Int64((0..n).map(f).collect());
    match feature.source {
        Source::Observation => Values::Float32(record.observations.clone()),
        Source::Command => Values::Float32(record.commands.clone()),
        Source::HumanAction => Values::Float32(record.human_actions.clone()),
        Source::RobotState => Values::Float32(record.robot_states.clone()),
        Source::OperatorInput => Values::Float32(record.operator_inputs.clone()),
        Source::Gamma => Values::Float32(vec![record.meta.gamma; n]),
        Source::Timestamp => Values::Float32(
            record
                .ticks
                .iter()
                .map(|&t| (t.saturating_sub(tick0) as f64 / record.meta.rate_hz) as f32)
                .collect(),
        ),
        Source::CommandSource => ints(&|t| i64::from(record.command_sources[t])),
        Source::Phase => ints(&|t| i64::from(record.phases[t])),
        Source::Tick => ints(&|t| saturating_i64(record.ticks[t])),
        Source::Stamps => Values::Int64(record.stamps.iter().map(|&s| saturating_i64(s)).collect()),
        Source::FrameIndex => ints(&|t| t as i64),
        Source::EpisodeIndex => ints(&|_| episode_index as i64),
        Source::Index => ints(&|t| (first_index + t) as i64),
        Source::TaskIndex => ints(&|_| 0),
    }
}

/// JSON whose objects keep their keys' order (serde_json's `Map` sorts
/// them in this build): info.json lists the features in column order, as
/// LeRobot does.
enum Json {
    /// A value as serde_json writes it.
    Value(Value),
    /// An object in the given key order.
    Ordered(Vec<(String, Json)>),
}

impl serde::Serialize for Json {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Json::Value(v) => v.serialize(s),
            Json::Ordered(pairs) => s.collect_map(pairs.iter().map(|(k, v)| (k, v))),
        }
    }
}

/// An object of `pairs`, in their order.
fn ordered<K: Into<String>>(pairs: impl IntoIterator<Item = (K, Json)>) -> Json {
    Json::Ordered(pairs.into_iter().map(|(k, v)| (k.into(), v)).collect())
}

fn saturating_i64(x: u64) -> i64 {
    i64::try_from(x).unwrap_or(i64::MAX)
}

/// The data file's arrow schema, with the `huggingface` metadata that
/// `datasets` restores its `Features` from.
fn data_schema(features: &[Feature]) -> Schema {
    let fields: Vec<Field> = features
        .iter()
        .map(|f| Field::new(f.key, columns::data_type(f), true))
        .collect();
    let hf = ordered(
        features
            .iter()
            .map(|f| (f.key, Json::Value(f.hf_feature()))),
    );
    let text = serde_json::to_string(&ordered([("info", ordered([("features", hf)]))]))
        .unwrap_or_default();
    let metadata = [("huggingface".to_owned(), text)];
    Schema::new(fields).with_metadata(metadata)
}

/// Exports the episodes in `dataset` to a LeRobot v3.0 dataset at `out`;
/// `progress(done, total)` after each episode.
pub fn export(
    dataset: &Path,
    out: &Path,
    options: &ExportOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ExportSummary, ExportError> {
    let episodes = Dataset::open(dataset)?;
    if episodes.is_empty() {
        return Err(ExportError::Empty {
            dir: dataset.to_owned(),
            why: "",
        });
    }
    check_out(out, options.overwrite)?;
    let staging = staging_dir(out);
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(io(&staging))?;
    }
    let result = write_all(&episodes, &staging, options, progress).and_then(|mut summary| {
        if out.exists() {
            std::fs::remove_dir_all(out).map_err(io(out))?;
        }
        std::fs::rename(&staging, out).map_err(io(out))?;
        summary.out = out.to_owned();
        Ok(summary)
    });
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
    }
    result
}

/// The hidden sibling the export is written into.
fn staging_dir(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map_or_else(|| "lerobot".into(), |n| n.to_string_lossy().into_owned());
    out.with_file_name(format!(".{name}.partial"))
}

/// Refuses an output path that holds anything but an earlier export (and
/// that too without `overwrite`).
fn check_out(out: &Path, overwrite: bool) -> Result<(), ExportError> {
    let empty = match std::fs::read_dir(out) {
        Ok(mut entries) => entries.next().is_none(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => true,
        Err(e) => return Err(io(out)(e)),
    };
    if empty {
        return Ok(());
    }
    if !out.join(layout::INFO_PATH).is_file() {
        return Err(ExportError::NotLerobot(out.to_owned()));
    }
    if !overwrite {
        return Err(ExportError::Exists(out.to_owned()));
    }
    Ok(())
}

fn write_all(
    episodes: &Dataset,
    root: &Path,
    options: &ExportOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ExportSummary, ExportError> {
    let mut schema0: Option<Schema0> = None;
    let mut data: Option<DataFiles> = None;
    let mut entries: Vec<EpisodeEntry> = Vec::new();
    let mut frames = 0usize;
    let mut skipped = 0usize;
    for (i, file) in episodes.files().iter().enumerate() {
        let record = episodes.load(i)?;
        progress(i + 1, episodes.len());
        if options.successful_only && !record.meta.success() {
            skipped += 1;
            continue;
        }
        let s0 = match &schema0 {
            Some(s) => s,
            None => schema0.insert(Schema0::of(file, &record)?),
        };
        s0.check(file, &record)?;
        let files = data.get_or_insert_with(|| DataFiles {
            root: root.to_owned(),
            schema: Arc::new(data_schema(&s0.features)),
            writer: None,
            next: (0, 0),
            written: 0,
        });
        let episode_index = entries.len();
        let mut arrays = Vec::with_capacity(s0.features.len());
        let mut stats = Vec::with_capacity(s0.features.len());
        for feature in &s0.features {
            let values = values_of(feature, &record, episode_index, frames);
            stats.push(FeatureStats::of(&values.to_f64(), feature.width));
            arrays.push(columns::to_array(feature, values));
        }
        let batch = RecordBatch::try_new(files.schema.clone(), arrays).map_err(|source| {
            ExportError::Arrow {
                what: "the data table",
                source,
            }
        })?;
        let data_file = files.write(&batch)?;
        entries.push(EpisodeEntry {
            length: record.len(),
            data_file,
            from: frames,
            stats,
            meta: record.meta,
        });
        frames += batch.num_rows();
    }
    let (Some(s0), Some(mut files)) = (schema0, data) else {
        return Err(ExportError::Empty {
            dir: episodes.dir().to_owned(),
            why: " (none succeeded; --successful-only)",
        });
    };
    files.close()?;
    write_episodes(root, &s0, &entries)?;
    write_tasks(root, s0.spec)?;
    write_info(root, &s0, entries.len(), frames)?;
    write_stats(root, &s0, &entries)?;
    Ok(ExportSummary {
        out: root.to_owned(),
        task: s0.spec.name.to_owned(),
        fps: s0.fps,
        episodes: entries.len(),
        frames,
        skipped,
        data_files: files.written,
    })
}

/// Writes `batch` to a new parquet file at `root/rel`.
fn write_table(root: &Path, rel: &str, batch: &RecordBatch) -> Result<(), ExportError> {
    let path = root.join(rel);
    let parent = path.parent().unwrap_or(root);
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let file = File::create(&path).map_err(io(&path))?;
    let parquet = |source| ExportError::Parquet {
        path: path.clone(),
        source,
    };
    let mut w = ArrowWriter::try_new(file, batch.schema(), Some(DataFiles::properties()))
        .map_err(parquet)?;
    w.write(batch).map_err(parquet)?;
    w.close().map_err(parquet)?;
    Ok(())
}

fn batch(what: &'static str, columns: Vec<(String, ArrayRef)>) -> Result<RecordBatch, ExportError> {
    RecordBatch::try_from_iter(columns).map_err(|source| ExportError::Arrow { what, source })
}

/// `meta/episodes/chunk-000/file-000.parquet`: where each episode's frames
/// are, its stats, and our metadata (`teleop/...`).
fn write_episodes(root: &Path, s0: &Schema0, entries: &[EpisodeEntry]) -> Result<(), ExportError> {
    let ints = |f: &dyn Fn(usize, &EpisodeEntry) -> usize| -> ArrayRef {
        Arc::new(Int64Array::from_iter_values(
            entries.iter().enumerate().map(|(i, e)| f(i, e) as i64),
        ))
    };
    let strings = |f: &dyn Fn(&EpisodeEntry) -> String| -> ArrayRef {
        Arc::new(StringArray::from_iter_values(entries.iter().map(f)))
    };
    let mut tasks = ListBuilder::new(StringBuilder::new());
    for _ in entries {
        tasks.values().append_value(features::instruction(s0.spec));
        tasks.append(true);
    }
    let mut columns: Vec<(String, ArrayRef)> = vec![
        ("episode_index".into(), ints(&|i, _| i)),
        ("tasks".into(), Arc::new(tasks.finish())),
        ("length".into(), ints(&|_, e| e.length)),
        ("data/chunk_index".into(), ints(&|_, e| e.data_file.0)),
        ("data/file_index".into(), ints(&|_, e| e.data_file.1)),
        ("dataset_from_index".into(), ints(&|_, e| e.from)),
        ("dataset_to_index".into(), ints(&|_, e| e.from + e.length)),
        ("meta/episodes/chunk_index".into(), ints(&|_, _| 0)),
        ("meta/episodes/file_index".into(), ints(&|_, _| 0)),
    ];
    for (j, feature) in s0.features.iter().enumerate() {
        let Some(first) = entries.first() else { break };
        for (k, (stat, _)) in first.stats[j].values.iter().enumerate() {
            let list = ListArray::from_iter_primitive::<Float64Type, _, _>(
                entries
                    .iter()
                    .map(|e| Some(e.stats[j].values[k].1.iter().copied().map(Some))),
            );
            columns.push((format!("stats/{}/{stat}", feature.key), Arc::new(list)));
        }
        let counts = ListArray::from_iter_primitive::<Int64Type, _, _>(
            entries
                .iter()
                .map(|e| Some([Some(e.stats[j].count as i64)])),
        );
        columns.push((format!("stats/{}/count", feature.key), Arc::new(counts)));
    }
    let m = |e: &EpisodeEntry| e.meta.clone();
    columns.extend([
        ("teleop/task".into(), strings(&|e| m(e).task)),
        ("teleop/run_id".into(), strings(&|e| m(e).run_id)),
        (
            "teleop/episode".into(),
            Arc::new(UInt64Array::from_iter_values(
                entries.iter().map(|e| e.meta.episode),
            )) as ArrayRef,
        ),
        (
            "teleop/seed".into(),
            Arc::new(UInt64Array::from_iter_values(
                entries.iter().map(|e| e.meta.seed),
            )) as ArrayRef,
        ),
        ("teleop/outcome".into(), strings(&|e| m(e).outcome)),
        (
            "teleop/success".into(),
            Arc::new(BooleanArray::from_iter(
                entries.iter().map(|e| Some(e.meta.success())),
            )) as ArrayRef,
        ),
        (
            "teleop/operator_profile".into(),
            strings(&|e| m(e).operator_profile),
        ),
        (
            "teleop/gamma".into(),
            Arc::new(Float64Array::from_iter_values(
                entries.iter().map(|e| f64::from(e.meta.gamma)),
            )) as ArrayRef,
        ),
        (
            "teleop/rate_hz".into(),
            Arc::new(Float64Array::from_iter_values(
                entries.iter().map(|e| e.meta.rate_hz),
            )) as ArrayRef,
        ),
        ("teleop/clock_mode".into(), strings(&|e| m(e).clock_mode)),
        ("teleop/driver".into(), strings(&|e| m(e).driver)),
        ("teleop/profile".into(), strings(&|e| m(e).profile)),
    ]);
    write_table(
        root,
        &layout::episodes_path(0, 0),
        &batch("the episodes table", columns)?,
    )
}

/// `meta/tasks.parquet`: as pandas writes LeRobot's tasks DataFrame, the
/// task string is the index (named `task`) and `task_index` the column; the
/// `pandas` metadata tells `pd.read_parquet` so.
fn write_tasks(root: &Path, spec: &TaskSpec) -> Result<(), ExportError> {
    let b = batch(
        "the tasks table",
        vec![
            (
                "task_index".into(),
                Arc::new(Int64Array::from(vec![0i64])) as ArrayRef,
            ),
            (
                "task".into(),
                Arc::new(StringArray::from(vec![features::instruction(spec)])) as ArrayRef,
            ),
        ],
    )?;
    let pandas = json!({
        "index_columns": ["task"],
        "column_indexes": [{
            "name": null, "field_name": null, "pandas_type": "unicode",
            "numpy_type": "object", "metadata": { "encoding": "UTF-8" }
        }],
        "columns": [
            { "name": "task_index", "field_name": "task_index", "pandas_type": "int64",
              "numpy_type": "int64", "metadata": null },
            { "name": "task", "field_name": "task", "pandas_type": "unicode",
              "numpy_type": "object", "metadata": null }
        ],
        "creator": { "library": "teleop-lerobot", "version": env!("CARGO_PKG_VERSION") },
        "pandas_version": "2.2.3"
    });
    let schema = b
        .schema()
        .as_ref()
        .clone()
        .with_metadata([("pandas".to_owned(), pandas.to_string())]);
    let b = b
        .with_schema(Arc::new(schema))
        .map_err(|source| ExportError::Arrow {
            what: "the tasks table",
            source,
        })?;
    write_table(root, layout::TASKS_PATH, &b)
}

fn write_json(root: &Path, rel: &str, value: &Json) -> Result<(), ExportError> {
    let path = root.join(rel);
    let parent = path.parent().unwrap_or(root);
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let text = serde_json::to_string_pretty(value).unwrap_or_default();
    std::fs::write(&path, text + "\n").map_err(io(&path))
}

/// `meta/info.json`, as LeRobot's `create_empty_dataset_info` lays it out.
fn write_info(
    root: &Path,
    s0: &Schema0,
    episodes: usize,
    frames: usize,
) -> Result<(), ExportError> {
    let features = ordered(s0.features.iter().map(|f| (f.key, Json::Value(f.info()))));
    let robot_type = if s0.spec.id.is_hand() {
        "shadow_hand"
    } else {
        "franka_panda"
    };
    let v = |value: Value| Json::Value(value);
    let info = ordered([
        ("codebase_version", v(json!(layout::CODEBASE_VERSION))),
        ("robot_type", v(json!(robot_type))),
        ("total_episodes", v(json!(episodes))),
        ("total_frames", v(json!(frames))),
        ("total_tasks", v(json!(1))),
        ("chunks_size", v(json!(layout::CHUNKS_SIZE))),
        (
            "data_files_size_in_mb",
            v(json!(layout::DATA_FILES_SIZE_IN_MB)),
        ),
        (
            "video_files_size_in_mb",
            v(json!(layout::VIDEO_FILES_SIZE_IN_MB)),
        ),
        ("fps", v(json!(s0.fps))),
        ("splits", v(json!({ "train": format!("0:{episodes}") }))),
        ("data_path", v(json!(layout::DATA_PATH))),
        ("video_path", v(Value::Null)),
        ("features", features),
    ]);
    write_json(root, layout::INFO_PATH, &info)
}

/// `meta/stats.json`: every feature's statistics over the whole export.
fn write_stats(root: &Path, s0: &Schema0, entries: &[EpisodeEntry]) -> Result<(), ExportError> {
    let out = ordered(s0.features.iter().enumerate().map(|(j, feature)| {
        let parts: Vec<FeatureStats> = entries.iter().map(|e| e.stats[j].clone()).collect();
        (feature.key, Json::Value(stats::aggregate(&parts).to_json()))
    }));
    write_json(root, layout::STATS_PATH, &out)
}
