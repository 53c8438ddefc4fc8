//! The simulated robot: [`teleop_sim::PickPlace`] behind the [`Robot`] seam.

use shared_types::{DriverKind, Observation, TaskId};
use teleop_kinematics::panda::DOF;
use teleop_sim::{EpisodeStatus, PickPlace, PickPlaceConfig, SimError};

use crate::robot::{ApplyOutcome, Robot, StepStatus};

/// The rapier3d pick-and-place simulation as a [`Robot`].
pub struct SimRobot {
    sim: PickPlace,
}

impl core::fmt::Debug for SimRobot {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SimRobot")
            .field("config", self.sim.config())
            .finish_non_exhaustive()
    }
}

impl SimRobot {
    /// A simulation with `control_period` seconds per tick and episodes of
    /// at most `episode_timeout` seconds.
    pub fn new(control_period: f64, episode_timeout: f64) -> Result<Self, SimError> {
        let defaults = PickPlaceConfig::default();
        // Above 240 Hz a tick is shorter than the nominal physics step: one
        // physics step per tick then.
        let physics_dt = defaults.physics_dt.min(control_period);
        let config = PickPlaceConfig {
            control_period,
            episode_timeout,
            physics_dt,
            ..defaults
        };
        Ok(Self {
            sim: PickPlace::new(config)?,
        })
    }

    /// The simulation itself (tests and tools).
    pub fn sim(&self) -> &PickPlace {
        &self.sim
    }
}

impl Robot for SimRobot {
    fn kind(&self) -> DriverKind {
        DriverKind::Sim
    }

    fn task(&self) -> TaskId {
        TaskId::GripperPickPlace
    }

    fn reset(&mut self, episode_seed: u64) {
        self.sim.reset(episode_seed);
    }

    fn apply(&mut self, action: &[f32]) -> ApplyOutcome {
        let Ok(action) = <&[f32; DOF + 1]>::try_from(action) else {
            return ApplyOutcome::Rejected;
        };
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

    fn observe(&self, out: &mut Observation) {
        out.task = TaskId::GripperPickPlace as u32;
        out.driver = DriverKind::Sim as u32;
        out.set_values(&self.sim.observation());
        let state = self.sim.robot_state();
        let robot = &mut out.robot;
        robot.joint_count = DOF as u32;
        robot.joint_positions[..DOF].copy_from_slice(&state.q);
        robot.joint_velocities[..DOF].copy_from_slice(&state.qd);
        robot.gripper_width = state.gripper_width;
        robot.tcp_position = state.tcp_position;
        robot.tcp_orientation = state.tcp_orientation;
        robot.flange_position = state.flange_position;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_sim::layout;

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
        let mut robot = SimRobot::new(0.05, 30.0).expect("sim");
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
        assert_eq!(&obs.values()[cube], &robot.sim().cube_position());
        assert_eq!(obs.robot.joint_count as usize, DOF);
        assert!(
            (obs.robot.gripper_width - 0.08).abs() < 1e-3,
            "{}",
            obs.robot.gripper_width
        );
    }

    #[test]
    fn wrong_sized_commands_are_rejected() {
        let mut robot = SimRobot::new(0.05, 30.0).expect("sim");
        robot.reset(1);
        assert_eq!(robot.apply(&[0.0; 7]), ApplyOutcome::Rejected);
        assert_eq!(robot.apply(&[f32::NAN; 8]), ApplyOutcome::Rejected);
        assert!(matches!(
            robot.apply(&[0.0; 8]),
            ApplyOutcome::Applied { .. }
        ));
    }
}
