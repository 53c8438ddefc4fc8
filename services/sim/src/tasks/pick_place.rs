//! Gripper pick-and-place (seed section II.A): pick the cube, place it in
//! the container.
//!
//! The cube (5 cm, 0.1 kg) starts within x 0.45..0.55, y -0.20..-0.10
//! (seeded); the container (14 x 14 cm inside, floor 1 cm, walls 4 cm
//! above the floor) is centred at (0.50, 0.20). Both lie 0.5 m in front of
//! the base, reached top-down. The grasp is purely frictional: no
//! attachment joint ever links the cube to the gripper. Success: the cube
//! rests, released, inside the container. The observation is the 27-dim
//! layout of [`layout`]; the action is 7 joint deltas and the gripper
//! width delta.

use rapier3d::prelude::*;
use shared_types::TaskId;

use crate::arm::{Arm, GripperBodies};
use crate::config::SimError;
use crate::episode::GripperEpisode;
use crate::task::{BodyPose, GripperTask, GripperUse};
use crate::world::{PAD_FRICTION, object_groups, open_box, square_offset, sub, v3, v3f};

/// Index ranges of the 27-dim observation (the catalog's
/// `gripper-pick-place` layout, as constants for the sim's own use).
///
/// All entries are world-frame (= robot base frame) vectors in metres:
/// `[0..15]` cube position minus the positions of link7, the hand (flange),
/// the left finger, the right finger and the TCP (3 each, in that order);
/// `[15..18]` left minus right finger; `[18..21]` cube position;
/// `[21..24]` target minus cube; `[24..27]` target minus flange. The target
/// is the container centre at cube-resting height.
pub mod layout {
    use core::ops::Range;

    /// Length of the observation vector.
    pub const OBS_DIM: usize = 27;
    /// Cube minus link7 origin.
    pub const CUBE_MINUS_LINK7: Range<usize> = 0..3;
    /// Cube minus hand origin (the hand frame sits at the flange).
    pub const CUBE_MINUS_HAND: Range<usize> = 3..6;
    /// Cube minus left finger body origin.
    pub const CUBE_MINUS_LEFT_FINGER: Range<usize> = 6..9;
    /// Cube minus right finger body origin.
    pub const CUBE_MINUS_RIGHT_FINGER: Range<usize> = 9..12;
    /// Cube minus tool centre point.
    pub const CUBE_MINUS_TCP: Range<usize> = 12..15;
    /// All five "cube minus gripper body" blocks together.
    pub const CUBE_MINUS_GRIPPER_BODIES: Range<usize> = 0..15;
    /// Left finger origin minus right finger origin.
    pub const LEFT_MINUS_RIGHT_FINGER: Range<usize> = 15..18;
    /// Cube centre position.
    pub const CUBE_POSITION: Range<usize> = 18..21;
    /// Target (container centre at cube-resting height) minus cube.
    pub const TARGET_MINUS_CUBE: Range<usize> = 21..24;
    /// Target minus flange position.
    pub const TARGET_MINUS_FLANGE: Range<usize> = 24..27;
}

/// Edge length of the cube (m).
pub const CUBE_SIZE: f64 = 0.05;
/// Mass of the cube (kg).
pub const CUBE_MASS: f64 = 0.1;
/// Nominal cube start (centre), before randomisation (m).
pub const CUBE_NOMINAL_START: [f64; 3] = [0.50, -0.15, 0.5 * CUBE_SIZE];
/// The cube start is drawn uniformly within +- this of the nominal x and y (m).
pub const CUBE_START_HALF_RANGE: f64 = 0.05;

/// Container centre on the table (m); its floor bottom is at z = 0.
pub const CONTAINER_CENTRE: [f64; 3] = [0.50, 0.20, 0.0];
/// Inner side of the (square) container footprint (m).
pub const CONTAINER_INNER_SIZE: f64 = 0.14;
/// Thickness of the container walls (m).
pub const CONTAINER_WALL_THICKNESS: f64 = 0.01;
/// Thickness of the container floor (m): its top is at this height.
pub const CONTAINER_FLOOR_THICKNESS: f64 = 0.01;
/// Height of the walls above the floor top (m).
pub const CONTAINER_WALL_HEIGHT: f64 = 0.04;
/// World z of the wall tops (m).
pub const CONTAINER_WALL_TOP_Z: f64 = CONTAINER_FLOOR_THICKNESS + CONTAINER_WALL_HEIGHT;
/// Task target: the container centre at cube-resting height (m).
pub const TARGET_POSITION: [f64; 3] = [
    CONTAINER_CENTRE[0],
    CONTAINER_CENTRE[1],
    CONTAINER_FLOOR_THICKNESS + 0.5 * CUBE_SIZE,
];

