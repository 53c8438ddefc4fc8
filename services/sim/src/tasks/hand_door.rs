//! Hand articulated manipulation (seed section II.A): reach a door's lever
//! handle, turn it down until the latch lets go, pull the door open.
//!
//! The door (30 cm wide, 40 cm tall, 2 cm thick, 1.5 kg) hangs on a
//! vertical hinge at its +y edge, its face toward the hand (-x); it opens
//! toward the hand. Its base (the hinge's foot on the table) is drawn in
//! the catalog's 40 x 40 cm square around [`DOOR_NOMINAL`], the door
//! always facing -x. A lever handle (12 cm bar on a 5 cm spindle, 4 cm in
//! from the free edge, 20 cm up) turns down about the door's normal
//! against a spring that brings it back; its range is 0 to
//! [`HANDLE_MAX_ANGLE`].
//!
//! The latch is the hinge's limit: while latched the hinge may not turn
//! at all; once the handle is turned past [`UNLATCH_ANGLE`] the limit opens
//! to [`DOOR_MAX_ANGLE`]; a door shut again (below [`RELATCH_ANGLE`]) with
//! the handle up latches again. Hinge friction (a velocity motor of
//! bounded torque) keeps the door where the hand leaves it.
//!
//! Success: the door open past [`SUCCESS_DOOR_ANGLE`] (30 degrees). The
//! observation is the catalog's 32 values: fingertips 15, wrist 3, the
//! handle's grip point 3 and its orientation 4 (x, y, z, w), the door's
//! base 3 and orientation 4.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rapier3d::prelude::*;
use shared_types::TaskId;

use crate::config::SimError;
use crate::hand::SimHand;
use crate::hand_episode::{HandEpisode, HandTask};
use crate::task::BodyPose;
use crate::world::{object_groups, square_offset, v3f};

/// Nominal door base, the hinge's foot on the table (m).
pub const DOOR_NOMINAL: [f64; 3] = [0.60, 0.15, 0.0];
/// Door panel half extents (m): thickness, width, height.
pub const DOOR_HALF_EXTENTS: [f64; 3] = [0.01, 0.15, 0.20];
/// Gap between the door's bottom edge and the table (m).
pub const DOOR_GAP: f64 = 0.01;
/// Door mass (kg).
pub const DOOR_MASS: f64 = 1.5;
/// Torque the hinge's friction resists with (N m).
pub const HINGE_FRICTION: f64 = 0.3;
/// How far the unlatched door may open (rad).
pub const DOOR_MAX_ANGLE: f64 = 1.6;
/// The door counts as open past this angle (rad, 30 degrees).
pub const SUCCESS_DOOR_ANGLE: f64 = core::f64::consts::FRAC_PI_6;
/// Below this angle a door whose handle is up latches again (rad).
pub const RELATCH_ANGLE: f64 = 0.01;
/// The handle's spindle: from the door's free edge, and its height above
/// the table (m).
pub const HANDLE_PIVOT_INSET: f64 = 0.04;
/// Height of the handle's axis above the table (m).
pub const HANDLE_HEIGHT: f64 = 0.20;
/// How far the lever stands off the door's face (m, to the bar's axis).
pub const HANDLE_STANDOFF: f64 = 0.05;
/// Lever bar length from the spindle, and its radius (m).
pub const HANDLE_LENGTH: f64 = 0.12;
/// Lever bar radius (m).
pub const HANDLE_RADIUS: f64 = 0.01;
/// The grip point: this far along the bar from the spindle (m).
pub const HANDLE_GRIP: f64 = 0.07;
/// The handle's travel (rad).
pub const HANDLE_MAX_ANGLE: f64 = 1.0;
/// Turned this far, the handle lets the latch go (rad, about 29 degrees).
pub const UNLATCH_ANGLE: f64 = 0.5;
/// The return spring's stiffness (N m/rad) and damping (N m s/rad).
pub const HANDLE_SPRING: (f64, f64) = (0.3, 0.01);
/// The spring's preload (rad): it pulls toward this far above the stop,
/// so the handle rests on its stop against its own weight (0.05 N m);
/// turning it to [`UNLATCH_ANGLE`] takes about 0.2 N m, 3 N at the grip.
pub const HANDLE_PRELOAD: f64 = 0.3;
/// Where the wrist starts (m): in front of and below every handle place.
pub const WRIST_START: [f64; 3] = [0.22, -0.04, 0.08];

