//! The surrogate operator: a task's phase plan ([`crate::TaskPlan`])
//! picks a goal for the robot's TCP, a spring-damper hand moves so as to
//! bring the TCP there, and the errors of its profile are layered on top.
//! It sees the scene with its reaction lag, like a person, and drives the
//! robot by moving its hand (ik-blend maps hand *motion* to TCP motion), so
//! what it steers is where it believes the robot's TCP to be: the TCP it
//! last saw plus how far it has moved its hand since (a person's internal
//! model of its own motion). When the robot does not follow the hand (the
//! agent shares control, a step is clamped), what it sees corrects that
//! belief after its reaction lag, and its hand motion aims from where the
//! robot really is. Orientation is steered the same way: ik-blend turns the
//! TCP by the hand's turn each tick, so the surrogate turns its hand until
//! the gripper it believes it sees points as the plan wants (top-down, or
//! with a door's lever), at a person's wrist speed; with ik-blend's
//! absolute orientation mapping it holds its hand at the plan's orientation
//! instead ([`SurrogateOperator::set_orientation_feedback`]).

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared_types::Embodiment;
use shared_types::{FINGERTIP_VALUES, OperatorInput, OperatorSource, STATE_CAPACITY, TaskId};
use teleop_kinematics::fk::forward_kinematics;
use teleop_kinematics::panda::HOME;

use crate::hand_shape::{CLOSURE_RATE, local_fingertips};
use crate::params::OperatorParams;
use crate::persona::Style;
use crate::plan::{self, PlanContext, TaskPlan, v3};
use crate::plans::plan_for;
use crate::view::SceneView;

/// Hand dynamics are integrated at this step whatever the tick rate.
const INNER_DT: f64 = 0.005;

/// How fast the hand turns the gripper it sees toward the orientation it
/// wants (1/s: the error falls by e in 1/6 s), and at most (rad/s): a
/// person's deliberate wrist turn.
const TURN_RATE: f64 = 6.0;
const MAX_TURN_SPEED: f64 = 2.0;

/// A seeded surrogate human operator (see the module docs).
#[derive(Debug)]
pub struct SurrogateOperator {
    params: OperatorParams,
    style: Style,
    /// Position noise of what it sees (m, std): a bias per episode and
    /// half of it again per tick, on every 3-vector it reads.
    perception_noise: f64,
    /// Its own randomness for what it sees, so the hand's stream does not
    /// depend on whether it misperceives.
    perception_rng: ChaCha8Rng,
    perception_bias: [f32; STATE_CAPACITY],
    last_phase: &'static str,
    period: f64,
    rng: ChaCha8Rng,
    plan: Box<dyn TaskPlan>,
    time: f64,
    hand: Vector3<f64>,
    velocity: Vector3<f64>,
    /// The gripper orientation it wants: the plan's, or top-down with the
    /// fingers on a world axis.
    orientation: UnitQuaternion<f64>,
    /// Whether it turns its hand by what it sees (ik-blend's relative
    /// orientation mapping) or holds it at `orientation` (absolute).
    orientation_feedback: bool,
    /// The hand's orientation as the tracker reports it.
    hand_turn: UnitQuaternion<f64>,
    /// What it saw, each with where its hand was and how it was turned
    /// when that was observed.
    seen: VecDeque<(SceneView, Vector3<f64>, UnitQuaternion<f64>)>,
    /// Where it believes the robot's TCP is now.
    believed_tcp: Vector3<f64>,
    lag_ticks: usize,
    hesitation_left: f64,
    wrong_move: Option<(f64, Vector3<f64>)>,
    tremor_phase: f64,
    /// The dexterous hand's closure (0 open, 1 closed); hand tasks only.
    closure: f64,
}

/// The index ranges of `task`'s 3-vector observation fields: positions and
/// offsets, which a person sees with an error (quaternions and scalars
/// are left as they are).
fn vector_fields(task: TaskId) -> impl Iterator<Item = core::ops::Range<usize>> {
    task.spec()
        .observation
        .iter()
        .filter(|f| f.len == 3)
        .map(|f| f.range())
}

/// The fixed top-down hand orientation: the TCP at home, turned about the
/// vertical so the fingers close along a world axis (the cube's faces).
fn top_down_orientation() -> UnitQuaternion<f64> {
    let home = forward_kinematics(&HOME).rotation;
    let finger_axis = home * Vector3::y();
    let yaw = finger_axis.y.atan2(finger_axis.x);
    let snapped = (yaw / core::f64::consts::FRAC_PI_2).round() * core::f64::consts::FRAC_PI_2;
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), snapped - yaw) * home
}

