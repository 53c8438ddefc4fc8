//! Gripper articulated manipulation (seed section II.A): open a drawer.
//!
//! A cabinet stands on the table in front of the robot, its front facing
//! the base (-x); its drawer slides out toward the robot on a prismatic
//! joint with Coulomb friction ([`DRAWER_FRICTION`], a force-capped
//! velocity motor holding it still) and viscous damping, up to
//! [`MAX_OPENING`]. A bar handle stands [`HANDLE_STANDOFF`] off the drawer
//! front. The cabinet's position is drawn from the episode seed in a
//! 10 x 10 cm square. The gripper is held closed (the action is the 7
//! joint deltas): the closed fingers hook behind the bar and pull;
//! nothing attaches them. Success: the drawer is open to within
//! [`OPEN_TOLERANCE`] of [`TARGET_OPENING`] and at rest, for the success
//! hold time.
//!
//! Observation (16): the handle bar's centre minus each of the five gripper
//! bodies (link7, hand, left finger, right finger, TCP; 15), and the
//! drawer's remaining distance to the target opening (1, m; negative past
//! it).

use rapier3d::prelude::*;
use shared_types::TaskId;

use crate::arm::{Arm, GripperBodies};
use crate::config::SimError;
use crate::episode::GripperEpisode;
use crate::task::{BodyPose, GripperTask, GripperUse};
use crate::world::{GROUP_GRIPPER, GROUP_OBJECT, square_offset, static_groups, sub, v3, v3f};

/// Index ranges of the 16-dim observation.
pub mod layout {
    use core::ops::Range;
    /// Length of the observation vector.
    pub const OBS_DIM: usize = 16;
    /// Handle minus link7, hand, left finger, right finger, TCP (3 each).
    pub const HANDLE_MINUS_GRIPPER_BODIES: Range<usize> = 0..15;
    /// Handle minus TCP (the last of the five blocks).
    pub const HANDLE_MINUS_TCP: Range<usize> = 12..15;
    /// Target opening minus the drawer's opening (m).
    pub const REMAINING_OPENING: usize = 15;
}

/// Nominal position of the drawer front's centre when closed (m).
pub const FRONT_NOMINAL: [f64; 3] = [0.58, 0.0, 0.06];
/// Side of the square the cabinet's position is drawn in (m).
pub const RANDOMISATION_SIDE: f64 = 0.10;
/// Height of the handle bar's centre (m).
pub const HANDLE_Z: f64 = 0.085;
/// Distance from the drawer front to the bar's inner face (m): the gap
/// the closed fingers hook into.
pub const HANDLE_STANDOFF: f64 = 0.05;
/// Half thickness of the square bar (m).
pub const HANDLE_HALF_THICKNESS: f64 = 0.0075;
/// Half length of the bar along y (m).
pub const HANDLE_HALF_LENGTH: f64 = 0.06;
/// How far the drawer must open (m).
pub const TARGET_OPENING: f64 = 0.15;
/// How close to the target opening counts as open (m).
pub const OPEN_TOLERANCE: f64 = 0.01;
/// The drawer's travel (m).
pub const MAX_OPENING: f64 = 0.22;
/// Mass of the drawer (kg).
pub const DRAWER_MASS: f64 = 1.0;
/// Coulomb friction of the drawer's slide (N).
pub const DRAWER_FRICTION: f64 = 3.0;
/// Viscous damping of the drawer (1/s, rapier's linear damping).
pub const DRAWER_DAMPING: f64 = 2.0;
/// The drawer counts as at rest below this speed (m/s): over the
/// success hold it moves at most 1 mm, so passing through the target
/// window does not count.
pub const REST_SPEED: f64 = 0.005;
/// The gripper's opening for this task (m): closed.
pub const HELD_WIDTH: f64 = 0.0;

/// The cabinet's closed drawer front for a seed: nominal plus a uniform
/// offset in the square.
pub fn front_for_seed(episode_seed: u64) -> [f64; 3] {
    let [dx, dy] = square_offset(episode_seed, RANDOMISATION_SIDE);
    [
        FRONT_NOMINAL[0] + dx,
        FRONT_NOMINAL[1] + dy,
        FRONT_NOMINAL[2],
    ]
}

/// Half the cabinet's footprint side (m): it stands this far behind the
/// drawer front's centre, on the table.
const CABINET_HALF_SIDE: f64 = 0.15;

