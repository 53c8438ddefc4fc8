//! The task catalog: the six tasks of the paper, with the meaning of every
//! index of their observation and action vectors.
//!
//! The sim, the operator, the agent and the recorder read layouts from here,
//! so they agree on what index means what. The three gripper tasks are
//! simulated; the hand tasks are listed so datasets and models name their
//! task unambiguously.

/// A named, contiguous range of a vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Snake-case name.
    pub name: &'static str,
    /// First index.
    pub start: usize,
    /// Number of entries.
    pub len: usize,
    /// Whether the field describes the scene (an object, a handle, a
    /// target) rather than only the robot itself: LeRobot's
    /// `observation.environment_state` is these fields.
    pub scene: bool,
}

impl Field {
    /// The index range of the field.
    pub const fn range(&self) -> core::ops::Range<usize> {
        self.start..self.start + self.len
    }
}

/// A field of the robot itself (or of an action).
const fn field(name: &'static str, start: usize, len: usize) -> Field {
    Field {
        name,
        start,
        len,
        scene: false,
    }
}

/// A field that describes the scene: an object, a handle, a target.
const fn scene(name: &'static str, start: usize, len: usize) -> Field {
    Field {
        name,
        start,
        len,
        scene: true,
    }
}

/// Which task a message, dataset or model belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum TaskId {
    /// Shadow hand: pick an object and place it into a container.
    HandPickPlace = 0,
    /// Shadow hand: grasp, twist and pull a door handle.
    HandArticulated = 1,
    /// Shadow hand: drive a nail with a hammer.
    HandToolUse = 2,
    /// Panda with a parallel gripper: pick a cube, place it in a container.
    GripperPickPlace = 3,
    /// Panda: open a drawer.
    GripperArticulated = 4,
    /// Panda: push a cube to a target.
    GripperCubePush = 5,
}

/// The robot a task is done with. Each layer that depends on it (the
/// surrogate's hand, ik-blend's retargeting, blending and safety, the
/// dataset's robot state, the console's view, the LeRobot features) has one
/// `match` over it, so a new embodiment is a compile error at each place
/// that must learn it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Embodiment {
    /// A 7-joint arm (the Panda) with a parallel gripper.
    ArmGripper,
    /// A dexterous hand (Shadow-like, 22 joints) on a floating wrist.
    DexterousHand,
}

/// What the data of an embodiment says about its robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmbodimentSpec {
    /// The embodiment.
    pub embodiment: Embodiment,
    /// Kebab-case name (docs, tables).
    pub name: &'static str,
    /// LeRobot's `robot_type` of a dataset recorded with it.
    pub robot_type: &'static str,
    /// Joint positions its recorded robot state holds.
    pub state_joints: usize,
    /// The names of the recorded robot state's values after the joints.
    pub state_tail: &'static [&'static str],
}

impl EmbodimentSpec {
    /// Values per recorded robot state: the joints and the tail.
    pub const fn state_dim(&self) -> usize {
        self.state_joints + self.state_tail.len()
    }
}

static EMBODIMENTS: [EmbodimentSpec; 2] = [
    EmbodimentSpec {
        embodiment: Embodiment::ArmGripper,
        name: "arm-gripper",
        robot_type: "franka_panda",
        state_joints: 7,
        state_tail: &["gripper_width"],
    },
    EmbodimentSpec {
        embodiment: Embodiment::DexterousHand,
        name: "dexterous-hand",
        robot_type: "shadow_hand",
        state_joints: 22,
        state_tail: &[
            "wrist.x", "wrist.y", "wrist.z", "wrist.qx", "wrist.qy", "wrist.qz", "wrist.qw",
        ],
    },
];

impl Embodiment {
    /// Its data.
    pub const fn spec(self) -> &'static EmbodimentSpec {
        &EMBODIMENTS[self as usize]
    }
}