/// Why a surrogate could not be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SurrogateError {
    /// No phase plan exists for the task.
    #[error("no surrogate operator plan for task `{0}`")]
    NoPlan(&'static str),
}

impl SurrogateOperator {
    /// A surrogate for `task` with `params`, for ticks of `period`
    /// seconds. Call [`SurrogateOperator::reset`] at each episode start.
    pub fn new(task: TaskId, params: OperatorParams, period: f64) -> Result<Self, SurrogateError> {
        let plan = plan_for(task).ok_or(SurrogateError::NoPlan(task.spec().name))?;
        let orientation = plan
            .wrist_orientation()
            .unwrap_or_else(top_down_orientation);
        Ok(Self {
            params,
            style: Style::default(),
            perception_noise: 0.0,
            perception_rng: ChaCha8Rng::seed_from_u64(0),
            perception_bias: [0.0; STATE_CAPACITY],
            last_phase: "",
            period,
            rng: ChaCha8Rng::seed_from_u64(0),
            plan,
            time: 0.0,
            hand: Vector3::zeros(),
            velocity: Vector3::zeros(),
            orientation,
            orientation_feedback: true,
            hand_turn: orientation,
            seen: VecDeque::new(),
            believed_tcp: Vector3::zeros(),
            lag_ticks: (params.reaction_lag / period).round() as usize,
            hesitation_left: 0.0,
            wrong_move: None,
            tremor_phase: 0.0,
            closure: 0.0,
        })
    }

