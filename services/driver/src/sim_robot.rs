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