/// Layout and facts of one task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskSpec {
    /// The task.
    pub id: TaskId,
    /// Kebab-case name used in profiles and files.
    pub name: &'static str,
    /// The robot it is done with.
    pub embodiment: Embodiment,
    /// Observation dimension.
    pub observation_dim: usize,
    /// Action dimension.
    pub action_dim: usize,
    /// Named ranges of the observation, covering it exactly.
    pub observation: &'static [Field],
    /// Named ranges of the action, covering it exactly.
    pub action: &'static [Field],
    /// Side of the square the object (or door, nail) start is drawn in (m).
    pub randomisation_side: f32,
    /// Whether this build simulates the task.
    pub simulated: bool,
    /// The phases an operator goes through, as the surrogate's plan names
    /// them (kebab-case; empty for a task without a plan):
    /// `OperatorInput::phase` and the episode files index them, and
    /// Fig. 4's alignment is binned by them.
    pub phases: &'static [&'static str],
    /// Pairs of 3-vector observation fields `(to, from)` whose difference
    /// `to - from` the diffusion agent also reads (its own input features,
    /// not part of the observation): where the observation holds absolute
    /// positions, so the network need not subtract two of them to the
    /// centimetre a grasp or an aim needs. Empty where the observation is
    /// relative already (the gripper tasks).
    pub relative_positions: &'static [(&'static str, &'static str)],
    /// The diffusion agent's training epochs where the task was measured
    /// to need other than the trainer's default (None: that default).
    pub diffusion_epochs: Option<usize>,
}

impl TaskSpec {
    /// The wire value of phase `name`: 1 + its index in [`Self::phases`],
    /// 0 for a name the task does not list.
    pub fn phase_code(&self, name: &str) -> u32 {
        self.phases
            .iter()
            .position(|p| *p == name)
            .map_or(0, |i| i as u32 + 1)
    }

    /// The name of wire phase `code` (None for 0 or out of range).
    pub fn phase_name(&self, code: u32) -> Option<&'static str> {
        (code as usize)
            .checked_sub(1)
            .and_then(|i| self.phases.get(i).copied())
    }

    /// The observation field called `name`.
    pub fn observation_field(&self, name: &str) -> Option<Field> {
        self.observation.iter().copied().find(|f| f.name == name)
    }

    /// The observation's scene fields (objects, handles, targets), in
    /// order: what a LeRobot policy reads as `observation.environment_state`.
    pub fn scene_fields(&self) -> impl Iterator<Item = Field> + '_ {
        self.observation.iter().copied().filter(|f| f.scene)
    }

    /// The width of [`Self::scene_fields`] together.
    pub fn scene_dim(&self) -> usize {
        self.scene_fields().map(|f| f.len).sum()
    }

    /// [`Self::relative_positions`] as observation offsets `(to, from)`
    /// of their 3-vectors (the catalog's test checks every name resolves
    /// to a 3-vector field).
    pub fn relative_position_offsets(&self) -> Vec<(usize, usize)> {
        self.relative_positions
            .iter()
            .filter_map(|(to, from)| {
                let (to, from) = (self.observation_field(to)?, self.observation_field(from)?);
                Some((to.start, from.start))
            })
            .collect()
    }

    /// The action field called `name`.
    pub fn action_field(&self, name: &str) -> Option<Field> {
        self.action.iter().copied().find(|f| f.name == name)
    }
}

/// Gripper pick-and-place observation (27): vectors from five gripper bodies
/// to the cube, the finger separation, the cube position, and the vectors to
/// the target (container centre at cube-resting height).
pub const GRIPPER_PICK_PLACE_OBSERVATION: &[Field] = &[
    scene("cube_from_link7", 0, 3),
    scene("cube_from_hand", 3, 3),
    scene("cube_from_left_finger", 6, 3),
    scene("cube_from_right_finger", 9, 3),
    scene("cube_from_tcp", 12, 3),
    field("left_from_right_finger", 15, 3),
    scene("cube_position", 18, 3),
    scene("target_from_cube", 21, 3),
    scene("target_from_flange", 24, 3),
];

/// Gripper pick-and-place action (8): joint deltas and gripper width delta.
pub const GRIPPER_PICK_PLACE_ACTION: &[Field] = &[
    field("joint_deltas", 0, 7),
    field("gripper_width_delta", 7, 1),
];

/// Action of the gripper tasks that hold the gripper still (7): joint deltas.
pub const GRIPPER_JOINT_ACTION: &[Field] = &[field("joint_deltas", 0, 7)];

