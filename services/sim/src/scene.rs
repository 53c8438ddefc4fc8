//! The scene for viewers, read off any task's rapier world: every collider
//! as a shape on its body ([`shapes`]), and the bodies' poses ([`poses`]).
//! Generic over the tasks, so a new task is drawn without code of its own.
//!
//! A body's index is the order in which its first collider comes in the
//! world's collider set. The set is built in the same order at every reset
//! and never changes inside an episode, so [`shapes`] and [`poses`] agree
//! on the indices without keeping any state.

use rapier3d::prelude::*;
use shared_types::scene::{
    PoseWire, SCENE_BODIES, ScenePart, ScenePoses, SceneShape, SceneShapes, ShapeKind,
};

use crate::world::{GROUP_GRIPPER, GROUP_OBJECT};

/// The bodies that carry colliders, in scene order (at most
/// [`SCENE_BODIES`]; a body past that is not drawn).
fn bodies(world: &PhysicsWorld) -> Vec<RigidBodyHandle> {
    let mut out: Vec<RigidBodyHandle> = Vec::new();
    for (_, collider) in world.colliders.iter() {
        if let Some(body) = collider.parent()
            && !out.contains(&body)
            && out.len() < SCENE_BODIES
        {
            out.push(body);
        }
    }
    out
}

/// What a collider belongs to: fixed bodies are fixtures; the gripper's
/// and hand's colliders (and the arm's visual ones, which touch nothing)
/// are the robot's; the rest is the task's objects.
fn part(world: &PhysicsWorld, collider: &Collider, body: RigidBodyHandle) -> ScenePart {
    let memberships = collider.collision_groups().memberships;
    if world.bodies[body].is_fixed() {
        ScenePart::Fixture
    } else if memberships.intersects(GROUP_GRIPPER) || memberships.is_empty() {
        ScenePart::Robot
    } else if memberships.intersects(GROUP_OBJECT) {
        ScenePart::Object
    } else {
        // A movable body in the static groups (the hammer's nail).
        ScenePart::Object
    }
}

/// The shape of `shape` as the wire describes it, with its pose in the
/// collider's frame; anything other than a box, ball, cylinder or capsule
/// is drawn as its bounding box.
fn geometry(shape: &dyn Shape) -> (ShapeKind, [f32; 3], Pose) {
    if let Some(c) = shape.as_cuboid() {
        let h = c.half_extents;
        (ShapeKind::Cuboid, [h.x, h.y, h.z], Pose::IDENTITY)
    } else if let Some(b) = shape.as_ball() {
        (ShapeKind::Ball, [b.radius, 0.0, 0.0], Pose::IDENTITY)
    } else if let Some(c) = shape.as_cylinder() {
        (
            ShapeKind::Cylinder,
            [c.half_height, c.radius, 0.0],
            Pose::IDENTITY,
        )
    } else if let Some(c) = shape.as_capsule() {
        // Along its segment: centred on it, y turned onto it.
        let (a, b) = (c.segment.a, c.segment.b);
        let axis = b - a;
        let half = 0.5 * axis.length();
        let rotation = if half > 0.0 {
            Rotation::from_rotation_arc(Vec3::Y, axis / (2.0 * half))
        } else {
            Rotation::IDENTITY
        };
        let pose = Pose::from_parts(0.5 * (a + b), rotation);
        (ShapeKind::Capsule, [half, c.radius, 0.0], pose)
    } else {
        let aabb = shape.compute_local_aabb();
        let h = aabb.half_extents();
        let pose = Pose::from_parts(aabb.center(), Rotation::IDENTITY);
        (ShapeKind::Cuboid, [h.x, h.y, h.z], pose)
    }
}

/// Writes the shapes of `world` into `out` (episode and task are the
/// caller's); shapes past [`shared_types::scene::SCENE_SHAPES`] are left
/// out.
pub fn shapes(world: &PhysicsWorld, out: &mut SceneShapes) {
    let bodies = bodies(world);
    out.len = 0;
    out.bodies = bodies.len() as u32;
    for (_, collider) in world.colliders.iter() {
        let Some(body) = collider.parent() else {
            continue;
        };
        let Some(index) = bodies.iter().position(|b| *b == body) else {
            continue;
        };
        let (kind, size, local) = geometry(collider.shape());
        let in_body = collider
            .position_wrt_parent()
            .copied()
            .unwrap_or(Pose::IDENTITY)
            * local;
        let r = in_body.rotation;
        let t = in_body.translation;
        let shape = SceneShape {
            body: index as u32,
            kind: kind as u32,
            part: part(world, collider, body) as u32,
            _reserved: 0,
            size,
            position: [t.x, t.y, t.z],
            orientation: [r.x, r.y, r.z, r.w],
        };
        if !out.push(shape) {
            break;
        }
    }
}

/// Writes the poses of the bodies of `world` into `out`, indexed as
/// [`shapes`] indexes them (tick and episode are the caller's).
pub fn poses(world: &PhysicsWorld, out: &mut ScenePoses) {
    let bodies = bodies(world);
    out.len = bodies.len() as u32;
    for (slot, body) in out.poses.iter_mut().zip(&bodies) {
        let p = world.bodies[*body].position();
        let (t, r) = (p.translation, p.rotation);
        *slot = PoseWire {
            position: [t.x, t.y, t.z],
            orientation: [r.x, r.y, r.z, r.w],
        };
    }
}
