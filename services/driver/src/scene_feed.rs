//! The scene for viewers, as the driver sends it: the shapes when an
//! episode starts, the poses at display rate. Nothing in the loop reads
//! either; the console draws them.

use shared_types::{ScenePoses, SceneShapes};

use crate::robot::Robot;

/// Poses sent per second at most (a display's rate): at 1 kHz the driver
/// sends one tick's poses in 16.
pub const POSES_PER_SECOND: u64 = 60;

/// Builds the scene messages and decimates the poses.
#[derive(Debug)]
pub struct SceneFeed {
    shapes: Box<SceneShapes>,
    poses: Box<ScenePoses>,
    min_gap_ns: u64,
    last_poses_ns: Option<u64>,
}

impl Default for SceneFeed {
    fn default() -> Self {
        Self::new()
    }
}

impl SceneFeed {
    /// A feed sending at most [`POSES_PER_SECOND`] poses a second.
    pub fn new() -> Self {
        Self {
            shapes: Box::default(),
            poses: Box::default(),
            min_gap_ns: 1_000_000_000 / POSES_PER_SECOND,
            last_poses_ns: None,
        }
    }

    /// Episode `episode` started on `robot`: its shapes, if the robot has a
    /// scene.
    pub fn on_episode_started<R: Robot>(
        &mut self,
        robot: &R,
        episode: u64,
    ) -> Option<&SceneShapes> {
        if !robot.scene_shapes(&mut self.shapes) {
            return None;
        }
        self.shapes.episode = episode;
        self.shapes.task = robot.task() as u32;
        // The new scene's first poses go out at once.
        self.last_poses_ns = None;
        Some(&self.shapes)
    }

    /// `robot` observed tick `tick` of `episode` at `now_ns` (monotonic):
    /// its poses when a display frame is due and the robot has a scene.
    pub fn on_observed<R: Robot>(
        &mut self,
        robot: &R,
        tick: u64,
        episode: u64,
        now_ns: u64,
    ) -> Option<&ScenePoses> {
        if self
            .last_poses_ns
            .is_some_and(|last| now_ns.saturating_sub(last) < self.min_gap_ns)
        {
            return None;
        }
        if !robot.scene_poses(&mut self.poses) {
            return None;
        }
        self.last_poses_ns = Some(now_ns);
        self.poses.tick = tick;
        self.poses.episode = episode;
        Some(&self.poses)
    }
}

#[cfg(test)]
mod tests {
    use shared_types::TaskId;

    use super::*;
    use crate::sim_robot::SimRobot;

    #[test]
    fn shapes_come_with_each_episode_and_poses_at_display_rate() {
        let mut robot = SimRobot::new(TaskId::GripperPickPlace, 0.001, 30.0).expect("sim");
        crate::robot::Robot::reset(&mut robot, 5);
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
}
