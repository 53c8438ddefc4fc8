//! The gripper pick-and-place task: actions, stepping, success and the
//! observation.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use teleop_kinematics::panda::{DOF, GRIPPER_MAX_WIDTH, HOME, Q_MAX, Q_MIN, QD_MAX};

use crate::config::{PickPlaceConfig, SimError};
use crate::layout;
use crate::scene::{
    self, ARM_MOTOR_DAMPING, ARM_MOTOR_STIFFNESS, CONTAINER_CENTRE, CONTAINER_INNER_SIZE,
    CONTAINER_WALL_TOP_Z, CUBE_NOMINAL_START, CUBE_SIZE, CUBE_START_HALF_RANGE, FINGER_GAIN,
    FINGER_MOTOR_DAMPING, Scene, TARGET_POSITION,
};

/// Cube centre speed below which the cube counts as at rest (m/s).
pub const SUCCESS_MAX_SPEED: f64 = 0.05;
/// How long the success condition must hold without a break (s).
pub const SUCCESS_HOLD_TIME: f64 = 0.2;
/// A gripper wider than the cube by more than this does not hold it (m).
pub const RELEASE_MARGIN: f64 = 0.005;
/// A finger touches the cube when their closest contact point is nearer
/// than this (m). Rapier also keeps predictive contacts up to 2 cm apart.
pub const TOUCH_DISTANCE: f64 = 0.001;

/// Outcome of one control tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeStatus {
    /// The episode goes on.
    Running,
    /// For at least [`SUCCESS_HOLD_TIME`] without a break: the cube centre
    /// inside the container's inner footprint and below its wall tops,
    /// slower than [`SUCCESS_MAX_SPEED`], and released
    /// ([`PickPlace::is_cube_released`]). Latched until reset.
    Success,
    /// The episode ran `episode_timeout` sim seconds without success (latched).
    Timeout,
}

/// What [`PickPlace::apply_action`] did with an action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionReport {
    /// A non-finite element: the whole action was ignored, setpoints held.
    pub rejected: bool,
    /// Some element was clamped (any of the flags below).
    pub clamped: bool,
    /// Per joint: the delta exceeded `QD_MAX * control_period`, or the
    /// setpoint left the joint limits.
    pub joints_clamped: [bool; DOF],
    /// The width delta exceeded `gripper_max_speed * control_period`, or the
    /// setpoint left [0, 0.08].
    pub gripper_clamped: bool,
    /// Joint setpoints in force after the call (rad).
    pub joint_setpoint: [f64; DOF],
    /// Gripper width setpoint in force after the call (m).
    pub gripper_setpoint: f64,
}

/// Measured state of the arm and gripper (world frame, SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Joint angles (rad).
    pub q: [f32; DOF],
    /// Joint velocities (rad/s).
    pub qd: [f32; DOF],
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

/// The simulated pick-and-place episode.
///
/// Each control tick the driver calls [`Self::apply_action`] (optional; the
/// last setpoints are held otherwise) and then [`Self::step`].
pub struct PickPlace {
    config: PickPlaceConfig,
    substeps: usize,
    scene: Scene,
    seed: u64,
    cube_start: [f64; 3],
    /// Joint setpoint of the current action.
    joint_setpoint: [f64; DOF],
    /// Measured q when the current setpoint was commanded.
    segment_start: [f64; DOF],
    /// Physics steps taken since the current setpoint was commanded.
    segment_substep: usize,
    width_setpoint: f64,
    /// Measured gripper width when the current setpoint was commanded.
    width_segment_start: f64,
    elapsed_ticks: u64,
    elapsed_substeps: u64,
    success_time: f64,
    status: EpisodeStatus,
}

impl core::fmt::Debug for PickPlace {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PickPlace")
            .field("config", &self.config)
            .field("episode_seed", &self.seed)
            .field("elapsed_ticks", &self.elapsed_ticks)
            .field("status", &self.status)
            .field("cube_position", &self.cube_position())
            .finish_non_exhaustive()
    }
}

