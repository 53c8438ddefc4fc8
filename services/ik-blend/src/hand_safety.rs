//! The safety rules of a hand command (the seed's 28 values: 22 finger
//! joint deltas, then the wrist's translation and rotation vector): a
//! non-finite value rejects it, each finger joint moves at most its
//! per-tick step and stays inside its limits, and the wrist moves and
//! turns at most its per-tick step.

use nalgebra::Vector3;
use shared_types::Command;
use teleop_kinematics::hand::{
    FINGER_JOINTS, FINGER_MAX_SPEED, WRIST_MAX_SPEED, WRIST_MAX_TURN_SPEED, q_max, q_min,
};

use crate::safety::{SafetyCounters, joint_step};

/// Values of a hand action.
pub const HAND_ACTION_DIM: usize = FINGER_JOINTS + 6;

/// Per-tick limits of a hand command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandLimits {
    /// Largest finger joint change per tick (rad).
    pub max_joint_step: f32,
    /// Largest wrist translation per tick (m).
    pub max_wrist_step: f32,
    /// Largest wrist rotation per tick (rad).
    pub max_wrist_turn: f32,
}

impl HandLimits {
    /// Limits for ticks of `period_s`: finger joints at `joint_speed`
    /// (rad/s), the wrist at `wrist_speed` (m/s) and `wrist_turn_speed`
    /// (rad/s).
    pub fn for_period(
        period_s: f64,
        joint_speed: f64,
        wrist_speed: f64,
        wrist_turn_speed: f64,
    ) -> Self {
        Self {
            max_joint_step: (joint_speed * period_s) as f32,
            max_wrist_step: (wrist_speed * period_s) as f32,
            max_wrist_turn: (wrist_turn_speed * period_s) as f32,
        }
    }

    /// The hand model's speeds (the simulated hand's own limits):
    /// fingers [`FINGER_MAX_SPEED`], the wrist [`WRIST_MAX_SPEED`] and
    /// [`WRIST_MAX_TURN_SPEED`].
    pub fn default_for_period(period_s: f64) -> Self {
        Self::for_period(
            period_s,
            FINGER_MAX_SPEED,
            WRIST_MAX_SPEED,
            WRIST_MAX_TURN_SPEED,
        )
    }

    /// Makes `action` safe at the measured finger joints `q`: `None`
    /// (counted) when anything is not finite, else the action limited and
    /// whether a limit acted (counted).
    pub fn apply(
        &self,
        q: &[f32; FINGER_JOINTS],
        action: &[f32; HAND_ACTION_DIM],
        counters: &mut SafetyCounters,
    ) -> Option<([f32; HAND_ACTION_DIM], u32)> {
        if !action.iter().chain(q).all(|v| v.is_finite()) {
            counters.non_finite_rejected += 1;
            return None;
        }
        let (lo, hi) = (q_min(), q_max());
        let mut out = *action;
        for i in 0..FINGER_JOINTS {
            let range = (lo[i] as f32, hi[i] as f32);
            out[i] = joint_step(q[i], action[i], range, self.max_joint_step);
        }
        let wrist = FINGER_JOINTS;
        clamp_norm(&mut out[wrist..wrist + 3], self.max_wrist_step);
        clamp_norm(&mut out[wrist + 3..wrist + 6], self.max_wrist_turn);
        let clamped = out != *action;
        if clamped {
            counters.clamped += 1;
        }
        Some((out, if clamped { Command::FLAG_CLAMPED } else { 0 }))
    }
}

/// Scales the 3-vector `v` down to length `max` if it is longer.
pub(crate) fn clamp_norm(v: &mut [f32], max: f32) {
    let n = Vector3::new(v[0], v[1], v[2]).norm();
    if n > max {
        let k = max / n;
        v.iter_mut().for_each(|x| *x *= k);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> HandLimits {
        HandLimits::default_for_period(0.1)
    }

    #[test]
    fn steps_limits_and_the_wrist_are_bounded() {
        let mut c = SafetyCounters::default();
        let q = [0.0f32; FINGER_JOINTS];
        let mut a = [0.0f32; HAND_ACTION_DIM];
        a[1] = 1.0; // FFJ3: more than a step
        a[2] = -0.1; // FFJ2 at its lower limit 0: may not go below
        a[22] = 1.0; // the wrist 1 m in one tick
        a[25] = 0.1; // a small turn: kept
        let (safe, flags) = limits().apply(&q, &a, &mut c).expect("finite");
        assert!((safe[1] - 0.2).abs() < 1e-6, "{}", safe[1]);
        assert_eq!(safe[2], 0.0);
        assert!((safe[22] - 0.05).abs() < 1e-6);
        assert!((safe[25] - 0.1).abs() < 1e-6);
        assert_eq!(flags, Command::FLAG_CLAMPED);
        assert_eq!(c.clamped, 1);
        // Within every limit: unchanged, no flag.
        let mut small = [0.0f32; HAND_ACTION_DIM];
        small[1] = 0.1;
        assert_eq!(limits().apply(&q, &small, &mut c), Some((small, 0)));
    }

    #[test]
    fn a_nan_anywhere_is_rejected_and_counted() {
        let mut c = SafetyCounters::default();
        let mut a = [0.0f32; HAND_ACTION_DIM];
        a[27] = f32::NAN;
        assert!(limits().apply(&[0.0; FINGER_JOINTS], &a, &mut c).is_none());
        let mut q = [0.0f32; FINGER_JOINTS];
        q[3] = f32::INFINITY;
        let a = [0.0f32; HAND_ACTION_DIM];
        assert!(limits().apply(&q, &a, &mut c).is_none());
        assert_eq!(c.non_finite_rejected, 2);
    }
}
