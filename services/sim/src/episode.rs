//! One simulated episode of a gripper task: what every task shares (the
//! arm's setpoints and motors, stepping, the success hold, the timeout).

use rapier3d::prelude::*;
use shared_types::TaskId;
use teleop_kinematics::panda::{DOF, GRIPPER_MAX_WIDTH, HOME, Q_MAX, Q_MIN, QD_MAX};

use crate::arm::{self, Arm, FINGER_GAIN, GripperBodies};
use crate::config::{SimConfig, SimError};
use crate::episode_clock::EpisodeClock;
use crate::task::{
    ActionReport, ArmActionReport, BodyPose, EpisodeStatus, GripperTask, GripperUse, MAX_JOINTS,
    RobotState, SimTask,
};
use crate::world::new_world;

const LINK_NAMES: [&str; DOF] = [
    "link1", "link2", "link3", "link4", "link5", "link6", "link7",
];

/// A gripper task's episode: the Panda, the task's objects, setpoints and
/// the episode clock.
///
/// Each control tick the driver calls [`SimTask::apply_action`] (optional;
/// the last setpoints are held otherwise) and then [`SimTask::step`].
/// Runs are single threaded and bit-identical for the same seed and action
/// sequence; a reset rebuilds the world.
pub struct GripperEpisode<T: GripperTask> {
    pub(crate) config: SimConfig,
    substeps: usize,
    pub(crate) world: PhysicsWorld,
    pub(crate) arm: Arm,
    pub(crate) task: T,
    seed: u64,
    /// Joint setpoint of the current action.
    joint_setpoint: [f64; DOF],
    /// Measured q when the current setpoint was commanded.
    segment_start: [f64; DOF],
    /// Physics steps taken since the current setpoint was commanded.
    segment_substep: usize,
    width_setpoint: f64,
    /// Measured gripper width when the current setpoint was commanded.
    width_segment_start: f64,
    clock: EpisodeClock,
}

impl<T: GripperTask> core::fmt::Debug for GripperEpisode<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("GripperEpisode")
            .field("task", &T::TASK)
            .field("config", &self.config)
            .field("episode_seed", &self.seed)
            .field("elapsed_ticks", &self.clock.ticks())
            .field("status", &self.clock.status())
            .field("objects", &self.task)
            .finish_non_exhaustive()
    }
}

/// The gripper opening a task starts with.
fn initial_width<T: GripperTask>() -> f64 {
    match T::GRIPPER {
        GripperUse::Commanded => GRIPPER_MAX_WIDTH,
        GripperUse::Held(w) => w.clamp(0.0, GRIPPER_MAX_WIDTH),
    }
}

fn build_world<T: GripperTask>(
    config: &SimConfig,
    seed: u64,
) -> Result<(PhysicsWorld, Arm, T), SimError> {
    let mut world = new_world(config);
    let task = T::build(&mut world, seed)?;
    let arm = arm::build(&mut world, initial_width::<T>())?;
    Ok((world, arm, task))
}

impl<T: GripperTask> GripperEpisode<T> {
    /// Validates `config` and builds the scene, reset with episode seed 0.
    pub fn new(config: SimConfig) -> Result<Self, SimError> {
        config.validate()?;
        Self::start(config, 0)
    }

    /// Episode `episode_seed` from scratch: the world built, the arm at
    /// [`HOME`], setpoints at that state, the episode clock at zero.
    fn start(config: SimConfig, episode_seed: u64) -> Result<Self, SimError> {
        let (world, arm, task) = build_world::<T>(&config, episode_seed)?;
        let width = initial_width::<T>();
        Ok(Self {
            config,
            substeps: config.substeps_per_tick(),
            world,
            arm,
            task,
            seed: episode_seed,
            joint_setpoint: HOME,
            segment_start: HOME,
            segment_substep: usize::MAX,
            width_setpoint: width,
            width_segment_start: width,
            clock: EpisodeClock::new(),
        })
    }

    /// Starts a new episode: the world is rebuilt from scratch (nothing of
    /// the previous episode survives), the arm at [`HOME`], the gripper
    /// open (or at the task's held opening), the objects at rest at their
    /// seeded start, setpoints at that state.
    ///
    /// # Panics
    /// Never in practice: the scene was already built once by [`Self::new`]
    /// with the same topology.
    pub fn reset(&mut self, episode_seed: u64) {
        *self = Self::start(self.config, episode_seed).expect("scene built once in new() already");
    }

    fn rejected(&self) -> ArmActionReport {
        ArmActionReport {
            rejected: true,
            clamped: false,
            joints_clamped: [false; DOF],
            gripper_clamped: false,
            joint_setpoint: self.joint_setpoint,
            gripper_setpoint: self.width_setpoint,
        }
    }