/// Cube centre speed below which the cube counts as at rest (m/s).
pub const SUCCESS_MAX_SPEED: f64 = 0.05;
/// A gripper wider than the cube by more than this does not hold it (m).
pub const RELEASE_MARGIN: f64 = 0.005;
/// A finger touches the cube when their closest contact point is nearer
/// than this (m). Rapier also keeps predictive contacts up to 2 cm apart.
pub const TOUCH_DISTANCE: f64 = 0.001;

/// Cube start for a seed: nominal start plus a uniform offset in the
/// +-[`CUBE_START_HALF_RANGE`] square (ChaCha8 seeded with `episode_seed`).
pub fn cube_start_for_seed(episode_seed: u64) -> [f64; 3] {
    let [dx, dy] = square_offset(episode_seed, 2.0 * CUBE_START_HALF_RANGE);
    [
        CUBE_NOMINAL_START[0] + dx,
        CUBE_NOMINAL_START[1] + dy,
        CUBE_NOMINAL_START[2],
    ]
}

/// The pick-and-place objects: the container and the cube.
#[derive(Debug)]
pub struct PickPlaceObjects {
    cube: RigidBodyHandle,
    cube_collider: ColliderHandle,
    cube_start: [f64; 3],
}

/// The simulated pick-and-place episode.
pub type PickPlace = GripperEpisode<PickPlaceObjects>;

impl GripperTask for PickPlaceObjects {
    const TASK: TaskId = TaskId::GripperPickPlace;
    const GRIPPER: GripperUse = GripperUse::Commanded;

    fn build(world: &mut PhysicsWorld, episode_seed: u64) -> Result<Self, SimError> {
        let cube_start = cube_start_for_seed(episode_seed);
        open_box(
            world,
            CONTAINER_CENTRE,
            CONTAINER_INNER_SIZE,
            CONTAINER_WALL_THICKNESS,
            CONTAINER_FLOOR_THICKNESS,
            CONTAINER_WALL_TOP_Z,
        );
        let half = 0.5 * CUBE_SIZE as f32;
        let (cube, cube_collider) = world.insert(
            RigidBodyBuilder::dynamic()
                .translation(v3(cube_start))
                .can_sleep(false),
            ColliderBuilder::cuboid(half, half, half)
                .mass(CUBE_MASS as f32)
                .friction(PAD_FRICTION as f32)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .collision_groups(object_groups()),
        );
        Ok(Self {
            cube,
            cube_collider,
            cube_start,
        })
    }

    fn observe(&self, world: &PhysicsWorld, gripper: &GripperBodies, out: &mut [f32]) {
        let cube = v3f(world.bodies[self.cube].translation());
        let target = TARGET_POSITION.map(|x| x as f32);
        for (k, body) in gripper.five().into_iter().enumerate() {
            out[3 * k..3 * k + 3].copy_from_slice(&sub(cube, body));
        }
        out[layout::LEFT_MINUS_RIGHT_FINGER]
            .copy_from_slice(&sub(gripper.left_finger, gripper.right_finger));
        out[layout::CUBE_POSITION].copy_from_slice(&cube);
        out[layout::TARGET_MINUS_CUBE].copy_from_slice(&sub(target, cube));
        out[layout::TARGET_MINUS_FLANGE].copy_from_slice(&sub(target, gripper.hand));
    }

    /// The cube centre inside the container's inner footprint and below
    /// its wall tops, slower than [`SUCCESS_MAX_SPEED`], and released.
    fn success_condition(&self, world: &PhysicsWorld, arm: &Arm) -> bool {
        let c = world.bodies[self.cube].translation();
        let half_inner = 0.5 * CONTAINER_INNER_SIZE;
        let inside = (f64::from(c.x) - CONTAINER_CENTRE[0]).abs() < half_inner
            && (f64::from(c.y) - CONTAINER_CENTRE[1]).abs() < half_inner
            && f64::from(c.z) < CONTAINER_WALL_TOP_Z;
        if !inside {
            return false;
        }
        let speed = world.bodies[self.cube].linvel().length();
        f64::from(speed) < SUCCESS_MAX_SPEED && self.released(world, arm)
    }

