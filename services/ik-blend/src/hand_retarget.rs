//! Hand-tracker retargeting for the hand tasks: the operator's wrist pose
//! and fingertips (as a Leap Motion, MediaPipe or a Quest 3 report them)
//! become the 28-value human action `a_h`: 22 finger joint deltas, then
//! the wrist's translation (m) and rotation vector (rad), both in the base
//! frame (the wrist moves to `p + dp`, `exp(dw) R`).
//!
//! The wrist is mapped as the arm's TCP is ([`crate::retarget`]): relative
//! (clutched: the measured wrist moved and turned by the hand's motion
//! since the previous tick; its orientation absolute with
//! [`crate::OrientationMapping::Absolute`]). The
//! fingertips are taken relative to the operator's wrist, in the wrist's
//! frame, scaled from the operator's hand to the robot's (`hand_scale`),
//! and placed on the wrist target; the hand IK
//! ([`teleop_kinematics::hand`]) solves the finger joints for them from
//! the measured ones. The operator's wrist frame follows the robot palm's
//! convention: z along the fingers, x toward the thumb, the palm facing -y.

use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use shared_types::OperatorInput;
use teleop_kinematics::hand::{FINGER_JOINTS, HandIkConfig, HandTargets, solve_hand};

use crate::clutch::Clutch;
use crate::hand_safety::{HAND_ACTION_DIM, HandLimits, clamp_norm};
use crate::retarget::Retargeting;

/// What the robot hand measured: the wrist (floating base) pose and the
/// finger joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredHand {
    /// The wrist in the base frame.
    pub wrist: Isometry3<f64>,
    /// The 22 finger joints (rad).
    pub q: [f64; FINGER_JOINTS],
}

/// The hand's human action of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandActionOutput {
    /// `a_h` (see the module docs), within the per-tick limits.
    pub action: [f32; HAND_ACTION_DIM],
    /// Whether every fingertip met the IK's tolerance.
    pub converged: bool,
    /// False when the input was invalid (not tracked, not finite): the
    /// action is then zero.
    pub valid: bool,
}

/// Operator input -> the hand's `a_h`. Keeps the clutch between calls:
/// feed it every input of a run, in order.
#[derive(Debug, Clone)]
pub struct HandActionSolver {
    retargeting: Retargeting,
    hand_scale: f64,
    ik: HandIkConfig,
    limits: HandLimits,
    clutch: Clutch,
    /// The last tick's IK solution (episode, tick, joints): the next
    /// solve starts from it.
    warm: Option<(u64, u64, [f64; FINGER_JOINTS])>,
}

impl HandActionSolver {
    /// A solver mapping the wrist with `retargeting`, the operator's hand
    /// to the robot's with `hand_scale` (1: the same size; the Shadow-like
    /// hand is human-sized), each tick within `limits`.
    pub fn new(retargeting: Retargeting, hand_scale: f64, limits: HandLimits) -> Self {
        Self {
            retargeting,
            hand_scale,
            ik: HandIkConfig::default(),
            limits,
            clutch: Clutch::default(),
            warm: None,
        }
    }

    /// Forgets the previous wrist position (see [`crate::retarget`]).
    pub fn declutch(&mut self) {
        self.clutch.release();
        self.warm = None;
    }

