//! Agent model files: one safetensors file holding the network's f32
//! tensors (names as [`Weights::named`]) and, in the safetensors header's
//! metadata, `format` (`"teleop-agent"`), `format_version` and `agent` (the
//! JSON of [`FileMeta`]: task, dimensions, schedule, normaliser bounds, state
//! noise ratio, training-data summary).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use shared_types::TaskId;

use crate::AgentError;
use crate::agent::{Agent, AgentMeta};
use crate::model::{HIDDEN_LAYERS, LAYERS, Weights};
use crate::normalize::Normalizer;

/// Version of the file layout written by [`save`].
pub const FORMAT_VERSION: u32 = 1;
/// Value of the `format` metadata entry.
pub const FORMAT_NAME: &str = "teleop-agent";

/// The JSON metadata of a model file.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FileMeta {
    /// Agent metadata.
    pub agent: AgentMeta,
    /// State normaliser lower bounds (map to -1).
    pub state_min: Vec<f32>,
    /// State normaliser upper bounds (map to 1).
    pub state_max: Vec<f32>,
    /// Action normaliser lower bounds (map to -1; percentiles by default).
    pub action_min: Vec<f32>,
    /// Action normaliser upper bounds (map to 1).
    pub action_max: Vec<f32>,
}

/// Writes `agent` to `path` (atomically: a temporary file, then a rename).
pub fn save(agent: &Agent, path: &Path) -> Result<(), AgentError> {
    let meta = FileMeta {
        agent: agent.meta().clone(),
        state_min: agent.state_normalizer().min().to_vec(),
        state_max: agent.state_normalizer().max().to_vec(),
        action_min: agent.action_normalizer().min().to_vec(),
        action_max: agent.action_normalizer().max().to_vec(),
    };
    let json = serde_json::to_string(&meta).map_err(|e| malformed(path, e.to_string()))?;
    write_file(path, FORMAT_NAME, ("agent", json), agent.weights().named())
}

