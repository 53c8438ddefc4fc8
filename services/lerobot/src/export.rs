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

use arrow_array::RecordBatch;
use arrow_schema::{Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use shared_types::{TaskId, TaskSpec};
use teleop_dataset::{Dataset, EpisodeRecord, RecordError};

use self::meta_files::{Json, ordered};
use crate::columns::{self, Values};
use crate::features::{self, Feature, Source};
use crate::layout;
use crate::stats::FeatureStats;

mod meta_files;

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

pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ExportError + '_ {
    move |source| ExportError::Io {
        path: path.to_owned(),
        source,
    }
}

/// The first episode's schema, which every other must match.
pub(crate) struct Schema0 {
    pub(crate) spec: &'static TaskSpec,
    robot_state_dim: usize,
    pub(crate) fps: u32,
    rate_hz: f64,
    pub(crate) features: Vec<Feature>,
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
pub(crate) struct EpisodeEntry {
    pub(crate) length: usize,
    pub(crate) data_file: (usize, usize),
    pub(crate) from: usize,
    pub(crate) stats: Vec<FeatureStats>,
    pub(crate) meta: teleop_dataset::EpisodeMeta,
}

/// The data file being written and where the next one goes.
pub(crate) struct DataFiles {
    root: PathBuf,
    schema: Arc<Schema>,
    writer: Option<(PathBuf, ArrowWriter<File>)>,
    next: (usize, usize),
    written: usize,
}

impl DataFiles {
    pub(crate) fn properties() -> WriterProperties {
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
/// export's running `index` from `first_index`); `record` is of `spec`'s task.
fn values_of(
    feature: &Feature,
    spec: &TaskSpec,
    record: &EpisodeRecord,
    episode_index: usize,
    first_index: usize,
) -> Values {
    let n = record.len();
    let tick0 = record.ticks.first().copied().unwrap_or(0);
    let ints = |f: &dyn Fn(usize) -> i64| Values::Int64((0..n).map(f).collect());
    match feature.source {
        Source::Observation => Values::Float32(record.observations.clone()),
        Source::Environment => Values::Float32(
            (0..n)
                .flat_map(|t| {
                    let s = record.observation(t);
                    spec.scene_fields().flat_map(move |f| s[f.range()].to_vec())
                })
                .collect(),
        ),
        Source::Command => Values::Float32(record.commands.clone()),
        Source::HumanAction => Values::Float32(record.human_actions.clone()),
        Source::RobotState => Values::Float32(record.robot_states.clone()),
        Source::OperatorInput => Values::Float32(record.operator_inputs.clone()),
        Source::Gamma => Values::Float32(record.gammas.clone()),
        Source::AgentAction => Values::Float32(record.agent_actions.clone()),
        Source::Proposal => ints(&|t| i64::from(record.proposals[t])),
        Source::DenoiseSteps => ints(&|t| i64::from(record.denoise_steps[t])),
        Source::CommandFlags => ints(&|t| i64::from(record.command_flags[t])),
        Source::Timestamp => Values::Float32(
            record
                .ticks
                .iter()
                .map(|&t| (t.saturating_sub(tick0) as f64 / record.meta.rate_hz) as f32)
                .collect(),
        ),
        Source::CommandSource => ints(&|t| i64::from(record.command_sources[t])),
        Source::Phase => ints(&|t| i64::from(record.phases[t])),
        Source::Gaps => ints(&|t| i64::from(record.gaps[t])),
        Source::Tick => ints(&|t| saturating_i64(record.ticks[t])),
        Source::Stamps => Values::Int64(record.stamps.iter().map(|&s| saturating_i64(s)).collect()),
        Source::FrameIndex => ints(&|t| t as i64),
        Source::EpisodeIndex => ints(&|_| episode_index as i64),
        Source::Index => ints(&|t| (first_index + t) as i64),
        Source::TaskIndex => ints(&|_| 0),
    }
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
            let values = values_of(feature, s0.spec, &record, episode_index, frames);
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
    meta_files::write_episodes(root, &s0, &entries)?;
    meta_files::write_tasks(root, s0.spec)?;
    meta_files::write_info(root, &s0, entries.len(), frames)?;
    meta_files::write_stats(root, &s0, &entries)?;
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
