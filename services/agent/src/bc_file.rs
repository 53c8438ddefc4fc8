//! BC and BC-RNN policy files: the same safetensors layout as the agent's
//! ([`crate::file`]) with `format` `"teleop-bc"` (or `"teleop-bc-rnn"`)
//! and a `policy` entry (the JSON of [`BcFileMeta`]: task, dimensions,
//! normaliser bounds and the training summary with its control rate).

use std::path::Path;

use safetensors::tensor::SafeTensors;
use shared_types::TaskId;

use crate::AgentError;
use crate::bc::{BC_LAYERS, BcMeta, BcPolicy, BcWeights};
use crate::bc_rnn::{BcRnnMeta, BcRnnPolicy, BcRnnWeights};
use crate::file::{
    check_format, check_rate, check_task, header_info, malformed, read_f32, read_file, write_file,
};
use crate::normalize::Normalizer;

/// Value of the `format` metadata entry of a BC policy file.
pub const BC_FORMAT_NAME: &str = "teleop-bc";
/// Value of the `format` metadata entry of a BC-RNN policy file.
pub const BC_RNN_FORMAT_NAME: &str = "teleop-bc-rnn";

/// The JSON metadata of a BC (`M` = [`BcMeta`]) or BC-RNN policy file.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BcFileMeta<M = BcMeta> {
    /// Policy metadata.
    pub policy: M,
    /// State normaliser lower bounds (map to -1).
    pub state_min: Vec<f32>,
    /// State normaliser upper bounds (map to 1).
    pub state_max: Vec<f32>,
    /// Action normaliser lower bounds.
    pub action_min: Vec<f32>,
    /// Action normaliser upper bounds.
    pub action_max: Vec<f32>,
}

/// Writes `policy` to `path` (atomically).
pub fn save_bc(policy: &BcPolicy, path: &Path) -> Result<(), AgentError> {
    write_policy(
        path,
        BC_FORMAT_NAME,
        policy.meta(),
        (policy.state_normalizer(), policy.action_normalizer()),
        policy.weights().named(),
    )
}

/// Writes a policy file of `format` with the metadata `meta` and the
/// normalisers' bounds.
fn write_policy<M: serde::Serialize + Clone>(
    path: &Path,
    format: &str,
    meta: &M,
    (state, action): (&Normalizer, &Normalizer),
    named: Vec<(String, Vec<usize>, &[f32])>,
) -> Result<(), AgentError> {
    let meta = BcFileMeta {
        policy: meta.clone(),
        state_min: state.min().to_vec(),
        state_max: state.max().to_vec(),
        action_min: action.min().to_vec(),
        action_max: action.max().to_vec(),
    };
    let json = serde_json::to_string(&meta).map_err(|e| malformed(path, e.to_string()))?;
    write_file(path, format, ("policy", json), named)
}

/// The bytes of the policy file `path` of `format` and its metadata.
fn read_policy<M: serde::de::DeserializeOwned>(
    path: &Path,
    format: &str,
) -> Result<(Vec<u8>, BcFileMeta<M>), AgentError> {
    let buffer = read_file(path)?;
    let info = header_info(path, &buffer)?;
    check_format(path, &info, format)?;
    let json = info
        .get("policy")
        .ok_or_else(|| malformed(path, "no 'policy' metadata".into()))?;
    let meta = serde_json::from_str(json).map_err(|e| malformed(path, format!("metadata: {e}")))?;
    Ok((buffer, meta))
}

impl<M> BcFileMeta<M> {
    /// The state and action normalisers of the file `path`.
    fn normalizers(&self, path: &Path) -> Result<(Normalizer, Normalizer), AgentError> {
        let state = Normalizer::from_bounds(self.state_min.clone(), self.state_max.clone())
            .map_err(|e| malformed(path, format!("state normaliser: {e}")))?;
        let action = Normalizer::from_bounds(self.action_min.clone(), self.action_max.clone())
            .map_err(|e| malformed(path, format!("action normaliser: {e}")))?;
        Ok((state, action))
    }
}

