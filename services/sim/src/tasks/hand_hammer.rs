//! Hand tool use (seed section II.A): pick up a hammer standing on the
//! table and drive a nail into a board with it.
//!
//! The hammer stands on its head in a holder at [`HAMMER_START`]: a
//! 10 x 4 x 4 cm head (0.2 kg) lying along x, its handle (5.2 cm thick,
//! 16 cm long, 0.08 kg: a mallet's grip) upright from the head's middle;
//! the holder's walls round the head keep it from tipping while the
//! fingers close. The hand grasps the handle next to the head
//! ([`GRIP_HEIGHT`]) with the same side wrap that lifts the can (palm
//! facing +x, thumb up), carries the hammer over the nail and strikes
//! down: the head's underside is the striking face. The hammer's frame is
//! the centre of that face, z along the handle. In this task the wrist
//! pushes down with at most [`WRIST_PUSH_LIMIT`].
//!
//! The nail stands in a board (12 x 12 x 2 cm, fixed) whose centre is drawn
//! in the catalog's 10 x 10 cm square around [`BOARD_NOMINAL`]; it sticks
//! out [`NAIL_PROTRUSION`]. It slides down a prismatic joint against the
//! wood's friction, a velocity motor of bounded force ([`NAIL_FRICTION`]):
//! a touch, the hammer resting on it or a push below that force leaves
//! it; a blow's impulse (the hammer's momentum stopped in milliseconds)
//! overcomes it and sinks it by about the blow's energy over the friction
//! force. Nothing pulls it back. Only the hammer (an object) meets the
//! nail: the hand passes through its head, so the hand cannot drive it.
//!
//! Success: the nail driven [`SUCCESS_DEPTH`] (2 cm) into the board. The
//! observation is the catalog's 32 values: fingertips 15, wrist 3, the
//! hammer's frame 3 and orientation 4 (x, y, z, w), the nail head's top 3
//! and the nail's orientation 4 (the seed leaves those last 4 unnamed; the
//! nail only slides, so it is constant, kept so the layout is the seed's
//! 32).

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rapier3d::prelude::*;
use shared_types::TaskId;

use crate::config::SimError;
use crate::hand::SimHand;
use crate::hand::iso_of;
use crate::hand_episode::{HandEpisode, HandTask};
use crate::task::BodyPose;
use crate::world::{
    GROUP_OBJECT, GROUP_STATIC, object_groups, square_offset, static_groups, upright_cylinder, v3,
    v3f,
};

/// Where the hammer's striking face stands on the table (m).
pub const HAMMER_START: [f64; 3] = [0.45, 0.0, 0.0];
/// Hammer head half extents (m): along x, y, z.
pub const HEAD_HALF_EXTENTS: [f64; 3] = [0.05, 0.02, 0.02];
/// Hammer head mass (kg).
pub const HEAD_MASS: f64 = 0.20;
/// Handle radius (m).
pub const HANDLE_RADIUS: f64 = 0.026;
/// Handle length above the head (m).
pub const HANDLE_LENGTH: f64 = 0.16;
/// Handle mass (kg).
pub const HANDLE_MASS: f64 = 0.08;
/// The handle's friction (a rubber grip).
pub const HANDLE_FRICTION: f64 = 1.0;
/// The holder the hammer stands in: walls this high around its head (m).
pub const HOLDER_HEIGHT: f64 = 0.03;
/// The holder's clearance around the head, each side (m).
pub const HOLDER_CLEARANCE: f64 = 0.002;
/// The holder's wall thickness (m).
pub const HOLDER_WALL: f64 = 0.01;
/// Where the hand wraps the handle: this high above the striking face (m).
pub const GRIP_HEIGHT: f64 = 0.085;
/// Nominal board centre on the table (m).
pub const BOARD_NOMINAL: [f64; 3] = [0.45, -0.22, 0.0];
/// Board half extents (m).
pub const BOARD_HALF_EXTENTS: [f64; 3] = [0.06, 0.06, 0.01];
/// Nail head radius and half height (m).
pub const NAIL_HEAD: (f64, f64) = (0.008, 0.002);
/// Nail shank radius (m).
pub const NAIL_SHANK_RADIUS: f64 = 0.003;
/// How far the nail head's top stands above the board at the start (m).
pub const NAIL_PROTRUSION: f64 = 0.03;
/// Length of the nail's shank below its head (m): the part that shows
/// above the board, short enough never to reach the table when driven
/// (the part in the wood is the joint, not a collider).
pub const NAIL_SHANK_LENGTH: f64 = 0.015;
/// Nail mass (kg).
pub const NAIL_MASS: f64 = 0.02;
/// The most the wrist pushes down with in this task (N): the wrist's
/// force limit, so a hand pressing the hammer on the nail cannot drive it.
pub const WRIST_PUSH_LIMIT: f64 = 50.0;
/// The force the wood holds the nail with (N): above what the wrist pushes
/// with ([`WRIST_PUSH_LIMIT`]) plus the hammer's weight, below a blow's peak.
pub const NAIL_FRICTION: f64 = 75.0;
/// The nail counts as driven this deep (m).
pub const SUCCESS_DEPTH: f64 = 0.02;
/// Where the wrist starts (m): behind and beside the hammer's handle.
pub const WRIST_START: [f64; 3] = [0.30, 0.12, 0.18];