pub use teleop_kinematics::hand::hook_orientation;

/// The door's base for a seed: the nominal place plus a uniform offset in
/// the catalog's 40 cm square (ChaCha8 seeded with `episode_seed`).
pub fn door_base_for_seed(episode_seed: u64) -> [f64; 3] {
    let side = f64::from(TaskId::HandArticulated.spec().randomisation_side);
    let [dx, dy] = square_offset(episode_seed, side);
    [DOOR_NOMINAL[0] + dx, DOOR_NOMINAL[1] + dy, DOOR_NOMINAL[2]]
}

/// The door, its handle and the latch's state.
#[derive(Debug)]
pub struct HandDoorObjects {
    base: [f64; 3],
    frame: RigidBodyHandle,
    pub(crate) door: RigidBodyHandle,
    pub(crate) handle: RigidBodyHandle,
    hinge: ImpulseJointHandle,
    latched: bool,
}

/// The simulated hand door episode.
pub type HandDoor = HandEpisode<HandDoorObjects>;

/// Angle of `rotation` about `axis` (a unit vector; the rotation is about
/// it or nearly so).
fn angle_about(rotation: Rotation, axis: Vec3) -> f64 {
    let v = Vec3::new(rotation.x, rotation.y, rotation.z);
    f64::from(2.0 * v.dot(axis).atan2(rotation.w))
}

impl HandTask for HandDoorObjects {
    const TASK: TaskId = TaskId::HandArticulated;

    fn mount() -> UnitQuaternion<f64> {
        hook_orientation()
    }

    fn start_wrist() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(WRIST_START[0], WRIST_START[1], WRIST_START[2]),
            hook_orientation(),
        )
    }

    fn build(world: &mut PhysicsWorld, episode_seed: u64) -> Result<Self, SimError> {
        let base = door_base_for_seed(episode_seed);
        let [hx, hy, hz] = DOOR_HALF_EXTENTS.map(|v| v as f32);
        let hinge_z = (DOOR_GAP + DOOR_HALF_EXTENTS[2]) as f32;
        let frame = world.insert_body(RigidBodyBuilder::fixed().translation(Vec3::new(
            base[0] as f32,
            base[1] as f32,
            base[2] as f32,
        )));
        let (door, _) = world.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vec3::new(
                    base[0] as f32,
                    base[1] as f32 - hy,
                    base[2] as f32 + hinge_z,
                ))
                .can_sleep(false),
            ColliderBuilder::cuboid(hx, hy, hz)
                .mass(DOOR_MASS as f32)
                .collision_groups(object_groups()),
        );
        // Positive angles open the free edge toward -x (the hand).
        let hinge = RevoluteJointBuilder::new(Vec3::NEG_Z)
            .local_anchor1(Vec3::new(0.0, 0.0, hinge_z))
            .local_anchor2(Vec3::new(0.0, hy, 0.0))
            .limits([0.0, 0.0])
            .motor_model(MotorModel::ForceBased)
            .motor_velocity(0.0, 1.0e3)
            .motor_max_force(HINGE_FRICTION as f32)
            .contacts_enabled(false);
        let hinge = world.insert_impulse_joint(frame, door, hinge);
        // The lever's frame is on the spindle's axis, at the bar.
        let pivot = Vec3::new(
            -hx - HANDLE_STANDOFF as f32,
            -hy + HANDLE_PIVOT_INSET as f32,
            HANDLE_HEIGHT as f32 - hinge_z,
        );
        let door_at = world.bodies[door].translation();
        let handle = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(door_at + pivot)
                .can_sleep(false),
        );
        let r = HANDLE_RADIUS as f32;
        let half_bar = 0.5 * HANDLE_LENGTH as f32;
        world.insert_collider(
            ColliderBuilder::capsule_y(half_bar - r, r)
                .translation(Vec3::new(0.0, half_bar, 0.0))
                .mass(0.08)
                .friction(1.0)
                .collision_groups(object_groups()),
            Some(handle),
        );
        let spindle = 0.5 * HANDLE_STANDOFF as f32;
        world.insert_collider(
            ColliderBuilder::cuboid(spindle, 0.012, 0.012)
                .translation(Vec3::new(spindle, 0.0, 0.0))
                .mass(0.02)
                .collision_groups(object_groups()),
            Some(handle),
        );
        let (k, d) = HANDLE_SPRING;
        // Positive angles turn the bar's free end down.
        let lever = RevoluteJointBuilder::new(Vec3::NEG_X)
            .local_anchor1(pivot)
            .local_anchor2(Vec3::ZERO)
            .limits([0.0, HANDLE_MAX_ANGLE as f32])
            .motor_model(MotorModel::ForceBased)
            .motor_position(-HANDLE_PRELOAD as f32, k as f32, d as f32)
            .contacts_enabled(false);
        world.insert_impulse_joint(door, handle, lever);
        Ok(Self {
            base,
            frame,
            door,
            handle,
            hinge,
            latched: true,
        })
    }

    fn before_substep(&mut self, world: &mut PhysicsWorld) {
        let door = self.door_angle(world);
        let handle = self.handle_angle(world);
        let limits = if self.latched && handle >= UNLATCH_ANGLE {
            self.latched = false;
            Some([0.0, DOOR_MAX_ANGLE as f32])
        } else if !self.latched && door < RELATCH_ANGLE && handle < UNLATCH_ANGLE {
            self.latched = true;
            Some([0.0, 0.0])
        } else {
            None
        };
        if let (Some(limits), Some(joint)) =
            (limits, world.impulse_joints.get_mut(self.hinge, true))
        {
            joint.data.set_limits(JointAxis::AngX, limits);
        }
    }

    fn observe_objects(&self, world: &PhysicsWorld, out: &mut [f32]) {
        out[0..3].copy_from_slice(&self.grip_point(world));
        let q = world.bodies[self.handle].rotation();
        out[3..7].copy_from_slice(&[q.x, q.y, q.z, q.w]);
        out[7..10].copy_from_slice(&self.base.map(|v| v as f32));
        let f = world.bodies[self.frame].rotation();
        out[10..14].copy_from_slice(&[f.x, f.y, f.z, f.w]);
    }

    fn success_condition(&self, world: &PhysicsWorld, _hand: &SimHand) -> bool {
        self.door_angle(world) > SUCCESS_DOOR_ANGLE
    }

    fn snapshot(&self, world: &PhysicsWorld, out: &mut Vec<BodyPose>) {
        out.push(BodyPose::of("door", world, self.door));
        out.push(BodyPose::of("handle", world, self.handle));
    }
}