    /// Applies a delta action (the driver-side second safety layer).
    ///
    /// `action[0..7]`: joint position deltas (rad) relative to the measured
    /// q, each clamped to `QD_MAX[i] * control_period`; the setpoint
    /// `q + delta` is clamped to the joint limits. The motors follow the
    /// setpoint along a straight line over the next control period.
    /// `action[7]` (tasks that command the gripper): gripper width delta
    /// (m) relative to the measured width, clamped to
    /// `gripper_max_speed * control_period`; the setpoint is clamped to
    /// [0, 0.08]. To keep squeezing a grasped object, keep commanding a
    /// closing delta: a zero delta sets the setpoint to the measured width
    /// and the grip relaxes. Tasks that hold the gripper take 7 values and
    /// keep the width setpoint.
    ///
    /// A wrong length or any non-finite element rejects the whole action:
    /// the previous setpoints stay in force.
    pub fn apply_action(&mut self, action: &[f32]) -> ArmActionReport {
        let expected = T::TASK.spec().action_dim;
        if action.len() != expected || action.iter().any(|a| !a.is_finite()) {
            return self.rejected();
        }
        let q = self.arm.q(&self.world);
        let t = self.config.control_period;
        let mut joints_clamped = [false; DOF];
        let mut setpoint = [0.0; DOF];
        for i in 0..DOF {
            let max = QD_MAX[i] * t;
            let raw = f64::from(action[i]);
            let delta = raw.clamp(-max, max);
            let target = q[i] + delta;
            let sp = target.clamp(Q_MIN[i], Q_MAX[i]);
            joints_clamped[i] = delta != raw || sp != target;
            setpoint[i] = sp;
        }
        let width = self.arm.width(&self.world);
        let (sp_w, gripper_clamped) = match T::GRIPPER {
            GripperUse::Commanded => {
                let max_w = self.config.gripper_max_speed * t;
                let raw_w = f64::from(action[DOF]);
                let dw = raw_w.clamp(-max_w, max_w);
                let target_w = width + dw;
                let sp_w = target_w.clamp(0.0, GRIPPER_MAX_WIDTH);
                (sp_w, dw != raw_w || sp_w != target_w)
            }
            GripperUse::Held(_) => (self.width_setpoint, false),
        };

        self.segment_start = q;
        self.joint_setpoint = setpoint;
        self.segment_substep = 0;
        self.width_segment_start = width;
        self.width_setpoint = sp_w;
        ArmActionReport {
            rejected: false,
            clamped: gripper_clamped || joints_clamped.iter().any(|&c| c),
            joints_clamped,
            gripper_clamped,
            joint_setpoint: setpoint,
            gripper_setpoint: sp_w,
        }
    }

    /// Advances one control period (`round(control_period / physics_dt)`
    /// physics steps of [`SimConfig::effective_physics_dt`]) and reports the
    /// episode status. The success condition is checked after every physics
    /// step. Success and Timeout are latched until [`Self::reset`];
    /// stepping after them still simulates.
    pub fn step(&mut self) -> EpisodeStatus {
        let dt = self.config.effective_physics_dt();
        for _ in 0..self.substeps {
            self.drive_motors();
            self.world.step();
            self.segment_substep = self.segment_substep.saturating_add(1);
            let success = self.task.success_condition(&self.world, &self.arm);
            self.clock.after_substep(success, dt);
        }
        self.clock.after_tick(dt, self.config.episode_timeout)
    }

    /// Sets the motor targets for the next physics step.
    ///
    /// Arm: during the control period after an action, the position target
    /// runs linearly from the measured q (at the action) to the setpoint with
    /// the matching feed-forward velocity; the target handed to physics step
    /// `j` is the line's value at the *start* of that step (the motor compares
    /// it with the joint position at the start of the step; using the end
    /// value made every joint run ~5% faster than commanded). Afterwards the
    /// setpoint is held at zero velocity.
    ///
    /// Fingers: like the arm, a feed-forward velocity that covers the
    /// commanded width change in one control period, plus a proportional
    /// correction toward the setpoint, each finger capped at
    /// `gripper_max_speed / 2`: the width moves at the commanded rate at any
    /// tick rate, and a finger blocked by an object pushes at full force.
    fn drive_motors(&mut self) {
        let n = self.substeps;
        let t = self.config.control_period;
        let (frac, moving) = if self.segment_substep < n {
            (self.segment_substep as f64 / n as f64, true)
        } else {
            (1.0, false)
        };
        let mut target = [0.0; DOF];
        let mut velocity = [0.0; DOF];
        for i in 0..DOF {
            let span = self.joint_setpoint[i] - self.segment_start[i];
            target[i] = self.segment_start[i] + span * frac;
            velocity[i] = if moving { span / t } else { 0.0 };
        }
        let width = self.arm.width(&self.world);
        let gain = FINGER_GAIN.min(0.8 / self.config.effective_physics_dt());
        let vmax = 0.5 * self.config.gripper_max_speed;
        let feed_forward = if moving {
            0.5 * (self.width_setpoint - self.width_segment_start) / t
        } else {
            0.0
        };
        let err = 0.5 * (self.width_setpoint - width);
        let finger_velocity = (feed_forward + gain * err).clamp(-vmax, vmax);
        self.arm.drive_joints(&mut self.world, &target, &velocity);
        self.arm.drive_fingers(&mut self.world, finger_velocity);
    }

