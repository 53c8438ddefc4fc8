//! The scene feed of a simulated robot: its shapes with each episode, its
//! poses at the display rate.

use shared_types::TaskId;
use teleop_driver::{Robot, SceneFeed};
use teleop_sim::SimRobot;

#[test]
fn shapes_come_with_each_episode_and_poses_at_display_rate() {
    let mut robot = SimRobot::new(TaskId::GripperPickPlace, 0.001, 30.0).expect("sim");
    Robot::reset(&mut robot, 5);
    let mut feed = SceneFeed::new();
    let shapes = feed
        .on_episode_started(&robot, 3)
        .expect("a sim has a scene");
    assert_eq!(shapes.episode, 3);
    assert_eq!(shapes.task, TaskId::GripperPickPlace as u32);
    assert!(!shapes.shapes().is_empty());
    let bodies = shapes.bodies;
    // A 1 kHz loop for a second sends at most 60 frames (one in 17
    // ticks), the first at once.
    let sent = (0..1000u64)
        .filter(|&t| feed.on_observed(&robot, t, 3, t * 1_000_000).is_some())
        .count();
    assert!((55..=60).contains(&sent), "{sent}");
    let poses = feed
        .on_observed(&robot, 2000, 3, 2_000_000_000)
        .expect("due");
    assert_eq!((poses.tick, poses.episode), (2000, 3));
    assert_eq!(poses.len, bodies);
}