/// Reads a BC policy file for a run of `task` at `rate_hz`; refuses
/// (naming the file) one that is malformed, of another task, dimensions or
/// control rate.
pub fn load_bc_for_rate(path: &Path, task: TaskId, rate_hz: f64) -> Result<BcPolicy, AgentError> {
    let policy = load_bc_any(path)?;
    let m = policy.meta();
    check_task(path, task, &m.task, m.state_dim, m.action_dim)?;
    check_rate(path, m.training.rate_hz, rate_hz)?;
    Ok(policy)
}

/// Reads a BC policy file without checking its task or rate.
pub fn load_bc_any(path: &Path) -> Result<BcPolicy, AgentError> {
    let (buffer, meta): (_, BcFileMeta) = read_policy(path, BC_FORMAT_NAME)?;
    let tensors = SafeTensors::deserialize(&buffer).map_err(|e| malformed(path, e.to_string()))?;
    let p = &meta.policy;
    let mut w = BcWeights {
        state_dim: p.state_dim,
        action_dim: p.action_dim,
        hidden: p.hidden,
        weights: Default::default(),
        biases: Default::default(),
    };
    for l in 0..BC_LAYERS {
        let (o, i) = w.layer_shape(l);
        w.weights[l] = read_f32(path, &tensors, &format!("l{l}.weight"), &[o, i])?;
        w.biases[l] = read_f32(path, &tensors, &format!("l{l}.bias"), &[o])?;
    }
    w.validate().map_err(|e| malformed(path, e))?;
    let (state_norm, action_norm) = meta.normalizers(path)?;
    BcPolicy::new(meta.policy, w, state_norm, action_norm)
        .map_err(|e| malformed(path, e.to_string()))
}

/// Writes a BC-RNN `policy` to `path` (atomically).
pub fn save_bc_rnn(policy: &BcRnnPolicy, path: &Path) -> Result<(), AgentError> {
    write_policy(
        path,
        BC_RNN_FORMAT_NAME,
        policy.meta(),
        (policy.state_normalizer(), policy.action_normalizer()),
        policy.weights().named(),
    )
}