    /// `a_h` for `input` from the measured `hand`. An invalid input
    /// (untracked, not finite, a degenerate orientation) or a non-finite
    /// measurement gives no action and declutches.
    pub fn solve(&mut self, hand: &MeasuredHand, input: &OperatorInput) -> HandActionOutput {
        let invalid = HandActionOutput {
            action: [0.0; HAND_ACTION_DIM],
            converged: false,
            valid: false,
        };
        let measured_ok = hand.q.iter().all(|v| v.is_finite())
            && hand.wrist.translation.vector.iter().all(|v| v.is_finite())
            && hand.wrist.rotation.coords.iter().all(|v| v.is_finite());
        let tips_ok = input.fingertips.iter().all(|v| v.is_finite());
        let operator = self.retargeting.target(input).filter(|_| tips_ok);
        let (Some(operator), true, true) = (operator, input.valid != 0, measured_ok) else {
            self.declutch();
            return invalid;
        };
        let motion = self.clutch.motion(
            input.episode,
            input.tick,
            operator.translation.vector,
            self.retargeting
                .orientation
                .tracks_turns()
                .then_some(operator.rotation),
        );
        let rotation = self.retargeting.orientation.target(
            hand.wrist.rotation,
            operator.rotation,
            motion.rotation,
        );
        let wrist = Isometry3::from_parts(
            Translation3::from(hand.wrist.translation.vector + motion.translation),
            rotation,
        );
        let targets = HandTargets {
            wrist,
            tips: self.tip_targets(input, &wrist),
        };
        // Start from the last tick's solution, not the measured joints: a
        // finger blocked by the object is not where the operator's is, and
        // solving from there let the redundant joints (abduction, the
        // thumb) swing from tick to tick and shove the object.
        let start = match self.warm {
            Some((episode, tick, q)) if episode == input.episode && input.tick == tick + 1 => q,
            _ => hand.q,
        };
        let solution = solve_hand(&targets, &start, &self.ik);
        self.warm = Some((input.episode, input.tick, solution.q));
        let mut action = [0.0f32; HAND_ACTION_DIM];
        for (i, a) in action[..FINGER_JOINTS].iter_mut().enumerate() {
            let step = self.limits.max_joint_step;
            *a = ((solution.q[i] - hand.q[i]) as f32).max(-step).min(step);
        }
        let w = FINGER_JOINTS;
        let dp = wrist.translation.vector - hand.wrist.translation.vector;
        let dw = (wrist.rotation * hand.wrist.rotation.inverse()).scaled_axis();
        for k in 0..3 {
            action[w + k] = dp[k] as f32;
            action[w + 3 + k] = dw[k] as f32;
        }
        clamp_norm(&mut action[w..w + 3], self.limits.max_wrist_step);
        clamp_norm(&mut action[w + 3..w + 6], self.limits.max_wrist_turn);
        HandActionOutput {
            action,
            converged: solution.converged(self.ik.tolerance),
            valid: true,
        }
    }