/// Writes `named` tensors with the metadata `format`, the format version
/// and `entry` to `path`, atomically (a temporary file, then a rename).
pub(crate) fn write_file(
    path: &Path,
    format: &str,
    entry: (&str, String),
    named: Vec<(String, Vec<usize>, &[f32])>,
) -> Result<(), AgentError> {
    let mut info = HashMap::new();
    info.insert("format".to_string(), format.to_string());
    info.insert("format_version".to_string(), FORMAT_VERSION.to_string());
    info.insert(entry.0.to_string(), entry.1);
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = named
        .into_iter()
        .map(|(name, shape, values)| {
            let b = values.iter().flat_map(|v| v.to_le_bytes()).collect();
            (name, shape, b)
        })
        .collect();
    let views = bytes
        .iter()
        .map(|(name, shape, b)| {
            TensorView::new(Dtype::F32, shape.clone(), b)
                .map(|v| (name.clone(), v))
                .map_err(|e| malformed(path, e.to_string()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let buffer =
        safetensors::serialize(views, Some(info)).map_err(|e| malformed(path, e.to_string()))?;
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, &buffer).map_err(|source| AgentError::Io {
        path: tmp.clone(),
        source,
    })?;
    std::fs::rename(&tmp, path).map_err(|source| AgentError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads a model file for `expected_task`; fails (naming the file) if it is
/// malformed, for another task, or has dimensions other than the task's.
pub fn load(path: &Path, expected_task: TaskId) -> Result<Agent, AgentError> {
    let agent = load_any(path)?;
    let m = agent.meta();
    check_task(path, expected_task, &m.task, m.state_dim, m.action_dim)?;
    Ok(agent)
}

/// [`load`], and also refuses a model trained on episodes of another
/// control rate than `rate_hz` (models from before the rate was recorded
/// carry none and are accepted).
pub fn load_for_rate(
    path: &Path,
    expected_task: TaskId,
    rate_hz: f64,
) -> Result<Agent, AgentError> {
    let agent = load(path, expected_task)?;
    check_rate(path, agent.meta().training.rate_hz, rate_hz)?;
    Ok(agent)
}

/// Refuses a model of another task than `expected` or with other
/// dimensions than its.
pub(crate) fn check_task(
    path: &Path,
    expected: TaskId,
    task: &str,
    state_dim: usize,
    action_dim: usize,
) -> Result<(), AgentError> {
    let spec = expected.spec();
    if task != spec.name {
        return Err(AgentError::WrongTask {
            path: path.to_path_buf(),
            expected: spec.name.to_string(),
            found: task.to_owned(),
        });
    }
    if state_dim != spec.observation_dim || action_dim != spec.action_dim {
        return Err(AgentError::WrongDims {
            path: path.to_path_buf(),
            task: spec.name.to_string(),
            expected_state: spec.observation_dim,
            expected_action: spec.action_dim,
            found_state: state_dim,
            found_action: action_dim,
        });
    }
    Ok(())
}

/// Refuses a model trained at another rate than `rate_hz` (one without a
/// recorded rate is accepted).
pub(crate) fn check_rate(
    path: &Path,
    trained_hz: Option<f64>,
    rate_hz: f64,
) -> Result<(), AgentError> {
    if let Some(trained_hz) = trained_hz
        && (trained_hz - rate_hz).abs() > 1e-6 * rate_hz.max(1.0)
    {
        return Err(AgentError::WrongRate {
            path: path.to_path_buf(),
            trained_hz,
            run_hz: rate_hz,
        });
    }
    Ok(())
}

/// Reads a model file without checking which task it is for (synthetic
/// models, tools).
pub fn load_any(path: &Path) -> Result<Agent, AgentError> {
    let buffer = read_file(path)?;
    let info = header_info(path, &buffer)?;
    check_format(path, &info, FORMAT_NAME)?;
    let json = info
        .get("agent")
        .ok_or_else(|| malformed(path, "no 'agent' metadata".into()))?;
    let meta: FileMeta =
        serde_json::from_str(json).map_err(|e| malformed(path, format!("metadata: {e}")))?;
    let tensors = SafeTensors::deserialize(&buffer).map_err(|e| malformed(path, e.to_string()))?;
    let a = &meta.agent;
    // Dimensions from the file: no product or sum of them may overflow.
    let chunk_dim = a
        .action_dim
        .checked_mul(a.horizon)
        .filter(|&d| d > 0)
        .ok_or_else(|| {
            malformed(
                path,
                format!(
                    "action dims {} x horizon {} are invalid",
                    a.action_dim, a.horizon
                ),
            )
        })?;
    let previous = if a.previous_action { a.action_dim } else { 0 };
    a.state_dim
        .checked_add(previous)
        .and_then(|c| c.checked_add(a.relative_positions.len().checked_mul(3)?))
        .and_then(|c| c.checked_add(chunk_dim))
        .ok_or_else(|| malformed(path, format!("state dims {} are invalid", a.state_dim)))?;
    let mut w = Weights {
        action_dim: chunk_dim,
        state_dim: a.condition_dim(),
        hidden: a.hidden,
        steps: a.steps,
        weights: Default::default(),
        biases: Default::default(),
        step_scale: Default::default(),
        step_shift: Default::default(),
    };
    let read = |name: &str, shape: &[usize]| read_f32(path, &tensors, name, shape);
    for l in 0..LAYERS {
        let (o, i) = w.layer_shape(l);
        w.weights[l] = read(&format!("l{l}.weight"), &[o, i])?;
        w.biases[l] = read(&format!("l{l}.bias"), &[o])?;
    }
    for l in 0..HIDDEN_LAYERS {
        w.step_scale[l] = read(&format!("l{l}.step_scale"), &[w.steps, w.hidden])?;
        w.step_shift[l] = read(&format!("l{l}.step_shift"), &[w.steps, w.hidden])?;
    }
    w.validate().map_err(|e| malformed(path, e))?;
    let state_norm = Normalizer::from_bounds(meta.state_min, meta.state_max)
        .map_err(|e| malformed(path, format!("state normaliser: {e}")))?;
    let action_norm = Normalizer::from_bounds(meta.action_min, meta.action_max)
        .map_err(|e| malformed(path, format!("action normaliser: {e}")))?;
    Agent::new(meta.agent, w, state_norm, action_norm).map_err(|e| malformed(path, e.to_string()))
}

/// The bytes of `path`.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, AgentError> {
    std::fs::read(path).map_err(|source| AgentError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The safetensors header metadata of `buffer` (the file `path`).
pub(crate) fn header_info(
    path: &Path,
    buffer: &[u8],
) -> Result<HashMap<String, String>, AgentError> {
    let (_, header) =
        SafeTensors::read_metadata(buffer).map_err(|e| malformed(path, e.to_string()))?;
    header
        .metadata()
        .clone()
        .ok_or_else(|| malformed(path, "no metadata".into()))
}

/// Refuses a file whose `format` is not `expected` or whose version this
/// build does not read.
pub(crate) fn check_format(
    path: &Path,
    info: &HashMap<String, String>,
    expected: &str,
) -> Result<(), AgentError> {
    match info.get("format") {
        Some(f) if f == expected => {}
        other => {
            return Err(malformed(
                path,
                format!("format is {other:?}, expected '{expected}'"),
            ));
        }
    }
    let version = info.get("format_version").map(String::as_str);
    if version != Some(FORMAT_VERSION.to_string().as_str()) {
        return Err(malformed(
            path,
            format!("format version {version:?}, this build reads {FORMAT_VERSION}"),
        ));
    }
    Ok(())
}

/// Tensor `name` of `tensors` (the file `path`) as f32, checked to be
/// F32 of `shape`.
pub(crate) fn read_f32(
    path: &Path,
    tensors: &SafeTensors<'_>,
    name: &str,
    shape: &[usize],
) -> Result<Vec<f32>, AgentError> {
    let t = tensors
        .tensor(name)
        .map_err(|e| malformed(path, format!("tensor {name}: {e}")))?;
    if t.dtype() != Dtype::F32 || t.shape() != shape {
        return Err(malformed(
            path,
            format!(
                "tensor {name} is {:?} {:?}, expected F32 {shape:?}",
                t.dtype(),
                t.shape()
            ),
        ));
    }
    Ok(t.data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

pub(crate) fn malformed(path: &Path, what: String) -> AgentError {
    AgentError::Malformed {
        path: PathBuf::from(path),
        what,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::TrainingSummary;
    use rand::SeedableRng;

    /// A model file as written before `horizon` and `previous_action`
    /// existed: its metadata has neither.
    #[test]
    fn a_file_from_before_chunking_and_the_previous_command_loads_as_before() {
        let (sd, ad) = (3, 2);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let weights = Weights::init(ad, sd, 8, 4, &mut rng);
        let meta = AgentMeta {
            task: "synthetic".into(),
            state_dim: sd,
            action_dim: ad,
            hidden: 8,
            steps: 4,
            beta_min: 1e-4,
            beta_max: 0.1,
            noise_ratio: 0.1,
            training: TrainingSummary::default(),
            horizon: 1,
            previous_action: false,
            relative_positions: Vec::new(),
        };
        let file = FileMeta {
            agent: meta.clone(),
            state_min: vec![-1.0; sd],
            state_max: vec![1.0; sd],
            action_min: vec![-1.0; ad],
            action_max: vec![1.0; ad],
        };
        let mut json: serde_json::Value = serde_json::to_value(&file).expect("json");
        let agent = json["agent"].as_object_mut().expect("object");
        assert!(agent.remove("horizon").is_some());
        assert!(agent.remove("previous_action").is_some());
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("old.safetensors");
        write_file(
            &path,
            FORMAT_NAME,
            ("agent", json.to_string()),
            weights.named(),
        )
        .expect("write");
        let loaded = load_any(&path).expect("an old file loads");
        assert_eq!(loaded.meta(), &meta);
        assert_eq!(loaded.weights(), &weights);
    }
}
