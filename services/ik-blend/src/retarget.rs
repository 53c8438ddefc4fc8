//! Retargeting: the operator's wrist pose drives the TCP target, hand
//! closure drives the gripper, as in the seed's real-robot setup. The IK
//! turns the target into joint deltas: the human action `a_h`.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use shared_types::OperatorInput;
use teleop_kinematics::ik::{IkConfig, IkSolver};
use teleop_kinematics::panda::{DOF, GRIPPER_MAX_WIDTH};

use crate::safety::SafetyLimits;
use crate::{ACTION_DIM, MeasuredArm};

/// Maps the tracker's wrist frame to the robot's base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Retargeting {
    /// Scale of hand motion to robot motion (1: one to one).
    pub position_scale: f64,
    /// Tracker origin in the robot base frame (m).
    pub position_offset: [f64; 3],
}

impl Default for Retargeting {
    /// Identity: the surrogate operator already works in the base frame.
    fn default() -> Self {
        Self {
            position_scale: 1.0,
            position_offset: [0.0; 3],
        }
    }
}

impl Retargeting {
    /// The TCP target for a wrist pose, or None when the pose is not finite
    /// or its quaternion is degenerate.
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

/// Operator input -> `a_h`.
#[derive(Debug, Clone)]
pub struct HumanActionSolver {
    retargeting: Retargeting,
    ik: IkSolver,
    limits: SafetyLimits,
}

impl HumanActionSolver {
    /// A solver with the default IK settings.
    pub fn new(retargeting: Retargeting, limits: SafetyLimits) -> Self {
        Self {
            retargeting,
            ik: IkSolver::new(IkConfig::default()),
            limits,
        }
    }

    /// `a_h` for `input` from the measured state `arm`: the joint deltas to
    /// the IK solution and the width delta to the grip's target opening,
    /// each limited to what one tick may move.
    pub fn solve(&self, arm: &MeasuredArm, input: &OperatorInput) -> HumanActionOutput {
        let invalid = HumanActionOutput {
            action: [0.0; ACTION_DIM],
            converged: false,
            valid: false,
        };
        if input.valid == 0 || !input.grip.is_finite() || !arm.q.iter().all(|v| v.is_finite()) {
            return invalid;
        }
        let Some(target) = self.retargeting.target(input) else {
            return invalid;
        };
        let seed: [f64; DOF] = arm.q.map(f64::from);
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

    #[test]
    fn holding_the_hand_still_gives_a_zero_action() {
        let solver = HumanActionSolver::new(
            Retargeting::default(),
            SafetyLimits::for_period(0.1, 0.5, 0.1),
        );
        let out = solver.solve(&home_arm(), &input_at(&forward_kinematics(&HOME), 0.0));
        assert!(out.valid && out.converged);
        assert!(
            out.action.iter().all(|a| a.abs() < 1e-3),
            "{:?}",
            out.action
        );
    }

    #[test]
    fn moving_the_hand_moves_the_tcp_toward_it() {
        let limits = SafetyLimits::for_period(0.1, 0.5, 0.1);
        let solver = HumanActionSolver::new(Retargeting::default(), limits);
        let mut target = forward_kinematics(&HOME);
        target.translation.vector.z -= 0.02;
        let out = solver.solve(&home_arm(), &input_at(&target, 1.0));
        let mut q = HOME;
        for (qi, a) in q.iter_mut().zip(out.action) {
            *qi += f64::from(a);
        }
        let reached = forward_kinematics(&q).translation.vector;
        assert!(
            (reached - target.translation.vector).norm() < 2e-3,
            "{reached:?}"
        );
        // Closing the hand closes the gripper at most one step per tick.
        assert!((out.action[DOF] + limits.max_gripper_step).abs() < 1e-6);
    }

    #[test]
    fn an_untracked_or_non_finite_hand_gives_no_action() {
        let solver = HumanActionSolver::new(
            Retargeting::default(),
            SafetyLimits::for_period(0.1, 0.5, 0.1),
        );
        let mut input = input_at(&forward_kinematics(&HOME), 0.0);
        input.valid = 0;
        assert!(!solver.solve(&home_arm(), &input).valid);
        input.valid = 1;
        input.wrist_position[1] = f32::NAN;
        let out = solver.solve(&home_arm(), &input);
        assert!(!out.valid && out.action == [0.0; ACTION_DIM]);
        input.wrist_position[1] = 0.0;
        input.wrist_orientation = [0.0; 4];
        assert!(!solver.solve(&home_arm(), &input).valid);
    }
}
