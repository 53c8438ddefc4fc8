//! The episode file: one safetensors file per episode.
//!
//! Tensors (T rows, one per tick, in tick order):
//!
//! | name | dtype | shape | content |
//! |---|---|---|---|
//! | `ticks` | U64 | [T] | tick numbers |
//! | `observations` | F32 | [T, obs_dim] | the task observation `s` |
//! | `robot_states` | F32 | [T, robot_state_dim] | the measured robot ([`robot_state_row`]) |
//! | `operator_inputs` | F32 | [T, 8] | wrist position 3, quaternion (x, y, z, w) 4, grip 1 |
//! | `human_actions` | F32 | [T, action_dim] | `a_h` |
//! | `commands` | F32 | [T, action_dim] | the command applied |
//! | `command_sources` | U32 | [T] | `shared_types::CommandSource` |
//! | `phases` | U32 | [T] | the operator's phase: 1 + index into `phase_names`, 0 unknown |
//! | `stamps` | U64 | [T, 8] | stage timestamps, `shared_types::Stage` order |
//! | `gaps` | U32 | [T] | parts the recorder never received ([`gaps`]), 0 for a whole row |
//!
//! Metadata (all strings): `format` (= [`FORMAT_VERSION`]), `task`,
//! `observation_dim`, `action_dim`, `robot_state_dim` (8 when absent: files
//! written before the hand), `episode`, `seed`, `outcome`,
//! `success`, `steps`, `operator_profile`, `gamma`, `rate_hz`, `clock_mode`,
//! `driver`, `run_id`, `phase_names` (the task's phases, comma-separated),
//! `profile` (the whole profile TOML). Files without `phases` or `gaps`
//! (written before them) read as all 0.

#![warn(missing_docs)]

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use shared_types::Embodiment;
use shared_types::{RobotState, Stage, TaskId};

/// Version of the episode file layout.
pub const FORMAT_VERSION: &str = "teleop-episode-1";
/// File extension of an episode.
pub const EXTENSION: &str = "safetensors";
/// Values per row of `robot_states` for an arm: 7 joints, gripper width.
pub const ARM_ROBOT_STATE_DIM: usize = 8;
/// Values per row of `robot_states` for a hand: 22 joints, then the
/// wrist's position 3 and quaternion (x, y, z, w) 4.
pub const HAND_ROBOT_STATE_DIM: usize = 29;

/// The parts of a row the recorder never received, as bits of
/// [`EpisodeRecord::gaps`]: a row is kept with its gaps marked (and the
/// missing values zero) rather than the whole episode thrown away.
pub mod gaps {
    /// The operator's input (it was restarting): `operator_inputs` and
    /// `phases` are zero.
    pub const OPERATOR_INPUT: u32 = 1;
    /// The human action `a_h` (ik-blend was restarting): `human_actions`
    /// is zero; the command is still what was applied.
    pub const HUMAN_ACTION: u32 = 2;
    /// The command the driver applied: `commands` is zero, and what the
    /// robot did in that period is unknown (training skips the row).
    pub const COMMAND: u32 = 4;
}

/// What the agent proposed at a row, as [`EpisodeRecord::proposals`]:
/// with the agent's action (`agent_actions`), the executed command, the
/// operator's action, gamma and k, a recorded teleoperation can be
/// recomputed and re-assisted offline by another agent.
pub mod proposal {
    /// No reply of the agent was recorded (no agent, gamma 0, or its reply
    /// was lost): `agent_actions` is zero.
    pub const NONE: u32 = 0;
    /// The agent's action `a_s` (the diffusion agent's denoised action, a
    /// BC policy's own), as the assist replied it; the command's source
    /// says whether the blend used it (a reply past the deadline is
    /// recorded but not blended).
    pub const PROPOSED: u32 = 1;
    /// The agent replied with an error status; `agent_actions` is zero and
    /// the operator's action went through.
    pub const REFUSED: u32 = 2;
}

/// The file name of episode `episode` of run `run_id` in a dataset.
pub fn episode_file_name(run_id: &str, episode: u64) -> String {
    format!("{run_id}-e{episode:05}.{EXTENSION}")
}

/// Values per row of `robot_states` for `task`'s robot (its embodiment's).
pub fn robot_state_dim(task: TaskId) -> usize {
    task.embodiment().spec().state_dim()
}

/// The `robot_states` row of `task`'s robot: an arm's 7 joints and its
/// gripper width; a hand's 22 joints and its wrist pose (the state's TCP).
/// Joints the state does not carry are 0.
pub fn robot_state_row(task: TaskId, state: &RobotState) -> Vec<f32> {
    let joints = task.embodiment().spec().state_joints;
    let mut row: Vec<f32> = state.joints().iter().copied().take(joints).collect();
    row.resize(joints, 0.0);
    match task.embodiment() {
        Embodiment::ArmGripper => row.push(state.gripper_width),
        Embodiment::DexterousHand => {
            row.extend_from_slice(&state.tcp_position);
            row.extend_from_slice(&state.tcp_orientation);
        }
    }
    row
}
/// Values per row of `operator_inputs`.
pub const OPERATOR_INPUT_DIM: usize = 8;