/// The cabinet's footprint centre on the table for a closed drawer front.
fn cabinet_centre(front: [f64; 3]) -> [f32; 3] {
    [(front[0] + CABINET_HALF_SIDE) as f32, front[1] as f32, 0.0]
}

/// Handle bar centre in the drawer body's frame (origin at the front's centre).
fn handle_in_drawer() -> Vec3 {
    Vec3::new(
        -(HANDLE_STANDOFF + HANDLE_HALF_THICKNESS) as f32,
        0.0,
        (HANDLE_Z - FRONT_NOMINAL[2]) as f32,
    )
}

/// The cabinet and its drawer.
#[derive(Debug)]
pub struct DrawerObjects {
    drawer: RigidBodyHandle,
    front_closed: [f64; 3],
}

/// The simulated drawer episode.
pub type Drawer = GripperEpisode<DrawerObjects>;

impl GripperTask for DrawerObjects {
    const TASK: TaskId = TaskId::GripperArticulated;
    const GRIPPER: GripperUse = GripperUse::Held(HELD_WIDTH);

    fn build(world: &mut PhysicsWorld, episode_seed: u64) -> Result<Self, SimError> {
        let front = front_for_seed(episode_seed);
        // Cabinet: 30 x 30 cm, 11 cm high, behind the front; its top is
        // below the hand when the fingers are hooked into the handle.
        let cabinet = world.insert_body(
            RigidBodyBuilder::fixed().translation(Vec3::from_array(cabinet_centre(front))),
        );
        let half = CABINET_HALF_SIDE as f32;
        world.insert_collider(
            ColliderBuilder::cuboid(half, half, 0.055)
                .translation(Vec3::new(0.0, 0.0, 0.055))
                .collision_groups(static_groups()),
            Some(cabinet),
        );
        // The drawer touches only the gripper (the slide joint keeps it in
        // the cabinet, so their overlap makes no contacts).
        let groups = InteractionGroups::new(GROUP_OBJECT, GROUP_GRIPPER, InteractionTestMode::And);
        let drawer = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(v3(front))
                .linear_damping(DRAWER_DAMPING as f32)
                .can_sleep(false),
        );
        // The box behind the front carries the mass.
        world.insert_collider(
            ColliderBuilder::cuboid(0.13, 0.13, 0.04)
                .translation(Vec3::new(0.13, 0.0, 0.0))
                .mass(DRAWER_MASS as f32)
                .collision_groups(groups),
            Some(drawer),
        );
        let t = HANDLE_HALF_THICKNESS as f32;
        let handle = handle_in_drawer();
        world.insert_collider(
            ColliderBuilder::cuboid(t, HANDLE_HALF_LENGTH as f32, t)
                .translation(handle)
                .mass(0.01)
                .collision_groups(groups),
            Some(drawer),
        );
        let post_half_x = 0.5 * HANDLE_STANDOFF as f32;
        for y in [-1.0f32, 1.0] {
            world.insert_collider(
                ColliderBuilder::cuboid(post_half_x, t, t)
                    .translation(Vec3::new(
                        -post_half_x,
                        y * (HANDLE_HALF_LENGTH as f32 - t),
                        handle.z,
                    ))
                    .mass(0.01)
                    .collision_groups(groups),
                Some(drawer),
            );
        }
        let anchor = v3(front) - world.bodies[cabinet].translation();
        let slide = PrismaticJointBuilder::new(Vec3::NEG_X)
            .local_anchor1(anchor)
            .local_anchor2(Vec3::ZERO)
            .limits([0.0, MAX_OPENING as f32])
            .motor_model(MotorModel::ForceBased)
            .motor_velocity(0.0, 1.0e3)
            .motor_max_force(DRAWER_FRICTION as f32)
            .contacts_enabled(false);
        world.insert_impulse_joint(cabinet, drawer, slide);
        Ok(Self {
            drawer,
            front_closed: front,
        })
    }

    fn observe(&self, world: &PhysicsWorld, gripper: &GripperBodies, out: &mut [f32]) {
        let handle = self.handle(world);
        for (k, body) in gripper.five().into_iter().enumerate() {
            out[3 * k..3 * k + 3].copy_from_slice(&sub(handle, body));
        }
        out[layout::REMAINING_OPENING] = (TARGET_OPENING - self.opening(world)) as f32;
    }

    fn success_condition(&self, world: &PhysicsWorld, _arm: &Arm) -> bool {
        let speed = world.bodies[self.drawer].linvel().length();
        (self.opening(world) - TARGET_OPENING).abs() <= OPEN_TOLERANCE
            && f64::from(speed) < REST_SPEED
    }

    fn snapshot(&self, world: &PhysicsWorld, out: &mut Vec<BodyPose>) {
        out.push(BodyPose::of("drawer", world, self.drawer));
        out.push(BodyPose::fixed(
            "cabinet",
            cabinet_centre(self.front_closed),
        ));
    }
}

