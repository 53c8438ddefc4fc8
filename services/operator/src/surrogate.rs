//! The surrogate operator: a phase machine that picks a goal for the
//! robot's TCP, a spring-damper hand that moves so as to bring the TCP
//! there, and the errors of its profile layered on top. It sees the scene
//! with its reaction lag, like a person, and drives the robot by moving its
//! hand (ik-blend maps hand *motion* to TCP motion), so what it steers is
//! where it believes the robot's TCP to be: the TCP it last saw plus how
//! far it has moved its hand since (a person's internal model of its own
//! motion). When the robot does not follow the hand (the agent shares
//! control, a step is clamped), what it sees corrects that belief after its
//! reaction lag, and its hand motion aims from where the robot really is.
//! Its hand stays top-down: ik-blend maps hand orientation absolutely, so
//! that is the gripper orientation it asks for.

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use shared_types::{OperatorInput, OperatorSource};
use teleop_kinematics::fk::forward_kinematics;
use teleop_kinematics::panda::HOME;

use crate::params::OperatorParams;
use crate::view::SceneView;

/// Hand dynamics are integrated at this step whatever the tick rate.
const INNER_DT: f64 = 0.005;
/// Height above the cube of the approach point (m).
const APPROACH_HEIGHT: f64 = 0.10;
/// Carry height of the TCP (m).
const CARRY_HEIGHT: f64 = 0.17;
/// TCP height above the target when releasing (m).
const RELEASE_HEIGHT: f64 = 0.035;
/// Further than this from the TCP, the cube is not in the hand (m).
const CUBE_IN_HAND: f64 = 0.045;
/// The cube this far above where it rested is off the table (m).
const LIFTED: f64 = 0.02;

/// Where the surrogate is in the task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Move above the cube, gripper open.
    ReachAbove,
    /// Lower the open gripper around the cube.
    Descend,
    /// Close the hand and wait for the grip.
    Close,
    /// Lift the cube.
    Lift,
    /// Carry it above the container.
    Carry,
    /// Lower it into the container.
    Lower,
    /// Open the hand.
    Release,
    /// Move up and away; watch whether the cube stayed.
    Retreat,
}

/// A seeded surrogate human operator (see the crate docs).
#[derive(Debug, Clone)]
pub struct SurrogateOperator {
    params: OperatorParams,
    period: f64,
    rng: ChaCha8Rng,
    phase: Phase,
    phase_time: f64,
    time: f64,
    hand: Vector3<f64>,
    velocity: Vector3<f64>,
    grip: f32,
    /// The hand's orientation: top-down, fingers on a world axis.
    orientation: UnitQuaternion<f64>,
    /// What it saw, each with where its hand was when that was observed.
    seen: VecDeque<(SceneView, Vector3<f64>)>,
    /// Where it believes the robot's TCP is now.
    believed_tcp: Vector3<f64>,
    lag_ticks: usize,
    hesitation_left: f64,
    wrong_move: Option<(f64, Vector3<f64>)>,
    aim: Vector3<f64>,
    place_offset: Vector3<f64>,
    close_early: bool,
    anchor: Vector3<f64>,
    /// Height of the cube's centre at rest on the table.
    cube_rest_z: f64,
    tremor_phase: f64,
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

fn v3(a: [f32; 3]) -> Vector3<f64> {
    Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]))
}

impl SurrogateOperator {
    /// A surrogate with `params` for ticks of `period` seconds. Call
    /// [`SurrogateOperator::reset`] at each episode start.
    pub fn new(params: OperatorParams, period: f64) -> Self {
        Self {
            params,
            period,
            rng: ChaCha8Rng::seed_from_u64(0),
            phase: Phase::ReachAbove,
            phase_time: 0.0,
            time: 0.0,
            hand: Vector3::zeros(),
            velocity: Vector3::zeros(),
            grip: 0.0,
            orientation: top_down_orientation(),
            seen: VecDeque::new(),
            believed_tcp: Vector3::zeros(),
            lag_ticks: (params.reaction_lag / period).round() as usize,
            hesitation_left: 0.0,
            wrong_move: None,
            aim: Vector3::zeros(),
            place_offset: Vector3::zeros(),
            close_early: false,
            anchor: Vector3::zeros(),
            cube_rest_z: 0.0,
            tremor_phase: 0.0,
        }
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Starts an episode: the hand where the robot's TCP is, open, with the
    /// randomness of `seed`.
    pub fn reset(&mut self, seed: u64, view: &SceneView) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.time = 0.0;
        self.hand = v3(view.tcp);
        self.believed_tcp = self.hand;
        self.velocity = Vector3::zeros();
        self.grip = 0.0;
        self.seen.clear();
        self.hesitation_left = 0.0;
        self.wrong_move = None;
        self.tremor_phase = self.rng.random_range(0.0..core::f64::consts::TAU);
        self.cube_rest_z = f64::from(view.cube[2]);
        self.enter(Phase::ReachAbove, view);
    }

