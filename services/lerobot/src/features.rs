//! The columns of a LeRobot data file for one of our tasks: LeRobot's own
//! (`observation.state`: the robot's joints and gripper or wrist;
//! `observation.environment_state`: the task observation's scene fields,
//! the objects, handles and targets; `action`, `timestamp`, the indices)
//! and ours (`teleop.*`: the whole task observation our agents read, the
//! human action, ...), each with its dtype, shape and names as
//! `meta/info.json` declares them. Export, the stats and import all read
//! this one table.

use serde_json::{Value, json};
use shared_types::tasks::Field;
use shared_types::{Stage, TaskSpec};

/// How a column's values are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    /// `float32`.
    Float32,
    /// `int64`.
    Int64,
}

impl Dtype {
    /// LeRobot's (numpy's) name of the dtype.
    pub fn name(self) -> &'static str {
        match self {
            Dtype::Float32 => "float32",
            Dtype::Int64 => "int64",
        }
    }
}

/// Where a column's values come from in one of our episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The task observation `s`.
    Observation,
    /// The scene fields of `s` (`TaskSpec::scene_fields`).
    Environment,
    /// The command applied (LeRobot's `action`).
    Command,
    /// The human action `a_h`.
    HumanAction,
    /// The measured robot.
    RobotState,
    /// The operator's wrist pose and grip.
    OperatorInput,
    /// `CommandSource` of the command.
    CommandSource,
    /// The operator's phase.
    Phase,
    /// The parts of the row the recorder never received.
    Gaps,
    /// The effective gamma of each frame's command.
    Gamma,
    /// The agent's proposal `a_s` (zero where it made none).
    AgentAction,
    /// Which proposal (`teleop_dataset::proposal`).
    Proposal,
    /// The agent's network evaluations (k).
    DenoiseSteps,
    /// The command's safety flags.
    CommandFlags,
    /// The tick number.
    Tick,
    /// The stage stamps (ns).
    Stamps,
    /// Seconds since the episode's first tick.
    Timestamp,
    /// Frame within the episode.
    FrameIndex,
    /// Episode within the export.
    EpisodeIndex,
    /// Frame within the export.
    Index,
    /// Index into `meta/tasks.parquet`.
    TaskIndex,
}

/// One column of the data file.
#[derive(Debug, Clone, PartialEq)]
pub struct Feature {
    /// The column name (LeRobot's feature key).
    pub key: &'static str,
    /// Storage type.
    pub dtype: Dtype,
    /// Values per frame: 1 is a scalar column, more a fixed-size list.
    pub width: usize,
    /// A name per value, when the values have names.
    pub names: Option<Vec<String>>,
    /// Where the values come from.
    pub source: Source,
}

impl Feature {
    /// The feature's entry in `meta/info.json`'s `features`.
    pub fn info(&self) -> Value {
        json!({
            "dtype": self.dtype.name(),
            "shape": [self.width],
            "names": self.names,
        })
    }

    /// The feature as the `huggingface` schema metadata describes it
    /// (what `datasets.Features` restores when it loads the file).
    pub fn hf_feature(&self) -> Value {
        let value = json!({ "dtype": self.dtype.name(), "_type": "Value" });
        if self.width == 1 {
            value
        } else {
            json!({ "feature": value, "length": self.width, "_type": "Sequence" })
        }
    }
}

/// LeRobot's five index features, in its order (`DEFAULT_FEATURES`).
const DEFAULT_FEATURES: [(&str, Dtype, Source); 5] = [
    ("timestamp", Dtype::Float32, Source::Timestamp),
    ("frame_index", Dtype::Int64, Source::FrameIndex),
    ("episode_index", Dtype::Int64, Source::EpisodeIndex),
    ("index", Dtype::Int64, Source::Index),
    ("task_index", Dtype::Int64, Source::TaskIndex),
];

/// The names of a vector laid out as `fields`: `name` for a one-value
/// field, `name.0`, `name.1`, ... for longer ones.
fn field_names(fields: &[Field]) -> Vec<String> {
    fields
        .iter()
        .flat_map(|f| {
            (0..f.len).map(move |i| {
                if f.len == 1 {
                    f.name.to_owned()
                } else {
                    format!("{}.{i}", f.name)
                }
            })
        })
        .collect()
}

/// The robot state's names: an arm's 7 joints and gripper width, a hand's
/// joints and wrist pose (`teleop_dataset::robot_state_row`).
fn robot_state_names(spec: &TaskSpec, width: usize) -> Vec<String> {
    let tail = spec.embodiment.spec().state_tail;
    let joints = width.saturating_sub(tail.len());
    (0..joints)
        .map(|i| format!("joint.{i}"))
        .chain(tail.iter().map(|s| (*s).to_owned()))
        .collect()
}