/// An episode file is unreadable or not what it should be.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not a valid safetensors file.
    #[error("{path}: not a safetensors episode: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// A tensor or metadata entry is missing or has the wrong type or shape.
    #[error("{path}: {what}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

/// What an episode was and how it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeMeta {
    /// Task name from the catalog.
    pub task: String,
    /// Episode index within its run.
    pub episode: u64,
    /// The episode's seed.
    pub seed: u64,
    /// `succeeded`, `timed-out` or `aborted`.
    pub outcome: String,
    /// Surrogate or human operator profile.
    pub operator_profile: String,
    /// Control ratio gamma during the episode.
    pub gamma: f32,
    /// Tick rate (Hz; in lockstep the simulated rate).
    pub rate_hz: f64,
    /// `fixed-rate` or `lockstep`.
    pub clock_mode: String,
    /// `sim` or `hardware`.
    pub driver: String,
    /// Identifier of the run that recorded it.
    pub run_id: String,
    /// The run's whole profile (TOML).
    pub profile: String,
    /// The surrogate persona who operated the episode (drawn from its seed
    /// for a set), `demonstrator` for the task plan as written, empty for
    /// a person or a file from before personas.
    pub persona: String,
    /// The run seed the assist's sampler noise derives from
    /// (`teleop_agent::sampling_seed(assist_seed, episode, tick)`).
    pub assist_seed: u64,
}

impl EpisodeMeta {
    /// Whether the task was solved.
    pub fn success(&self) -> bool {
        self.outcome == shared_types::EpisodeEventKind::Succeeded.name()
    }

    /// A filled-in example (tests, docs).
    pub fn example() -> Self {
        Self {
            task: TaskId::GripperPickPlace.spec().name.to_owned(),
            episode: 0,
            seed: 1,
            outcome: "succeeded".to_owned(),
            operator_profile: "skilled".to_owned(),
            gamma: 0.0,
            rate_hz: 20.0,
            clock_mode: "lockstep".to_owned(),
            driver: "sim".to_owned(),
            run_id: "example".to_owned(),
            profile: String::new(),
            persona: String::new(),
            assist_seed: 1,
        }
    }
}

/// One tick of an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Tick number.
    pub tick: u64,
    /// Observation (obs_dim values).
    pub observation: Vec<f32>,
    /// The measured robot ([`robot_state_row`]).
    pub robot_state: Vec<f32>,
    /// Wrist position, quaternion, grip.
    pub operator_input: [f32; OPERATOR_INPUT_DIM],
    /// `a_h` (action_dim values).
    pub human_action: Vec<f32>,
    /// The command (action_dim values).
    pub command: Vec<f32>,
    /// `CommandSource` as u32.
    pub command_source: u32,
    /// The operator's phase (`OperatorInput::phase`).
    pub phase: u32,
    /// Stage timestamps.
    pub stamps: [u64; Stage::COUNT],
    /// The parts never received ([`gaps`]).
    pub gaps: u32,
    /// The agent's proposal (action_dim values; empty: none).
    pub agent_action: Vec<f32>,
    /// Which proposal ([`proposal`]).
    pub proposal: u32,
    /// Network evaluations the agent spent (the diffusion agent's k).
    pub denoise_steps: u32,
    /// The effective gamma of the command.
    pub gamma: f32,
    /// The command's safety flags (`Command::FLAG_*`).
    pub command_flags: u32,
}

impl Row {
    /// A row of zeros for the given dimensions.
    pub fn zeros(observation_dim: usize, action_dim: usize) -> Self {
        Self {
            tick: 0,
            observation: vec![0.0; observation_dim],
            robot_state: Vec::new(),
            operator_input: [0.0; OPERATOR_INPUT_DIM],
            human_action: vec![0.0; action_dim],
            command: vec![0.0; action_dim],
            command_source: 0,
            phase: 0,
            stamps: [0; Stage::COUNT],
            gaps: 0,
            agent_action: Vec::new(),
            proposal: proposal::NONE,
            denoise_steps: 0,
            gamma: 0.0,
            command_flags: 0,
        }
    }
}

