//! Hand pick-and-place (seed section II.A): pick an upright can with the
//! dexterous hand and put it into a tray.
//!
//! The can (radius 3 cm, 10 cm tall, 0.15 kg) stands within x 0.40..0.50,
//! y -0.05..0.05 (the 10 x 10 cm square, seeded); the tray (20 x 20 cm
//! inside, 1 cm floor, walls 2 cm above it) is centred at (0.45, -0.32), beyond the reach of the straight
//! fingers when the hand grasps a can at the near edge of its square.
//! The hand starts open, its palm vertical facing +x, thumb up and fingers
//! along -y (the side grasp's orientation: its base is mounted there).
//!
//! Why a can and a side wrap grasp: top-down power grasps of a cube never
//! lifted it with this hand's proportions (REFERENCE), and a pinch of the
//! can between the thumb and the fingertips held 1-4 of 5; a wrap with the
//! palm on the can and the fingers round its far side held 25 of 25 placed
//! positions and tolerates about 1 cm of aiming error
//! (`hand_grasp_tests`). The grasp is friction only.
//!
//! Success: the can rests in the tray (its centre inside the inner
//! footprint and below [`SUCCESS_MAX_HEIGHT`], upright or lying), slower
//! than [`SUCCESS_MAX_SPEED`], and no part of the hand touches it. The
//! observation is the catalog's 24 values: fingertips 15, wrist 3, can
//! centre 3, tray centre (on its floor) 3.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rapier3d::prelude::*;
use shared_types::TaskId;

use crate::config::SimError;
use crate::hand::SimHand;
use crate::hand_episode::{HandEpisode, HandTask};
use crate::task::BodyPose;
use crate::world::{object_groups, open_box, square_offset, upright_cylinder, v3, v3f};

/// Can radius (m).
pub const CAN_RADIUS: f64 = 0.03;
/// Can height (m).
pub const CAN_HEIGHT: f64 = 0.10;
/// Can mass (kg).
pub const CAN_MASS: f64 = 0.15;
/// The can's own friction (aluminium), averaged with the table's (0.5):
/// about 0.45 on the table, so a can the palm pushes slides before it
/// tips. The grip is the finger pads' 1.2 (their Max rule wins).
pub const CAN_FRICTION: f64 = 0.4;
/// Nominal can centre, before randomisation (m).
pub const CAN_NOMINAL: [f64; 3] = [0.45, 0.0, 0.5 * CAN_HEIGHT];
/// Tray centre on the table, its floor's bottom at z = 0 (m).
pub const TRAY_CENTRE: [f64; 3] = [0.45, -0.32, 0.0];
/// Inner side of the square tray (m).
pub const TRAY_INNER_SIZE: f64 = 0.20;
/// Tray wall thickness (m).
pub const TRAY_WALL_THICKNESS: f64 = 0.01;
/// Tray floor thickness (m): its top is at this height.
pub const TRAY_FLOOR_THICKNESS: f64 = 0.01;
/// Wall height above the floor (m).
pub const TRAY_WALL_HEIGHT: f64 = 0.02;
/// The observed container position: the tray centre on its floor (m).
pub const TRAY_POSITION: [f64; 3] = [TRAY_CENTRE[0], TRAY_CENTRE[1], TRAY_FLOOR_THICKNESS];
/// Can centre speed below which it counts as at rest (m/s).
pub const SUCCESS_MAX_SPEED: f64 = 0.05;
/// Highest can centre that counts as resting in the tray (m): upright on
/// the floor is 0.06, lying 0.04.
pub const SUCCESS_MAX_HEIGHT: f64 = TRAY_FLOOR_THICKNESS + 0.5 * CAN_HEIGHT + 0.01;
/// Where the wrist starts (m): behind and above the can's square.
pub const WRIST_START: [f64; 3] = [0.30, 0.12, 0.15];

pub use teleop_kinematics::hand::side_grasp_orientation;

/// Can start for a seed: the nominal place plus a uniform offset in the
/// catalog's 10 cm square (ChaCha8 seeded with `episode_seed`).
pub fn can_start_for_seed(episode_seed: u64) -> [f64; 3] {
    let side = f64::from(TaskId::HandPickPlace.spec().randomisation_side);
    let [dx, dy] = square_offset(episode_seed, side);
    [CAN_NOMINAL[0] + dx, CAN_NOMINAL[1] + dy, CAN_NOMINAL[2]]
}