    /// The current phase of the task's plan.
    pub fn phase(&self) -> &'static str {
        self.plan.phase()
    }

    /// From the next episode on, moves and errs as `params` and does the
    /// task in `style` (a persona), seeing positions with `perception_noise`
    /// (m, std).
    pub fn set_operator(&mut self, params: OperatorParams, style: Style, perception_noise: f64) {
        self.lag_ticks = (params.reaction_lag / self.period).round() as usize;
        self.params = params;
        self.style = style;
        self.perception_noise = perception_noise;
    }

    /// Whether it steers the gripper's orientation by what it sees (true,
    /// the default: ik-blend maps orientation relative) or holds its hand
    /// at the orientation it wants (false: ik-blend maps it absolutely).
    pub fn set_orientation_feedback(&mut self, on: bool) {
        self.orientation_feedback = on;
    }

    /// The task it operates.
    pub fn task(&self) -> TaskId {
        self.plan.task()
    }

    /// Starts an episode: the hand where the robot's TCP is, open, with the
    /// randomness of `seed`.
    pub fn reset(&mut self, seed: u64, view: &SceneView) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.time = 0.0;
        self.hand = v3(view.tcp);
        self.believed_tcp = self.hand;
        // The hand starts turned as the gripper is, as it starts where the
        // gripper is.
        self.hand_turn = view.tcp_orientation;
        self.velocity = Vector3::zeros();
        self.seen.clear();
        self.hesitation_left = 0.0;
        self.wrong_move = None;
        self.tremor_phase = self.rng.random_range(0.0..core::f64::consts::TAU);
        self.closure = 0.0;
        self.perception_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7065_7263_6569_7665);
        self.perception_bias = [0.0; STATE_CAPACITY];
        if self.perception_noise > 0.0 {
            let noise = self.perception_noise;
            let rng = &mut self.perception_rng;
            for f in vector_fields(view.task) {
                for i in f {
                    self.perception_bias[i] = plan::gauss(rng, noise) as f32;
                }
            }
        }
        let view = self.perceive(view);
        let mut cx = PlanContext {
            params: &self.params,
            style: &self.style,
            rng: &mut self.rng,
            period: self.period,
        };
        self.plan.reset(&view, &mut cx);
        self.last_phase = self.plan.phase();
    }

    /// `view` as the operator sees it: every position off by its episode's
    /// bias and this tick's jitter.
    fn perceive(&mut self, view: &SceneView) -> SceneView {
        if self.perception_noise <= 0.0 {
            return *view;
        }
        let jitter = 0.5 * self.perception_noise;
        let mut offsets = self.perception_bias;
        for f in vector_fields(view.task) {
            for i in f {
                offsets[i] += plan::gauss(&mut self.perception_rng, jitter) as f32;
            }
        }
        view.offset(&offsets)
    }

    fn gauss(&mut self, std: f64) -> f64 {
        plan::gauss(&mut self.rng, std)
    }

    /// Moves the hand one tick so that the believed TCP heads for `goal`,
    /// with hesitations and wrong moves of the profile.
    fn move_hand(&mut self, goal: Vector3<f64>) {
        let p = self.params;
        let thrown = self.plan.thrown_speed();
        let (rate, duration) = p.hesitation;
        if self.hesitation_left <= 0.0
            && rate > 0.0
            && self.rng.random_bool((rate * self.period).min(1.0))
        {
            self.hesitation_left = duration * self.rng.random_range(0.5..1.5);
        }
        let (wrong_rate, wrong_duration, wrong_speed) = p.wrong_move;
        if self.wrong_move.is_none()
            && wrong_rate > 0.0
            && self.rng.random_bool((wrong_rate * self.period).min(1.0))
        {
            let dir = Vector3::new(self.gauss(1.0), self.gauss(1.0), self.gauss(0.5));
            let dir = if dir.norm() > 1e-9 {
                dir.normalize()
            } else {
                Vector3::x()
            };
            self.wrong_move = Some((wrong_duration, dir * wrong_speed));
        }
        let steps = (self.period / INNER_DT).ceil().max(1.0) as usize;
        let dt = self.period / steps as f64;
        for _ in 0..steps {
            if self.hesitation_left > 0.0 {
                self.hesitation_left -= dt;
                self.velocity = Vector3::zeros();
                continue;
            }
            if let Some((left, v)) = &mut self.wrong_move {
                self.hand += *v * dt;
                self.believed_tcp += *v * dt;
                *left -= dt;
                if *left <= 0.0 {
                    self.wrong_move = None;
                }
                continue;
            }
            if let Some(speed) = thrown {
                let left = goal - self.believed_tcp;
                let step = (speed * dt).min(left.norm());
                self.velocity = left.try_normalize(1e-12).unwrap_or_default() * (step / dt);
            } else {
                let wn = p.natural_frequency;
                let accel = (goal - self.believed_tcp) * wn * wn
                    - self.velocity * (2.0 * p.damping_ratio * wn);
                self.velocity += accel * dt;
                let speed = self.velocity.norm();
                if speed > p.max_speed {
                    self.velocity *= p.max_speed / speed;
                }
            }
            self.hand += self.velocity * dt;
            self.believed_tcp += self.velocity * dt;
        }
    }

    /// Turns the hand one tick so that the gripper, believed turned as
    /// `believed`, heads for the orientation it wants.
    fn turn_hand(&mut self, believed: UnitQuaternion<f64>) {
        let error = (self.orientation * believed.inverse()).scaled_axis();
        let angle = error.norm();
        if angle < 1e-9 {
            return;
        }
        let step =
            (angle * (1.0 - (-TURN_RATE * self.period).exp())).min(MAX_TURN_SPEED * self.period);
        self.hand_turn = UnitQuaternion::from_scaled_axis(error * (step / angle)) * self.hand_turn;
    }

    /// One tick: what the tracker reports for the operator's hand.
    pub fn act(&mut self, view: &SceneView) -> OperatorInput {
        // `view` shows the robot after the hand motion reported so far.
        let view = self.perceive(view);
        self.seen.push_back((view, self.hand, self.hand_turn));
        while self.seen.len() > self.lag_ticks + 1 {
            self.seen.pop_front();
        }
        let (perceived, hand_then, turn_then) =
            self.seen
                .front()
                .copied()
                .unwrap_or((view, self.hand, self.hand_turn));
        // The TCP it saw, moved on by its own hand motion since.
        self.believed_tcp = v3(perceived.tcp) + (self.hand - hand_then);
        let believed_turn = self.hand_turn * turn_then.inverse() * perceived.tcp_orientation;
        let mut cx = PlanContext {
            params: &self.params,
            style: &self.style,
            rng: &mut self.rng,
            period: self.period,
        };
        let intent = self.plan.intent(&perceived, &mut cx);
        let phase = self.plan.phase();
        let (pause, pause_s) = self.style.pause;
        if phase != self.last_phase && pause > 0.0 && self.rng.random_bool(pause.min(1.0)) {
            // A deliberate pause before the next phase: the hand holds.
            self.hesitation_left = self.hesitation_left.max(pause_s);
        }
        self.last_phase = phase;
        if let Some(o) = self.plan.wrist_orientation() {
            // A plan may turn the hand with what it holds (a door's lever).
            self.orientation = o;
        }
        self.move_hand(intent.goal);
        if self.orientation_feedback {
            self.turn_hand(believed_turn);
        } else {
            self.hand_turn = self.orientation;
        }
        self.time += self.period;

        let (amp, hz) = self.params.tremor;
        let tremor = (core::f64::consts::TAU * hz * self.time + self.tremor_phase).sin() * amp;
        let noise = self.params.position_noise;
        let reported = self.hand
            + Vector3::new(
                self.gauss(noise) + tremor,
                self.gauss(noise) - 0.5 * tremor,
                self.gauss(noise),
            );
        let q = self.hand_turn.into_inner();
        let fingertips = match self.plan.task().embodiment() {
            Embodiment::DexterousHand => self.fingertips(reported, f64::from(intent.grip)),
            Embodiment::ArmGripper => [0.0; FINGERTIP_VALUES],
        };
        OperatorInput {
            wrist_position: [reported.x as f32, reported.y as f32, reported.z as f32],
            wrist_orientation: [q.i as f32, q.j as f32, q.k as f32, q.w as f32],
            grip: intent.grip,
            fingertips,
            source: OperatorSource::Surrogate as u32,
            valid: 1,
            phase: self.plan.task().spec().phase_code(self.plan.phase()),
            ..OperatorInput::default()
        }
    }

    /// The dexterous hand's fingertips as a tracker reports them: the
    /// closure moved toward `grip` at a person's speed, its shape
    /// ([`crate::hand_shape`]) placed on the reported wrist, each tip with
    /// the profile's position noise.
    fn fingertips(&mut self, wrist: Vector3<f64>, grip: f64) -> [f32; FINGERTIP_VALUES] {
        let step = CLOSURE_RATE * self.period;
        self.closure += (grip - self.closure).clamp(-step, step);
        let noise = self.params.position_noise;
        let mut out = [0.0f32; FINGERTIP_VALUES];
        for (f, tip) in local_fingertips(self.closure).iter().enumerate() {
            let p = wrist + self.hand_turn * tip;
            for k in 0..3 {
                out[3 * f + k] = (p[k] + self.gauss(noise)) as f32;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::OperatorSkill;

    /// A pick-and-place view of the cube, the target and the TCP (the
    /// fields the plan reads).
    fn pick_place_view(cube: [f32; 3], target: [f32; 3], tcp: [f32; 3], width: f32) -> SceneView {
        let spec = TaskId::GripperPickPlace.spec();
        let mut values = vec![0.0; spec.observation_dim];
        let c = spec.observation_field("cube_position").unwrap().range();
        values[c].copy_from_slice(&cube);
        let t = spec.observation_field("target_from_cube").unwrap().range();
        for (k, i) in t.enumerate() {
            values[i] = target[k] - cube[k];
        }
        SceneView::new(TaskId::GripperPickPlace, tcp, width, &values)
    }

    fn view() -> SceneView {
        pick_place_view(
            [0.5, -0.15, 0.025],
            [0.5, 0.2, 0.035],
            [0.31, 0.0, 0.49],
            0.08,
        )
    }

    fn surrogate(skill: OperatorSkill) -> SurrogateOperator {
        SurrogateOperator::new(
            TaskId::GripperPickPlace,
            OperatorParams::for_skill(skill),
            0.05,
        )
        .unwrap()
    }

    #[test]
    fn same_seed_same_inputs() {
        let run = |seed| {
            let mut op = surrogate(OperatorSkill::Unskilled);
            op.reset(seed, &view());
            (0..200)
                .map(|_| op.act(&view()).wrist_position)
                .collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }

    fn rotation(q: [f32; 4]) -> UnitQuaternion<f64> {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            f64::from(q[3]),
            f64::from(q[0]),
            f64::from(q[1]),
            f64::from(q[2]),
        ))
    }

    /// `view` after the robot followed the hand from `input` to `next`, as
    /// ik-blend's relative retargeting makes it: moved and turned by the
    /// hand's motion.
    fn followed(mut view: SceneView, input: &OperatorInput, next: &OperatorInput) -> SceneView {
        for i in 0..3 {
            view.tcp[i] += next.wrist_position[i] - input.wrist_position[i];
        }
        let turn = rotation(next.wrist_orientation) * rotation(input.wrist_orientation).inverse();
        view.tcp_orientation = turn * view.tcp_orientation;
        view
    }

    /// A robot that follows the reported hand's motion: `ticks` ticks
    /// from `view`, with `push` added to the TCP (as if the agent moved
    /// it) at tick `push_at`; stops early once the operator judges the
    /// approach point reached (it leaves `reach-above`). Returns the last
    /// view and input.
    fn follow(
        op: &mut SurrogateOperator,
        mut view: SceneView,
        ticks: usize,
        push_at: usize,
        push: [f32; 3],
    ) -> (SceneView, OperatorInput) {
        let mut input = op.act(&view);
        for t in 0..ticks {
            let next = op.act(&view);
            view = followed(view, &input, &next);
            if t == push_at {
                for (i, p) in push.iter().enumerate() {
                    view.tcp[i] += p;
                }
            }
            input = next;
            if op.phase() != "reach-above" {
                break;
            }
        }
        (view, input)
    }

    fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
        a.iter()
            .zip(b)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f32>()
            .sqrt()
    }

    const ABOVE_THE_CUBE: [f32; 3] = [0.5, -0.15, 0.025 + 0.10];

    #[test]
    fn the_robot_heads_for_the_cube_and_the_orientation_is_top_down() {
        let mut op = surrogate(OperatorSkill::Skilled);
        op.reset(1, &view());
        let (seen, _) = follow(&mut op, view(), 60, usize::MAX, [0.0; 3]);
        assert_eq!(op.phase(), "descend");
        let d = distance(seen.tcp, ABOVE_THE_CUBE);
        assert!(d < 0.03, "TCP at {:?}", seen.tcp);
        // The gripper, which started unturned, was turned top-down (the
        // hand need not be: only its turns reach the robot).
        let rot = seen.tcp_orientation;
        let approach = rot * Vector3::z();
        assert!(approach.z < -0.99, "TCP z axis points down: {approach:?}");
        let fingers = rot * Vector3::y();
        assert!(
            fingers.x.abs() > 0.999 || fingers.y.abs() > 0.999,
            "fingers along a world axis: {fingers:?}"
        );
    }

    #[test]
    fn it_turns_back_a_gripper_the_agent_turned() {
        let mut op = surrogate(OperatorSkill::Skilled);
        let mut view = view();
        view.tcp_orientation = top_down_orientation();
        op.reset(1, &view);
        let mut input = op.act(&view);
        // The agent turns the gripper 0.4 rad about the approach axis.
        view.tcp_orientation =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.4) * view.tcp_orientation;
        let turned = view.tcp_orientation;
        for _ in 0..40 {
            let next = op.act(&view);
            view = followed(view, &input, &next);
            input = next;
        }
        // Its hand turned by about the opposite, not to where it was held.
        let gap = view.tcp_orientation.angle_to(&top_down_orientation());
        assert!(gap < 0.02, "{gap} rad from top-down");
        assert!(turned.angle_to(&top_down_orientation()) > 0.39);
        // With the absolute mapping it just holds its hand top-down.
        let mut op = surrogate(OperatorSkill::Skilled);
        op.set_orientation_feedback(false);
        op.reset(1, &view);
        let held = rotation(op.act(&view).wrist_orientation);
        assert!(held.angle_to(&top_down_orientation()) < 1e-6);
    }

    #[test]
    fn it_steers_the_robot_from_where_the_robot_is() {
        // The robot is pushed 8 cm off mid-reach: the operator, seeing it,
        // brings it to the goal anyway instead of replaying its hand path.
        let mut op = surrogate(OperatorSkill::Skilled);
        op.reset(1, &view());
        let (seen, _) = follow(&mut op, view(), 80, 20, [0.08, 0.0, 0.0]);
        assert_eq!(op.phase(), "descend");
        assert!(
            distance(seen.tcp, ABOVE_THE_CUBE) < 0.03,
            "TCP at {:?}",
            seen.tcp
        );
        // A robot that does not move at all: the hand keeps pushing toward
        // the goal from where the robot is.
        let mut op = surrogate(OperatorSkill::Skilled);
        op.reset(1, &view());
        let first = op.act(&view());
        let mut last = first;
        for _ in 0..60 {
            last = op.act(&view());
        }
        let moved: Vector3<f64> = v3(last.wrist_position) - v3(first.wrist_position);
        let wanted = v3(ABOVE_THE_CUBE) - v3(view().tcp);
        assert!(
            moved.norm() > wanted.norm() && moved.normalize().dot(&wanted.normalize()) > 0.95,
            "hand moved {moved:?}"
        );
    }

    #[test]
    fn it_goes_along_with_what_the_robot_has_done() {
        for skill in [OperatorSkill::Skilled, OperatorSkill::Unskilled] {
            let mut op = surrogate(skill);
            op.reset(5, &view());
            assert_eq!(op.phase(), "reach-above");
            // The robot (the agent) has grasped and lifted the cube.
            let v = pick_place_view(
                [0.5, -0.15, 0.08],
                [0.5, 0.2, 0.035],
                [0.5, -0.15, 0.09],
                0.05,
            );
            for _ in 0..20 {
                op.act(&v);
            }
            assert!(matches!(op.phase(), "lift" | "carry"), "{skill:?}");
            assert_eq!(op.act(&v).grip, 1.0, "{skill:?} holds on");
            // ... and put it into the container.
            let v = pick_place_view([0.5, 0.2, 0.035], [0.5, 0.2, 0.035], [0.5, 0.2, 0.12], 0.08);
            for _ in 0..20 {
                op.act(&v);
            }
            assert_eq!(op.phase(), "retreat", "{skill:?}");
            assert_eq!(op.act(&v).grip, 0.0, "{skill:?} lets go");
        }
    }

    /// A hand pick-and-place view: the can, the tray and the wrist.
    fn hand_view(can: [f32; 3], wrist: [f32; 3]) -> SceneView {
        let spec = TaskId::HandPickPlace.spec();
        let mut values = vec![0.0; spec.observation_dim];
        let field = |n: &str| spec.observation_field(n).unwrap().range();
        values[field("object_position")].copy_from_slice(&can);
        values[field("container_position")].copy_from_slice(&[0.45, -0.32, 0.01]);
        values[field("wrist_position")].copy_from_slice(&wrist);
        SceneView::new(TaskId::HandPickPlace, wrist, 0.0, &values)
    }

    #[test]
    fn the_hand_surrogate_reports_a_wrist_and_fingertips_that_close_on_the_can() {
        let mut op = SurrogateOperator::new(
            TaskId::HandPickPlace,
            OperatorParams::for_skill(OperatorSkill::Skilled),
            0.05,
        )
        .unwrap();
        let can = [0.45, 0.0, 0.05];
        let mut view = hand_view(can, [0.30, 0.12, 0.15]);
        op.reset(2, &view);
        let reach = |input: &OperatorInput| {
            let w = v3(input.wrist_position);
            (0..5)
                .map(|f| (v3([0, 1, 2].map(|k| input.fingertips[3 * f + k])) - w).norm())
                .fold(0.0, f64::max)
        };
        let first = op.act(&view);
        assert!(
            reach(&first) > 0.12 && reach(&first) < 0.2,
            "{}",
            reach(&first)
        );
        // Follow the hand as ik-blend's relative mapping would, until it
        // has closed on the can.
        let mut input = first;
        for _ in 0..200 {
            let next = op.act(&view);
            let moved = followed(view, &input, &next);
            view = hand_view(can, moved.tcp);
            view.tcp_orientation = moved.tcp_orientation;
            input = next;
            if op.phase() == "lift" {
                break;
            }
        }
        assert_eq!(op.phase(), "lift");
        assert!(reach(&input) < reach(&first) - 0.02, "the fingers curled");
        let w = v3(view.tcp) - v3(can);
        assert!(
            (w.x + 0.035).abs() < 0.01 && (w.y - 0.08).abs() < 0.01,
            "{w:?}"
        );
    }

    #[test]
    fn the_unskilled_hand_is_noisier() {
        let jitter = |skill| {
            let mut op = surrogate(skill);
            let v = pick_place_view(
                [0.5, -0.15, 0.025],
                [0.5, 0.2, 0.035],
                [0.5, -0.15, 0.125],
                0.08,
            );
            op.reset(9, &v);
            let xs: Vec<f32> = (0..100).map(|_| op.act(&v).wrist_position[2]).collect();
            // Second differences: tremor and noise, not purposeful motion.
            xs.windows(3)
                .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
                .sum::<f32>()
        };
        assert!(jitter(OperatorSkill::Unskilled) > 3.0 * jitter(OperatorSkill::Skilled));
    }
}