/// A whole episode in memory, column-major by field.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// Metadata.
    pub meta: EpisodeMeta,
    /// Observation dimension.
    pub observation_dim: usize,
    /// Action dimension.
    pub action_dim: usize,
    /// Values per robot state ([`robot_state_dim`] of the task).
    pub robot_state_dim: usize,
    /// Tick of each row.
    pub ticks: Vec<u64>,
    /// Observations, row-major [T, observation_dim].
    pub observations: Vec<f32>,
    /// Robot states, row-major [T, robot_state_dim].
    pub robot_states: Vec<f32>,
    /// Operator inputs, row-major [T, 8].
    pub operator_inputs: Vec<f32>,
    /// Human actions, row-major [T, action_dim].
    pub human_actions: Vec<f32>,
    /// Commands, row-major [T, action_dim].
    pub commands: Vec<f32>,
    /// Command sources [T].
    pub command_sources: Vec<u32>,
    /// The operator's phase of each row [T] (1 + index into the task's
    /// `shared_types::TaskSpec::phases`, 0 unknown).
    pub phases: Vec<u32>,
    /// Stage stamps, row-major [T, 8].
    pub stamps: Vec<u64>,
    /// The parts of each row never received [T] ([`gaps`]).
    pub gaps: Vec<u32>,
    /// The agent's proposals, row-major [T, action_dim] (zero where
    /// [`Self::proposals`] says none).
    pub agent_actions: Vec<f32>,
    /// Which proposal each row had [T] ([`proposal`]).
    pub proposals: Vec<u32>,
    /// The agent's network evaluations per row [T] (k).
    pub denoise_steps: Vec<u32>,
    /// The effective gamma of each row's command [T].
    pub gammas: Vec<f32>,
    /// Each command's safety flags [T] (`Command::FLAG_*`).
    pub command_flags: Vec<u32>,
}

impl EpisodeRecord {
    /// An empty episode; its robot state width is its task's (an arm's
    /// for a task this build does not know).
    pub fn new(meta: EpisodeMeta, observation_dim: usize, action_dim: usize) -> Self {
        let robot_state_dim =
            TaskId::from_name(&meta.task).map_or(ARM_ROBOT_STATE_DIM, robot_state_dim);
        Self {
            meta,
            observation_dim,
            action_dim,
            robot_state_dim,
            ticks: Vec::new(),
            observations: Vec::new(),
            robot_states: Vec::new(),
            operator_inputs: Vec::new(),
            human_actions: Vec::new(),
            commands: Vec::new(),
            command_sources: Vec::new(),
            phases: Vec::new(),
            stamps: Vec::new(),
            gaps: Vec::new(),
            agent_actions: Vec::new(),
            proposals: Vec::new(),
            denoise_steps: Vec::new(),
            gammas: Vec::new(),
            command_flags: Vec::new(),
        }
    }

    /// Appends a row (vectors are truncated or zero-padded to the dims).
    pub fn push_row(&mut self, row: &Row) {
        fn fit(dst: &mut Vec<f32>, src: &[f32], dim: usize) {
            let n = src.len().min(dim);
            dst.extend_from_slice(&src[..n]);
            dst.extend(std::iter::repeat_n(0.0, dim - n));
        }
        self.ticks.push(row.tick);
        fit(
            &mut self.observations,
            &row.observation,
            self.observation_dim,
        );
        fit(
            &mut self.robot_states,
            &row.robot_state,
            self.robot_state_dim,
        );
        self.operator_inputs.extend_from_slice(&row.operator_input);
        fit(&mut self.human_actions, &row.human_action, self.action_dim);
        fit(&mut self.commands, &row.command, self.action_dim);
        self.command_sources.push(row.command_source);
        self.phases.push(row.phase);
        self.stamps.extend_from_slice(&row.stamps);
        self.gaps.push(row.gaps);
        fit(&mut self.agent_actions, &row.agent_action, self.action_dim);
        self.proposals.push(row.proposal);
        self.denoise_steps.push(row.denoise_steps);
        self.gammas.push(row.gamma);
        self.command_flags.push(row.command_flags);
    }

    /// Number of rows (ticks).
    pub fn len(&self) -> usize {
        self.ticks.len()
    }

    /// Whether the episode has no rows.
    pub fn is_empty(&self) -> bool {
        self.ticks.is_empty()
    }

    /// Observation of row `t`.
    pub fn observation(&self, t: usize) -> &[f32] {
        &self.observations[t * self.observation_dim..(t + 1) * self.observation_dim]
    }

    /// Robot state of row `t`.
    pub fn robot_state(&self, t: usize) -> &[f32] {
        &self.robot_states[t * self.robot_state_dim..(t + 1) * self.robot_state_dim]
    }

    /// Human action of row `t`.
    pub fn human_action(&self, t: usize) -> &[f32] {
        &self.human_actions[t * self.action_dim..(t + 1) * self.action_dim]
    }

    /// Command of row `t`.
    pub fn command(&self, t: usize) -> &[f32] {
        &self.commands[t * self.action_dim..(t + 1) * self.action_dim]
    }

    /// Whether row `t`'s command is what the robot did in its period: not
    /// a period the driver held in, nor a command the recorder never got.
    /// The rows training learns from.
    pub fn command_applied(&self, t: usize) -> bool {
        self.command_sources.get(t) != Some(&(shared_types::CommandSource::Held as u32))
            && self.gaps.get(t).is_none_or(|g| g & gaps::COMMAND == 0)
    }