pub use teleop_kinematics::hand::side_grasp_orientation;

/// The board's centre for a seed: the nominal place plus a uniform offset
/// in the catalog's 10 cm square (ChaCha8 seeded with `episode_seed`).
pub fn board_centre_for_seed(episode_seed: u64) -> [f64; 3] {
    let side = f64::from(TaskId::HandToolUse.spec().randomisation_side);
    let [dx, dy] = square_offset(episode_seed, side);
    [
        BOARD_NOMINAL[0] + dx,
        BOARD_NOMINAL[1] + dy,
        BOARD_NOMINAL[2],
    ]
}

/// The height of the board's top (m).
pub fn board_top() -> f64 {
    2.0 * BOARD_HALF_EXTENTS[2]
}

/// The hammer, the board and the nail.
#[derive(Debug)]
pub struct HandHammerObjects {
    board: [f64; 3],
    pub(crate) hammer: RigidBodyHandle,
    pub(crate) nail: RigidBodyHandle,
}

/// The simulated hand hammer episode.
pub type HandHammer = HandEpisode<HandHammerObjects>;

/// The hammer as a body with its striking face's centre at `at`.
fn insert_hammer(world: &mut PhysicsWorld, at: [f64; 3]) -> RigidBodyHandle {
    let hammer = world.insert_body(
        RigidBodyBuilder::dynamic()
            .translation(v3(at))
            .can_sleep(false),
    );
    let [hx, hy, hz] = HEAD_HALF_EXTENTS.map(|v| v as f32);
    world.insert_collider(
        ColliderBuilder::cuboid(hx, hy, hz)
            .translation(Vec3::new(0.0, 0.0, hz))
            .mass(HEAD_MASS as f32)
            .friction(0.5)
            .collision_groups(object_groups()),
        Some(hammer),
    );
    let half = 0.5 * HANDLE_LENGTH as f32;
    world.insert_collider(
        upright_cylinder(half, HANDLE_RADIUS as f32)
            .translation(Vec3::new(0.0, 0.0, 2.0 * hz + half))
            .mass(HANDLE_MASS as f32)
            .friction(HANDLE_FRICTION as f32)
            .collision_groups(object_groups()),
        Some(hammer),
    );
    hammer
}

/// The nail meets the task's objects (the hammer), not the table and board
/// it stands in, nor the hand: the simulated hand is rigid and heavier than
/// the hammer, so its fingers thrown at the nail drove it as a blow does
/// (agents that never lifted the hammer succeeded that way), which a real
/// hand cannot. The success criterion is unchanged: the nail's depth.
fn nail_groups() -> InteractionGroups {
    InteractionGroups::new(GROUP_STATIC, GROUP_OBJECT, InteractionTestMode::And)
}

/// The holder: four fixed walls round the hammer's head at its start, so
/// the wrap closing on the handle cannot tip it (a 10 x 4 cm head with
/// its centre of mass 4 cm up tips under 0.6 N at the grip).
fn insert_holder(world: &mut PhysicsWorld) {
    let body = world.insert_body(RigidBodyBuilder::fixed().translation(v3(HAMMER_START)));
    let (ix, iy) = (
        (HEAD_HALF_EXTENTS[0] + HOLDER_CLEARANCE) as f32,
        (HEAD_HALF_EXTENTS[1] + HOLDER_CLEARANCE) as f32,
    );
    let (t, h) = (0.5 * HOLDER_WALL as f32, 0.5 * HOLDER_HEIGHT as f32);
    for (hx, hy, cx, cy) in [
        (t, iy + 2.0 * t, ix + t, 0.0),
        (t, iy + 2.0 * t, -(ix + t), 0.0),
        (ix, t, 0.0, iy + t),
        (ix, t, 0.0, -(iy + t)),
    ] {
        world.insert_collider(
            ColliderBuilder::cuboid(hx, hy, h)
                .translation(Vec3::new(cx, cy, h))
                .collision_groups(static_groups()),
            Some(body),
        );
    }
}

