//! One simulated episode of a hand task: what every hand task shares (the
//! floating hand's setpoints and motors, stepping, the success hold, the
//! timeout), as [`crate::GripperEpisode`] is for the arm.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use shared_types::TaskId;
use teleop_kinematics::hand::{
    CHAINS, FINGER_JOINTS, FINGER_MAX_SPEED, WRIST_MAX_SPEED, WRIST_MAX_TURN_SPEED, couple,
    joint_at, q_max, q_min,
};

use crate::config::{SimConfig, SimError};
use crate::episode_clock::EpisodeClock;
use crate::hand::SimHand;
use crate::task::{ActionReport, BodyPose, EpisodeStatus, MAX_JOINTS, RobotState, SimTask};
use crate::world::new_world;

/// Solver iterations (substeps) per physics step of a hand task.
///
/// Each substep rebuilds the 28-DoF multibody's mass matrix, which is
/// nearly all of the step's cost; the internal Gauss-Seidel iterations
/// ([`HAND_PGS_ITERATIONS`]) only revisit the constraints. Measured
/// 2026-12-18 on 12 scripted pick-and-place episodes at 1/240 s: 8
/// substeps x 1 iteration succeeded in 7 and ran 53 s; 2 x 4 succeeded in
/// 12 and ran 17 s; 4 x 3 in 11; 1 x 8 in 9. Larger physics steps (1/120,
/// 1/80 s) dropped the can at any count.
pub const HAND_SOLVER_ITERATIONS: usize = 2;
/// Internal Gauss-Seidel iterations per substep of a hand task.
pub const HAND_PGS_ITERATIONS: usize = 4;

/// A world for a hand task: the shared table and contact settings of
/// `config`, with the hand's solver settings in place of its
/// `solver_iterations` (which the gripper tasks use).
pub(crate) fn hand_world(config: &SimConfig) -> PhysicsWorld {
    let mut world = new_world(config);
    let ip = &mut world.integration_parameters;
    ip.num_solver_iterations = HAND_SOLVER_ITERATIONS;
    ip.num_internal_pgs_iterations = HAND_PGS_ITERATIONS;
    world
}

/// Values of a hand action: 22 finger joint deltas, the wrist's
/// translation (m) and rotation vector (rad).
pub const HAND_ACTION_DIM: usize = FINGER_JOINTS + 6;

/// Where the hand is, as every hand task's observation starts: the five
/// fingertips (15 values, [`teleop_kinematics::hand::FINGERS`] order), then
/// the wrist position (3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandView {
    /// Fingertip positions (m, world frame).
    pub fingertips: [[f32; 3]; 5],
    /// Wrist (palm frame origin) position (m).
    pub wrist: [f32; 3],
}

impl HandView {
    /// Values of [`HandView::write`].
    pub const LEN: usize = 18;

    /// Writes the fingertips and the wrist into `out[..18]`.
    pub fn write(&self, out: &mut [f32]) {
        for (k, tip) in self.fingertips.iter().enumerate() {
            out[3 * k..3 * k + 3].copy_from_slice(tip);
        }
        out[15..18].copy_from_slice(&self.wrist);
    }
}

/// What one hand task adds to the shared hand: where the hand starts, its
/// objects, observation and success condition.
pub trait HandTask: Sized + Send + core::fmt::Debug {
    /// The catalog entry.
    const TASK: TaskId;

    /// The orientation the hand's base is mounted at: the task's working
    /// orientation, so the base's Euler angles stay small.
    fn mount() -> UnitQuaternion<f64>;

    /// Where the wrist starts an episode.
    fn start_wrist() -> Isometry3<f64>;

    /// Builds the task's objects into `world` (which already holds the
    /// table), placed from `episode_seed`.
    fn build(world: &mut PhysicsWorld, episode_seed: u64) -> Result<Self, SimError>;

    /// Writes the observation after the hand's 18 values, into
    /// `out[18..]` (the catalog's layout).
    fn observe_objects(&self, world: &PhysicsWorld, out: &mut [f32]);

    /// The most force the wrist pushes with vertically (N), where the task
    /// needs the wrist's force limit (hammering: the hand must not press a
    /// nail in); None leaves it uncapped. The pick-and-place and door
    /// grasps were tuned uncapped: a 50 N cap on the vertical alone halved
    /// the skilled can pick-and-place (19 of 20 to 11 of 20 on seed 31),
    /// its wrap pressing the hand's edge on the table.
    const VERTICAL_PUSH_LIMIT: Option<f64> = None;