    fn gauss(&mut self, std: f64) -> f64 {
        if std <= 0.0 {
            return 0.0;
        }
        let z: f64 = StandardNormal.sample(&mut self.rng);
        z * std
    }

    fn enter(&mut self, phase: Phase, view: &SceneView) {
        self.phase = phase;
        self.phase_time = 0.0;
        match phase {
            Phase::ReachAbove => {
                let (dz, dxy) = self.params.grasp_error;
                self.aim = Vector3::new(self.gauss(dxy), self.gauss(dxy), self.gauss(dz));
                self.close_early = self
                    .rng
                    .random_bool(self.params.early_close.clamp(0.0, 1.0));
                self.grip = 0.0;
            }
            Phase::Carry => {
                let e = self.params.place_error;
                self.place_offset = Vector3::new(self.gauss(e), self.gauss(e), 0.0);
            }
            Phase::Lift | Phase::Release | Phase::Retreat | Phase::Close => {
                self.anchor = v3(view.tcp)
            }
            Phase::Descend | Phase::Lower => {}
        }
    }

    /// Moves the phase on to what the operator sees the robot has already
    /// done, whoever did it: under shared control the agent may grasp,
    /// lift or place ahead of the operator's own plan.
    fn follow_the_scene(&mut self, view: &SceneView) {
        let cube = v3(view.cube);
        let target = v3(view.target);
        let cube_in_hand = (cube - v3(view.tcp)).norm() < CUBE_IN_HAND;
        let lifted = cube.z > self.cube_rest_z + LIFTED;
        let placed = (cube.xy() - target.xy()).norm() < 0.06 && cube.z < target.z + 0.03;
        match self.phase {
            Phase::ReachAbove | Phase::Descend | Phase::Close if cube_in_hand && lifted => {
                // The robot has the cube up: hold it and lift on.
                self.grip = 1.0;
                self.enter(Phase::Lift, view);
            }
            Phase::Lift | Phase::Carry if !cube_in_hand && placed => {
                self.enter(Phase::Retreat, view);
            }
            _ => {}
        }
    }

