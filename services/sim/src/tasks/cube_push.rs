//! Gripper cube push (seed section II.A): push a cube across the table to
//! a target.
//!
//! The cube (5 cm, 0.1 kg) starts in a 5 x 5 cm square drawn from the
//! episode seed around (0.45, -0.10); the target is a spot on the table
//! [`PUSH_DISTANCE`] further along +y. The gripper is held closed (the
//! action is the 7 joint deltas): the closed fingers are the pusher. The
//! push is physical: the cube slides on the table with friction
//! ([`CUBE_FRICTION`]), nothing moves it kinematically. Success: the
//! cube's centre within [`TARGET_TOLERANCE`] of the target (in the table
//! plane) and at rest, for the success hold time.
//!
//! Observation (22): the cube minus three gripper bodies (left finger,
//! right finger, TCP; 9), the flange pose (position 3, orientation
//! quaternion x, y, z, w 4), target minus cube (3), target minus flange (3).

use rapier3d::prelude::*;
use shared_types::TaskId;

use crate::arm::{Arm, GripperBodies};
use crate::config::SimError;
use crate::episode::GripperEpisode;
use crate::task::{BodyPose, GripperTask, GripperUse};
use crate::world::{object_groups, square_offset, sub, v3, v3f};

/// Index ranges of the 22-dim observation.
pub mod layout {
    use core::ops::Range;
    /// Length of the observation vector.
    pub const OBS_DIM: usize = 22;
    /// Cube minus left finger, right finger, TCP (3 each).
    pub const CUBE_MINUS_GRIPPER_BODIES: Range<usize> = 0..9;
    /// Cube minus TCP (the last of the three blocks).
    pub const CUBE_MINUS_TCP: Range<usize> = 6..9;
    /// Flange position.
    pub const FLANGE_POSITION: Range<usize> = 9..12;
    /// Flange orientation, quaternion x, y, z, w.
    pub const FLANGE_ORIENTATION: Range<usize> = 12..16;
    /// Target minus cube.
    pub const TARGET_MINUS_CUBE: Range<usize> = 16..19;
    /// Target minus flange.
    pub const TARGET_MINUS_FLANGE: Range<usize> = 19..22;
}

/// Edge length of the cube (m).
pub const CUBE_SIZE: f64 = 0.05;
/// Mass of the cube (kg).
pub const CUBE_MASS: f64 = 0.1;
/// Nominal cube start (centre) (m).
pub const CUBE_NOMINAL_START: [f64; 3] = [0.45, -0.10, 0.5 * CUBE_SIZE];
/// Side of the square the cube start is drawn in (m).
pub const RANDOMISATION_SIDE: f64 = 0.05;
/// How far the target lies from the nominal start, along +y (m).
pub const PUSH_DISTANCE: f64 = 0.15;
/// The target (the cube's centre at rest there) (m).
pub const TARGET_POSITION: [f64; 3] = [
    CUBE_NOMINAL_START[0],
    CUBE_NOMINAL_START[1] + PUSH_DISTANCE,
    0.5 * CUBE_SIZE,
];
/// Success: the cube centre this close to the target in the table plane (m).
pub const TARGET_TOLERANCE: f64 = 0.02;
/// The cube counts as at rest below this speed (m/s): over the
/// success hold it moves at most 1 mm, so passing through the target
/// window does not count.
pub const REST_SPEED: f64 = 0.005;
/// Friction coefficient of the cube (averaged with the table's 0.5; the
/// finger pads' Max rule still grips it at 1.0). Low enough that a push
/// at the cube's lower half slides it instead of tipping it.
pub const CUBE_FRICTION: f64 = 0.4;
/// The gripper's opening for this task (m): closed.
pub const HELD_WIDTH: f64 = 0.0;

/// Cube start for a seed: nominal plus a uniform offset in the square.
pub fn cube_start_for_seed(episode_seed: u64) -> [f64; 3] {
    let [dx, dy] = square_offset(episode_seed, RANDOMISATION_SIDE);
    [
        CUBE_NOMINAL_START[0] + dx,
        CUBE_NOMINAL_START[1] + dy,
        CUBE_NOMINAL_START[2],
    ]
}

/// The cube to push.
#[derive(Debug)]
pub struct CubePushObjects {
    cube: RigidBodyHandle,
    cube_start: [f64; 3],
}

/// The simulated cube-push episode.
pub type CubePush = GripperEpisode<CubePushObjects>;

impl GripperTask for CubePushObjects {
    const TASK: TaskId = TaskId::GripperCubePush;
    const GRIPPER: GripperUse = GripperUse::Held(HELD_WIDTH);

    fn build(world: &mut PhysicsWorld, episode_seed: u64) -> Result<Self, SimError> {
        let cube_start = cube_start_for_seed(episode_seed);
        let half = 0.5 * CUBE_SIZE as f32;
        let (cube, _) = world.insert(
            RigidBodyBuilder::dynamic()
                .translation(v3(cube_start))
                .can_sleep(false),
            ColliderBuilder::cuboid(half, half, half)
                .mass(CUBE_MASS as f32)
                .friction(CUBE_FRICTION as f32)
                .collision_groups(object_groups()),
        );
        Ok(Self { cube, cube_start })
    }

    fn observe(&self, world: &PhysicsWorld, gripper: &GripperBodies, out: &mut [f32]) {
        let cube = v3f(world.bodies[self.cube].translation());
        let target = TARGET_POSITION.map(|x| x as f32);
        let bodies = [gripper.left_finger, gripper.right_finger, gripper.tcp];
        for (k, body) in bodies.into_iter().enumerate() {
            out[3 * k..3 * k + 3].copy_from_slice(&sub(cube, body));
        }
        out[layout::FLANGE_POSITION].copy_from_slice(&gripper.hand);
        out[layout::FLANGE_ORIENTATION].copy_from_slice(&gripper.orientation);
        out[layout::TARGET_MINUS_CUBE].copy_from_slice(&sub(target, cube));
        out[layout::TARGET_MINUS_FLANGE].copy_from_slice(&sub(target, gripper.hand));
    }

    fn success_condition(&self, world: &PhysicsWorld, _arm: &Arm) -> bool {
        let body = &world.bodies[self.cube];
        let c = body.translation();
        let dx = f64::from(c.x) - TARGET_POSITION[0];
        let dy = f64::from(c.y) - TARGET_POSITION[1];
        (dx * dx + dy * dy).sqrt() <= TARGET_TOLERANCE
            && f64::from(body.linvel().length()) < REST_SPEED
    }

    fn snapshot(&self, world: &PhysicsWorld, out: &mut Vec<BodyPose>) {
        out.push(BodyPose::of("cube", world, self.cube));
        out.push(BodyPose::fixed("target", TARGET_POSITION.map(|x| x as f32)));
    }
}

impl GripperEpisode<CubePushObjects> {
    /// Cube centre position (m).
    pub fn cube_position(&self) -> [f32; 3] {
        v3f(self.world.bodies[self.task.cube].translation())
    }

    /// Where the cube started this episode (m).
    pub fn cube_start(&self) -> [f64; 3] {
        self.task.cube_start
    }
}
