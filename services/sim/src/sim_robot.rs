//! The simulated robot: the profile's task from [`crate::build`] behind
//! the driver's [`Robot`] seam.

use shared_types::{DriverKind, Observation, STATE_CAPACITY, TaskId};
use teleop_driver::{ApplyOutcome, Robot, StepStatus};

use crate::{EpisodeStatus, SimConfig, SimError, SimTask};

/// A rapier3d gripper-task simulation as a [`Robot`].
#[derive(Debug)]
pub struct SimRobot {
    sim: Box<dyn SimTask>,
}

impl SimRobot {
    /// The simulation of `task` with `control_period` seconds per tick and
    /// episodes of at most `episode_timeout` seconds.
    pub fn new(task: TaskId, control_period: f64, episode_timeout: f64) -> Result<Self, SimError> {
        Ok(Self {
            sim: crate::build(task, Self::config(control_period, episode_timeout))?,
        })
    }

    /// The simulation settings for a control period and an episode timeout.
    pub fn config(control_period: f64, episode_timeout: f64) -> SimConfig {
        let defaults = SimConfig::default();
        // Above 240 Hz a tick is shorter than the nominal physics step: one
        // physics step per tick then.
        let physics_dt = defaults.physics_dt.min(control_period);
        SimConfig {
            control_period,
            episode_timeout,
            physics_dt,
            ..defaults
        }
    }

    /// The simulation itself (tests and tools).
    pub fn sim(&self) -> &dyn SimTask {
        self.sim.as_ref()
    }
}

impl Robot for SimRobot {
    fn kind(&self) -> DriverKind {
        DriverKind::Sim
    }

    fn task(&self) -> TaskId {
        self.sim.task()
    }

    fn reset(&mut self, episode_seed: u64) {
        self.sim.reset(episode_seed);
    }

    fn apply(&mut self, action: &[f32]) -> ApplyOutcome {
        let report = self.sim.apply_action(action);
        if report.rejected {
            ApplyOutcome::Rejected
        } else {
            ApplyOutcome::Applied {
                clamped: report.clamped,
            }
        }
    }

    fn step(&mut self) -> StepStatus {
        match self.sim.step() {
            EpisodeStatus::Running => StepStatus::Running,
            EpisodeStatus::Success => StepStatus::Succeeded,
            EpisodeStatus::Timeout => StepStatus::TimedOut,
        }
    }

    fn scene_shapes(&self, out: &mut shared_types::SceneShapes) -> bool {
        self.sim.scene_shapes(out);
        true
    }

    fn scene_poses(&self, out: &mut shared_types::ScenePoses) -> bool {
        self.sim.scene_poses(out);
        true
    }

    fn observe(&self, out: &mut Observation) {
        let task = self.sim.task();
        out.task = task as u32;
        out.driver = DriverKind::Sim as u32;
        let mut values = [0.0f32; STATE_CAPACITY];
        let values = &mut values[..task.spec().observation_dim];
        self.sim.observe(values);
        out.set_values(values);
        let state = self.sim.robot_state();
        let robot = &mut out.robot;
        robot.joint_count = state.joint_count as u32;
        robot.joint_positions = state.q;
        robot.joint_velocities = state.qd;
        robot.gripper_width = state.gripper_width;
        robot.tcp_position = state.tcp_position;
        robot.tcp_orientation = state.tcp_orientation;
        robot.flange_position = state.flange_position;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout;

    /// The sim writes the observation, shared-types says what each index
    /// means to everyone else: they must agree index for index.
    #[test]
    fn the_sim_layout_is_the_catalog_layout() {
        let spec = TaskId::GripperPickPlace.spec();
        assert_eq!(spec.observation_dim, layout::OBS_DIM);
        let pairs = [
            ("cube_from_link7", layout::CUBE_MINUS_LINK7),
            ("cube_from_hand", layout::CUBE_MINUS_HAND),
            ("cube_from_left_finger", layout::CUBE_MINUS_LEFT_FINGER),
            ("cube_from_right_finger", layout::CUBE_MINUS_RIGHT_FINGER),
            ("cube_from_tcp", layout::CUBE_MINUS_TCP),
            ("left_from_right_finger", layout::LEFT_MINUS_RIGHT_FINGER),
            ("cube_position", layout::CUBE_POSITION),
            ("target_from_cube", layout::TARGET_MINUS_CUBE),
            ("target_from_flange", layout::TARGET_MINUS_FLANGE),
        ];
        for (name, range) in pairs {
            assert_eq!(
                spec.observation_field(name).map(|f| f.range()),
                Some(range),
                "{name}"
            );
        }
    }

    #[test]
    fn observations_carry_the_catalog_layout_and_the_robot_state() {
        let mut robot = SimRobot::new(TaskId::GripperPickPlace, 0.05, 30.0).expect("sim");
        robot.reset(3);
        let mut obs = Observation::default();
        robot.observe(&mut obs);
        let spec = TaskId::GripperPickPlace.spec();
        assert_eq!(obs.values().len(), spec.observation_dim);
        assert_eq!(
            (obs.task, obs.driver),
            (TaskId::GripperPickPlace as u32, DriverKind::Sim as u32)
        );
        let cube = spec
            .observation_field("cube_position")
            .expect("field")
            .range();
        let mut sim = crate::PickPlace::new(SimRobot::config(0.05, 30.0)).expect("sim");
        sim.reset(3);
        assert_eq!(&obs.values()[cube], &sim.cube_position());
        assert_eq!(
            obs.robot.joint_count as usize,
            teleop_kinematics::panda::DOF
        );
        assert!(
            (obs.robot.gripper_width - 0.08).abs() < 1e-3,
            "{}",
            obs.robot.gripper_width
        );
    }

    #[test]
    fn wrong_sized_commands_are_rejected() {
        let mut robot = SimRobot::new(TaskId::GripperPickPlace, 0.05, 30.0).expect("sim");
        robot.reset(1);
        assert_eq!(robot.apply(&[0.0; 7]), ApplyOutcome::Rejected);
        assert_eq!(robot.apply(&[f32::NAN; 8]), ApplyOutcome::Rejected);
        assert!(matches!(
            robot.apply(&[0.0; 8]),
            ApplyOutcome::Applied { .. }
        ));
    }
}