    fn snapshot(&self, world: &PhysicsWorld, out: &mut Vec<BodyPose>) {
        out.push(BodyPose::of("cube", world, self.cube));
        out.push(BodyPose::fixed(
            "container",
            CONTAINER_CENTRE.map(|x| x as f32),
        ));
    }
}

impl PickPlaceObjects {
    fn contacts(&self, world: &PhysicsWorld, arm: &Arm) -> [bool; 2] {
        let np = &world.narrow_phase;
        arm.finger_colliders.map(|fc| {
            np.contact_pair(fc, self.cube_collider)
                .map(|pair| {
                    pair.manifolds()
                        .iter()
                        .flat_map(|m| m.points.iter())
                        .any(|p| f64::from(p.dist) <= TOUCH_DISTANCE)
                })
                .unwrap_or(false)
        })
    }

    fn released(&self, world: &PhysicsWorld, arm: &Arm) -> bool {
        arm.width(world) > CUBE_SIZE + RELEASE_MARGIN || self.contacts(world, arm) == [false; 2]
    }
}

impl GripperEpisode<PickPlaceObjects> {
    /// Whether each finger (left, right) touches the cube.
    pub fn finger_contacts(&self) -> [bool; 2] {
        self.task.contacts(&self.world, &self.arm)
    }

    /// Normal contact force (N) between each finger (left, right) and the
    /// cube during the last physics step: the grip force.
    pub fn finger_contact_forces(&self) -> [f32; 2] {
        let np = &self.world.narrow_phase;
        let inv_dt = (1.0 / self.config.effective_physics_dt()) as f32;
        self.arm.finger_colliders.map(|fc| {
            np.contact_pair(fc, self.task.cube_collider)
                .map(|pair| pair.total_impulse_magnitude() * inv_dt)
                .unwrap_or(0.0)
        })
    }

    /// The gripper has let go of the cube: neither finger touches it, or the
    /// gripper is wider than the cube plus [`RELEASE_MARGIN`]. Part of the
    /// success condition.
    pub fn is_cube_released(&self) -> bool {
        self.task.released(&self.world, &self.arm)
    }

    /// The cube is held: both fingers touch it and the gripper is no wider
    /// than the cube plus [`RELEASE_MARGIN`].
    pub fn is_cube_held(&self) -> bool {
        self.arm.width(&self.world) <= CUBE_SIZE + RELEASE_MARGIN
            && self.finger_contacts() == [true; 2]
    }

    /// Cube centre position (m).
    pub fn cube_position(&self) -> [f32; 3] {
        v3f(self.world.bodies[self.task.cube].translation())
    }

    /// Cube orientation as a unit quaternion `[x, y, z, w]`.
    pub fn cube_orientation(&self) -> [f32; 4] {
        let r = self.world.bodies[self.task.cube].rotation();
        [r.x, r.y, r.z, r.w]
    }

    /// Where the cube started this episode (m).
    pub fn cube_start(&self) -> [f64; 3] {
        self.task.cube_start
    }

    /// Container centre on the table, floor bottom (m).
    pub fn container_position(&self) -> [f32; 3] {
        CONTAINER_CENTRE.map(|x| x as f32)
    }

    /// Task target: container centre at cube-resting height (m).
    pub fn target_position(&self) -> [f32; 3] {
        TARGET_POSITION.map(|x| x as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;
    use teleop_kinematics::panda::{FINGER_TRAVEL, HOME};

    /// Regression: calling `detect_collisions` on the freshly built world
    /// (before the first step) left every body out of the active set, so
    /// nothing ever moved. The world must simulate from its first step.
    #[test]
    fn bodies_are_simulated_from_the_first_step() {
        let mut sim = PickPlace::new(SimConfig::default()).unwrap();
        let cube = sim.task.cube;
        sim.world.bodies[cube].set_translation(Vec3::new(0.5, -0.15, 0.2), true);
        for _ in 0..24 {
            sim.world.step();
        }
        let z = sim.world.bodies[cube].translation().z;
        assert!(z < 0.19, "a cube dropped from 0.2 m is still at z = {z}");
        assert!(sim.world.active_bodies().count() >= 10);
    }

    #[test]
    fn the_arm_starts_at_home_with_the_gripper_open() {
        let sim = PickPlace::new(SimConfig::default()).unwrap();
        for (q, h) in sim.robot_state().q.iter().zip(HOME) {
            assert!((f64::from(*q) - h).abs() < 1e-6);
        }
        for d in sim.robot_state().finger_positions {
            assert!((f64::from(d) - FINGER_TRAVEL).abs() < 1e-7);
        }
    }
}
