//! The task seam of the simulator.
//!
//! [`SimTask`] is what a driver sees of a simulated task: reset from an
//! episode seed, apply a delta action, step one control period, read the
//! observation in the catalog's layout, the robot state, the outcome and a
//! snapshot of every body's pose. Every gripper task implements it through
//! [`crate::GripperEpisode`], which owns what the tasks share (the Panda
//! and its motors, setpoints, the success hold, the timeout); a task adds
//! only its objects, its observation and its success condition
//! ([`GripperTask`]). [`crate::build`] maps a [`TaskId`] to its
//! implementation.

use rapier3d::prelude::PhysicsWorld;
use shared_types::TaskId;
use teleop_kinematics::panda::DOF;

use crate::arm::{Arm, GripperBodies};
use crate::config::{SimConfig, SimError};

/// Outcome of one control tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeStatus {
    /// The episode goes on.
    Running,
    /// The task's success condition held for
    /// [`SUCCESS_HOLD_TIME`] without a break. Latched until reset.
    Success,
    /// The episode ran `episode_timeout` sim seconds without success (latched).
    Timeout,
}

/// How long a task's success condition must hold without a break (s).
pub const SUCCESS_HOLD_TIME: f64 = 0.2;

/// What [`SimTask::apply_action`] did with an action, for any task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActionReport {
    /// A non-finite element or a wrong size: the whole action was ignored,
    /// setpoints held.
    pub rejected: bool,
    /// Some element was clamped to the robot's limits.
    pub clamped: bool,
}

/// What [`GripperEpisode::apply_action`](crate::GripperEpisode::apply_action)
/// did with an arm action, joint by joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmActionReport {
    /// A non-finite element or a wrong size: the whole action was ignored,
    /// setpoints held.
    pub rejected: bool,
    /// Some element was clamped (any of the flags below).
    pub clamped: bool,
    /// Per joint: the delta exceeded `QD_MAX * control_period`, or the
    /// setpoint left the joint limits.
    pub joints_clamped: [bool; DOF],
    /// The width delta exceeded `gripper_max_speed * control_period`, or the
    /// setpoint left [0, 0.08] (never for a task that holds the gripper).
    pub gripper_clamped: bool,
    /// Joint setpoints in force after the call (rad).
    pub joint_setpoint: [f64; DOF],
    /// Gripper width setpoint in force after the call (m).
    pub gripper_setpoint: f64,
}

impl From<ArmActionReport> for ActionReport {
    fn from(r: ArmActionReport) -> Self {
        Self {
            rejected: r.rejected,
            clamped: r.clamped,
        }
    }
}

/// Most joints a simulated robot reports (the wire's capacity).
pub const MAX_JOINTS: usize = shared_types::JOINT_CAPACITY;

/// Measured state of the robot (world frame, SI units). The arm reports
/// its 7 joints and the gripper; the hand its 22 finger joints, its wrist
/// (palm frame) as the TCP and flange, and no gripper (width 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// How many entries of `q` and `qd` are joints.
    pub joint_count: usize,
    /// Joint angles (rad), the first `joint_count` used.
    pub q: [f32; MAX_JOINTS],
    /// Joint velocities (rad/s), the first `joint_count` used.
    pub qd: [f32; MAX_JOINTS],
    /// Distance between the finger inner faces (m), 0..0.08.
    pub gripper_width: f32,
    /// Left and right finger joint positions (m), 0..0.04 each.
    pub finger_positions: [f32; 2],
    /// Tool centre point position (m).
    pub tcp_position: [f32; 3],
    /// Hand / TCP orientation as a unit quaternion `[x, y, z, w]`.
    pub tcp_orientation: [f32; 4],
    /// Flange (hand frame origin) position (m).
    pub flange_position: [f32; 3],
}

impl RobotState {
    /// The measured joint angles.
    pub fn joints(&self) -> &[f32] {
        &self.q[..self.joint_count]
    }

    /// The measured joint velocities.
    pub fn joint_velocities(&self) -> &[f32] {
        &self.qd[..self.joint_count]
    }

    /// The arm's seven joint angles (zeros past `joint_count`).
    pub fn arm_q(&self) -> [f32; DOF] {
        core::array::from_fn(|i| self.q[i])
    }
}