    /// The phase machine: the goal of the hand for what the operator sees,
    /// moving on when a phase's goal is reached.
    fn goal(&mut self, view: &SceneView) -> Vector3<f64> {
        self.follow_the_scene(view);
        let cube = v3(view.cube);
        let target = v3(view.target);
        let tcp = v3(view.tcp);
        let tol = self.params.tolerance;
        let cube_in_hand = (cube - tcp).norm() < CUBE_IN_HAND;
        match self.phase {
            Phase::ReachAbove => {
                let goal = cube + Vector3::new(self.aim.x, self.aim.y, APPROACH_HEIGHT);
                // Already over the cube and lower (the agent went first).
                let over = (tcp.xy() - goal.xy()).norm() < tol && tcp.z < goal.z;
                if over || (tcp - goal).norm() < tol {
                    self.enter(Phase::Descend, view);
                }
                goal
            }
            Phase::Descend => {
                let goal = cube + self.aim;
                // An early closer grips while still well above the cube.
                let early = self.close_early && tcp.z - cube.z < 0.045;
                if early || (tcp - goal).norm() < 0.6 * tol {
                    self.enter(Phase::Close, view);
                }
                goal
            }
            Phase::Close => {
                self.grip = 1.0;
                if self.phase_time >= self.params.grip_wait {
                    self.enter(Phase::Lift, view);
                }
                self.anchor
            }
            Phase::Lift | Phase::Carry | Phase::Lower
                if self.params.drop_rate > 0.0
                    && self
                        .rng
                        .random_bool((self.params.drop_rate * self.period).min(1.0)) =>
            {
                // A slip of the hand: it opens while carrying.
                self.enter(Phase::Release, view);
                self.anchor
            }
            Phase::Lift => {
                let goal = Vector3::new(self.anchor.x, self.anchor.y, CARRY_HEIGHT);
                if self.phase_time > 0.6 && !cube_in_hand {
                    self.enter(Phase::ReachAbove, view);
                } else if tcp.z > CARRY_HEIGHT - tol {
                    self.enter(Phase::Carry, view);
                }
                goal
            }
            Phase::Carry => {
                let over = target + self.place_offset;
                let goal = Vector3::new(over.x, over.y, CARRY_HEIGHT);
                if !cube_in_hand {
                    self.enter(Phase::ReachAbove, view);
                } else if (tcp - goal).norm() < tol {
                    self.enter(Phase::Lower, view);
                }
                goal
            }
            Phase::Lower => {
                let goal = target + self.place_offset + Vector3::new(0.0, 0.0, RELEASE_HEIGHT);
                if !cube_in_hand {
                    self.enter(Phase::Retreat, view);
                } else if (tcp - goal).norm() < tol {
                    self.enter(Phase::Release, view);
                }
                goal
            }
            Phase::Release => {
                self.grip = 0.0;
                if self.phase_time >= self.params.grip_wait {
                    self.enter(Phase::Retreat, view);
                }
                self.anchor
            }
            Phase::Retreat => {
                self.grip = 0.0;
                let goal = self.anchor + Vector3::new(0.0, 0.0, 0.10);
                // The cube is not in the container and not moving: try again.
                let placed = (cube.xy() - target.xy()).norm() < 0.06 && cube.z < target.z + 0.03;
                if self.phase_time > 1.5 && !placed {
                    self.enter(Phase::ReachAbove, view);
                }
                goal
            }
        }
    }

