//! The scene viewers draw: every task's world as shapes on bodies, whole
//! (nothing cut off by the wire's capacity), finite, and moving as the
//! robot moves.

use shared_types::scene::{SCENE_BODIES, SCENE_SHAPES};
use shared_types::{ScenePart, ScenePoses, SceneShapes, ShapeKind};
use teleop_sim::{SimConfig, SimTask};

fn unit(q: [f32; 4]) -> bool {
    let n: f32 = q.iter().map(|v| v * v).sum();
    (n - 1.0).abs() < 1e-4
}

fn step(sim: &mut dyn SimTask, ticks: u64) {
    let dim = sim.task().spec().action_dim;
    for _ in 0..ticks {
        let mut action = vec![0.0f32; dim];
        for a in action.iter_mut().take(3) {
            *a = 0.01;
        }
        sim.apply_action(&action);
        sim.step();
    }
}

#[test]
fn every_task_is_drawn_whole_and_its_robot_moves_in_the_poses() {
    for task in shared_types::tasks::CATALOG.iter().map(|t| t.id) {
        let name = task.spec().name;
        let mut sim = teleop_sim::build(task, SimConfig::default()).expect("sim");
        sim.reset(3);
        let mut shapes = SceneShapes::default();
        sim.scene_shapes(&mut shapes);
        let bodies = shapes.bodies as usize;
        assert!(
            bodies > 2 && bodies < SCENE_BODIES,
            "{name}: {bodies} bodies"
        );
        assert!(
            shapes.shapes().len() > 3 && shapes.shapes().len() < SCENE_SHAPES,
            "{name}: {} shapes",
            shapes.shapes().len()
        );
        for part in [ScenePart::Robot, ScenePart::Object, ScenePart::Fixture] {
            assert!(
                shapes.shapes().iter().any(|s| s.part == part as u32),
                "{name}: no {part:?}"
            );
        }
        for s in shapes.shapes() {
            assert!((s.body as usize) < bodies, "{name}");
            let kind = ShapeKind::try_from(s.kind).expect("kind");
            let thickness = match kind {
                ShapeKind::Cuboid => s.size[0].min(s.size[1]).min(s.size[2]),
                ShapeKind::Ball => s.size[0],
                // A capsule's segment may be 0 long (a ball), not its radius.
                ShapeKind::Cylinder | ShapeKind::Capsule => s.size[1],
            };
            assert!(thickness > 0.0, "{name}: {s:?}");
            assert!(s.size.iter().chain(&s.position).all(|v| v.is_finite()));
            assert!(unit(s.orientation), "{name}: {s:?}");
        }

        let mut before = ScenePoses::default();
        sim.scene_poses(&mut before);
        assert_eq!(before.poses().len(), bodies, "{name}");
        assert!(before.poses().iter().all(|p| unit(p.orientation)));
        step(sim.as_mut(), 20);
        let mut after = ScenePoses::default();
        sim.scene_poses(&mut after);
        let robot_bodies: Vec<usize> = shapes
            .shapes()
            .iter()
            .filter(|s| s.part == ScenePart::Robot as u32)
            .map(|s| s.body as usize)
            .collect();
        let moved = robot_bodies.iter().any(|&b| {
            let (p, q) = (before.poses[b].position, after.poses[b].position);
            (0..3).any(|i| (p[i] - q[i]).abs() > 1e-3)
        });
        assert!(moved, "{name}: the robot does not move in the scene");
        let fixed = shapes
            .shapes()
            .iter()
            .filter(|s| s.part == ScenePart::Fixture as u32)
            .all(|s| before.poses[s.body as usize] == after.poses[s.body as usize]);
        assert!(fixed, "{name}: a fixture moved");
    }
}