    /// The robot fingertip targets for `input` with the robot's wrist at
    /// `wrist`: each operator fingertip in the operator's wrist frame,
    /// scaled, placed on the robot's wrist.
    fn tip_targets(&self, input: &OperatorInput, wrist: &Isometry3<f64>) -> [Point3<f64>; 5] {
        let w = input.wrist_position.map(f64::from);
        let operator_wrist = Vector3::new(w[0], w[1], w[2]);
        let to_hand = self
            .retargeting
            .target(input)
            .map(|t| t.rotation.inverse())
            .unwrap_or_default();
        core::array::from_fn(|f| {
            let t = &input.fingertips[3 * f..3 * f + 3];
            let tip = Vector3::new(f64::from(t[0]), f64::from(t[1]), f64::from(t[2]));
            let local = to_hand * (tip - operator_wrist) * self.hand_scale;
            wrist * Point3::from(local)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;
    use teleop_kinematics::hand::{couple, fingertips};

    /// A tracker frame: the operator's wrist at `wrist` with the fingers
    /// of the robot model at `q` (so the targets are reachable).
    fn input_for(wrist: &Isometry3<f64>, q: &[f64; FINGER_JOINTS], tick: u64) -> OperatorInput {
        let t = wrist.translation.vector;
        let r = wrist.rotation.into_inner();
        let mut tips = [0.0f32; 15];
        for (f, p) in fingertips(wrist, q).iter().enumerate() {
            for k in 0..3 {
                tips[3 * f + k] = p[k] as f32;
            }
        }
        OperatorInput {
            tick,
            wrist_position: [t.x as f32, t.y as f32, t.z as f32],
            wrist_orientation: [r.i as f32, r.j as f32, r.k as f32, r.w as f32],
            fingertips: tips,
            valid: 1,
            ..OperatorInput::default()
        }
    }

    fn robot_at() -> MeasuredHand {
        MeasuredHand {
            wrist: Isometry3::from_parts(
                Translation3::new(0.5, 0.0, 0.3),
                UnitQuaternion::from_euler_angles(0.2, 0.1, -0.4),
            ),
            q: [0.0; FINGER_JOINTS],
        }
    }

    fn solver() -> HandActionSolver {
        HandActionSolver::new(
            Retargeting::default(),
            1.0,
            HandLimits::default_for_period(0.1),
        )
    }

    fn bent() -> [f64; FINGER_JOINTS] {
        let mut q = [0.15; FINGER_JOINTS];
        couple(&mut q);
        q
    }

    #[test]
    fn the_fingers_follow_the_operators_fingers_wherever_the_operator_is() {
        // The operator's hand is somewhere else and turned as the robot's
        // is: only the fingers' shape relative to the wrist counts.
        let mut s = solver();
        let robot = robot_at();
        let mut operator = robot.wrist;
        operator.translation.vector += Vector3::new(-0.3, 0.2, 0.1);
        let out = s.solve(&robot, &input_for(&operator, &bent(), 0));
        assert!(out.valid && out.converged);
        // The thumb and the little finger have more joints than their tip
        // needs: compare where the tips end up, not the joints.
        let q: [f64; FINGER_JOINTS] =
            core::array::from_fn(|i| robot.q[i] + f64::from(out.action[i]));
        let reached = fingertips(&robot.wrist, &q);
        let wanted = fingertips(&robot.wrist, &bent());
        for (r, w) in reached.iter().zip(&wanted) {
            assert!((r - w).norm() < 1e-3, "{r} vs {w}");
        }
        // Same orientation, first tick: the wrist does not move.
        assert!(out.action[FINGER_JOINTS..].iter().all(|v| v.abs() < 1e-6));
    }

    #[test]
    fn the_wrist_moves_and_turns_by_the_operators_motion() {
        let mut s = solver();
        let robot = robot_at();
        let q = [0.0; FINGER_JOINTS];
        let mut operator = robot.wrist;
        operator.translation.vector += Vector3::new(0.4, 0.0, 0.0);
        s.solve(&robot, &input_for(&operator, &q, 0));
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.05);
        let moved = Isometry3::from_parts(
            Translation3::from(operator.translation.vector + Vector3::new(0.0, 0.01, -0.02)),
            turn * operator.rotation,
        );
        let out = s.solve(&robot, &input_for(&moved, &q, 1));
        let w = &out.action[FINGER_JOINTS..];
        assert!((w[0]).abs() < 1e-6 && (w[1] - 0.01).abs() < 1e-6 && (w[2] + 0.02).abs() < 1e-6);
        assert!((w[5] - 0.05).abs() < 1e-5 && w[3].abs() < 1e-5 && w[4].abs() < 1e-5);
        // The fingers keep their (open) shape on the turned wrist.
        assert!(out.action[..FINGER_JOINTS].iter().all(|v| v.abs() < 1e-3));
    }

    #[test]
    fn a_bigger_operator_hand_is_scaled_to_the_robots() {
        // An operator hand 20% larger than the robot's with its fingers
        // bent as `bent()`: scaled by 1 / 1.2 the robot reaches the shape.
        let robot = robot_at();
        let mut input = input_for(&robot.wrist, &bent(), 0);
        let w = Vector3::new(0.5f32, 0.0, 0.3);
        for tip in input.fingertips.chunks_mut(3) {
            for k in 0..3 {
                tip[k] = w[k] + 1.2 * (tip[k] - w[k]);
            }
        }
        let limits = HandLimits::default_for_period(0.1);
        let mut scaled = HandActionSolver::new(Retargeting::default(), 1.0 / 1.2, limits);
        let out = scaled.solve(&robot, &input);
        assert!(out.converged, "{:?}", out.action);
        let mut unscaled = solver();
        assert!(!unscaled.solve(&robot, &input).converged);
    }

    #[test]
    fn steps_are_limited_per_tick() {
        let mut s = solver();
        let robot = robot_at();
        let mut q = [1.2; FINGER_JOINTS];
        couple(&mut q);
        let out = s.solve(&robot, &input_for(&robot.wrist, &q, 0));
        let step = HandLimits::default_for_period(0.1).max_joint_step;
        assert!(
            out.action[..FINGER_JOINTS]
                .iter()
                .all(|v| v.abs() <= step + 1e-6)
        );
        assert!(
            out.action[..FINGER_JOINTS]
                .iter()
                .any(|v| (v - step).abs() < 1e-6)
        );
    }

    #[test]
    fn untracked_or_non_finite_input_gives_no_action() {
        let mut s = solver();
        let robot = robot_at();
        let mut input = input_for(&robot.wrist, &bent(), 0);
        input.fingertips[7] = f32::NAN;
        assert!(!s.solve(&robot, &input).valid);
        let mut input = input_for(&robot.wrist, &bent(), 1);
        input.valid = 0;
        assert!(!s.solve(&robot, &input).valid);
        let mut broken = robot;
        broken.q[4] = f64::NAN;
        let out = s.solve(&broken, &input_for(&robot.wrist, &bent(), 2));
        assert!(!out.valid && out.action == [0.0; HAND_ACTION_DIM]);
    }
}