/// The can's collider: an upright cylinder of [`CAN_MASS`] and
/// [`CAN_FRICTION`].
pub(crate) fn can_collider() -> ColliderBuilder {
    upright_cylinder(0.5 * CAN_HEIGHT as f32, CAN_RADIUS as f32)
        .mass(CAN_MASS as f32)
        .friction(CAN_FRICTION as f32)
        .collision_groups(object_groups())
}

/// The hand pick-and-place objects: the tray and the can.
#[derive(Debug)]
pub struct HandPickPlaceObjects {
    can: RigidBodyHandle,
    can_collider: ColliderHandle,
    can_start: [f64; 3],
}

/// The simulated hand pick-and-place episode.
pub type HandPickPlace = HandEpisode<HandPickPlaceObjects>;

impl HandTask for HandPickPlaceObjects {
    const TASK: TaskId = TaskId::HandPickPlace;

    fn mount() -> UnitQuaternion<f64> {
        side_grasp_orientation()
    }

    fn start_wrist() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(WRIST_START[0], WRIST_START[1], WRIST_START[2]),
            side_grasp_orientation(),
        )
    }

    fn build(world: &mut PhysicsWorld, episode_seed: u64) -> Result<Self, SimError> {
        open_box(
            world,
            TRAY_CENTRE,
            TRAY_INNER_SIZE,
            TRAY_WALL_THICKNESS,
            TRAY_FLOOR_THICKNESS,
            TRAY_FLOOR_THICKNESS + TRAY_WALL_HEIGHT,
        );
        let can_start = can_start_for_seed(episode_seed);
        let (can, can_collider) = world.insert(
            RigidBodyBuilder::dynamic()
                .translation(v3(can_start))
                .can_sleep(false),
            can_collider(),
        );
        Ok(Self {
            can,
            can_collider,
            can_start,
        })
    }

    fn observe_objects(&self, world: &PhysicsWorld, out: &mut [f32]) {
        out[0..3].copy_from_slice(&v3f(world.bodies[self.can].translation()));
        out[3..6].copy_from_slice(&TRAY_POSITION.map(|v| v as f32));
    }

    fn success_condition(&self, world: &PhysicsWorld, hand: &SimHand) -> bool {
        let c = world.bodies[self.can].translation();
        let half = 0.5 * TRAY_INNER_SIZE;
        let inside = (f64::from(c.x) - TRAY_CENTRE[0]).abs() < half
            && (f64::from(c.y) - TRAY_CENTRE[1]).abs() < half
            && f64::from(c.z) < SUCCESS_MAX_HEIGHT;
        inside
            && f64::from(world.bodies[self.can].linvel().length()) < SUCCESS_MAX_SPEED
            && !self.touched(world, hand)
    }

    fn snapshot(&self, world: &PhysicsWorld, out: &mut Vec<BodyPose>) {
        out.push(BodyPose::of("can", world, self.can));
        out.push(BodyPose::fixed(
            "container",
            TRAY_POSITION.map(|v| v as f32),
        ));
    }
}

impl HandPickPlaceObjects {
    /// Whether any part of the hand is in contact with the can.
    fn touched(&self, world: &PhysicsWorld, hand: &SimHand) -> bool {
        world
            .narrow_phase
            .contact_pairs_with(self.can_collider)
            .filter(|pair| pair.has_any_active_contact())
            .any(|pair| {
                let other = if pair.collider1 == self.can_collider {
                    pair.collider2
                } else {
                    pair.collider1
                };
                hand.owns_collider(world, other)
            })
    }
}

impl HandEpisode<HandPickPlaceObjects> {
    /// Can centre position (m).
    pub fn can_position(&self) -> [f32; 3] {
        v3f(self.world.bodies[self.task.can].translation())
    }

    /// Where the can started this episode (m).
    pub fn can_start(&self) -> [f64; 3] {
        self.task.can_start
    }

    /// Whether some part of the hand touches the can.
    pub fn is_can_touched(&self) -> bool {
        self.task.touched(&self.world, &self.hand)
    }
}
