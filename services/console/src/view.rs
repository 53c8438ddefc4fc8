//! What the page shows, folded from the group's messages: the scene, the
//! launcher's figures, the command in force and how well the shared
//! action agrees with the operator's. One entry point per message; the
//! page's frames are built from it as JSON.

use std::collections::VecDeque;

use serde::Serialize;
use shared_types::Embodiment;
use shared_types::{
    Command, CommandSource, EpisodeEvent, EpisodeEventKind, GroupStatus, HumanAction, Observation,
    ScenePart, ScenePoses, SceneShapes, ShapeKind, TaskId,
};
use teleop_kinematics::fk::forward_kinematics;
use teleop_kinematics::panda::DOF;

/// How far back the alignment figure looks (ns).
pub const ALIGNMENT_WINDOW_NS: u64 = 3_000_000_000;
/// Operator actions kept for their commands to come (more than a poll's
/// worth at 1 kHz).
const HUMAN_ACTIONS_KEPT: usize = 64;

/// The scene's shapes, as the page reads them.
#[derive(Debug, Clone, Serialize)]
pub struct ShapesJson {
    /// Always `shapes`.
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// Counts up with each new scene, so a page knows when to rebuild.
    pub version: u64,
    /// The episode.
    pub episode: u64,
    /// The task's name.
    pub task: &'static str,
    /// Bodies.
    pub bodies: u32,
    /// The shapes.
    pub shapes: Vec<ShapeJson>,
}

/// One shape.
#[derive(Debug, Clone, Serialize)]
pub struct ShapeJson {
    /// Its body's index.
    pub body: u32,
    /// `cuboid`, `ball`, `cylinder` or `capsule`.
    pub kind: &'static str,
    /// `robot`, `object` or `fixture`.
    pub part: &'static str,
    /// Dimensions (see [`ShapeKind`]).
    pub size: [f32; 3],
    /// Position in the body's frame.
    pub position: [f32; 3],
    /// Orientation in the body's frame `[x, y, z, w]`.
    pub orientation: [f32; 4],
}

/// One frame for the page.
#[derive(Debug, Clone, Serialize)]
pub struct FrameJson {
    /// Always `frame`.
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// The scene version the poses belong to.
    pub version: u64,
    /// The tick of the poses.
    pub tick: u64,
    /// Their episode.
    pub episode: u64,
    /// Per body: position then orientation `[x, y, z, qx, qy, qz, qw]`.
    pub poses: Vec<[f32; 7]>,
    /// The launcher's figures, once it has sent any.
    pub status: Option<StatusJson>,
    /// The last command: its gamma and source.
    pub command: Option<CommandJson>,
    /// Mean cosine between the operator's action and the command over the
    /// last [`ALIGNMENT_WINDOW_NS`] (1: the command is the operator's).
    pub alignment: Option<f32>,
    /// Controls the console applied and dropped.
    pub controls: ControlCounts,
    /// How the last episode this console saw end ended (`aborted on
    /// request` for a reset or skip).
    pub last_outcome: Option<&'static str>,
    /// The seed of the episode in progress (a reset runs it again).
    pub seed: Option<u64>,
    /// The robot's TCP (m, base frame) at the latest observation.
    pub tcp: Option<[f32; 3]>,
    /// Where the operator's action of the last command's tick moves the
    /// TCP in one tick (m, base frame).
    pub human_motion: Option<[f32; 3]>,
    /// Where the command itself (the shared action, once blended) moves it.
    pub command_motion: Option<[f32; 3]>,
}

