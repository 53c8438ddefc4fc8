//! Retargeting: the operator's hand motion drives the TCP, hand closure
//! drives the gripper, as in the seed's real-robot setup. The IK turns the
//! TCP target into joint deltas: the human action `a_h`.
//!
//! The pose is mapped *relative* (clutched): each tick the TCP target is the
//! measured TCP pose (forward kinematics of the measured joints) moved by
//! the hand's displacement and turned by the hand's turn since the previous
//! tick, so `a_h` is the operator's frame-to-frame motion carried over to
//! the robot, as in the paper. Where the hand is and how it is turned in
//! absolute terms does not matter: when the robot does not follow the hand
//! exactly (shared control, a clamped step, a contact), `a_h` stays "what
//! the operator just did" instead of becoming "go back to where my hand
//! is". The operator closes the loop by watching the robot.
//!
//! Orientation was once mapped absolutely (the TCP turned to the hand's
//! orientation, [`OrientationMapping::Absolute`], still selectable): then
//! every turn the agent added came back in the next `a_h` as a catch-up
//! turn no demonstration holds, the assist turned it into joint deltas
//! that wandered further, and the gap grew through the episode (issue 32).
//!
//! The grip stays absolute: the gripper's target opening follows hand
//! closure (as a bounded step from the measured width), a state the
//! operator holds, closed like the hand.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};
use shared_types::OperatorInput;
use teleop_kinematics::fk::forward_kinematics;
use teleop_kinematics::ik::{IkConfig, IkSolver};
use teleop_kinematics::panda::{DOF, GRIPPER_MAX_WIDTH};

use crate::clutch::Clutch;
pub use crate::clutch::{CLUTCH_JUMP, CLUTCH_TURN_JUMP};
use crate::safety::SafetyLimits;
use crate::{ACTION_DIM, MeasuredArm};

/// How the hand's orientation becomes the TCP's (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OrientationMapping {
    /// The TCP turns by the hand's turn since the previous tick.
    #[default]
    Relative,
    /// The TCP turns to the hand's orientation.
    Absolute,
}

impl OrientationMapping {
    /// Whether the hand's turns matter (relative), so the clutch tracks them.
    pub(crate) fn tracks_turns(self) -> bool {
        self == Self::Relative
    }

    /// The TCP target orientation from the measured one, the hand's
    /// orientation and its turn since the previous tick.
    pub(crate) fn target(
        self,
        measured: UnitQuaternion<f64>,
        hand: UnitQuaternion<f64>,
        turn: UnitQuaternion<f64>,
    ) -> UnitQuaternion<f64> {
        match self {
            Self::Relative => turn * measured,
            Self::Absolute => hand,
        }
    }
}

/// Maps the tracker's wrist frame to the robot's base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Retargeting {
    /// Scale of hand motion to robot motion (1: one to one).
    pub position_scale: f64,
    /// Tracker origin in the robot base frame (m).
    pub position_offset: [f64; 3],
    /// How the hand's orientation reaches the TCP.
    pub orientation: OrientationMapping,
}

impl Default for Retargeting {
    /// Identity: the surrogate operator already works in the base frame;
    /// orientation relative.
    fn default() -> Self {
        Self {
            position_scale: 1.0,
            position_offset: [0.0; 3],
            orientation: OrientationMapping::Relative,
        }
    }
}

impl Retargeting {
    /// The wrist pose of `input` in the robot's base frame, or None when
    /// the pose is not finite or its quaternion is degenerate.
    pub fn target(&self, input: &OperatorInput) -> Option<Isometry3<f64>> {
        let p = input.wrist_position.map(f64::from);
        let q = input.wrist_orientation.map(f64::from);
        if !p.iter().chain(q.iter()).all(|v| v.is_finite()) {
            return None;
        }
        let quat = Quaternion::new(q[3], q[0], q[1], q[2]);
        if quat.norm() < 1e-6 {
            return None;
        }
        let s = self.position_scale;
        let o = self.position_offset;
        let translation = Translation3::new(o[0] + s * p[0], o[1] + s * p[1], o[2] + s * p[2]);
        Some(Isometry3::from_parts(
            translation,
            UnitQuaternion::from_quaternion(quat),
        ))
    }
}