impl DrawerObjects {
    fn opening(&self, world: &PhysicsWorld) -> f64 {
        self.front_closed[0] - f64::from(world.bodies[self.drawer].translation().x)
    }

    fn handle(&self, world: &PhysicsWorld) -> [f32; 3] {
        let p = world.bodies[self.drawer].position();
        v3f(*p * handle_in_drawer())
    }
}

impl GripperEpisode<DrawerObjects> {
    /// How far the drawer is open (m).
    pub fn opening(&self) -> f64 {
        self.task.opening(&self.world)
    }

    /// Where the handle bar's centre is (m).
    pub fn handle_position(&self) -> [f32; 3] {
        self.task.handle(&self.world)
    }

    /// Where the closed drawer's front centre is this episode (m).
    pub fn front_closed(&self) -> [f64; 3] {
        self.task.front_closed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;

    fn drawer() -> Drawer {
        let mut sim = Drawer::new(SimConfig::default()).unwrap();
        sim.reset(3);
        sim
    }

    /// Pushes the drawer along -x (out) with `force` N for `steps` steps.
    fn pull(sim: &mut Drawer, force: f32, steps: usize) {
        let h = sim.task.drawer;
        for _ in 0..steps {
            sim.world.bodies[h].reset_forces(true);
            sim.world.bodies[h].add_force(Vec3::new(-force, 0.0, 0.0), true);
            sim.world.step();
        }
    }

    #[test]
    fn friction_holds_the_drawer_against_a_light_pull_and_the_slide_ends_at_its_travel() {
        let mut sim = drawer();
        pull(&mut sim, 0.5 * DRAWER_FRICTION as f32, 240);
        assert!(sim.opening().abs() < 2e-3, "moved {}", sim.opening());
        pull(&mut sim, 4.0 * DRAWER_FRICTION as f32, 480);
        assert!(
            sim.opening() > 0.1,
            "a firm pull opens it: {}",
            sim.opening()
        );
        assert!(sim.opening() <= MAX_OPENING + 5e-3, "{}", sim.opening());
        // Let go: it stops and stays (friction), not sliding on.
        pull(&mut sim, 0.0, 240);
        let rest = sim.opening();
        pull(&mut sim, 0.0, 240);
        assert!((sim.opening() - rest).abs() < 1e-4);
        // The drawer slides straight out: no sideways or vertical drift.
        let p = sim.world.bodies[sim.task.drawer].translation();
        assert!((f64::from(p.y) - sim.front_closed()[1]).abs() < 1e-3);
        assert!((f64::from(p.z) - sim.front_closed()[2]).abs() < 1e-3);
    }

    /// The handle the observation reports is where its bar collider is.
    #[test]
    fn the_reported_handle_is_the_bar_collider() {
        let mut sim = drawer();
        pull(&mut sim, 4.0 * DRAWER_FRICTION as f32, 120);
        let bar = sim
            .world
            .colliders
            .iter()
            .filter(|(_, c)| c.parent() == Some(sim.task.drawer))
            .find(|(_, c)| {
                c.shape().as_cuboid().is_some_and(|b| {
                    (f64::from(b.half_extents.y) - HANDLE_HALF_LENGTH).abs() < 1e-6
                })
            })
            .map(|(_, c)| v3f(c.position().translation))
            .expect("the bar collider");
        let h = sim.handle_position();
        for k in 0..3 {
            assert!((h[k] - bar[k]).abs() < 1e-5, "{h:?} vs {bar:?}");
        }
        // Bar centre: standoff plus half the bar in front of the drawer, at
        // the handle height.
        let front_x = sim.front_closed()[0] - sim.opening();
        let expected_x = front_x - HANDLE_STANDOFF - HANDLE_HALF_THICKNESS;
        assert!((f64::from(h[0]) - expected_x).abs() < 1e-4);
        assert!((f64::from(h[2]) - HANDLE_Z).abs() < 1e-3);
    }
}