fn v3f(v: Vec3) -> [f32; 3] {
    [v.x, v.y, v.z]
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Cube start for a seed: nominal start plus a uniform offset in the
/// +-[`CUBE_START_HALF_RANGE`] square (ChaCha8 seeded with `episode_seed`).
pub fn cube_start_for_seed(episode_seed: u64) -> [f64; 3] {
    let mut rng = ChaCha8Rng::seed_from_u64(episode_seed);
    let dx: f64 = rng.random::<f64>() * 2.0 - 1.0;
    let dy: f64 = rng.random::<f64>() * 2.0 - 1.0;
    [
        CUBE_NOMINAL_START[0] + CUBE_START_HALF_RANGE * dx,
        CUBE_NOMINAL_START[1] + CUBE_START_HALF_RANGE * dy,
        CUBE_NOMINAL_START[2],
    ]
}

impl PickPlace {
    /// Validates `config` and builds the scene, reset with episode seed 0.
    pub fn new(config: PickPlaceConfig) -> Result<Self, SimError> {
        config.validate()?;
        let cube_start = cube_start_for_seed(0);
        let scene = scene::build(&config, cube_start)?;
        Ok(Self {
            config,
            substeps: config.substeps_per_tick(),
            scene,
            seed: 0,
            cube_start,
            joint_setpoint: HOME,
            segment_start: HOME,
            segment_substep: usize::MAX,
            width_setpoint: GRIPPER_MAX_WIDTH,
            width_segment_start: GRIPPER_MAX_WIDTH,
            elapsed_ticks: 0,
            elapsed_substeps: 0,
            success_time: 0.0,
            status: EpisodeStatus::Running,
        })
    }

    /// Starts a new episode: the world is rebuilt from scratch (nothing of
    /// the previous episode survives), the arm at [`HOME`], the gripper open
    /// (0.08), the cube at rest at its seeded start, setpoints at that state.
    ///
    /// # Panics
    /// Never in practice: the scene was already built once by [`Self::new`]
    /// with the same topology.
    pub fn reset(&mut self, episode_seed: u64) {
        let cube_start = cube_start_for_seed(episode_seed);
        self.scene =
            scene::build(&self.config, cube_start).expect("scene built once in new() already");
        self.seed = episode_seed;
        self.cube_start = cube_start;
        self.joint_setpoint = HOME;
        self.segment_start = HOME;
        self.segment_substep = usize::MAX;
        self.width_setpoint = GRIPPER_MAX_WIDTH;
        self.width_segment_start = GRIPPER_MAX_WIDTH;
        self.elapsed_ticks = 0;
        self.elapsed_substeps = 0;
        self.success_time = 0.0;
        self.status = EpisodeStatus::Running;
    }

    /// Applies a delta action (the driver-side second safety layer).
    ///
    /// `action[0..7]`: joint position deltas (rad) relative to the measured
    /// q, each clamped to `QD_MAX[i] * control_period`; the setpoint
    /// `q + delta` is clamped to the joint limits. The motors follow the
    /// setpoint along a straight line over the next control period.
    /// `action[7]`: gripper width delta (m) relative to the measured width,
    /// clamped to `gripper_max_speed * control_period`; the setpoint is
    /// clamped to [0, 0.08]. To keep squeezing a grasped object, keep
    /// commanding a closing delta: a zero delta sets the setpoint to the
    /// measured width and the grip relaxes.
    ///
    /// Any non-finite element rejects the whole action: the previous
    /// setpoints stay in force.
    pub fn apply_action(&mut self, action: &[f32; 8]) -> ActionReport {
        if action.iter().any(|a| !a.is_finite()) {
            return ActionReport {
                rejected: true,
                clamped: false,
                joints_clamped: [false; DOF],
                gripper_clamped: false,
                joint_setpoint: self.joint_setpoint,
                gripper_setpoint: self.width_setpoint,
            };
        }
        let q = self.measured_q();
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
        let max_w = self.config.gripper_max_speed * t;
        let raw_w = f64::from(action[7]);
        let dw = raw_w.clamp(-max_w, max_w);
        let target_w = self.measured_width() + dw;
        let sp_w = target_w.clamp(0.0, GRIPPER_MAX_WIDTH);
        let gripper_clamped = dw != raw_w || sp_w != target_w;

        self.segment_start = q;
        self.joint_setpoint = setpoint;
        self.segment_substep = 0;
        self.width_segment_start = self.measured_width();
        self.width_setpoint = sp_w;
        ActionReport {
            rejected: false,
            clamped: gripper_clamped || joints_clamped.iter().any(|&c| c),
            joints_clamped,
            gripper_clamped,
            joint_setpoint: setpoint,
            gripper_setpoint: sp_w,
        }
    }

    /// Advances one control period (`round(control_period / physics_dt)`
    /// physics steps of [`PickPlaceConfig::effective_physics_dt`]) and
    /// reports the episode status. The success condition is checked after
    /// every physics step. Success and Timeout are latched until
    /// [`Self::reset`]; stepping after them still simulates.
    pub fn step(&mut self) -> EpisodeStatus {
        let dt = self.config.effective_physics_dt();
        for _ in 0..self.substeps {
            self.drive_motors();
            self.scene.world.step();
            self.segment_substep = self.segment_substep.saturating_add(1);
            self.elapsed_substeps += 1;
            if self.success_condition() {
                self.success_time += dt;
            } else {
                self.success_time = 0.0;
            }
            if self.status == EpisodeStatus::Running
                && self.success_time >= SUCCESS_HOLD_TIME - 1e-9
            {
                self.status = EpisodeStatus::Success;
            }
        }
        self.elapsed_ticks += 1;
        if self.status == EpisodeStatus::Running
            && self.elapsed_time() >= self.config.episode_timeout - 1e-9
        {
            self.status = EpisodeStatus::Timeout;
        }
        self.status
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
    /// tick rate, and a finger blocked by the cube pushes at full force.
    fn drive_motors(&mut self) {
        let n = self.substeps;
        let t = self.config.control_period;
        let (frac, moving) = if self.segment_substep < n {
            (self.segment_substep as f64 / n as f64, true)
        } else {
            (1.0, false)
        };
        let d = self.finger_positions();
        let width = d[0] + d[1];
        let gain = FINGER_GAIN.min(0.8 / self.config.effective_physics_dt());
        let vmax = 0.5 * self.config.gripper_max_speed;
        let world = &mut self.scene.world;
        for i in 0..DOF {
            let span = self.joint_setpoint[i] - self.segment_start[i];
            let target = self.segment_start[i] + span * frac;
            let vel = if moving { span / t } else { 0.0 };
            let (mb, id) = world
                .multibody_joints
                .get_mut(self.scene.arm_joints[i])
                .expect("arm joint handle");
            mb.link_mut(id).expect("arm link").joint.data.set_motor(
                JointAxis::AngX,
                target as f32,
                vel as f32,
                ARM_MOTOR_STIFFNESS as f32,
                ARM_MOTOR_DAMPING as f32,
            );
        }
        let feed_forward = if moving {
            0.5 * (self.width_setpoint - self.width_segment_start) / t
        } else {
            0.0
        };
        for k in 0..2 {
            let err = 0.5 * (self.width_setpoint - width);
            let vel = (feed_forward + gain * err).clamp(-vmax, vmax);
            let (mb, id) = world
                .multibody_joints
                .get_mut(self.scene.finger_joints[k])
                .expect("finger joint handle");
            mb.link_mut(id).expect("finger link").joint.data.set_motor(
                JointAxis::LinX,
                0.0,
                vel as f32,
                0.0,
                FINGER_MOTOR_DAMPING as f32,
            );
        }
    }

    fn success_condition(&self) -> bool {
        let c = self.cube_position();
        let half_inner = 0.5 * CONTAINER_INNER_SIZE;
        let inside = (f64::from(c[0]) - CONTAINER_CENTRE[0]).abs() < half_inner
            && (f64::from(c[1]) - CONTAINER_CENTRE[1]).abs() < half_inner
            && f64::from(c[2]) < CONTAINER_WALL_TOP_Z;
        if !inside {
            return false;
        }
        let speed = self.scene.world.bodies[self.scene.cube].linvel().length();
        f64::from(speed) < SUCCESS_MAX_SPEED && self.is_cube_released()
    }

    /// Whether each finger (left, right) touches the cube.
    pub fn finger_contacts(&self) -> [bool; 2] {
        let np = &self.scene.world.narrow_phase;
        self.scene.finger_colliders.map(|fc| {
            np.contact_pair(fc, self.scene.cube_collider)
                .map(|pair| {
                    pair.manifolds()
                        .iter()
                        .flat_map(|m| m.points.iter())
                        .any(|p| f64::from(p.dist) <= TOUCH_DISTANCE)
                })
                .unwrap_or(false)
        })
    }

    /// Normal contact force (N) between each finger (left, right) and the
    /// cube during the last physics step: the grip force.
    pub fn finger_contact_forces(&self) -> [f32; 2] {
        let np = &self.scene.world.narrow_phase;
        let inv_dt = (1.0 / self.config.effective_physics_dt()) as f32;
        self.scene.finger_colliders.map(|fc| {
            np.contact_pair(fc, self.scene.cube_collider)
                .map(|pair| pair.total_impulse_magnitude() * inv_dt)
                .unwrap_or(0.0)
        })
    }

    /// The gripper has let go of the cube: neither finger touches it, or the
    /// gripper is wider than the cube plus [`RELEASE_MARGIN`]. Part of the
    /// success condition.
    pub fn is_cube_released(&self) -> bool {
        self.measured_width() > CUBE_SIZE + RELEASE_MARGIN || self.finger_contacts() == [false; 2]
    }

    /// The cube is held: both fingers touch it and the gripper is no wider
    /// than the cube plus [`RELEASE_MARGIN`].
    pub fn is_cube_held(&self) -> bool {
        self.measured_width() <= CUBE_SIZE + RELEASE_MARGIN && self.finger_contacts() == [true; 2]
    }

    fn joint_state(&self, h: MultibodyJointHandle, coord: usize) -> (f64, f64) {
        let (mb, id) = self
            .scene
            .world
            .multibody_joints
            .get(h)
            .expect("joint handle");
        let link = mb.link(id).expect("link");
        let q = link.joint().coords()[coord];
        let qd = mb.joint_velocity(link)[0];
        (f64::from(q), f64::from(qd))
    }

    fn measured_q(&self) -> [f64; DOF] {
        self.scene.arm_joints.map(|h| self.joint_state(h, 3).0)
    }

    fn finger_positions(&self) -> [f64; 2] {
        self.scene.finger_joints.map(|h| self.joint_state(h, 0).0)
    }

    fn measured_width(&self) -> f64 {
        let d = self.finger_positions();
        d[0] + d[1]
    }

    fn link7_pose(&self) -> Pose {
        *self.scene.world.bodies[self.scene.links[DOF - 1]].position()
    }

    fn body_position(&self, h: RigidBodyHandle) -> [f32; 3] {
        v3f(self.scene.world.bodies[h].translation())
    }

    /// The 27-dim observation; see [`crate::layout`] for the index ranges.
    pub fn observation(&self) -> [f32; layout::OBS_DIM] {
        let cube = self.cube_position();
        let l7 = self.link7_pose();
        let link7 = v3f(l7.translation);
        let hand = v3f((l7 * scene::hand_in_link7()).translation);
        let left = self.body_position(self.scene.fingers[0]);
        let right = self.body_position(self.scene.fingers[1]);
        let tcp = v3f((l7 * scene::tcp_in_link7()).translation);
        let target = TARGET_POSITION.map(|x| x as f32);
        let mut obs = [0.0f32; layout::OBS_DIM];
        for (k, body) in [link7, hand, left, right, tcp].into_iter().enumerate() {
            obs[3 * k..3 * k + 3].copy_from_slice(&sub(cube, body));
        }
        obs[layout::LEFT_MINUS_RIGHT_FINGER].copy_from_slice(&sub(left, right));
        obs[layout::CUBE_POSITION].copy_from_slice(&cube);
        obs[layout::TARGET_MINUS_CUBE].copy_from_slice(&sub(target, cube));
        obs[layout::TARGET_MINUS_FLANGE].copy_from_slice(&sub(target, hand));
        obs
    }

    /// Measured arm and gripper state.
    pub fn robot_state(&self) -> RobotState {
        let mut q = [0.0f32; DOF];
        let mut qd = [0.0f32; DOF];
        for (i, &h) in self.scene.arm_joints.iter().enumerate() {
            let (a, b) = self.joint_state(h, 3);
            q[i] = a as f32;
            qd[i] = b as f32;
        }
        let d = self.finger_positions();
        let l7 = self.link7_pose();
        let tcp = l7 * scene::tcp_in_link7();
        let r = tcp.rotation;
        RobotState {
            q,
            qd,
            gripper_width: (d[0] + d[1]) as f32,
            finger_positions: [d[0] as f32, d[1] as f32],
            tcp_position: v3f(tcp.translation),
            tcp_orientation: [r.x, r.y, r.z, r.w],
            flange_position: v3f((l7 * scene::hand_in_link7()).translation),
        }
    }

    /// Cube centre position (m).
    pub fn cube_position(&self) -> [f32; 3] {
        self.body_position(self.scene.cube)
    }

    /// Cube orientation as a unit quaternion `[x, y, z, w]`.
    pub fn cube_orientation(&self) -> [f32; 4] {
        let r = self.scene.world.bodies[self.scene.cube].rotation();
        [r.x, r.y, r.z, r.w]
    }

    /// Where the cube started this episode (m).
    pub fn cube_start(&self) -> [f64; 3] {
        self.cube_start
    }

    /// Container centre on the table, floor bottom (m).
    pub fn container_position(&self) -> [f32; 3] {
        CONTAINER_CENTRE.map(|x| x as f32)
    }

    /// Task target: container centre at cube-resting height (m).
    pub fn target_position(&self) -> [f32; 3] {
        TARGET_POSITION.map(|x| x as f32)
    }

    /// Read-only access to the rapier world (rendering, debugging, checks).
    pub fn physics_world(&self) -> &PhysicsWorld {
        &self.scene.world
    }

    /// Control ticks since the last reset.
    pub fn elapsed_ticks(&self) -> u64 {
        self.elapsed_ticks
    }

    /// Simulated seconds since the last reset.
    pub fn elapsed_time(&self) -> f64 {
        self.elapsed_substeps as f64 * self.config.effective_physics_dt()
    }

    /// Status after the last [`Self::step`] (Running right after a reset).
    pub fn status(&self) -> EpisodeStatus {
        self.status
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
    pub fn config(&self) -> &PickPlaceConfig {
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
}