    /// Before each physics step: the task's own mechanisms that are not
    /// joints and contacts (a latch). Nothing by default.
    fn before_substep(&mut self, _world: &mut PhysicsWorld) {}

    /// Whether the success condition holds after this physics step.
    fn success_condition(&self, world: &PhysicsWorld, hand: &SimHand) -> bool;

    /// Appends the task objects' poses.
    fn snapshot(&self, world: &PhysicsWorld, out: &mut Vec<BodyPose>);
}

/// A hand task's episode: the floating hand, the task's objects,
/// setpoints and the episode clock.
///
/// Each control tick the driver calls [`SimTask::apply_action`] (optional;
/// the last setpoints are held otherwise) and then [`SimTask::step`]. Runs
/// are single threaded and bit-identical for the same seed and action
/// sequence; a reset rebuilds the world.
pub struct HandEpisode<T: HandTask> {
    pub(crate) config: SimConfig,
    substeps: usize,
    pub(crate) world: PhysicsWorld,
    pub(crate) hand: SimHand,
    pub(crate) task: T,
    seed: u64,
    /// Setpoints of the current action, and the measured state when it
    /// was commanded (the segment the motors follow over one tick).
    finger_setpoint: [f64; FINGER_JOINTS],
    finger_start: [f64; FINGER_JOINTS],
    wrist_setpoint: Isometry3<f64>,
    wrist_start: Isometry3<f64>,
    segment_substep: usize,
    clock: EpisodeClock,
}

impl<T: HandTask> core::fmt::Debug for HandEpisode<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("HandEpisode")
            .field("task", &T::TASK)
            .field("config", &self.config)
            .field("episode_seed", &self.seed)
            .field("elapsed_ticks", &self.clock.ticks())
            .field("status", &self.clock.status())
            .field("objects", &self.task)
            .finish_non_exhaustive()
    }
}

/// The fingers an episode starts with: open and straight.
const OPEN: [f64; FINGER_JOINTS] = [0.0; FINGER_JOINTS];

/// Whether finger joint `i` is a coupled J1 (it follows its J2).
fn follows_j2(i: usize) -> bool {
    CHAINS.iter().any(|c| c.coupled && i == c.first + c.len - 1)
}

/// Scales the vector `v` down to length `max`; whether it had to.
fn clamp_norm(v: Vector3<f64>, max: f64) -> (Vector3<f64>, bool) {
    let n = v.norm();
    if n > max {
        (v * (max / n), true)
    } else {
        (v, false)
    }
}

fn interpolate(a: &Isometry3<f64>, b: &Isometry3<f64>, t: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(a.translation.vector.lerp(&b.translation.vector, t)),
        a.rotation.slerp(&b.rotation, t),
    )
}

impl<T: HandTask> HandEpisode<T> {
    /// Validates `config` and builds the scene, reset with episode seed 0.
    /// Hand tasks run their own solver settings
    /// ([`HAND_SOLVER_ITERATIONS`] x [`HAND_PGS_ITERATIONS`]) whatever
    /// `config.solver_iterations` says.
    pub fn new(config: SimConfig) -> Result<Self, SimError> {
        config.validate()?;
        Self::start(config, 0)
    }

    fn start(config: SimConfig, episode_seed: u64) -> Result<Self, SimError> {
        let mut world = hand_world(&config);
        let task = T::build(&mut world, episode_seed)?;
        let wrist = T::start_wrist();
        let hand = SimHand::build(&mut world, T::mount(), &wrist, &OPEN)?;
        if let Some(force) = T::VERTICAL_PUSH_LIMIT {
            hand.limit_vertical_push(&mut world, force);
        }
        Ok(Self {
            config,
            substeps: config.substeps_per_tick(),
            world,
            hand,
            task,
            seed: episode_seed,
            finger_setpoint: OPEN,
            finger_start: OPEN,
            wrist_setpoint: wrist,
            wrist_start: wrist,
            segment_substep: usize::MAX,
            clock: EpisodeClock::new(),
        })
    }