    /// Moves the hand one tick so that the believed TCP heads for `goal`,
    /// with hesitations and wrong moves of the profile.
    fn move_hand(&mut self, goal: Vector3<f64>) {
        let p = self.params;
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
            let wn = p.natural_frequency;
            let accel =
                (goal - self.believed_tcp) * wn * wn - self.velocity * (2.0 * p.damping_ratio * wn);
            self.velocity += accel * dt;
            let speed = self.velocity.norm();
            if speed > p.max_speed {
                self.velocity *= p.max_speed / speed;
            }
            self.hand += self.velocity * dt;
            self.believed_tcp += self.velocity * dt;
        }
    }

    /// One tick: what the tracker reports for the operator's hand.
    pub fn act(&mut self, view: &SceneView) -> OperatorInput {
        // `view` shows the robot after the hand motion reported so far.
        self.seen.push_back((*view, self.hand));
        while self.seen.len() > self.lag_ticks + 1 {
            self.seen.pop_front();
        }
        let (perceived, hand_then) = self.seen.front().copied().unwrap_or((*view, self.hand));
        // The TCP it saw, moved on by its own hand motion since.
        self.believed_tcp = v3(perceived.tcp) + (self.hand - hand_then);
        let goal = self.goal(&perceived);
        self.move_hand(goal);
        self.time += self.period;
        self.phase_time += self.period;

        let (amp, hz) = self.params.tremor;
        let tremor = (core::f64::consts::TAU * hz * self.time + self.tremor_phase).sin() * amp;
        let noise = self.params.position_noise;
        let reported = self.hand
            + Vector3::new(
                self.gauss(noise) + tremor,
                self.gauss(noise) - 0.5 * tremor,
                self.gauss(noise),
            );
        let q = self.orientation.into_inner();
        OperatorInput {
            wrist_position: [reported.x as f32, reported.y as f32, reported.z as f32],
            wrist_orientation: [q.i as f32, q.j as f32, q.k as f32, q.w as f32],
            grip: self.grip,
            source: OperatorSource::Surrogate as u32,
            valid: 1,
            ..OperatorInput::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_runtime::profile::OperatorSkill;

    fn view() -> SceneView {
        SceneView {
            cube: [0.5, -0.15, 0.025],
            target: [0.5, 0.2, 0.035],
            tcp: [0.31, 0.0, 0.49],
            gripper_width: 0.08,
        }
    }

    #[test]
    fn same_seed_same_inputs() {
        let params = OperatorParams::for_skill(OperatorSkill::Unskilled);
        let run = |seed| {
            let mut op = SurrogateOperator::new(params, 0.05);
            op.reset(seed, &view());
            (0..200)
                .map(|_| op.act(&view()).wrist_position)
                .collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }

    /// A robot whose TCP follows the reported hand's motion, as ik-blend's
    /// relative retargeting makes it: `ticks` ticks from `view`, with
    /// `push` added to the TCP (as if the agent moved it) at tick
    /// `push_at`; stops early once the operator judges the approach point
    /// reached (it leaves [`Phase::ReachAbove`]). Returns the last view and
    /// input.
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
            let push = if t == push_at { push } else { [0.0; 3] };
            for (i, p) in push.iter().enumerate() {
                view.tcp[i] += next.wrist_position[i] - input.wrist_position[i] + p;
            }
            input = next;
            if op.phase() != Phase::ReachAbove {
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

    const ABOVE_THE_CUBE: [f32; 3] = [0.5, -0.15, 0.025 + APPROACH_HEIGHT as f32];

    #[test]
    fn the_robot_heads_for_the_cube_and_the_orientation_is_top_down() {
        let params = OperatorParams::for_skill(OperatorSkill::Skilled);
        let mut op = SurrogateOperator::new(params, 0.05);
        op.reset(1, &view());
        let (seen, input) = follow(&mut op, view(), 60, usize::MAX, [0.0; 3]);
        assert_eq!(op.phase(), Phase::Descend);
        let d = distance(seen.tcp, ABOVE_THE_CUBE);
        assert!(d < 0.03, "TCP at {:?}", seen.tcp);
        let q = input.wrist_orientation;
        let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            f64::from(q[3]),
            f64::from(q[0]),
            f64::from(q[1]),
            f64::from(q[2]),
        ));
        let approach = rot * Vector3::z();
        assert!(approach.z < -0.99, "TCP z axis points down: {approach:?}");
        let fingers = rot * Vector3::y();
        assert!(
            fingers.x.abs() > 0.999 || fingers.y.abs() > 0.999,
            "fingers along a world axis: {fingers:?}"
        );
    }

    #[test]
    fn it_steers_the_robot_from_where_the_robot_is() {
        let params = OperatorParams::for_skill(OperatorSkill::Skilled);
        // The robot is pushed 8 cm off mid-reach: the operator, seeing it,
        // brings it to the goal anyway instead of replaying its hand path.
        let mut op = SurrogateOperator::new(params, 0.05);
        op.reset(1, &view());
        let (seen, _) = follow(&mut op, view(), 80, 20, [0.08, 0.0, 0.0]);
        assert_eq!(op.phase(), Phase::Descend);
        assert!(
            distance(seen.tcp, ABOVE_THE_CUBE) < 0.03,
            "TCP at {:?}",
            seen.tcp
        );
        // A robot that does not move at all: the hand keeps pushing toward
        // the goal from where the robot is.
        let mut op = SurrogateOperator::new(params, 0.05);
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
            let mut op = SurrogateOperator::new(OperatorParams::for_skill(skill), 0.05);
            op.reset(5, &view());
            assert_eq!(op.phase(), Phase::ReachAbove);
            // The robot (the agent) has grasped and lifted the cube.
            let mut v = view();
            v.cube = [0.5, -0.15, 0.08];
            v.tcp = [0.5, -0.15, 0.09];
            v.gripper_width = 0.05;
            for _ in 0..20 {
                op.act(&v);
            }
            assert!(
                matches!(op.phase(), Phase::Lift | Phase::Carry),
                "{skill:?}"
            );
            assert_eq!(op.act(&v).grip, 1.0, "{skill:?} holds on");
            // ... and put it into the container.
            v.cube = [0.5, 0.2, 0.035];
            v.tcp = [0.5, 0.2, 0.12];
            v.gripper_width = 0.08;
            for _ in 0..20 {
                op.act(&v);
            }
            assert_eq!(op.phase(), Phase::Retreat, "{skill:?}");
            assert_eq!(op.act(&v).grip, 0.0, "{skill:?} lets go");
        }
    }

    #[test]
    fn the_unskilled_hand_is_noisier() {
        let jitter = |skill| {
            let mut op = SurrogateOperator::new(OperatorParams::for_skill(skill), 0.05);
            let mut v = view();
            v.tcp = [0.5, -0.15, 0.125];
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
