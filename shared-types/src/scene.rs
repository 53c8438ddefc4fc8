//! What a viewer needs to draw the robot's scene: the shapes of every body
//! once per episode ([`SceneShapes`]) and the bodies' poses at display rate
//! ([`ScenePoses`]). The driver publishes both; the console draws them.
//!
//! Frames: the world frame is the robot's base frame, z up, metres.
//! Orientations are unit quaternions `[x, y, z, w]`. A shape's pose is
//! relative to its body; a cylinder's or capsule's axis is the shape's own
//! y axis (rapier's convention, and three.js's).

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use crate::messages::UnknownDiscriminant;

/// Most bodies a scene has (the hand has 22 links, the arm 10).
pub const SCENE_BODIES: usize = 48;
/// Most shapes a scene has.
pub const SCENE_SHAPES: usize = 96;

wire_enum! {
    /// The geometry of one shape.
    ShapeKind {
        /// A box; `size` is its half extents.
        Cuboid = 0 => "cuboid",
        /// A sphere; `size[0]` is its radius.
        Ball = 1 => "ball",
        /// A cylinder along y; `size` is `[half height, radius, 0]`.
        Cylinder = 2 => "cylinder",
        /// A capsule along y; `size` is `[half height of the segment, radius, 0]`.
        Capsule = 3 => "capsule",
    }
}

wire_enum! {
    /// What a shape belongs to, for its colour.
    ScenePart {
        /// The robot (arm links, fingers, the hand).
        Robot = 0 => "robot",
        /// Something the task moves (cube, can, door, hammer, nail).
        Object = 1 => "object",
        /// Fixed geometry (table, container, cabinet, board).
        Fixture = 2 => "fixture",
    }
}

/// One shape of a scene, on one of its bodies.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | body | u32 (index into [`ScenePoses::poses`]) |
/// | 4 | kind | u32 ([`ShapeKind`]) |
/// | 8 | part | u32 ([`ScenePart`]) |
/// | 12 | _reserved | u32 |
/// | 16 | size | [f32; 3] (see [`ShapeKind`]) |
/// | 28 | position | [f32; 3] (in the body's frame) |
/// | 40 | orientation | [f32; 4] (in the body's frame) |
///
/// Size 56, alignment 4.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[repr(C)]
pub struct SceneShape {
    /// The body it is on.
    pub body: u32,
    /// Its [`ShapeKind`].
    pub kind: u32,
    /// Its [`ScenePart`].
    pub part: u32,
    /// Always 0.
    pub _reserved: u32,
    /// Its dimensions (see [`ShapeKind`]).
    pub size: [f32; 3],
    /// Its position in its body's frame.
    pub position: [f32; 3],
    /// Its orientation in its body's frame.
    pub orientation: [f32; 4],
}

/// The shapes of an episode's scene, sent when the episode starts.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | episode | u64 |
/// | 8 | task | u32 ([`crate::TaskId`]) |
/// | 12 | bodies | u32 (bodies of the scene, <= [`SCENE_BODIES`]) |
/// | 16 | len | u32 (shapes, <= [`SCENE_SHAPES`]) |
/// | 20 | _reserved | u32 |
/// | 24 | shapes | [[`SceneShape`]; 96] |
///
/// Size 5400, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.SceneShapes.v1"))]
#[repr(C)]
pub struct SceneShapes {
    /// The episode the scene is of.
    pub episode: u64,
    /// The task.
    pub task: u32,
    /// Bodies of the scene.
    pub bodies: u32,
    /// Shapes used in `shapes`.
    pub len: u32,
    /// Always 0.
    pub _reserved: u32,
    /// The shapes.
    pub shapes: [SceneShape; SCENE_SHAPES],
}

impl Default for SceneShapes {
    fn default() -> Self {
        Self {
            episode: 0,
            task: 0,
            bodies: 0,
            len: 0,
            _reserved: 0,
            shapes: [SceneShape::default(); SCENE_SHAPES],
        }
    }
}