/// The launcher's figures.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StatusJson {
    /// Seconds since the first tick.
    pub elapsed_s: f64,
    /// Ticks.
    pub ticks: u64,
    /// Ticks a second.
    pub tick_rate: f32,
    /// Deadline misses.
    pub misses: u64,
    /// Tick-to-command percentiles (ms).
    pub latency_ms: [f64; 4],
    /// Episodes completed.
    pub episodes: u64,
    /// The run's budget (0: none).
    pub budget: u64,
    /// Success rate so far (0..1), none before an episode ends.
    pub success_rate: Option<f64>,
    /// Gamma in force.
    pub gamma: f32,
    /// Commands by source: human, shared, fallback.
    pub sources: [u64; 3],
    /// Restarts so far.
    pub restarts: u64,
    /// Processes down now.
    pub down: u32,
    /// Whether the assist was lost.
    pub assist_lost: bool,
    /// Whether the group is paused on request.
    pub paused: bool,
}

/// The last command.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CommandJson {
    /// Its tick.
    pub tick: u64,
    /// Gamma it was made with.
    pub gamma: f32,
    /// What it was made from.
    pub source: &'static str,
}

/// Controls counted.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ControlCounts {
    /// Applied (sent to the group).
    pub applied: u64,
    /// Dropped (malformed, out of range, too many).
    pub dropped: u64,
    /// Requests refused by the login (a wrong secret, no session).
    pub refused: u64,
}

/// The console's picture of the group.
#[derive(Debug, Default)]
pub struct ConsoleView {
    shapes: Option<ShapesJson>,
    version: u64,
    poses: Option<Box<ScenePoses>>,
    status: Option<GroupStatus>,
    command: Option<CommandJson>,
    /// The latest operator actions, to pair with their ticks' commands.
    human: VecDeque<HumanAction>,
    cosines: VecDeque<(u64, f32)>,
    controls: ControlCounts,
    last_outcome: Option<&'static str>,
    seed: Option<u64>,
    tcp: Option<[f32; 3]>,
    /// The arm's measured joints at the latest observation.
    joints: Option<[f64; DOF]>,
    /// The task of the latest observation.
    task: Option<TaskId>,
    /// The last command and the operator's action of its tick.
    last_pair: Option<(Command, Option<HumanAction>)>,
}

/// Where `action` (in `task`'s layout) moves the TCP in one tick: through
/// the arm's kinematics from `joints` for the arm's tasks, the wrist's
/// translation for the hand's.
fn tcp_motion(task: TaskId, joints: Option<&[f64; DOF]>, action: &[f32]) -> Option<[f32; 3]> {
    let spec = task.spec();
    let motion = if task.embodiment() == Embodiment::DexterousHand {
        let f = spec.action_field("wrist_delta")?;
        let w = action.get(f.range())?;
        [w[0], w[1], w[2]]
    } else {
        let q = joints?;
        let deltas = action.get(..DOF)?;
        let mut moved = *q;
        for (m, d) in moved.iter_mut().zip(deltas) {
            *m += f64::from(*d);
        }
        let d = forward_kinematics(&moved).translation.vector
            - forward_kinematics(q).translation.vector;
        [d.x as f32, d.y as f32, d.z as f32]
    };
    motion.iter().all(|v| v.is_finite()).then_some(motion)
}

fn cosine(a: &[f32], b: &[f32]) -> Option<f32> {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f32 = a.iter().map(|x| x * x).sum::<f32>().sqrt();
    let nb: f32 = b.iter().map(|x| x * x).sum::<f32>().sqrt();
    (na > 1e-9 && nb > 1e-9 && dot.is_finite()).then(|| (dot / (na * nb)).clamp(-1.0, 1.0))
}

impl ConsoleView {
    /// An empty view.
    pub fn new() -> Self {
        Self::default()
    }

    /// A new scene (an episode started).
    pub fn on_shapes(&mut self, shapes: &SceneShapes) {
        self.version += 1;
        let task = TaskId::from_u32(shapes.task).map_or("unknown", |t| t.spec().name);
        let json = shapes
            .shapes()
            .iter()
            .filter(|s| s.body < shapes.bodies)
            .map(|s| ShapeJson {
                body: s.body,
                kind: ShapeKind::try_from(s.kind).map_or("cuboid", ShapeKind::name),
                part: ScenePart::try_from(s.part).map_or("fixture", ScenePart::name),
                size: s.size,
                position: s.position,
                orientation: s.orientation,
            })
            .collect();
        self.shapes = Some(ShapesJson {
            kind: "shapes",
            version: self.version,
            episode: shapes.episode,
            task,
            bodies: shapes.bodies,
            shapes: json,
        });
        self.poses = None;
    }