    /// Starts a new episode: the world rebuilt from scratch, the hand open
    /// at the task's start pose, the objects at their seeded start.
    ///
    /// # Panics
    /// Never in practice: the scene was already built once by [`Self::new`]
    /// with the same topology.
    pub fn reset(&mut self, episode_seed: u64) {
        *self = Self::start(self.config, episode_seed).expect("scene built once in new() already");
    }

    /// Applies a 28-value delta action (the driver-side second safety
    /// layer), relative to the measured state:
    ///
    /// - `action[0..22]`: finger joint deltas (rad), each clamped to
    ///   [`FINGER_MAX_SPEED`] x the control period, the setpoint to the
    ///   joint's limits. The coupled J1 of the four fingers follows its J2
    ///   (its own delta is not used), as the real hand's tendon makes it.
    /// - `action[22..25]`: wrist translation (m, world frame), its length
    ///   clamped to [`WRIST_MAX_SPEED`] x the period.
    /// - `action[25..28]`: wrist rotation vector (rad, world frame: the
    ///   wrist turns to `exp(w) R`), clamped to [`WRIST_MAX_TURN_SPEED`] x
    ///   the period.
    ///
    /// The motors follow the setpoints along a straight line over the next
    /// control period. A wrong length or any non-finite element rejects
    /// the whole action: the previous setpoints stay in force.
    pub fn apply_action(&mut self, action: &[f32]) -> ActionReport {
        if action.len() != HAND_ACTION_DIM || action.iter().any(|a| !a.is_finite()) {
            return ActionReport {
                rejected: true,
                clamped: false,
            };
        }
        let t = self.config.control_period;
        let q = self.hand.q(&self.world);
        let (lo, hi) = (q_min(), q_max());
        let max = FINGER_MAX_SPEED * t;
        let mut clamped = false;
        let mut setpoint = [0.0; FINGER_JOINTS];
        for i in 0..FINGER_JOINTS {
            let raw = f64::from(action[i]);
            let delta = raw.clamp(-max, max);
            let target = q[i] + delta;
            setpoint[i] = target.clamp(lo[i], hi[i]);
            clamped |= !follows_j2(i) && (delta != raw || setpoint[i] != target);
        }
        couple(&mut setpoint);
        let wrist = self.hand.wrist(&self.world);
        let a = |k: usize| f64::from(action[HAND_ACTION_DIM - 6 + k]);
        let (dp, moved) = clamp_norm(Vector3::new(a(0), a(1), a(2)), WRIST_MAX_SPEED * t);
        let (dw, turned) = clamp_norm(Vector3::new(a(3), a(4), a(5)), WRIST_MAX_TURN_SPEED * t);
        self.wrist_start = wrist;
        self.wrist_setpoint = Isometry3::from_parts(
            Translation3::from(wrist.translation.vector + dp),
            UnitQuaternion::from_scaled_axis(dw) * wrist.rotation,
        );
        self.finger_start = q;
        self.finger_setpoint = setpoint;
        self.segment_substep = 0;
        ActionReport {
            rejected: false,
            clamped: clamped || moved || turned,
        }
    }

    /// Advances one control period and reports the episode status (the
    /// success condition is checked after every physics step; Success and
    /// Timeout are latched until [`Self::reset`]).
    pub fn step(&mut self) -> EpisodeStatus {
        let dt = self.config.effective_physics_dt();
        let n = self.substeps;
        for _ in 0..n {
            if self.segment_substep < n {
                let at = |j: usize| j as f64 / n as f64;
                let fingers = |f: f64| -> [f64; FINGER_JOINTS] {
                    core::array::from_fn(|i| {
                        self.finger_start[i] + (self.finger_setpoint[i] - self.finger_start[i]) * f
                    })
                };
                let (f0, f1) = (at(self.segment_substep), at(self.segment_substep + 1));
                let w0 = interpolate(&self.wrist_start, &self.wrist_setpoint, f0);
                let w1 = interpolate(&self.wrist_start, &self.wrist_setpoint, f1);
                let (q0, q1) = (fingers(f0), fingers(f1));
                self.hand
                    .drive_toward(&mut self.world, (&w0, &q0), (&w1, &q1), dt);
            } else {
                self.hand
                    .drive(&mut self.world, &self.wrist_setpoint, &self.finger_setpoint);
            }
            self.task.before_substep(&mut self.world);
            self.world.step();
            self.segment_substep = self.segment_substep.saturating_add(1);
            let success = self.task.success_condition(&self.world, &self.hand);
            self.clock.after_substep(success, dt);
        }
        self.clock.after_tick(dt, self.config.episode_timeout)
    }