/// The data file's columns for `spec` (robot states `robot_state_dim` wide),
/// in file order: LeRobot's states and action, ours, then LeRobot's indices.
pub fn features(spec: &TaskSpec, robot_state_dim: usize) -> Vec<Feature> {
    let vector = |key, source, width, names: Vec<String>| Feature {
        key,
        dtype: Dtype::Float32,
        width,
        names: Some(names),
        source,
    };
    let action_names = field_names(spec.action);
    let scene: Vec<Field> = spec.scene_fields().collect();
    let mut out = vec![
        vector(
            "observation.state",
            Source::RobotState,
            robot_state_dim,
            robot_state_names(spec, robot_state_dim),
        ),
        vector(
            "observation.environment_state",
            Source::Environment,
            spec.scene_dim(),
            field_names(&scene),
        ),
        vector(
            "action",
            Source::Command,
            spec.action_dim,
            action_names.clone(),
        ),
        vector(
            "teleop.observation",
            Source::Observation,
            spec.observation_dim,
            field_names(spec.observation),
        ),
        vector(
            "teleop.human_action",
            Source::HumanAction,
            spec.action_dim,
            action_names.clone(),
        ),
        vector(
            "teleop.agent_action",
            Source::AgentAction,
            spec.action_dim,
            action_names,
        ),
        vector(
            "teleop.operator_input",
            Source::OperatorInput,
            teleop_dataset::OPERATOR_INPUT_DIM,
            ["x", "y", "z", "qx", "qy", "qz", "qw", "grip"]
                .map(str::to_owned)
                .to_vec(),
        ),
        Feature {
            key: "teleop.command_source",
            dtype: Dtype::Int64,
            width: 1,
            names: None,
            source: Source::CommandSource,
        },
        Feature {
            key: "teleop.phase",
            dtype: Dtype::Int64,
            width: 1,
            names: None,
            source: Source::Phase,
        },
        Feature {
            key: "teleop.gaps",
            dtype: Dtype::Int64,
            width: 1,
            names: None,
            source: Source::Gaps,
        },
        Feature {
            key: "teleop.gamma",
            dtype: Dtype::Float32,
            width: 1,
            names: None,
            source: Source::Gamma,
        },
        Feature {
            key: "teleop.proposal",
            dtype: Dtype::Int64,
            width: 1,
            names: None,
            source: Source::Proposal,
        },
        Feature {
            key: "teleop.denoise_steps",
            dtype: Dtype::Int64,
            width: 1,
            names: None,
            source: Source::DenoiseSteps,
        },
        Feature {
            key: "teleop.command_flags",
            dtype: Dtype::Int64,
            width: 1,
            names: None,
            source: Source::CommandFlags,
        },
        Feature {
            key: "teleop.tick",
            dtype: Dtype::Int64,
            width: 1,
            names: None,
            source: Source::Tick,
        },
        Feature {
            key: "teleop.stamps_ns",
            dtype: Dtype::Int64,
            width: Stage::COUNT,
            names: Some(Stage::ALL.iter().map(|s| s.name().to_owned()).collect()),
            source: Source::Stamps,
        },
    ];
    out.extend(
        DEFAULT_FEATURES
            .iter()
            .map(|&(key, dtype, source)| Feature {
                key,
                dtype,
                width: 1,
                names: None,
                source,
            }),
    );
    out
}

/// The natural-language task LeRobot's `meta/tasks.parquet` carries (what
/// language-conditioned policies read); the task's own name is in the
/// episodes' `teleop/task` column.
pub fn instruction(spec: &TaskSpec) -> &'static str {
    use shared_types::TaskId;
    match spec.id {
        TaskId::GripperPickPlace => "Pick up the cube and place it in the container.",
        TaskId::GripperArticulated => "Open the drawer.",
        TaskId::GripperCubePush => "Push the cube to the target.",
        TaskId::HandPickPlace => "Pick up the object and place it in the container.",
        TaskId::HandArticulated => "Grasp the door handle, twist it and pull the door open.",
        TaskId::HandToolUse => "Drive the nail in with the hammer.",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::TaskId;

    #[test]
    fn every_task_names_each_value_of_its_vectors() {
        for spec in &shared_types::tasks::CATALOG {
            let width = teleop_dataset::robot_state_dim(spec.id);
            for f in features(spec, width) {
                if let Some(names) = &f.names {
                    assert_eq!(names.len(), f.width, "{} {}", spec.name, f.key);
                }
            }
        }
        let pick = TaskId::GripperPickPlace.spec();
        let f = features(pick, 8);
        assert_eq!(f[0].key, "observation.state");
        assert_eq!(f[0].width, 8);
        assert_eq!(f[1].key, "observation.environment_state");
        assert_eq!(f[1].width, 24);
        assert_eq!(f[2].key, "action");
        let keys: Vec<_> = f.iter().rev().take(5).map(|f| f.key).collect();
        assert_eq!(
            keys,
            [
                "task_index",
                "index",
                "episode_index",
                "frame_index",
                "timestamp"
            ]
        );
    }
}
