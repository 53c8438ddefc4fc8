//! What the operator sees of the scene: the robot's TCP and gripper, and
//! the task observation, read by the catalog's field names — but only what
//! a person at the controls could see ([`PRIVILEGED`] fields are the
//! simulation's, not the scene's).

use nalgebra::{Quaternion, UnitQuaternion};
use shared_types::Embodiment;
use shared_types::{Observation, STATE_CAPACITY, TaskId};
use teleop_kinematics::fk::forward_kinematics;
use teleop_kinematics::panda::DOF;

/// Observation fields a person at the controls cannot see: quantities of
/// the simulation, not of the scene (the drawer's remaining opening is its
/// success measure to the millimetre). No plan reads them: one that tried
/// would panic in the test that runs every plan.
pub const PRIVILEGED: &[(TaskId, &str)] = &[(TaskId::GripperArticulated, "remaining_opening")];

/// The scene as the operator sees it (base frame, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneView {
    /// The task the observation belongs to.
    pub task: TaskId,
    /// The robot's tool centre point.
    pub tcp: [f32; 3],
    /// How the TCP (the arm's gripper, the hand's palm) is turned, in the
    /// frame ik-blend maps the hand's orientation onto: a person sees which
    /// way the gripper points.
    pub tcp_orientation: UnitQuaternion<f64>,
    /// Gripper opening.
    pub gripper_width: f32,
    values: [f32; STATE_CAPACITY],
    len: usize,
}

impl SceneView {
    /// The view of `obs` for `task`; None when the observation is of
    /// another task or size, or anything in it is not finite.
    pub fn from_observation(task: TaskId, obs: &Observation) -> Option<Self> {
        let values = obs.values();
        if obs.task != task as u32 || values.len() != task.spec().observation_dim {
            return None;
        }
        let finite = values
            .iter()
            .chain(&obs.robot.tcp_position)
            .all(|v| v.is_finite())
            && obs.robot.gripper_width.is_finite();
        if !finite {
            return None;
        }
        let tcp_orientation = tcp_orientation(task, obs)?;
        let mut copy = [0.0; STATE_CAPACITY];
        copy[..values.len()].copy_from_slice(values);
        Some(Self {
            task,
            tcp: obs.robot.tcp_position,
            tcp_orientation,
            gripper_width: obs.robot.gripper_width,
            values: copy,
            len: values.len(),
        })
    }

    /// A view made of its parts (tests, tools), the TCP unturned.
    pub fn new(task: TaskId, tcp: [f32; 3], gripper_width: f32, values: &[f32]) -> Self {
        let mut copy = [0.0; STATE_CAPACITY];
        let len = values.len().min(STATE_CAPACITY);
        copy[..len].copy_from_slice(&values[..len]);
        Self {
            task,
            tcp,
            tcp_orientation: UnitQuaternion::identity(),
            gripper_width,
            values: copy,
            len,
        }
    }

    /// The observation values.
    pub fn values(&self) -> &[f32] {
        &self.values[..self.len]
    }

    /// This view with `offsets` added to its values: the scene as an
    /// operator who misjudges it sees it.
    pub fn offset(&self, offsets: &[f32; STATE_CAPACITY]) -> Self {
        let mut seen = *self;
        for (v, d) in seen.values[..seen.len].iter_mut().zip(offsets) {
            *v += d;
        }
        seen
    }

    /// The 3-vector field `name` of the task's observation layout.
    ///
    /// # Panics
    /// If the task has no 3-value field of that name: plans name only the
    /// fields of their own task (a test runs every plan).
    pub fn vector(&self, name: &str) -> [f32; 3] {
        let mut out = [0.0; 3];
        out.copy_from_slice(self.field(name, 3));
        out
    }

    /// The values of the `len`-value field `name`.
    ///
    /// # Panics
    /// If the task has no field of that name and length, or if a person
    /// cannot see it ([`PRIVILEGED`]).
    fn field(&self, name: &str, len: usize) -> &[f32] {
        assert!(
            !PRIVILEGED.contains(&(self.task, name)),
            "`{name}` is not something a person at the controls sees"
        );
        let field = self
            .task
            .spec()
            .observation_field(name)
            .filter(|f| f.len == len)
            .unwrap_or_else(|| {
                panic!(
                    "{} has no {len}-value field `{name}`",
                    self.task.spec().name
                )
            });
        &self.values[field.range()]
    }

    /// The 4-value (quaternion x, y, z, w) field `name` of the task's
    /// observation layout, as a unit quaternion (identity if degenerate).
    ///
    /// # Panics
    /// If the task has no 4-value field of that name.
    pub fn quaternion(&self, name: &str) -> UnitQuaternion<f64> {
        let v = self.field(name, 4);
        let q = Quaternion::new(
            f64::from(v[3]),
            f64::from(v[0]),
            f64::from(v[1]),
            f64::from(v[2]),
        );
        UnitQuaternion::try_new(q, 1e-9).unwrap_or_else(UnitQuaternion::identity)
    }

    /// The TCP plus the field `name` (a "thing from TCP" vector): where
    /// that thing is.
    pub fn from_tcp(&self, name: &str) -> [f32; 3] {
        let d = self.vector(name);
        [self.tcp[0] + d[0], self.tcp[1] + d[1], self.tcp[2] + d[2]]
    }
}

/// The TCP's orientation of `obs` in ik-blend's frame: the arm's from the
/// forward kinematics of its measured joints (as ik-blend computes it), the
/// hand's palm as measured. None when it is not finite or degenerate.
pub(crate) fn tcp_orientation(task: TaskId, obs: &Observation) -> Option<UnitQuaternion<f64>> {
    let joints = &obs.robot.joint_positions;
    if task.embodiment() == Embodiment::ArmGripper && obs.robot.joint_count as usize >= DOF {
        let q: [f64; DOF] = core::array::from_fn(|k| f64::from(joints[k]));
        return q
            .iter()
            .all(|v| v.is_finite())
            .then(|| forward_kinematics(&q).rotation);
    }
    let [x, y, z, w] = obs.robot.tcp_orientation.map(f64::from);
    UnitQuaternion::try_new(Quaternion::new(w, x, y, z), 1e-6)
        .filter(|q| q.coords.iter().all(|v| v.is_finite()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drawer_view() -> SceneView {
        let spec = TaskId::GripperArticulated.spec();
        SceneView::new(
            TaskId::GripperArticulated,
            [0.3, 0.0, 0.4],
            0.0,
            &vec![0.01; spec.observation_dim],
        )
    }

    #[test]
    #[should_panic(expected = "not something a person at the controls sees")]
    fn a_person_cannot_read_the_drawers_remaining_opening() {
        let _ = drawer_view().field("remaining_opening", 1);
    }

    #[test]
    fn offsets_move_what_is_seen_and_nothing_else() {
        let view = drawer_view();
        let mut offsets = [0.0; STATE_CAPACITY];
        offsets[12] = 0.005;
        let seen = view.offset(&offsets);
        assert!((seen.vector("handle_from_tcp")[0] - 0.015).abs() < 1e-6);
        assert_eq!(seen.tcp, view.tcp);
        assert_eq!(seen.values()[0], view.values()[0]);
    }
}
