//! What every gripper task's world shares: the physics settings, the
//! collision groups and the table.
//!
//! World frame = robot base frame, z up, table top at z = 0.

use rapier3d::prelude::*;

use crate::config::SimConfig;

/// Friction coefficient of the finger pads and the objects they handle
/// (combined with Max).
pub const PAD_FRICTION: f64 = 1.0;
/// Contact softness natural frequency (Hz); static contacts use twice this.
pub const CONTACT_NATURAL_FREQUENCY: f64 = 300.0;

/// Membership of static geometry (table, container, cabinet).
pub(crate) const GROUP_STATIC: Group = Group::GROUP_1;
/// Membership of the task's movable objects (cube, drawer).
pub(crate) const GROUP_OBJECT: Group = Group::GROUP_2;
/// Membership of the hand and fingers.
pub(crate) const GROUP_GRIPPER: Group = Group::GROUP_3;

/// Static geometry touches objects and the gripper.
pub(crate) fn static_groups() -> InteractionGroups {
    InteractionGroups::new(
        GROUP_STATIC,
        GROUP_OBJECT | GROUP_GRIPPER,
        InteractionTestMode::And,
    )
}

/// Objects touch static geometry and the gripper (not each other).
pub(crate) fn object_groups() -> InteractionGroups {
    InteractionGroups::new(
        GROUP_OBJECT,
        GROUP_STATIC | GROUP_GRIPPER,
        InteractionTestMode::And,
    )
}

/// The gripper touches static geometry and objects (never itself).
pub(crate) fn gripper_groups() -> InteractionGroups {
    InteractionGroups::new(
        GROUP_GRIPPER,
        GROUP_STATIC | GROUP_OBJECT,
        InteractionTestMode::And,
    )
}

/// The room's floor under the table (m): what falls off the table lands
/// there and stays in sight, its position finite, instead of falling for
/// ever (a knocked can rolls off the table's edge, and far: rapier has
/// no rolling resistance, and a real can rolls far too).
pub(crate) const FLOOR_HEIGHT: f32 = -0.75;

/// An empty world with gravity and the solver settings of `config`, plus
/// the table (a 1.2 x 1.2 m slab, top at z = 0) and the floor under it.
pub(crate) fn new_world(config: &SimConfig) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vec3::new(0.0, 0.0, -9.81);
    let ip = &mut world.integration_parameters;
    ip.dt = config.effective_physics_dt() as f32;
    ip.num_solver_iterations = config.solver_iterations;
    ip.contact_softness.natural_frequency = CONTACT_NATURAL_FREQUENCY as f32;
    ip.static_contact_softness.natural_frequency = 2.0 * CONTACT_NATURAL_FREQUENCY as f32;
    ip.friction_model = FrictionModel::Coulomb;
    // Recycled contacts can be up to 5 cm stale: far too coarse at gripper scale.
    ip.contact_recycling = false;
    world.insert(
        RigidBodyBuilder::fixed().translation(Vec3::new(0.4, 0.0, -0.025)),
        ColliderBuilder::cuboid(0.6, 0.6, 0.025).collision_groups(static_groups()),
    );
    world.insert(
        RigidBodyBuilder::fixed().translation(Vec3::new(0.4, 0.0, FLOOR_HEIGHT - 0.05)),
        ColliderBuilder::cuboid(25.0, 25.0, 0.05).collision_groups(static_groups()),
    );
    world
}

/// A fixed open box standing on the table (a container, a tray): a square
/// floor of `floor` thickness and four walls of `wall` thickness up to
/// `wall_top` above the floor's bottom, around an `inner` square, centred
/// at `centre` (the floor's bottom), all on one fixed body.
pub(crate) fn open_box(
    world: &mut PhysicsWorld,
    centre: [f64; 3],
    inner: f64,
    wall: f64,
    floor: f64,
    wall_top: f64,
) {
    let groups = static_groups();
    let body = world.insert_body(RigidBodyBuilder::fixed().translation(v3(centre)));
    let inner = 0.5 * inner as f32;
    let wt = wall as f32;
    let ft = floor as f32;
    let wall_top = wall_top as f32;
    let outer = inner + wt;
    world.insert_collider(
        ColliderBuilder::cuboid(outer, outer, 0.5 * ft)
            .translation(Vec3::new(0.0, 0.0, 0.5 * ft))
            .collision_groups(groups),
        Some(body),
    );
    let wall_hz = 0.5 * (wall_top - ft);
    let wall_cz = ft + wall_hz;
    for (hx, hy, cx, cy) in [
        (0.5 * wt, outer, inner + 0.5 * wt, 0.0),
        (0.5 * wt, outer, -(inner + 0.5 * wt), 0.0),
        (inner, 0.5 * wt, 0.0, inner + 0.5 * wt),
        (inner, 0.5 * wt, 0.0, -(inner + 0.5 * wt)),
    ] {
        world.insert_collider(
            ColliderBuilder::cuboid(hx, hy, wall_hz)
                .translation(Vec3::new(cx, cy, wall_cz))
                .collision_groups(groups),
            Some(body),
        );
    }
}

/// A cylinder standing along z (rapier's stand along y), `half_height`
/// and `radius` in metres.
pub(crate) fn upright_cylinder(half_height: f32, radius: f32) -> ColliderBuilder {
    ColliderBuilder::cylinder(half_height, radius).rotation(Vec3::new(
        core::f32::consts::FRAC_PI_2,
        0.0,
        0.0,
    ))
}

/// `[f64; 3]` as rapier's vector.
pub(crate) fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

/// Rapier's vector as `[f32; 3]`.
pub(crate) fn v3f(v: Vec3) -> [f32; 3] {
    [v.x, v.y, v.z]
}

/// `a - b`.
pub(crate) fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// A uniform offset in the square of side `side` centred on 0, drawn from
/// `seed` (ChaCha8): how every task places its object.
pub fn square_offset(seed: u64, side: f64) -> [f64; 2] {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let dx: f64 = rng.random::<f64>() * 2.0 - 1.0;
    let dy: f64 = rng.random::<f64>() * 2.0 - 1.0;
    [0.5 * side * dx, 0.5 * side * dy]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_falls_off_the_table_comes_to_rest_on_the_floor() {
        let mut world = new_world(&SimConfig::default());
        // Past the table's +x edge (x = 1.0), 10 cm above its top.
        let (ball, _) = world.insert(
            RigidBodyBuilder::dynamic().translation(Vec3::new(1.1, 0.0, 0.1)),
            ColliderBuilder::ball(0.03).collision_groups(object_groups()),
        );
        let steps = (2.0 / world.integration_parameters.dt).ceil() as usize;
        (0..steps).for_each(|_| world.step());
        let z = world.bodies[ball].translation().z;
        assert!((z - (FLOOR_HEIGHT + 0.03)).abs() < 0.005, "ball at z {z}");
    }
}