    /// The bodies moved.
    pub fn on_poses(&mut self, poses: &ScenePoses) {
        let keep = self
            .shapes
            .as_ref()
            .is_some_and(|s| s.episode == poses.episode);
        if keep {
            self.poses = Some(Box::new(*poses));
        }
    }

    /// The driver observed the robot.
    pub fn on_observation(&mut self, obs: &Observation) {
        let tcp = obs.robot.tcp_position;
        if tcp.iter().all(|v| v.is_finite()) {
            self.tcp = Some(tcp);
        }
        self.task = TaskId::from_u32(obs.task);
        let q = &obs.robot.joint_positions;
        if (obs.robot.joint_count as usize) >= DOF && q[..DOF].iter().all(|v| v.is_finite()) {
            let mut joints = [0.0; DOF];
            for (j, v) in joints.iter_mut().zip(q) {
                *j = f64::from(*v);
            }
            self.joints = Some(joints);
        }
    }

    /// The launcher's figures.
    pub fn on_status(&mut self, status: &GroupStatus) {
        self.status = Some(*status);
    }

    /// The operator's action of a tick (before the command of that tick).
    pub fn on_human_action(&mut self, action: &HumanAction) {
        if self.human.len() == HUMAN_ACTIONS_KEPT {
            self.human.pop_front();
        }
        self.human.push_back(*action);
    }

    /// A command went to the driver at `now_ns`.
    pub fn on_command(&mut self, command: &Command, now_ns: u64) {
        self.command = Some(CommandJson {
            tick: command.tick,
            gamma: command.gamma,
            source: CommandSource::try_from(command.source).map_or("unknown", CommandSource::name),
        });
        let human = self
            .human
            .iter()
            .rev()
            .find(|h| h.tick == command.tick)
            .copied();
        if let Some(h) = &human
            && let Some(c) = cosine(h.action(), command.action())
        {
            self.cosines.push_back((now_ns, c));
        }
        self.last_pair = Some((*command, human));
        while self
            .cosines
            .front()
            .is_some_and(|(t, _)| now_ns.saturating_sub(*t) > ALIGNMENT_WINDOW_NS)
        {
            self.cosines.pop_front();
        }
    }

    /// An episode event.
    pub fn on_episode_event(&mut self, event: &EpisodeEvent) {
        match EpisodeEventKind::try_from(event.kind) {
            Ok(EpisodeEventKind::Started) => self.seed = Some(event.seed),
            Ok(EpisodeEventKind::Aborted) if event.flags & EpisodeEvent::ON_REQUEST != 0 => {
                self.last_outcome = Some("aborted on request");
            }
            Ok(kind) => self.last_outcome = Some(kind.name()),
            Err(_) => {}
        }
    }

    /// A control was applied.
    pub fn control_applied(&mut self) {
        self.controls.applied += 1;
    }

    /// A control was dropped.
    pub fn control_dropped(&mut self) {
        self.controls.dropped += 1;
    }

    /// A request was refused by the login.
    pub fn request_refused(&mut self) {
        self.controls.refused += 1;
    }

    /// The controls counted.
    pub fn controls(&self) -> ControlCounts {
        self.controls
    }

    /// The scene's version (0 before any).
    pub fn version(&self) -> u64 {
        self.version
    }

    /// The scene's shapes as a message, if there is a scene.
    pub fn shapes_message(&self) -> Option<String> {
        self.shapes
            .as_ref()
            .and_then(|s| serde_json::to_string(s).ok())
    }

    /// The frame as a message.
    pub fn frame_message(&self) -> Option<String> {
        serde_json::to_string(&self.frame()).ok()
    }