/// Gripper drawer observation (16): vectors from five gripper bodies to
/// the handle bar's centre, and the drawer's remaining distance to its
/// target opening (m; negative past it).
pub const GRIPPER_ARTICULATED_OBSERVATION: &[Field] = &[
    scene("handle_from_link7", 0, 3),
    scene("handle_from_hand", 3, 3),
    scene("handle_from_left_finger", 6, 3),
    scene("handle_from_right_finger", 9, 3),
    scene("handle_from_tcp", 12, 3),
    scene("remaining_opening", 15, 1),
];

/// Gripper cube-push observation (22): vectors from three gripper bodies
/// to the cube, the flange pose (position, quaternion x, y, z, w), and the
/// vectors to the target from the cube and from the flange.
pub const GRIPPER_CUBE_PUSH_OBSERVATION: &[Field] = &[
    scene("cube_from_left_finger", 0, 3),
    scene("cube_from_right_finger", 3, 3),
    scene("cube_from_tcp", 6, 3),
    field("flange_position", 9, 3),
    field("flange_orientation", 12, 4),
    scene("target_from_cube", 16, 3),
    scene("target_from_flange", 19, 3),
];

const HAND_ACTION: &[Field] = &[
    field("finger_joint_deltas", 0, 22),
    field("wrist_delta", 22, 6),
];

const HAND_PICK_PLACE_OBSERVATION: &[Field] = &[
    field("fingertips", 0, 15),
    field("wrist_position", 15, 3),
    scene("object_position", 18, 3),
    scene("container_position", 21, 3),
];

const HAND_ARTICULATED_OBSERVATION: &[Field] = &[
    field("fingertips", 0, 15),
    field("wrist_position", 15, 3),
    scene("handle_position", 18, 3),
    scene("handle_orientation", 21, 4),
    scene("door_base_position", 25, 3),
    scene("door_base_orientation", 28, 4),
];

// The seed lists 28 of the 32 values (hand 18, hammer 7, nail 3); the last 4
// are unspecified there and kept as the nail's orientation. The hammer's
// position is its striking face's centre, the nail's the top of its head.
const HAND_TOOL_USE_OBSERVATION: &[Field] = &[
    field("fingertips", 0, 15),
    field("wrist_position", 15, 3),
    scene("hammer_position", 18, 3),
    scene("hammer_orientation", 21, 4),
    scene("nail_position", 25, 3),
    scene("nail_orientation", 28, 4),
];