/// Reads a BC-RNN policy file for a run of `task` at `rate_hz` (the checks
/// of [`load_bc_for_rate`]).
pub fn load_bc_rnn_for_rate(
    path: &Path,
    task: TaskId,
    rate_hz: f64,
) -> Result<BcRnnPolicy, AgentError> {
    let (buffer, meta): (_, BcFileMeta<BcRnnMeta>) = read_policy(path, BC_RNN_FORMAT_NAME)?;
    let p = &meta.policy;
    check_task(path, task, &p.task, p.state_dim, p.action_dim)?;
    check_rate(path, p.training.rate_hz, rate_hz)?;
    let tensors = SafeTensors::deserialize(&buffer).map_err(|e| malformed(path, e.to_string()))?;
    let (s, a, h) = (p.state_dim, p.action_dim, p.hidden);
    let read = |name: &str, shape: &[usize]| read_f32(path, &tensors, name, shape);
    let w = BcRnnWeights {
        state_dim: s,
        action_dim: a,
        hidden: h,
        w_ih: read("lstm.w_ih", &[4 * h, s])?,
        w_hh: read("lstm.w_hh", &[4 * h, h])?,
        bias: read("lstm.bias", &[4 * h])?,
        w_out: read("head.weight", &[a, h])?,
        b_out: read("head.bias", &[a])?,
    };
    w.validate().map_err(|e| malformed(path, e))?;
    let (state_norm, action_norm) = meta.normalizers(path)?;
    BcRnnPolicy::new(meta.policy, w, state_norm, action_norm)
        .map_err(|e| malformed(path, e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TrainingSummary;
    use crate::bc_rnn::{BcRnnMeta, BcRnnPolicy, BcRnnWeights};
    use crate::policy::{Policy, load_policy_for_rate};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn pick_place_policy(rate_hz: f64) -> BcPolicy {
        let task = TaskId::GripperPickPlace;
        let spec = task.spec();
        let (sd, ad) = (spec.observation_dim, spec.action_dim);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let meta = BcMeta {
            task: spec.name.into(),
            state_dim: sd,
            action_dim: ad,
            hidden: 16,
            training: TrainingSummary {
                rate_hz: Some(rate_hz),
                ..TrainingSummary::default()
            },
        };
        let s = Normalizer::from_bounds(vec![-1.0; sd], vec![1.0; sd]).expect("norm");
        let a = Normalizer::from_bounds(vec![-0.1; ad], vec![0.1; ad]).expect("norm");
        BcPolicy::new(meta, BcWeights::init(sd, ad, 16, &mut rng), s, a).expect("policy")
    }

    #[test]
    fn a_policy_file_round_trips_and_is_checked_against_the_run() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("bc.safetensors");
        let policy = pick_place_policy(10.0);
        save_bc(&policy, &path).expect("save");
        let back = load_bc_for_rate(&path, TaskId::GripperPickPlace, 10.0).expect("load");
        assert_eq!(back.meta(), policy.meta());
        assert_eq!(back.weights(), policy.weights());
        let state = vec![0.2; policy.meta().state_dim];
        assert_eq!(back.act(&state), policy.act(&state));

        let e = load_bc_for_rate(&path, TaskId::GripperPickPlace, 20.0).expect_err("rate");
        assert!(matches!(e, AgentError::WrongRate { .. }), "{e}");
        assert!(e.to_string().contains("bc.safetensors"), "{e}");
        let e = load_bc_for_rate(&path, TaskId::GripperCubePush, 10.0).expect_err("task");
        assert!(matches!(e, AgentError::WrongTask { .. }), "{e}");

        // Either kind through the one loader; the diffusion loader refuses.
        let p = load_policy_for_rate(&path, TaskId::GripperPickPlace, 10.0).expect("policy");
        assert!(matches!(p, Policy::Bc(_)), "{}", p.kind());
        let e = crate::load(&path, TaskId::GripperPickPlace).expect_err("not an agent");
        assert!(e.to_string().contains("teleop-bc"), "{e}");
    }

    #[test]
    fn a_bc_rnn_file_round_trips_through_the_one_loader() {
        let task = TaskId::GripperPickPlace;
        let spec = task.spec();
        let (sd, ad) = (spec.observation_dim, spec.action_dim);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let meta = BcRnnMeta {
            task: spec.name.into(),
            state_dim: sd,
            action_dim: ad,
            hidden: 8,
            seq_len: 5,
            training: TrainingSummary {
                rate_hz: Some(20.0),
                ..TrainingSummary::default()
            },
        };
        let s = Normalizer::from_bounds(vec![-1.0; sd], vec![1.0; sd]).expect("norm");
        let a = Normalizer::from_bounds(vec![-0.1; ad], vec![0.1; ad]).expect("norm");
        let policy =
            BcRnnPolicy::new(meta, BcRnnWeights::init(sd, ad, 8, &mut rng), s, a).expect("policy");
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("rnn.safetensors");
        save_bc_rnn(&policy, &path).expect("save");
        let back = load_bc_rnn_for_rate(&path, task, 20.0).expect("load");
        assert_eq!(back.weights(), policy.weights());
        assert_eq!(back.meta(), policy.meta());
        let e = load_bc_rnn_for_rate(&path, task, 10.0).expect_err("rate");
        assert!(matches!(e, AgentError::WrongRate { .. }), "{e}");
        let p = load_policy_for_rate(&path, task, 20.0).expect("policy");
        assert!(matches!(p, Policy::BcRnn(_)), "{}", p.kind());
        assert!(load_bc_any(&path).is_err(), "not a plain BC file");
    }

    #[test]
    fn a_truncated_policy_file_is_malformed() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("bc.safetensors");
        save_bc(&pick_place_policy(10.0), &path).expect("save");
        let bytes = std::fs::read(&path).expect("read");
        std::fs::write(&path, &bytes[..bytes.len() / 2]).expect("write");
        let e = load_bc_any(&path).expect_err("truncated");
        assert!(matches!(e, AgentError::Malformed { .. }), "{e}");
    }
}