/// Pose of one rigid body, for viewers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    /// What the body is (`link3`, `left_finger`, `cube`, `drawer`, ...).
    pub name: &'static str,
    /// Position of its frame (m).
    pub position: [f32; 3],
    /// Orientation, unit quaternion `[x, y, z, w]`.
    pub orientation: [f32; 4],
}

impl BodyPose {
    /// The pose of body `h` of `world`, called `name`.
    pub fn of(
        name: &'static str,
        world: &PhysicsWorld,
        h: rapier3d::prelude::RigidBodyHandle,
    ) -> Self {
        let p = world.bodies[h].position();
        let r = p.rotation;
        Self {
            name,
            position: [p.translation.x, p.translation.y, p.translation.z],
            orientation: [r.x, r.y, r.z, r.w],
        }
    }

    /// A body that never moves, at `position` and unrotated.
    pub fn fixed(name: &'static str, position: [f32; 3]) -> Self {
        Self {
            name,
            position,
            orientation: [0.0, 0.0, 0.0, 1.0],
        }
    }
}

/// How a task uses the gripper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GripperUse {
    /// The action's last value is the gripper width delta (the action has
    /// 7 + 1 values).
    Commanded,
    /// The action has only the 7 joint deltas; the gripper is held at this
    /// opening (m) the whole episode.
    Held(f64),
}

/// A simulated task as a driver sees it (object safe: the registry hands
/// out `Box<dyn SimTask>`).
pub trait SimTask: Send + core::fmt::Debug {
    /// Which task this is.
    fn task(&self) -> TaskId;

    /// Starts a new episode: the world is rebuilt from scratch, the arm at
    /// home, the task's objects placed from `episode_seed`.
    fn reset(&mut self, episode_seed: u64);

    /// Applies a delta action in the task's action layout (the driver-side
    /// safety layer: clamps to the robot's limits; a wrong size or a
    /// non-finite element rejects it and the setpoints stay).
    fn apply_action(&mut self, action: &[f32]) -> ActionReport;

    /// Advances one control period and reports the episode status.
    fn step(&mut self) -> EpisodeStatus;

    /// Writes the observation, in the catalog's layout, into `out`
    /// (exactly the task's observation dimension long).
    fn observe(&self, out: &mut [f32]);

    /// The observation as a new vector (tests and tools; the hot path
    /// uses [`SimTask::observe`]).
    fn observation(&self) -> Vec<f32> {
        let mut out = vec![0.0; self.task().spec().observation_dim];
        self.observe(&mut out);
        out
    }

    /// Measured robot state.
    fn robot_state(&self) -> RobotState;

    /// Appends the pose of every body of the scene (arm links, fingers,
    /// the task's objects) to `out`.
    fn snapshot(&self, out: &mut Vec<BodyPose>);

    /// Writes the shape of every body of the scene into `out`, for viewers
    /// ([`crate::scene::shapes`]; the episode and task fields are the
    /// caller's).
    fn scene_shapes(&self, out: &mut shared_types::SceneShapes);

    /// Writes the pose of every body of the scene into `out`, indexed as
    /// [`SimTask::scene_shapes`] indexes them.
    fn scene_poses(&self, out: &mut shared_types::ScenePoses);

    /// The configuration in force.
    fn config(&self) -> &SimConfig;

    /// Status after the last step (Running right after a reset).
    fn status(&self) -> EpisodeStatus;

    /// Control ticks since the last reset.
    fn elapsed_ticks(&self) -> u64;
}

/// What one gripper task adds to the shared arm: its objects, observation
/// and success condition. Each task of this crate implements it in its own
/// module of [`crate::tasks`].
pub trait GripperTask: Sized + Send + core::fmt::Debug {
    /// The catalog entry.
    const TASK: TaskId;
    /// How the task uses the gripper.
    const GRIPPER: GripperUse;

    /// Builds the task's objects into `world` (which already holds the
    /// table and the arm), placed from `episode_seed`.
    fn build(world: &mut PhysicsWorld, episode_seed: u64) -> Result<Self, SimError>;

    /// Writes the observation into `out` (the catalog's layout).
    fn observe(&self, world: &PhysicsWorld, gripper: &GripperBodies, out: &mut [f32]);

    /// Whether the success condition holds after this physics step.
    fn success_condition(&self, world: &PhysicsWorld, arm: &Arm) -> bool;

    /// Appends the task objects' poses.
    fn snapshot(&self, world: &PhysicsWorld, out: &mut Vec<BodyPose>);
}
