//! The interface every driver's robot implements.

use shared_types::{DriverKind, Observation, ScenePoses, SceneShapes, TaskId};

/// What happened to a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ApplyOutcome {
    /// New setpoints are in force; `clamped` when a limit cut the action.
    Applied {
        /// A joint, velocity or gripper limit cut the action.
        clamped: bool,
    },
    /// The command was refused (wrong size, non-finite); setpoints held.
    Rejected,
}

/// State of the episode after a control period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepStatus {
    /// The episode goes on.
    Running,
    /// The task is solved.
    Succeeded,
    /// The episode ran out of time.
    TimedOut,
    /// The robot cannot go on with the episode (a controller's safety
    /// stop, a controller that went silent): it ends as aborted, not in the
    /// budget, and the next episode's reset brings the robot back.
    Aborted,
}

/// What [`Robot::rejoin`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Rejoin {
    /// The robot does not outlive its driver (a simulation): the episode
    /// is rebuilt from the replay log instead.
    Unsupported,
    /// The robot is this driver's, in the episode, as it was left.
    Rejoined,
    /// The robot cannot go on with the episode; why.
    Refused(String),
}

/// A robot and its task, as the driver sees it: the hardware interface.
pub trait Robot {
    /// Which kind of driver this is (reported in every observation).
    fn kind(&self) -> DriverKind;

    /// The task it runs.
    fn task(&self) -> TaskId;

    /// Puts the robot and the scene in the start state of an episode.
    fn reset(&mut self, episode_seed: u64);

    /// Applies a delta-action command (the task's action layout). Must
    /// refuse anything not finite or of the wrong size and hold the last
    /// setpoints; must clamp to the robot's own limits.
    fn apply(&mut self, action: &[f32]) -> ApplyOutcome;

    /// Advances one control period on the setpoints in force.
    fn step(&mut self) -> StepStatus;

    /// Writes the task observation and the robot state into `out`.
    fn observe(&self, out: &mut Observation);

    /// Whether the robot is in the episode the driver last reset it to (a
    /// hardware robot whose controller has not acknowledged the reset is
    /// not). The driver publishes no observation while it is not ready.
    fn ready(&self) -> bool {
        true
    }

    /// Takes the robot over in the episode seeded `episode_seed`, as a
    /// driver that died left it, without a reset. Only a robot that
    /// outlives its driver can (hardware: the controller holds the arm
    /// where it was); the default cannot.
    fn rejoin(&mut self, episode_seed: u64) -> Rejoin {
        let _ = episode_seed;
        Rejoin::Unsupported
    }

    /// Writes the shapes of the scene into `out` for viewers (the episode
    /// and task fields are the driver's); false when the robot cannot
    /// describe its scene (the default: a hardware robot sees no objects).
    fn scene_shapes(&self, out: &mut SceneShapes) -> bool {
        let _ = out;
        false
    }

    /// Writes the bodies' poses, indexed as [`Robot::scene_shapes`] indexes
    /// them, into `out`; false when the robot has no scene.
    fn scene_poses(&self, out: &mut ScenePoses) -> bool {
        let _ = out;
        false
    }
}