    /// Whether row `t` has the operator's input and the human action (what
    /// fidelity and alignment compare).
    pub fn human_action_known(&self, t: usize) -> bool {
        self.gaps
            .get(t)
            .is_none_or(|g| g & (gaps::OPERATOR_INPUT | gaps::HUMAN_ACTION) == 0)
    }

    /// Length of the path the operator's wrist travelled over the episode
    /// (m), over the rows whose input was received and finite (what an
    /// evaluation's hand path measures live).
    pub fn hand_path_m(&self) -> f64 {
        let mut path = 0.0;
        let mut last: Option<[f64; 3]> = None;
        for t in 0..self.len() {
            let input = &self.operator_inputs[t * OPERATOR_INPUT_DIM..t * OPERATOR_INPUT_DIM + 3];
            let known = self
                .gaps
                .get(t)
                .is_none_or(|g| g & gaps::OPERATOR_INPUT == 0);
            if !known || !input.iter().all(|v| v.is_finite()) {
                continue;
            }
            let wrist = [input[0] as f64, input[1] as f64, input[2] as f64];
            if let Some(l) = last {
                path += ((wrist[0] - l[0]).powi(2)
                    + (wrist[1] - l[1]).powi(2)
                    + (wrist[2] - l[2]).powi(2))
                .sqrt();
            }
            last = Some(wrist);
        }
        path
    }

    /// Rows with any part never received.
    pub fn rows_with_gaps(&self) -> usize {
        self.gaps.iter().filter(|g| **g != 0).count()
    }

    /// The agent's proposal at row `t`, if it made one.
    pub fn agent_action(&self, t: usize) -> Option<&[f32]> {
        (self.proposals.get(t) == Some(&proposal::PROPOSED))
            .then(|| &self.agent_actions[t * self.action_dim..(t + 1) * self.action_dim])
    }

    /// Stage stamps of row `t`.
    pub fn stamps_of(&self, t: usize) -> &[u64] {
        &self.stamps[t * Stage::COUNT..(t + 1) * Stage::COUNT]
    }

    /// The file name this episode is stored under.
    pub fn file_name(&self) -> String {
        episode_file_name(&self.meta.run_id, self.meta.episode)
    }