impl HandTask for HandHammerObjects {
    const TASK: TaskId = TaskId::HandToolUse;
    const VERTICAL_PUSH_LIMIT: Option<f64> = Some(WRIST_PUSH_LIMIT);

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
        let board = board_centre_for_seed(episode_seed);
        let [bx, by, bz] = BOARD_HALF_EXTENTS.map(|v| v as f32);
        let board_body = world.insert_body(RigidBodyBuilder::fixed().translation(v3(board)));
        world.insert_collider(
            ColliderBuilder::cuboid(bx, by, bz)
                .translation(Vec3::new(0.0, 0.0, bz))
                .collision_groups(static_groups()),
            Some(board_body),
        );
        insert_holder(world);
        let hammer = insert_hammer(world, HAMMER_START);
        // The nail's frame is its head's top; the shank runs down into the
        // board (its contacts with the board are off: the joint is the wood).
        let top = (board_top() + NAIL_PROTRUSION) as f32;
        let nail = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vec3::new(board[0] as f32, board[1] as f32, top))
                .can_sleep(false),
        );
        let (r, h) = (NAIL_HEAD.0 as f32, NAIL_HEAD.1 as f32);
        world.insert_collider(
            upright_cylinder(h, r)
                .translation(Vec3::new(0.0, 0.0, -h))
                .mass(0.5 * NAIL_MASS as f32)
                .friction(0.5)
                .collision_groups(nail_groups()),
            Some(nail),
        );
        let shank = 0.5 * NAIL_SHANK_LENGTH as f32;
        world.insert_collider(
            upright_cylinder(shank, NAIL_SHANK_RADIUS as f32)
                .translation(Vec3::new(0.0, 0.0, -2.0 * h - shank))
                .mass(0.5 * NAIL_MASS as f32)
                .collision_groups(nail_groups()),
            Some(nail),
        );
        let slide = PrismaticJointBuilder::new(Vec3::Z)
            .local_anchor1(Vec3::new(0.0, 0.0, top))
            .local_anchor2(Vec3::ZERO)
            .limits([-NAIL_PROTRUSION as f32, 0.0])
            .motor_model(MotorModel::ForceBased)
            .motor_velocity(0.0, 1.0e8)
            .motor_max_force(NAIL_FRICTION as f32)
            .contacts_enabled(false);
        world.insert_impulse_joint(board_body, nail, slide);
        Ok(Self {
            board,
            hammer,
            nail,
        })
    }

    fn observe_objects(&self, world: &PhysicsWorld, out: &mut [f32]) {
        let h = world.bodies[self.hammer].position();
        out[0..3].copy_from_slice(&v3f(h.translation));
        let q = h.rotation;
        out[3..7].copy_from_slice(&[q.x, q.y, q.z, q.w]);
        let n = world.bodies[self.nail].position();
        out[7..10].copy_from_slice(&v3f(n.translation));
        let q = n.rotation;
        out[10..14].copy_from_slice(&[q.x, q.y, q.z, q.w]);
    }

    fn success_condition(&self, world: &PhysicsWorld, _hand: &SimHand) -> bool {
        self.depth(world) >= SUCCESS_DEPTH
    }

    fn snapshot(&self, world: &PhysicsWorld, out: &mut Vec<BodyPose>) {
        out.push(BodyPose::of("hammer", world, self.hammer));
        out.push(BodyPose::of("nail", world, self.nail));
        out.push(BodyPose::fixed(
            "board",
            [
                self.board[0] as f32,
                self.board[1] as f32,
                board_top() as f32,
            ],
        ));
    }
}

impl HandHammerObjects {
    /// How far the nail has been driven (m, 0 at the start).
    fn depth(&self, world: &PhysicsWorld) -> f64 {
        let z = f64::from(world.bodies[self.nail].translation().z);
        board_top() + NAIL_PROTRUSION - z
    }
}

impl HandEpisode<HandHammerObjects> {
    /// How far the nail has been driven (m).
    pub fn nail_depth(&self) -> f64 {
        self.task.depth(&self.world)
    }

    /// The board's centre this episode (m, on the table).
    pub fn board_centre(&self) -> [f64; 3] {
        self.task.board
    }

    /// The hammer's frame: the centre of its striking face (m).
    pub fn hammer_pose(&self) -> Isometry3<f64> {
        iso_of(self.world.bodies[self.task.hammer].position())
    }
}