/// The human action of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanActionOutput {
    /// `a_h`: 7 joint deltas (rad) then the gripper width delta (m).
    pub action: [f32; ACTION_DIM],
    /// Whether the IK met its tolerance.
    pub converged: bool,
    /// False when the input was invalid (not tracked, not finite): the
    /// action is then zero.
    pub valid: bool,
}

/// Operator input -> `a_h`, relative to the hand pose of the previous input
/// (see the module docs). Keeps that pose between calls: feed it every
/// input of a run, in order.
#[derive(Debug, Clone)]
pub struct HumanActionSolver {
    retargeting: Retargeting,
    ik: IkSolver,
    limits: SafetyLimits,
    clutch: Clutch,
}

impl HumanActionSolver {
    /// A solver with the default IK settings.
    pub fn new(retargeting: Retargeting, limits: SafetyLimits) -> Self {
        Self {
            retargeting,
            ik: IkSolver::new(IkConfig::default()),
            limits,
            clutch: Clutch::default(),
        }
    }

    /// Forgets the previous hand pose: the next input moves nothing, the
    /// ones after it move the robot by the hand's motion from there.
    pub fn declutch(&mut self) {
        self.clutch.release();
    }

    /// `a_h` for `input` from the measured state `arm`: the joint deltas
    /// that move and turn the measured TCP by the hand's motion since the
    /// previous input (or to its orientation, [`OrientationMapping::Absolute`]),
    /// and the width delta to the grip's target opening, each
    /// limited to what one tick may move. An invalid input (untracked, not
    /// finite) or a non-finite arm gives no action and declutches.
    pub fn solve(&mut self, arm: &MeasuredArm, input: &OperatorInput) -> HumanActionOutput {
        let invalid = HumanActionOutput {
            action: [0.0; ACTION_DIM],
            converged: false,
            valid: false,
        };
        if input.valid == 0 || !input.grip.is_finite() || !arm.q.iter().all(|v| v.is_finite()) {
            self.declutch();
            return invalid;
        }
        let Some(hand) = self.retargeting.target(input) else {
            self.declutch();
            return invalid;
        };
        let seed: [f64; DOF] = arm.q.map(f64::from);
        let motion = self.clutch.motion(
            input.episode,
            input.tick,
            hand.translation.vector,
            self.retargeting
                .orientation
                .tracks_turns()
                .then_some(hand.rotation),
        );
        let tcp = forward_kinematics(&seed);
        let rotation =
            self.retargeting
                .orientation
                .target(tcp.rotation, hand.rotation, motion.rotation);
        let target = Isometry3::from_parts(
            Translation3::from(tcp.translation.vector + motion.translation),
            rotation,
        );
        let solution = self.ik.solve(&target, &seed);
        let mut action = [0.0f32; ACTION_DIM];
        for i in 0..DOF {
            let step = self.limits.max_joint_step[i];
            action[i] = ((solution.q[i] - seed[i]) as f32).clamp(-step, step);
        }
        let grip = input.grip.clamp(0.0, 1.0);
        let width_target = (1.0 - grip) * GRIPPER_MAX_WIDTH as f32;
        let g = self.limits.max_gripper_step;
        action[DOF] = (width_target - arm.gripper_width).clamp(-g, g);
        HumanActionOutput {
            action,
            converged: solution.converged,
            valid: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use teleop_kinematics::fk::forward_kinematics;
    use teleop_kinematics::panda::HOME;

    fn input_at(pose: &Isometry3<f64>, grip: f32) -> OperatorInput {
        let t = pose.translation.vector;
        let q = pose.rotation.into_inner();
        OperatorInput {
            wrist_position: [t.x as f32, t.y as f32, t.z as f32],
            wrist_orientation: [q.i as f32, q.j as f32, q.k as f32, q.w as f32],
            grip,
            valid: 1,
            ..OperatorInput::default()
        }
    }

    fn home_arm() -> MeasuredArm {
        MeasuredArm {
            q: HOME.map(|v| v as f32),
            gripper_width: 0.08,
        }
    }

    fn solver() -> HumanActionSolver {
        HumanActionSolver::new(
            Retargeting::default(),
            SafetyLimits::for_period(0.1, 0.5, 0.1),
        )
    }

    /// The TCP pose after applying the joint part of `action` at HOME.
    fn reached(action: &[f32; ACTION_DIM]) -> Isometry3<f64> {
        let mut q = HOME;
        for (qi, a) in q.iter_mut().zip(action) {
            *qi += f64::from(*a);
        }
        forward_kinematics(&q)
    }

    /// A hand position far from the TCP (its orientation the TCP's): the
    /// mapping must not care.
    fn away_from_the_tcp() -> Isometry3<f64> {
        let mut pose = forward_kinematics(&HOME);
        pose.translation.vector += Vector3::new(0.12, -0.2, -0.1);
        pose
    }

    #[test]
    fn holding_the_hand_still_gives_a_zero_action_wherever_it_is() {
        let mut solver = solver();
        let hand = input_at(&away_from_the_tcp(), 0.0);
        for _ in 0..3 {
            let out = solver.solve(&home_arm(), &hand);
            assert!(out.valid && out.converged);
            assert!(
                out.action.iter().all(|a| a.abs() < 1e-3),
                "{:?}",
                out.action
            );
        }
    }

    #[test]
    fn the_tcp_moves_by_the_hands_motion_not_to_the_hand() {
        let limits = SafetyLimits::for_period(0.1, 0.5, 0.1);
        let mut solver = HumanActionSolver::new(Retargeting::default(), limits);
        let start = away_from_the_tcp();
        solver.solve(&home_arm(), &input_at(&start, 0.0));
        let mut moved = start;
        moved.translation.vector += Vector3::new(0.01, 0.0, -0.02);
        let out = solver.solve(
            &home_arm(),
            &OperatorInput {
                tick: 1,
                ..input_at(&moved, 1.0)
            },
        );
        let tcp = forward_kinematics(&HOME);
        let reached = reached(&out.action);
        let expected = tcp.translation.vector + Vector3::new(0.01, 0.0, -0.02);
        assert!(
            (reached.translation.vector - expected).norm() < 2e-3,
            "{reached:?}"
        );
        assert!(reached.rotation.angle_to(&tcp.rotation) < 1e-3);
        // Closing the hand closes the gripper at most one step per tick.
        assert!((out.action[DOF] + limits.max_gripper_step).abs() < 1e-6);
    }

    #[test]
    fn the_tcp_turns_by_the_hands_turn_not_to_its_orientation() {
        let mut solver = solver();
        let tcp = forward_kinematics(&HOME);
        // The hand held at an orientation far from the TCP's: nothing turns.
        let mut hand = away_from_the_tcp();
        hand.rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.4) * hand.rotation;
        for tick in 0..2 {
            let out = solver.solve(
                &home_arm(),
                &OperatorInput {
                    tick,
                    ..input_at(&hand, 0.0)
                },
            );
            assert!(out.valid && out.action.iter().all(|a| a.abs() < 1e-3));
        }
        // Turned by 0.03 rad about z: the TCP turns by that, from where it is.
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.03);
        hand.rotation = turn * hand.rotation;
        let out = solver.solve(
            &home_arm(),
            &OperatorInput {
                tick: 2,
                ..input_at(&hand, 0.0)
            },
        );
        let reached = reached(&out.action);
        assert!(reached.rotation.angle_to(&(turn * tcp.rotation)) < 2e-3);
        assert!((reached.translation.vector - tcp.translation.vector).norm() < 2e-3);
        // A turn of more than CLUTCH_TURN_JUMP in one tick is a tracking
        // jump: it re-clutches instead of turning the robot.
        hand.rotation = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.6) * hand.rotation;
        let out = solver.solve(
            &home_arm(),
            &OperatorInput {
                tick: 3,
                ..input_at(&hand, 0.0)
            },
        );
        assert!(out.valid && out.action.iter().all(|a| a.abs() < 1e-3));
    }

    #[test]
    fn absolute_orientation_turns_the_tcp_to_the_hands_orientation() {
        let retargeting = Retargeting {
            orientation: OrientationMapping::Absolute,
            ..Retargeting::default()
        };
        let mut solver =
            HumanActionSolver::new(retargeting, SafetyLimits::for_period(0.1, 0.5, 0.1));
        let start = away_from_the_tcp();
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.03);
        let turned = Isometry3::from_parts(start.translation, turn * start.rotation);
        // Already on the first input, and again on the next one with the
        // hand held still (the robot did not turn).
        for _ in 0..2 {
            let out = solver.solve(&home_arm(), &input_at(&turned, 0.0));
            let tcp = forward_kinematics(&HOME);
            let reached = reached(&out.action);
            assert!(reached.rotation.angle_to(&(turn * tcp.rotation)) < 2e-3);
            assert!((reached.translation.vector - tcp.translation.vector).norm() < 2e-3);
        }
    }

    #[test]
    fn a_new_episode_or_a_tracking_jump_moves_nothing() {
        let mut solver = solver();
        let start = away_from_the_tcp();
        solver.solve(&home_arm(), &input_at(&start, 0.0));
        let mut moved = start;
        moved.translation.vector.z -= 0.02;
        let mut next = input_at(&moved, 0.0);
        (next.episode, next.tick) = (1, 1);
        let out = solver.solve(&home_arm(), &next);
        assert!(out.valid && out.action.iter().all(|a| a.abs() < 1e-3));
        let mut jumped = moved;
        jumped.translation.vector.x += 1.5 * CLUTCH_JUMP;
        let mut jump = input_at(&jumped, 0.0);
        (jump.episode, jump.tick) = (1, 2);
        let out = solver.solve(&home_arm(), &jump);
        assert!(out.valid && out.action.iter().all(|a| a.abs() < 1e-3));
    }

    #[test]
    fn a_tick_gap_re_clutches_and_consecutive_ticks_move() {
        let mut solver = solver();
        let start = away_from_the_tcp();
        let step = |pose: &Isometry3<f64>, tick| OperatorInput {
            tick,
            ..input_at(pose, 0.0)
        };
        solver.solve(&home_arm(), &step(&start, 10));
        let mut moved = start;
        moved.translation.vector.z -= 0.02;
        // Tick 12 after tick 10 (a restarted operator, a missed tick): its
        // hand may have started elsewhere, so nothing moves.
        let out = solver.solve(&home_arm(), &step(&moved, 12));
        assert!(out.valid && out.action.iter().all(|a| a.abs() < 1e-3));
        moved.translation.vector.z -= 0.02;
        let out = solver.solve(&home_arm(), &step(&moved, 13));
        assert!(
            out.action.iter().any(|a| a.abs() > 1e-3),
            "{:?}",
            out.action
        );
    }

    #[test]
    fn an_untracked_or_non_finite_hand_gives_no_action_and_declutches() {
        let mut solver = solver();
        let pose = forward_kinematics(&HOME);
        let mut input = input_at(&pose, 0.0);
        assert!(solver.solve(&home_arm(), &input).valid);
        input.valid = 0;
        assert!(!solver.solve(&home_arm(), &input).valid);
        input.valid = 1;
        input.wrist_position[1] = f32::NAN;
        let out = solver.solve(&home_arm(), &input);
        assert!(!out.valid && out.action == [0.0; ACTION_DIM]);
        input.wrist_position[1] = 0.0;
        input.wrist_orientation = [0.0; 4];
        assert!(!solver.solve(&home_arm(), &input).valid);
        // Tracked again, somewhere else: the first input re-clutches.
        let mut elsewhere = pose;
        elsewhere.translation.vector.z -= 0.05;
        let out = solver.solve(&home_arm(), &input_at(&elsewhere, 0.0));
        assert!(out.valid && out.action.iter().all(|a| a.abs() < 1e-3));
    }
}