    /// Where one action of the last command's pair moves the TCP.
    fn motion(
        &self,
        pick: impl Fn(&(Command, Option<HumanAction>)) -> Option<&[f32]>,
    ) -> Option<[f32; 3]> {
        let task = self.task?;
        let action = pick(self.last_pair.as_ref()?)?;
        tcp_motion(task, self.joints.as_ref(), action)
    }

    /// The frame.
    pub fn frame(&self) -> FrameJson {
        let poses = self.poses.as_ref();
        FrameJson {
            kind: "frame",
            version: self.version,
            tick: poses.map_or(0, |p| p.tick),
            episode: poses.map_or(0, |p| p.episode),
            poses: poses.map_or_else(Vec::new, |p| {
                p.poses()
                    .iter()
                    .map(|b| {
                        let (t, q) = (b.position, b.orientation);
                        [t[0], t[1], t[2], q[0], q[1], q[2], q[3]]
                    })
                    .collect()
            }),
            status: self.status.map(|s| StatusJson {
                elapsed_s: s.elapsed_ns as f64 / 1e9,
                ticks: s.ticks,
                tick_rate: s.tick_rate,
                misses: s.deadline_misses,
                latency_ms: [
                    s.latency_p50_ns,
                    s.latency_p99_ns,
                    s.latency_p999_ns,
                    s.latency_max_ns,
                ]
                .map(|ns| ns as f64 / 1e6),
                episodes: s.episodes_ended,
                budget: s.episodes_budget,
                success_rate: (s.episodes_ended > 0)
                    .then(|| s.successes as f64 / s.episodes_ended as f64),
                gamma: s.gamma,
                sources: [s.commands_human, s.commands_shared, s.commands_fallback],
                restarts: s.restarts,
                down: s.down,
                assist_lost: s.assist_lost != 0,
                paused: s.paused != 0,
            }),
            command: self.command,
            alignment: (!self.cosines.is_empty()).then(|| {
                self.cosines.iter().map(|(_, c)| c).sum::<f32>() / self.cosines.len() as f32
            }),
            controls: self.controls,
            last_outcome: self.last_outcome,
            seed: self.seed,
            tcp: self.tcp,
            human_motion: self.motion(|(_, h)| h.as_ref().map(HumanAction::action)),
            command_motion: self.motion(|(c, _)| Some(c.action())),
        }
    }
}

#[cfg(test)]
mod tests {
    use shared_types::{PoseWire, SceneShape};

    use super::*;