impl SceneShapes {
    /// The shapes in use (the length clamped to the capacity).
    pub fn shapes(&self) -> &[SceneShape] {
        &self.shapes[..(self.len as usize).min(SCENE_SHAPES)]
    }

    /// Adds `shape`; false (and nothing added) when the message is full.
    pub fn push(&mut self, shape: SceneShape) -> bool {
        let n = self.len as usize;
        if n >= SCENE_SHAPES {
            return false;
        }
        self.shapes[n] = shape;
        self.len += 1;
        true
    }
}

/// The pose of one body.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | position | [f32; 3] |
/// | 12 | orientation | [f32; 4] |
///
/// Size 28, alignment 4.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[repr(C)]
pub struct PoseWire {
    /// Position (m).
    pub position: [f32; 3],
    /// Orientation, unit quaternion `[x, y, z, w]`.
    pub orientation: [f32; 4],
}

impl Default for PoseWire {
    fn default() -> Self {
        Self {
            position: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
        }
    }
}

/// The poses of a scene's bodies at one tick, sent at display rate (the
/// driver decimates to about 60 per second).
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | tick | u64 |
/// | 8 | episode | u64 |
/// | 16 | len | u32 (bodies, <= [`SCENE_BODIES`]) |
/// | 20 | _reserved | u32 |
/// | 24 | poses | [[`PoseWire`]; 48] |
///
/// Size 1368, alignment 8.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("teleop.ScenePoses.v1"))]
#[repr(C)]
pub struct ScenePoses {
    /// The tick observed.
    pub tick: u64,
    /// Its episode.
    pub episode: u64,
    /// Bodies used in `poses`.
    pub len: u32,
    /// Always 0.
    pub _reserved: u32,
    /// The bodies' poses, indexed as [`SceneShape::body`].
    pub poses: [PoseWire; SCENE_BODIES],
}

impl Default for ScenePoses {
    fn default() -> Self {
        Self {
            tick: 0,
            episode: 0,
            len: 0,
            _reserved: 0,
            poses: [PoseWire::default(); SCENE_BODIES],
        }
    }
}

impl ScenePoses {
    /// The poses in use (the length clamped to the capacity).
    pub fn poses(&self) -> &[PoseWire] {
        &self.poses[..(self.len as usize).min(SCENE_BODIES)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};

    #[test]
    fn layouts_are_as_documented() {
        assert_eq!((size_of::<SceneShape>(), align_of::<SceneShape>()), (56, 4));
        assert_eq!(offset_of!(SceneShape, size), 16);
        assert_eq!(offset_of!(SceneShape, position), 28);
        assert_eq!(offset_of!(SceneShape, orientation), 40);
        assert_eq!(
            (size_of::<SceneShapes>(), align_of::<SceneShapes>()),
            (5400, 8)
        );
        assert_eq!(offset_of!(SceneShapes, shapes), 24);
        assert_eq!((size_of::<PoseWire>(), align_of::<PoseWire>()), (28, 4));
        assert_eq!(
            (size_of::<ScenePoses>(), align_of::<ScenePoses>()),
            (1368, 8)
        );
        assert_eq!(offset_of!(ScenePoses, poses), 24);
    }

    #[test]
    fn lengths_from_the_wire_are_clamped_and_a_full_message_refuses_more() {
        let mut shapes = SceneShapes {
            len: 10_000,
            ..SceneShapes::default()
        };
        assert_eq!(shapes.shapes().len(), SCENE_SHAPES);
        assert!(!shapes.push(SceneShape::default()));
        shapes.len = 0;
        assert!(shapes.push(SceneShape::default()));
        assert_eq!(shapes.shapes().len(), 1);
        let poses = ScenePoses {
            len: u32::MAX,
            ..ScenePoses::default()
        };
        assert_eq!(poses.poses().len(), SCENE_BODIES);
        assert_eq!(ShapeKind::try_from(2), Ok(ShapeKind::Cylinder));
        assert!(ScenePart::try_from(7).is_err());
    }
}