/// Every task of the seed, indexed by `TaskId as usize`.
pub const CATALOG: [TaskSpec; 6] = [
    TaskSpec {
        id: TaskId::HandPickPlace,
        name: "hand-pick-place",
        embodiment: Embodiment::DexterousHand,
        observation_dim: 24,
        action_dim: 28,
        observation: HAND_PICK_PLACE_OBSERVATION,
        action: HAND_ACTION,
        randomisation_side: 0.10,
        simulated: true,
        phases: &[
            "reach-behind",
            "approach",
            "close",
            "lift",
            "carry",
            "lower",
            "release",
            "retreat",
        ],
        relative_positions: &[],
        diffusion_epochs: None,
    },
    TaskSpec {
        id: TaskId::HandArticulated,
        name: "hand-articulated",
        embodiment: Embodiment::DexterousHand,
        observation_dim: 32,
        action_dim: 28,
        observation: HAND_ARTICULATED_OBSERVATION,
        action: HAND_ACTION,
        randomisation_side: 0.40,
        simulated: true,
        phases: &[
            "reach", "rise-in", "close", "turn", "pull", "release", "retreat",
        ],
        relative_positions: &[],
        diffusion_epochs: None,
    },
    TaskSpec {
        id: TaskId::HandToolUse,
        name: "hand-tool-use",
        embodiment: Embodiment::DexterousHand,
        observation_dim: 32,
        action_dim: 28,
        observation: HAND_TOOL_USE_OBSERVATION,
        action: HAND_ACTION,
        randomisation_side: 0.10,
        simulated: true,
        phases: &[
            "reach-behind",
            "approach",
            "close",
            "lift",
            "carry",
            "raise",
            "strike",
            "release",
        ],
        relative_positions: &[
            ("hammer_position", "wrist_position"),
            ("nail_position", "hammer_position"),
        ],
        // The agents alone on tuning seeds: 13% at 200 epochs, 30% at 400,
        // 43% at 800 (docs/results.md, the hammer).
        diffusion_epochs: Some(800),
    },
    TaskSpec {
        id: TaskId::GripperPickPlace,
        name: "gripper-pick-place",
        embodiment: Embodiment::ArmGripper,
        observation_dim: 27,
        action_dim: 8,
        observation: GRIPPER_PICK_PLACE_OBSERVATION,
        action: GRIPPER_PICK_PLACE_ACTION,
        randomisation_side: 0.10,
        simulated: true,
        phases: &[
            "reach-above",
            "descend",
            "close",
            "lift",
            "carry",
            "lower",
            "release",
            "retreat",
        ],
        relative_positions: &[],
        diffusion_epochs: None,
    },
    TaskSpec {
        id: TaskId::GripperArticulated,
        name: "gripper-articulated",
        embodiment: Embodiment::ArmGripper,
        observation_dim: 16,
        action_dim: 7,
        observation: GRIPPER_ARTICULATED_OBSERVATION,
        action: GRIPPER_JOINT_ACTION,
        randomisation_side: 0.10,
        simulated: true,
        phases: &["reach-above", "descend", "pull", "lift-out"],
        relative_positions: &[],
        diffusion_epochs: None,
    },
    TaskSpec {
        id: TaskId::GripperCubePush,
        name: "gripper-cube-push",
        embodiment: Embodiment::ArmGripper,
        observation_dim: 22,
        action_dim: 7,
        observation: GRIPPER_CUBE_PUSH_OBSERVATION,
        action: GRIPPER_JOINT_ACTION,
        randomisation_side: 0.05,
        simulated: true,
        phases: &["reach-above", "descend", "push", "back-off"],
        relative_positions: &[],
        diffusion_epochs: None,
    },
];

impl TaskId {
    /// The task's spec.
    pub const fn spec(self) -> &'static TaskSpec {
        &CATALOG[self as usize]
    }

    /// The robot it is done with.
    pub const fn embodiment(self) -> Embodiment {
        self.spec().embodiment
    }

    /// The task called `name` (kebab-case, as in [`TaskSpec::name`]).
    pub fn from_name(name: &str) -> Option<TaskId> {
        CATALOG.iter().find(|t| t.name == name).map(|t| t.id)
    }

    /// The task called `name`, or why not, naming the catalog's tasks:
    /// what profiles and command lines take.
    pub fn parse(name: &str) -> Result<TaskId, String> {
        Self::from_name(name).ok_or_else(|| {
            let names: Vec<&str> = CATALOG.iter().map(|t| t.name).collect();
            format!("unknown task {name:?}; known tasks: {}", names.join(", "))
        })
    }

    /// The task with wire value `value`.
    pub fn from_u32(value: u32) -> Option<TaskId> {
        CATALOG.get(value as usize).map(|t| t.id)
    }
}

impl core::fmt::Display for TaskId {
    /// Its name in the catalog.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.spec().name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{ACTION_CAPACITY, STATE_CAPACITY};

    #[test]
    fn each_embodiment_is_its_own_data_and_each_task_names_its_robot() {
        for e in [Embodiment::ArmGripper, Embodiment::DexterousHand] {
            assert_eq!(e.spec().embodiment, e);
        }
        assert_eq!(Embodiment::ArmGripper.spec().state_dim(), 8);
        assert_eq!(Embodiment::DexterousHand.spec().state_dim(), 29);
        for t in CATALOG.iter() {
            // A hand task's action drives the wrist and the fingers; an
            // arm task's the joints (and the gripper).
            let hand = t.action.iter().any(|f| f.name == "wrist_delta");
            let expected = if hand {
                Embodiment::DexterousHand
            } else {
                Embodiment::ArmGripper
            };
            assert_eq!(t.embodiment, expected, "{}", t.name);
            assert_eq!(t.id.embodiment(), expected);
        }
    }