    fn metadata(&self) -> HashMap<String, String> {
        let m = &self.meta;
        [
            ("format", FORMAT_VERSION.to_owned()),
            ("task", m.task.clone()),
            ("observation_dim", self.observation_dim.to_string()),
            ("action_dim", self.action_dim.to_string()),
            ("robot_state_dim", self.robot_state_dim.to_string()),
            ("episode", m.episode.to_string()),
            ("seed", m.seed.to_string()),
            ("outcome", m.outcome.clone()),
            ("success", m.success().to_string()),
            ("steps", self.len().to_string()),
            ("operator_profile", m.operator_profile.clone()),
            ("gamma", m.gamma.to_string()),
            ("rate_hz", m.rate_hz.to_string()),
            ("clock_mode", m.clock_mode.clone()),
            ("driver", m.driver.clone()),
            ("run_id", m.run_id.clone()),
            (
                "phase_names",
                TaskId::from_name(&m.task)
                    .map(|t| t.spec().phases.join(","))
                    .unwrap_or_default(),
            ),
            ("profile", m.profile.clone()),
            ("persona", m.persona.clone()),
            ("assist_seed", m.assist_seed.to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .collect()
    }
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn u64_bytes(v: &[u64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn u32_bytes(v: &[u32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RecordError + '_ {
    move |source| RecordError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Writes `record` into `dir` atomically: a hidden temporary file is
/// written, synced and renamed to the final name, then the directory is
/// synced. Returns the final path.
pub fn write_episode(dir: &Path, record: &EpisodeRecord) -> Result<PathBuf, RecordError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let t = record.len();
    let buffers = [
        ("ticks", Dtype::U64, vec![t], u64_bytes(&record.ticks)),
        (
            "observations",
            Dtype::F32,
            vec![t, record.observation_dim],
            f32_bytes(&record.observations),
        ),
        (
            "robot_states",
            Dtype::F32,
            vec![t, record.robot_state_dim],
            f32_bytes(&record.robot_states),
        ),
        (
            "operator_inputs",
            Dtype::F32,
            vec![t, OPERATOR_INPUT_DIM],
            f32_bytes(&record.operator_inputs),
        ),
        (
            "human_actions",
            Dtype::F32,
            vec![t, record.action_dim],
            f32_bytes(&record.human_actions),
        ),
        (
            "commands",
            Dtype::F32,
            vec![t, record.action_dim],
            f32_bytes(&record.commands),
        ),
        (
            "command_sources",
            Dtype::U32,
            vec![t],
            u32_bytes(&record.command_sources),
        ),
        ("phases", Dtype::U32, vec![t], u32_bytes(&record.phases)),
        ("gaps", Dtype::U32, vec![t], u32_bytes(&record.gaps)),
        (
            "agent_actions",
            Dtype::F32,
            vec![t, record.action_dim],
            f32_bytes(&record.agent_actions),
        ),
        (
            "proposals",
            Dtype::U32,
            vec![t],
            u32_bytes(&record.proposals),
        ),
        (
            "denoise_steps",
            Dtype::U32,
            vec![t],
            u32_bytes(&record.denoise_steps),
        ),
        ("gammas", Dtype::F32, vec![t], f32_bytes(&record.gammas)),
        (
            "command_flags",
            Dtype::U32,
            vec![t],
            u32_bytes(&record.command_flags),
        ),
        (
            "stamps",
            Dtype::U64,
            vec![t, Stage::COUNT],
            u64_bytes(&record.stamps),
        ),
    ];
    let final_path = dir.join(record.file_name());
    let mut views = Vec::with_capacity(buffers.len());
    for (name, dtype, shape, bytes) in &buffers {
        let view =
            TensorView::new(*dtype, shape.clone(), bytes).map_err(|e| RecordError::Invalid {
                path: final_path.clone(),
                what: format!("tensor {name} does not match its shape: {e}"),
            })?;
        views.push((*name, view));
    }
    let bytes = safetensors::tensor::serialize(views, Some(record.metadata())).map_err(|e| {
        RecordError::Format {
            path: final_path.clone(),
            message: e.to_string(),
        }
    })?;
    let tmp_path = dir.join(format!(".{}.tmp", record.file_name()));
    let mut file = std::fs::File::create(&tmp_path).map_err(io(&tmp_path))?;
    file.write_all(&bytes).map_err(io(&tmp_path))?;
    file.sync_all().map_err(io(&tmp_path))?;
    drop(file);
    std::fs::rename(&tmp_path, &final_path).map_err(io(&final_path))?;
    if let Ok(d) = std::fs::File::open(dir) {
        // A directory fsync makes the rename durable; not all filesystems
        // support it, and the file is already complete either way.
        let _ = d.sync_all();
    }
    Ok(final_path)
}

/// Removes the temporary files of episodes of run `run_id` whose writer
/// died mid-write (a killed recorder), so the dataset holds only complete
/// episodes. Returns how many were removed.
pub fn remove_unfinished(dir: &Path, run_id: &str) -> Result<usize, RecordError> {
    let prefix = format!(".{run_id}-");
    let mut removed = 0;
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(io(dir)(e)),
    };
    for entry in entries {
        let path = entry.map_err(io(dir))?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name.starts_with(&prefix) && name.ends_with(".tmp") {
            std::fs::remove_file(&path).map_err(io(&path))?;
            removed += 1;
        }
    }
    Ok(removed)
}

struct Reader<'a> {
    path: &'a Path,
    tensors: SafeTensors<'a>,
    meta: HashMap<String, String>,
}

impl Reader<'_> {
    fn invalid(&self, what: String) -> RecordError {
        RecordError::Invalid {
            path: self.path.to_owned(),
            what,
        }
    }

    fn meta(&self, key: &str) -> Result<String, RecordError> {
        self.meta
            .get(key)
            .cloned()
            .ok_or_else(|| self.invalid(format!("metadata `{key}` is missing")))
    }

    fn meta_parse<T: std::str::FromStr>(&self, key: &str) -> Result<T, RecordError> {
        let text = self.meta(key)?;
        text.parse()
            .map_err(|_| self.invalid(format!("metadata `{key}` = {text:?} is not a valid number")))
    }

    fn tensor(&self, name: &str, dtype: Dtype, shape: &[usize]) -> Result<&[u8], RecordError> {
        let view = self
            .tensors
            .tensor(name)
            .map_err(|_| self.invalid(format!("tensor `{name}` is missing")))?;
        if view.dtype() != dtype || view.shape() != shape {
            return Err(self.invalid(format!(
                "tensor `{name}` is {:?} {:?}, expected {dtype:?} {shape:?}",
                view.dtype(),
                view.shape()
            )));
        }
        Ok(view.data())
    }

    fn f32s(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>, RecordError> {
        let data = self.tensor(name, Dtype::F32, shape)?;
        Ok(data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    fn u64s(&self, name: &str, shape: &[usize]) -> Result<Vec<u64>, RecordError> {
        let data = self.tensor(name, Dtype::U64, shape)?;
        Ok(data
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect())
    }

    fn u32s(&self, name: &str, shape: &[usize]) -> Result<Vec<u32>, RecordError> {
        let data = self.tensor(name, Dtype::U32, shape)?;
        Ok(data
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
}

/// Reads and checks one episode file.
pub fn read_episode(path: &Path) -> Result<EpisodeRecord, RecordError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let format_err = |e: safetensors::SafeTensorError| RecordError::Format {
        path: path.to_owned(),
        message: e.to_string(),
    };
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(format_err)?;
    let meta = header.metadata().clone().unwrap_or_default();
    let tensors = SafeTensors::deserialize(&bytes).map_err(format_err)?;
    let r = Reader {
        path,
        tensors,
        meta,
    };
    let format = r.meta("format")?;
    if format != FORMAT_VERSION {
        return Err(r.invalid(format!(
            "format {format:?}, this build reads {FORMAT_VERSION:?}"
        )));
    }
    let task = r.meta("task")?;
    let Some(task_id) = TaskId::from_name(&task) else {
        return Err(r.invalid(format!("unknown task {task:?}")));
    };
    let (obs_dim, act_dim): (usize, usize) = (
        r.meta_parse("observation_dim")?,
        r.meta_parse("action_dim")?,
    );
    let spec = task_id.spec();
    if (obs_dim, act_dim) != (spec.observation_dim, spec.action_dim) {
        return Err(r.invalid(format!(
            "dimensions {obs_dim}/{act_dim} do not match task {task} ({}/{})",
            spec.observation_dim, spec.action_dim
        )));
    }
    let robot_dim: usize = if r.meta.contains_key("robot_state_dim") {
        r.meta_parse("robot_state_dim")?
    } else {
        ARM_ROBOT_STATE_DIM
    };
    let t: usize = r.meta_parse("steps")?;
    let gamma: f32 = r.meta_parse("gamma")?;
    let names = r.tensors.names();
    let has = |name: &str| names.contains(&name);
    let record = EpisodeRecord {
        meta: EpisodeMeta {
            task,
            episode: r.meta_parse("episode")?,
            seed: r.meta_parse("seed")?,
            outcome: r.meta("outcome")?,
            operator_profile: r.meta("operator_profile")?,
            gamma,
            rate_hz: r.meta_parse("rate_hz")?,
            clock_mode: r.meta("clock_mode")?,
            driver: r.meta("driver")?,
            run_id: r.meta("run_id")?,
            profile: r.meta("profile")?,
            persona: r.meta.get("persona").cloned().unwrap_or_default(),
            assist_seed: if r.meta.contains_key("assist_seed") {
                r.meta_parse("assist_seed")?
            } else {
                0
            },
        },
        observation_dim: obs_dim,
        action_dim: act_dim,
        robot_state_dim: robot_dim,
        ticks: r.u64s("ticks", &[t])?,
        observations: r.f32s("observations", &[t, obs_dim])?,
        robot_states: r.f32s("robot_states", &[t, robot_dim])?,
        operator_inputs: r.f32s("operator_inputs", &[t, OPERATOR_INPUT_DIM])?,
        human_actions: r.f32s("human_actions", &[t, act_dim])?,
        commands: r.f32s("commands", &[t, act_dim])?,
        command_sources: r.u32s("command_sources", &[t])?,
        phases: if has("phases") {
            r.u32s("phases", &[t])?
        } else {
            vec![0; t]
        },
        stamps: r.u64s("stamps", &[t, Stage::COUNT])?,
        gaps: if has("gaps") {
            r.u32s("gaps", &[t])?
        } else {
            vec![0; t]
        },
        // Files from before provenance: no proposal, the episode's gamma.
        agent_actions: if has("agent_actions") {
            r.f32s("agent_actions", &[t, act_dim])?
        } else {
            vec![0.0; t * act_dim]
        },
        proposals: if has("proposals") {
            r.u32s("proposals", &[t])?
        } else {
            vec![proposal::NONE; t]
        },
        denoise_steps: if has("denoise_steps") {
            r.u32s("denoise_steps", &[t])?
        } else {
            vec![0; t]
        },
        gammas: if has("gammas") {
            r.f32s("gammas", &[t])?
        } else {
            vec![gamma; t]
        },
        command_flags: if has("command_flags") {
            r.u32s("command_flags", &[t])?
        } else {
            vec![0; t]
        },
    };
    Ok(record)
}

/// A dataset directory: its complete episode files, in name order.
#[derive(Debug, Clone)]
pub struct Dataset {
    dir: PathBuf,
    files: Vec<PathBuf>,
}

impl Dataset {
    /// Lists the episodes of `dir` (temporary files of episodes being
    /// written are not episodes).
    pub fn open(dir: &Path) -> Result<Self, RecordError> {
        let mut files = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(io(dir))? {
            let path = entry.map_err(io(dir))?.path();
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if !name.starts_with('.') && path.extension().is_some_and(|e| e == EXTENSION) {
                files.push(path);
            }
        }
        files.sort();
        Ok(Self {
            dir: dir.to_owned(),
            files,
        })
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Episode file paths.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Number of episodes.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// Whether the dataset has no episodes.
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }

    /// Reads episode `i`.
    pub fn load(&self, i: usize) -> Result<EpisodeRecord, RecordError> {
        let path = self.files.get(i).ok_or_else(|| RecordError::Invalid {
            path: self.dir.clone(),
            what: format!("no episode {i} (the dataset has {})", self.files.len()),
        })?;
        read_episode(path)
    }

    /// Reads every episode.
    pub fn load_all(&self) -> Result<Vec<EpisodeRecord>, RecordError> {
        self.files.iter().map(|p| read_episode(p)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(rows: usize) -> EpisodeRecord {
        let mut r = EpisodeRecord::new(EpisodeMeta::example(), 27, 8);
        for t in 0..rows {
            let mut row = Row::zeros(27, 8);
            row.tick = 100 + t as u64;
            row.observation = (0..27).map(|i| (t * 27 + i) as f32).collect();
            row.human_action = vec![t as f32; 8];
            row.command = vec![-(t as f32); 8];
            row.command_source = 1;
            row.phase = (t % 3) as u32;
            row.stamps[0] = 7 + t as u64;
            row.gaps = (t % 2) as u32 * gaps::OPERATOR_INPUT;
            if t % 3 != 0 {
                row.agent_action = vec![0.5 + t as f32; 8];
                row.proposal = proposal::PROPOSED;
                row.denoise_steps = 2 + t as u32;
            }
            row.gamma = 0.25 * (t % 4) as f32;
            row.command_flags = (t % 2) as u32;
            r.push_row(&row);
        }
        r.meta.persona = "dee".to_owned();
        r.meta.assist_seed = 77;
        r
    }

    #[test]
    fn a_hand_episode_keeps_all_its_joints_and_the_wrist_pose() {
        let task = TaskId::HandPickPlace;
        let spec = task.spec();
        let mut state = RobotState {
            joint_count: 22,
            tcp_position: [0.3, 0.1, 0.15],
            tcp_orientation: [0.0, 0.0, 0.6, 0.8],
            ..RobotState::default()
        };
        for (j, q) in state.joint_positions.iter_mut().enumerate() {
            *q = j as f32 * 0.01;
        }
        let meta = EpisodeMeta {
            task: spec.name.to_owned(),
            ..EpisodeMeta::example()
        };
        let mut r = EpisodeRecord::new(meta, spec.observation_dim, spec.action_dim);
        let mut row = Row::zeros(spec.observation_dim, spec.action_dim);
        row.robot_state = robot_state_row(task, &state);
        r.push_row(&row);
        let dir = tempfile::tempdir().expect("tmp");
        let back = read_episode(&write_episode(dir.path(), &r).expect("write")).expect("read");
        let s = back.robot_state(0);
        assert_eq!(s.len(), HAND_ROBOT_STATE_DIM);
        assert_eq!(&s[..22], &state.joint_positions[..22], "every finger joint");
        assert_eq!(&s[22..25], &state.tcp_position);
        assert_eq!(&s[25..], &state.tcp_orientation);
        // An arm keeps its 7 joints and the gripper width.
        let arm = RobotState {
            joint_count: 7,
            gripper_width: 0.04,
            ..state
        };
        let a = robot_state_row(TaskId::GripperPickPlace, &arm);
        assert_eq!(a.len(), ARM_ROBOT_STATE_DIM);
        assert_eq!((&a[..7], a[7]), (&state.joint_positions[..7], 0.04));
    }

    #[test]
    fn the_hand_path_skips_inputs_never_received_and_non_finite_ones() {
        let mut r = EpisodeRecord::new(EpisodeMeta::example(), 1, 1);
        let wrists = [
            [0.0, 0.0, 0.0],
            [0.3, 0.4, 0.0],
            [9.0, 9.0, 9.0],
            [f32::NAN, 0.0, 0.0],
            [0.3, 0.4, 1.0],
        ];
        for (t, w) in wrists.iter().enumerate() {
            let mut row = Row::zeros(1, 1);
            row.operator_input[..3].copy_from_slice(w);
            if t == 2 {
                row.gaps = gaps::OPERATOR_INPUT;
            }
            r.push_row(&row);
        }
        assert!((r.hand_path_m() - 1.5).abs() < 1e-6, "{}", r.hand_path_m());
    }

    #[test]
    fn round_trips_every_field() {
        let dir = tempfile::tempdir().expect("tmp");
        let r = record(5);
        let path = write_episode(dir.path(), &r).expect("write");
        assert_eq!(read_episode(&path).expect("read"), r);
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .expect("ls")
            .map(|e| e.expect("e").file_name())
            .collect();
        assert_eq!(names.len(), 1, "no temporary file stays behind: {names:?}");
    }

    #[test]
    fn rows_with_gaps_say_what_training_and_the_alignment_may_use() {
        let mut r = record(4);
        r.gaps = vec![0, gaps::OPERATOR_INPUT, gaps::COMMAND, 0];
        r.command_sources[3] = shared_types::CommandSource::Held as u32;
        let applied: Vec<bool> = (0..4).map(|t| r.command_applied(t)).collect();
        assert_eq!(applied, [true, true, false, false]);
        let known: Vec<bool> = (0..4).map(|t| r.human_action_known(t)).collect();
        assert_eq!(known, [true, false, true, true]);
        assert_eq!(r.rows_with_gaps(), 2);
    }

    #[test]
    fn each_row_says_what_the_agent_proposed_and_a_file_without_it_reads_as_none() {
        let r = record(3);
        assert_eq!(r.agent_action(0), None);
        assert_eq!(r.agent_action(1), Some(&[1.5_f32; 8][..]));
        assert_eq!(r.denoise_steps, [0, 3, 4]);
        assert_eq!(r.gammas, [0.0, 0.25, 0.5]);
        // A file from before provenance: the tensors are absent.
        let dir = tempfile::tempdir().expect("tmp");
        let mut old = r.clone();
        old.meta.persona.clear();
        let t = old.len();
        let path = write_without(
            dir.path(),
            &old,
            &[
                "agent_actions",
                "proposals",
                "denoise_steps",
                "gammas",
                "command_flags",
            ],
        );
        let back = read_episode(&path).expect("an older file reads");
        assert_eq!(back.proposals, vec![proposal::NONE; t]);
        assert_eq!(back.gammas, vec![old.meta.gamma; t]);
        assert_eq!(back.agent_actions.len(), t * 8);
        assert_eq!(back.observations, r.observations);
    }

    /// `record` written with the tensors `skip` left out (as a file made
    /// before they existed).
    fn write_without(dir: &Path, record: &EpisodeRecord, skip: &[&str]) -> PathBuf {
        let full = write_episode(dir, &{
            let mut r = record.clone();
            let t = r.len();
            r.agent_actions = vec![0.0; t * r.action_dim];
            r.proposals = vec![0; t];
            r.denoise_steps = vec![0; t];
            r.gammas = vec![0.0; t];
            r.command_flags = vec![0; t];
            r
        })
        .expect("write");
        let bytes = std::fs::read(&full).expect("read");
        let tensors = SafeTensors::deserialize(&bytes).expect("parse");
        let (_, header) = SafeTensors::read_metadata(&bytes).expect("header");
        let kept: Vec<(String, TensorView<'_>)> = tensors
            .tensors()
            .into_iter()
            .filter(|(name, _)| !skip.contains(&name.as_str()))
            .collect();
        let out =
            safetensors::tensor::serialize(kept, header.metadata().clone()).expect("serialize");
        std::fs::write(&full, out).expect("write");
        full
    }

    #[test]
    fn temporary_files_are_not_episodes() {
        let dir = tempfile::tempdir().expect("tmp");
        write_episode(dir.path(), &record(2)).expect("write");
        std::fs::write(dir.path().join(".x-e00001.safetensors.tmp"), b"partial").expect("tmp");
        let ds = Dataset::open(dir.path()).expect("open");
        assert_eq!(ds.len(), 1);
        assert_eq!(ds.load_all().expect("load").len(), 1);
    }

    #[test]
    fn unfinished_files_of_the_run_are_removed_and_nothing_else() {
        let dir = tempfile::tempdir().expect("tmp");
        let done = write_episode(dir.path(), &record(2)).expect("write");
        let ours = dir.path().join(".runA-e00003.safetensors.tmp");
        let other_run = dir.path().join(".runB-e00003.safetensors.tmp");
        std::fs::write(&ours, b"partial").expect("tmp");
        std::fs::write(&other_run, b"partial").expect("tmp");
        assert_eq!(remove_unfinished(dir.path(), "runA").expect("clean"), 1);
        assert!(!ours.exists() && other_run.exists() && done.exists());
        assert_eq!(
            remove_unfinished(&dir.path().join("absent"), "runA").ok(),
            Some(0)
        );
    }

    #[test]
    fn corrupt_or_foreign_files_are_clear_errors() {
        let dir = tempfile::tempdir().expect("tmp");
        let junk = dir.path().join("junk.safetensors");
        std::fs::write(&junk, b"not a tensor file").expect("write");
        let e = read_episode(&junk).expect_err("junk");
        assert!(e.to_string().contains("not a safetensors episode"), "{e}");

        let mut wrong = record(2);
        wrong.meta.task = "gripper-cube-push".to_owned();
        let path = write_episode(dir.path(), &wrong).expect("write");
        let e = read_episode(&path).expect_err("dims");
        assert!(
            e.to_string()
                .contains("do not match task gripper-cube-push"),
            "{e}"
        );
    }
}