    fn scene(episode: u64) -> SceneShapes {
        let mut s = SceneShapes {
            episode,
            task: TaskId::GripperPickPlace as u32,
            bodies: 2,
            ..SceneShapes::default()
        };
        s.push(SceneShape {
            body: 1,
            kind: ShapeKind::Cuboid as u32,
            part: ScenePart::Object as u32,
            size: [0.02; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
            ..SceneShape::default()
        });
        // A shape on a body the scene does not have is not drawn.
        s.push(SceneShape {
            body: 9,
            ..SceneShape::default()
        });
        s
    }

    #[test]
    fn the_scene_and_its_poses_become_the_pages_messages() {
        let mut v = ConsoleView::new();
        assert!(v.shapes_message().is_none());
        v.on_shapes(&scene(4));
        let shapes: serde_json::Value =
            serde_json::from_str(&v.shapes_message().expect("shapes")).expect("json");
        assert_eq!(shapes["type"], "shapes");
        assert_eq!(shapes["task"], "gripper-pick-place");
        assert_eq!(shapes["shapes"].as_array().map(Vec::len), Some(1));
        assert_eq!(shapes["shapes"][0]["part"], "object");
        let mut poses = ScenePoses {
            tick: 17,
            episode: 4,
            len: 2,
            ..ScenePoses::default()
        };
        poses.poses[1] = PoseWire {
            position: [0.5, 0.0, 0.02],
            orientation: [0.0, 0.0, 0.0, 1.0],
        };
        v.on_poses(&poses);
        let frame = v.frame();
        assert_eq!((frame.tick, frame.version, frame.poses.len()), (17, 1, 2));
        assert_eq!(frame.poses[1][0], 0.5);
        // Poses of another episode than the scene's are not shown on it.
        v.on_poses(&ScenePoses {
            tick: 30,
            episode: 5,
            len: 2,
            ..ScenePoses::default()
        });
        assert_eq!(v.frame().tick, 17);
    }

    #[test]
    fn alignment_is_the_mean_cosine_of_the_last_seconds() {
        let mut v = ConsoleView::new();
        let human = |tick, values: &[f32]| {
            let mut h = HumanAction {
                tick,
                ..HumanAction::default()
            };
            h.set_action(values);
            h
        };
        let command = |tick, values: &[f32]| {
            let mut c = Command {
                tick,
                gamma: 0.5,
                source: CommandSource::Shared as u32,
                ..Command::default()
            };
            c.set_action(values);
            c
        };
        v.on_human_action(&human(1, &[1.0, 0.0]));
        v.on_command(&command(1, &[1.0, 0.0]), 0);
        v.on_human_action(&human(2, &[1.0, 0.0]));
        v.on_command(&command(2, &[0.0, 1.0]), 1_000_000_000);
        let a = v.frame().alignment.expect("alignment");
        assert!((a - 0.5).abs() < 1e-6, "{a}");
        // A command of another tick than the human action is not compared.
        v.on_command(&command(9, &[-1.0, 0.0]), 1_500_000_000);
        assert!((v.frame().alignment.expect("a") - 0.5).abs() < 1e-6);
        // Four seconds on, only the newest is in the window.
        v.on_human_action(&human(10, &[1.0, 0.0]));
        v.on_command(&command(10, &[-1.0, 0.0]), 5_000_000_000);
        assert_eq!(v.frame().alignment, Some(-1.0));
        let c = v.frame().command.expect("command");
        assert_eq!((c.tick, c.source), (10, "shared"));
    }

    #[test]
    fn the_operators_and_the_commands_motion_are_shown_at_the_tcp() {
        let mut v = ConsoleView::new();
        let mut obs = Observation {
            task: TaskId::GripperPickPlace as u32,
            ..Observation::default()
        };
        obs.robot.joint_count = DOF as u32;
        for (q, home) in obs
            .robot
            .joint_positions
            .iter_mut()
            .zip(teleop_kinematics::panda::HOME)
        {
            *q = home as f32;
        }
        v.on_observation(&obs);
        let mut h = HumanAction {
            tick: 3,
            ..HumanAction::default()
        };
        h.set_action(&[0.0; 8]);
        let mut c = Command {
            tick: 3,
            ..Command::default()
        };
        // The first joint turns the arm about z: the TCP moves sideways.
        c.set_action(&[0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        v.on_human_action(&h);
        v.on_command(&c, 0);
        let f = v.frame();
        assert_eq!(f.human_motion, Some([0.0; 3]));
        let m = f.command_motion.expect("motion");
        assert!(m[1].abs() > 1e-3 && m[2].abs() < 1e-4, "{m:?}");
    }

    #[test]
    fn the_launchers_figures_are_shown_in_the_pages_units() {
        let mut v = ConsoleView::new();
        v.on_status(&GroupStatus {
            elapsed_ns: 2_500_000_000,
            latency_p50_ns: 1_500_000,
            episodes_ended: 4,
            successes: 3,
            gamma: 0.25,
            ..GroupStatus::default()
        });
        let s = v.frame().status.expect("status");
        assert_eq!(s.elapsed_s, 2.5);
        assert_eq!(s.latency_ms[0], 1.5);
        assert_eq!(s.success_rate, Some(0.75));
        v.control_dropped();
        v.control_applied();
        v.control_applied();
        let c = v.frame().controls;
        assert_eq!((c.applied, c.dropped), (2, 1));
    }
}