    #[test]
    fn a_task_parses_by_name_and_an_unknown_one_lists_the_catalog() {
        assert_eq!(
            TaskId::parse("gripper-articulated"),
            Ok(TaskId::GripperArticulated)
        );
        let err = TaskId::parse("juggling").expect_err("not a task");
        assert!(err.contains("\"juggling\""), "{err}");
        for spec in &CATALOG {
            assert!(err.contains(spec.name), "{err}");
        }
    }

    #[test]
    fn phase_codes_name_the_catalogs_phases_and_0_is_unknown() {
        for spec in &CATALOG {
            for (i, name) in spec.phases.iter().enumerate() {
                assert_eq!(spec.phase_code(name), i as u32 + 1);
                assert_eq!(spec.phase_name(i as u32 + 1), Some(*name));
            }
            assert_eq!(spec.phase_code("juggling"), 0);
            assert_eq!(spec.phase_name(0), None);
            assert_eq!(spec.phase_name(spec.phases.len() as u32 + 1), None);
            // A simulated task has a surrogate, and so its phases.
            assert!(!spec.simulated || !spec.phases.is_empty(), "{}", spec.name);
        }
    }

    fn covers_exactly(fields: &[Field], dim: usize) -> bool {
        let mut next = 0;
        for f in fields {
            if f.start != next {
                return false;
            }
            next += f.len;
        }
        next == dim
    }

    #[test]
    fn relative_positions_name_three_vector_fields() {
        for t in CATALOG {
            for (to, from) in t.relative_positions {
                for name in [to, from] {
                    let f = t.observation_field(name).expect(name);
                    assert_eq!(f.len, 3, "{} {name}", t.name);
                }
            }
            assert_eq!(
                t.relative_position_offsets().len(),
                t.relative_positions.len()
            );
        }
    }

    #[test]
    fn every_layout_covers_its_vector_exactly() {
        for (i, t) in CATALOG.iter().enumerate() {
            assert_eq!(t.id as usize, i);
            assert!(
                covers_exactly(t.observation, t.observation_dim),
                "{}",
                t.name
            );
            assert!(covers_exactly(t.action, t.action_dim), "{}", t.name);
            assert!(t.observation_dim <= STATE_CAPACITY && t.action_dim <= ACTION_CAPACITY);
        }
    }

    #[test]
    fn dimensions_match_the_seed() {
        let dims: Vec<_> = CATALOG
            .iter()
            .map(|t| (t.observation_dim, t.action_dim))
            .collect();
        assert_eq!(
            dims,
            [(24, 28), (32, 28), (32, 28), (27, 8), (16, 7), (22, 7)]
        );
    }

    #[test]
    fn names_round_trip() {
        for t in &CATALOG {
            assert_eq!(TaskId::from_name(t.name), Some(t.id));
            assert_eq!(TaskId::from_u32(t.id as u32), Some(t.id));
        }
        assert_eq!(TaskId::from_name("pick-place"), None);
        assert_eq!(TaskId::from_u32(6), None);
        let cube = TaskId::GripperPickPlace
            .spec()
            .observation_field("cube_position");
        assert_eq!(cube.map(|f| f.range()), Some(18..21));
    }

    #[test]
    fn every_task_has_scene_fields_and_robot_fields() {
        for t in &CATALOG {
            let scene = t.scene_dim();
            assert!(scene > 0, "{}: no scene field", t.name);
            assert!(t.action.iter().all(|f| !f.scene), "{}", t.name);
            // The hands see their own fingertips and wrist; the arms see
            // the scene only through vectors to it, except their own
            // finger gap (pick-place) or flange (push).
            let own: Vec<_> = t.observation.iter().filter(|f| !f.scene).collect();
            assert_eq!(
                own.is_empty(),
                t.id == TaskId::GripperArticulated,
                "{}: {own:?}",
                t.name
            );
        }
        assert_eq!(TaskId::GripperPickPlace.spec().scene_dim(), 24);
        assert_eq!(TaskId::GripperArticulated.spec().scene_dim(), 16);
        assert_eq!(TaskId::GripperCubePush.spec().scene_dim(), 15);
        assert_eq!(TaskId::HandPickPlace.spec().scene_dim(), 6);
        assert_eq!(TaskId::HandToolUse.spec().scene_dim(), 14);
    }
}
