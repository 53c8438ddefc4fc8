//! The `meta/` files of an export: the episodes table, the tasks table,
//! `info.json` and `stats.json`, written once the data files are.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::builder::{ListBuilder, StringBuilder};
use arrow_array::types::{Float64Type, Int64Type};
use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, Int64Array, ListArray, RecordBatch, StringArray,
    UInt64Array,
};
use parquet::arrow::ArrowWriter;
use serde_json::{Value, json};
use shared_types::TaskSpec;

use crate::export::{DataFiles, EpisodeEntry, ExportError, Schema0, io};
use crate::features;
use crate::layout;
use crate::stats::{self, FeatureStats};

/// JSON whose objects keep their keys' order (serde_json's `Map` sorts
/// them in this build): info.json lists the features in column order, as
/// LeRobot does.
pub(crate) enum Json {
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
pub(crate) fn ordered<K: Into<String>>(pairs: impl IntoIterator<Item = (K, Json)>) -> Json {
    Json::Ordered(pairs.into_iter().map(|(k, v)| (k.into(), v)).collect())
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
pub(crate) fn write_episodes(
    root: &Path,
    s0: &Schema0,
    entries: &[EpisodeEntry],
) -> Result<(), ExportError> {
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
        ("teleop/persona".into(), strings(&|e| m(e).persona)),
        (
            "teleop/assist_seed".into(),
            Arc::new(UInt64Array::from_iter_values(
                entries.iter().map(|e| e.meta.assist_seed),
            )) as ArrayRef,
        ),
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
pub(crate) fn write_tasks(root: &Path, spec: &TaskSpec) -> Result<(), ExportError> {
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
pub(crate) fn write_info(
    root: &Path,
    s0: &Schema0,
    episodes: usize,
    frames: usize,
) -> Result<(), ExportError> {
    let features = ordered(s0.features.iter().map(|f| (f.key, Json::Value(f.info()))));
    let robot_type = s0.spec.embodiment.spec().robot_type;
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
pub(crate) fn write_stats(
    root: &Path,
    s0: &Schema0,
    entries: &[EpisodeEntry],
) -> Result<(), ExportError> {
    let out = ordered(s0.features.iter().enumerate().map(|(j, feature)| {
        let parts: Vec<FeatureStats> = entries.iter().map(|e| e.stats[j].clone()).collect();
        (feature.key, Json::Value(stats::aggregate(&parts).to_json()))
    }));
    write_json(root, layout::STATS_PATH, &out)
}