    /// The observation in the catalog's layout of the task.
    pub fn observation(&self) -> Vec<f32> {
        let mut out = vec![0.0; T::TASK.spec().observation_dim];
        self.observe(&mut out);
        out
    }

    /// Writes the observation into `out` (the task's observation dimension).
    pub fn observe(&self, out: &mut [f32]) {
        let gripper = self.arm.bodies(&self.world);
        self.task.observe(&self.world, &gripper, out);
    }

    /// Where the gripper's five bodies are.
    pub fn gripper_bodies(&self) -> GripperBodies {
        self.arm.bodies(&self.world)
    }

    /// Measured arm and gripper state.
    pub fn robot_state(&self) -> RobotState {
        let joints = self.arm.joints(&self.world);
        let d = self.arm.finger_positions(&self.world);
        let bodies = self.arm.bodies(&self.world);
        let mut q = [0.0; MAX_JOINTS];
        let mut qd = [0.0; MAX_JOINTS];
        for (i, (p, v)) in joints.iter().enumerate() {
            q[i] = *p as f32;
            qd[i] = *v as f32;
        }
        RobotState {
            joint_count: DOF,
            q,
            qd,
            gripper_width: (d[0] + d[1]) as f32,
            finger_positions: [d[0] as f32, d[1] as f32],
            tcp_position: bodies.tcp,
            tcp_orientation: bodies.orientation,
            flange_position: bodies.hand,
        }
    }

    /// Appends every body's pose: the arm links, the fingers, the task's objects.
    pub fn snapshot(&self, out: &mut Vec<BodyPose>) {
        for (name, &h) in LINK_NAMES.iter().zip(&self.arm.links) {
            out.push(BodyPose::of(name, &self.world, h));
        }
        out.push(BodyPose::of(
            "left_finger",
            &self.world,
            self.arm.fingers[0],
        ));
        out.push(BodyPose::of(
            "right_finger",
            &self.world,
            self.arm.fingers[1],
        ));
        self.task.snapshot(&self.world, out);
    }

    /// Read-only access to the rapier world (rendering, debugging, checks).
    pub fn physics_world(&self) -> &PhysicsWorld {
        &self.world
    }

    /// Control ticks since the last reset.
    pub fn elapsed_ticks(&self) -> u64 {
        self.clock.ticks()
    }

    /// Simulated seconds since the last reset.
    pub fn elapsed_time(&self) -> f64 {
        self.clock.elapsed_time(self.config.effective_physics_dt())
    }

    /// Status after the last [`Self::step`] (Running right after a reset).
    pub fn status(&self) -> EpisodeStatus {
        self.clock.status()
    }

    /// Seed of the current episode.
    pub fn episode_seed(&self) -> u64 {
        self.seed
    }

    /// Physics steps per control tick.
    pub fn substeps_per_tick(&self) -> usize {
        self.substeps
    }

    /// The configuration in force.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Joint setpoints in force (rad).
    pub fn joint_setpoint(&self) -> [f64; DOF] {
        self.joint_setpoint
    }

    /// Gripper width setpoint in force (m).
    pub fn gripper_setpoint(&self) -> f64 {
        self.width_setpoint
    }

    /// The task this episode runs.
    pub fn task(&self) -> TaskId {
        T::TASK
    }
}

impl<T: GripperTask> SimTask for GripperEpisode<T> {
    fn task(&self) -> TaskId {
        T::TASK
    }
    fn reset(&mut self, episode_seed: u64) {
        GripperEpisode::reset(self, episode_seed);
    }
    fn apply_action(&mut self, action: &[f32]) -> ActionReport {
        GripperEpisode::apply_action(self, action).into()
    }
    fn step(&mut self) -> EpisodeStatus {
        GripperEpisode::step(self)
    }
    fn observe(&self, out: &mut [f32]) {
        GripperEpisode::observe(self, out);
    }
    fn robot_state(&self) -> RobotState {
        GripperEpisode::robot_state(self)
    }
    fn snapshot(&self, out: &mut Vec<BodyPose>) {
        GripperEpisode::snapshot(self, out);
    }
    fn scene_shapes(&self, out: &mut shared_types::SceneShapes) {
        crate::scene::shapes(&self.world, out);
    }
    fn scene_poses(&self, out: &mut shared_types::ScenePoses) {
        crate::scene::poses(&self.world, out);
    }
    fn config(&self) -> &SimConfig {
        &self.config
    }
    fn status(&self) -> EpisodeStatus {
        self.clock.status()
    }
    fn elapsed_ticks(&self) -> u64 {
        self.clock.ticks()
    }
}
