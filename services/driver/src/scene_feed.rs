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
