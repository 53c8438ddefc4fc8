//! What the operator reads off an observation, by the task catalog's names.

use shared_types::{Observation, TaskId};

/// The scene as the operator sees it (base frame, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneView {
    /// Cube centre.
    pub cube: [f32; 3],
    /// Where the cube should end up (container centre at resting height).
    pub target: [f32; 3],
    /// The robot's tool centre point.
    pub tcp: [f32; 3],
    /// Gripper opening.
    pub gripper_width: f32,
}

impl SceneView {
    /// Reads the gripper pick-and-place observation; None when it is not of
    /// that task's size or not finite.
    pub fn from_observation(obs: &Observation) -> Option<Self> {
        let spec = TaskId::GripperPickPlace.spec();
        let values = obs.values();
        if values.len() != spec.observation_dim {
            return None;
        }
        let cube_range = spec.observation_field("cube_position")?.range();
        let to_target = spec.observation_field("target_from_cube")?.range();
        let mut cube = [0.0; 3];
        cube.copy_from_slice(&values[cube_range]);
        let mut target = cube;
        for (t, d) in target.iter_mut().zip(&values[to_target]) {
            *t += d;
        }
        let view = Self {
            cube,
            target,
            tcp: obs.robot.tcp_position,
            gripper_width: obs.robot.gripper_width,
        };
        let finite = view
            .cube
            .iter()
            .chain(&view.target)
            .chain(&view.tcp)
            .all(|v| v.is_finite())
            && view.gripper_width.is_finite();
        finite.then_some(view)
    }
}