    /// Where the hand is (fingertips and wrist, f32).
    pub fn hand_view(&self) -> HandView {
        let tips = self.hand.fingertips(&self.world);
        let w = self.hand.wrist(&self.world).translation.vector;
        HandView {
            fingertips: tips.map(|p| p.map(|v| v as f32)),
            wrist: [w.x as f32, w.y as f32, w.z as f32],
        }
    }

    /// Writes the observation into `out` (the task's observation dimension).
    pub fn observe(&self, out: &mut [f32]) {
        self.hand_view().write(out);
        self.task
            .observe_objects(&self.world, &mut out[HandView::LEN..]);
    }

    /// The observation as a new vector.
    pub fn observation(&self) -> Vec<f32> {
        let mut out = vec![0.0; T::TASK.spec().observation_dim];
        self.observe(&mut out);
        out
    }

    /// Measured hand state: the 22 finger joints, the wrist as the TCP and
    /// flange, no gripper.
    pub fn robot_state(&self) -> RobotState {
        let mut q = [0.0; MAX_JOINTS];
        let mut qd = [0.0; MAX_JOINTS];
        let (pos, vel) = (self.hand.q(&self.world), self.hand.qd(&self.world));
        for i in 0..FINGER_JOINTS {
            q[i] = pos[i] as f32;
            qd[i] = vel[i] as f32;
        }
        let w = self.hand.wrist(&self.world);
        let t = w.translation.vector.map(|v| v as f32);
        let r = w.rotation.into_inner();
        RobotState {
            joint_count: FINGER_JOINTS,
            q,
            qd,
            gripper_width: 0.0,
            finger_positions: [0.0; 2],
            tcp_position: [t.x, t.y, t.z],
            tcp_orientation: [r.i as f32, r.j as f32, r.k as f32, r.w as f32],
            flange_position: [t.x, t.y, t.z],
        }
    }

    /// Appends every body's pose: the palm, each finger joint's body (by
    /// joint name), the task's objects.
    pub fn snapshot(&self, out: &mut Vec<BodyPose>) {
        let (palm, fingers) = self.hand.bodies();
        out.push(BodyPose::of("palm", &self.world, palm));
        for (i, &b) in fingers.iter().enumerate() {
            let name = joint_at(i).map_or("finger", |j| j.name);
            out.push(BodyPose::of(name, &self.world, b));
        }
        self.task.snapshot(&self.world, out);
    }

    /// The simulated hand (poses, joints).
    pub fn hand(&self) -> &SimHand {
        &self.hand
    }

    /// Read-only access to the rapier world.
    pub fn physics_world(&self) -> &PhysicsWorld {
        &self.world
    }

    /// Simulated seconds since the last reset.
    pub fn elapsed_time(&self) -> f64 {
        self.clock.elapsed_time(self.config.effective_physics_dt())
    }

    /// Seed of the current episode.
    pub fn episode_seed(&self) -> u64 {
        self.seed
    }

    /// Finger joint setpoints in force (rad).
    pub fn finger_setpoint(&self) -> [f64; FINGER_JOINTS] {
        self.finger_setpoint
    }

    /// Wrist setpoint in force.
    pub fn wrist_setpoint(&self) -> Isometry3<f64> {
        self.wrist_setpoint
    }
}

impl<T: HandTask> SimTask for HandEpisode<T> {
    fn task(&self) -> TaskId {
        T::TASK
    }
    fn reset(&mut self, episode_seed: u64) {
        HandEpisode::reset(self, episode_seed);
    }
    fn apply_action(&mut self, action: &[f32]) -> ActionReport {
        HandEpisode::apply_action(self, action)
    }
    fn step(&mut self) -> EpisodeStatus {
        HandEpisode::step(self)
    }
    fn observe(&self, out: &mut [f32]) {
        HandEpisode::observe(self, out);
    }
    fn robot_state(&self) -> RobotState {
        HandEpisode::robot_state(self)
    }
    fn snapshot(&self, out: &mut Vec<BodyPose>) {
        HandEpisode::snapshot(self, out);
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