impl HandDoorObjects {
    /// How far the door is open (rad, 0 shut).
    fn door_angle(&self, world: &PhysicsWorld) -> f64 {
        let frame = *world.bodies[self.frame].rotation();
        let door = *world.bodies[self.door].rotation();
        angle_about(frame.inverse() * door, Vec3::NEG_Z)
    }

    /// How far the handle is turned down (rad, 0 at rest).
    fn handle_angle(&self, world: &PhysicsWorld) -> f64 {
        let door = *world.bodies[self.door].rotation();
        let handle = *world.bodies[self.handle].rotation();
        angle_about(door.inverse() * handle, Vec3::NEG_X)
    }

    /// The handle's grip point (m): [`HANDLE_GRIP`] along its bar.
    fn grip_point(&self, world: &PhysicsWorld) -> [f32; 3] {
        let h = world.bodies[self.handle].position();
        v3f(h.transform_point(Vec3::new(0.0, HANDLE_GRIP as f32, 0.0)))
    }
}

impl HandEpisode<HandDoorObjects> {
    /// How far the door is open (rad).
    pub fn door_angle(&self) -> f64 {
        self.task.door_angle(&self.world)
    }

    /// How far the handle is turned down (rad).
    pub fn handle_angle(&self) -> f64 {
        self.task.handle_angle(&self.world)
    }

    /// Whether the latch holds the door shut.
    pub fn is_latched(&self) -> bool {
        self.task.latched
    }

    /// The door's base this episode (m).
    pub fn door_base(&self) -> [f64; 3] {
        self.task.base
    }

    /// The handle's grip point (m).
    pub fn handle_grip_point(&self) -> [f32; 3] {
        self.task.grip_point(&self.world)
    }
}
