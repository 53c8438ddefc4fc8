//! The last check before a command leaves ik-blend: non-finite values are
//! rejected, each joint moves at most its per-tick step, and the commanded
//! setpoint stays inside the joint limits. The driver enforces the same
//! limits again on its side.

use shared_types::Command;
use teleop_kinematics::panda::{DOF, Q_MAX, Q_MIN, QD_MAX};

use crate::ACTION_DIM;

/// Per-tick limits of the command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits {
    /// Largest joint change per tick (rad).
    pub max_joint_step: [f32; DOF],
    /// Largest gripper width change per tick (m).
    pub max_gripper_step: f32,
}

impl SafetyLimits {
    /// Limits for ticks of `period_s`: each joint may move
    /// `velocity_fraction` of its velocity limit, the gripper `gripper_speed`.
    pub fn for_period(period_s: f64, velocity_fraction: f64, gripper_speed: f64) -> Self {
        Self {
            max_joint_step: QD_MAX.map(|v| (v * velocity_fraction * period_s) as f32),
            max_gripper_step: (gripper_speed * period_s) as f32,
        }
    }

    /// Makes `action` safe at the measured joints `q`.
    pub fn apply(
        &self,
        q: &[f32; DOF],
        mut action: [f32; ACTION_DIM],
        counters: &mut SafetyCounters,
    ) -> SafeAction {
        if !action.iter().chain(q.iter()).all(|v| v.is_finite()) {
            counters.non_finite_rejected += 1;
            return SafeAction {
                action: [0.0; ACTION_DIM],
                flags: Command::FLAG_NON_FINITE,
                rejected: true,
            };
        }
        let mut clamped = false;
        for i in 0..DOF {
            let v = joint_step(
                q[i],
                action[i],
                (Q_MIN[i] as f32, Q_MAX[i] as f32),
                self.max_joint_step[i],
            );
            clamped |= v != action[i];
            action[i] = v;
        }
        let g = self.max_gripper_step;
        let v = action[DOF].clamp(-g, g);
        clamped |= v != action[DOF];
        action[DOF] = v;
        if clamped {
            counters.clamped += 1;
        }
        SafeAction {
            action,
            flags: if clamped { Command::FLAG_CLAMPED } else { 0 },
            rejected: false,
        }
    }
}

/// The change `wanted` of a joint at `q` limited to `step` and to the
/// range `(min, max)`. A joint more than a step past a limit may only move
/// back toward it, and no faster than a step.
pub(crate) fn joint_step(q: f32, wanted: f32, (min, max): (f32, f32), step: f32) -> f32 {
    let lo = (min - q).max(-step);
    let hi = (max - q).min(step);
    // Below the lower limit `lo` is positive, above the upper one `hi` is
    // below -step.
    let (lo, hi) = if lo > hi {
        if lo > 0.0 { (0.0, step) } else { (-step, 0.0) }
    } else {
        (lo, hi)
    };
    // max/min, not clamp: a NaN or negative step must not panic.
    wanted.max(lo).min(hi)
}

/// A command after the safety limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeAction {
    /// The action to send (zero when rejected).
    pub action: [f32; ACTION_DIM],
    /// `Command::FLAG_*` bits.
    pub flags: u32,
    /// The action was not finite and was replaced by zero.
    pub rejected: bool,
}

/// How often each safety rule acted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SafetyCounters {
    /// Commands rejected for a NaN or infinity.
    pub non_finite_rejected: u64,
    /// Commands clamped by a step or joint limit.
    pub clamped: u64,
    /// Ticks that fell back to `a_h` because the assist reply was missing,
    /// late or invalid.
    pub assist_fallbacks: u64,
    /// Ticks whose operator input had no matching observation.
    pub stale_inputs: u64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_kinematics::panda::HOME;

    fn limits() -> SafetyLimits {
        SafetyLimits::for_period(0.1, 0.5, 0.1)
    }

    #[test]
    fn a_joint_far_past_a_limit_moves_back_no_faster_than_a_step() {
        // Found by the fuzzer: a measured joint far outside its range (as a
        // hostile observation may claim) let the way back be any length.
        let l = limits();
        let mut counters = SafetyCounters::default();
        for (q0, wanted, expected) in [
            (-1e30, 0.5, l.max_joint_step[0]),
            (-1e30, -0.5, 0.0),
            (1e30, -0.5, -l.max_joint_step[0]),
            (1e30, 0.5, 0.0),
        ] {
            let mut q = HOME.map(|v| v as f32);
            q[0] = q0;
            let mut action = [0.0; ACTION_DIM];
            action[0] = wanted;
            let safe = l.apply(&q, action, &mut counters);
            assert_eq!(safe.action[0], expected, "q {q0}, wanted {wanted}");
        }
    }

    #[test]
    fn nan_and_infinity_are_rejected_and_counted() {
        let mut c = SafetyCounters::default();
        let q = HOME.map(|v| v as f32);
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut a = [0.0; ACTION_DIM];
            a[2] = bad;
            let s = limits().apply(&q, a, &mut c);
            assert!(s.rejected && s.action == [0.0; ACTION_DIM]);
            assert_eq!(s.flags, Command::FLAG_NON_FINITE);
        }
        assert_eq!(c.non_finite_rejected, 3);
    }

    #[test]
    fn steps_are_clamped_to_the_per_tick_limit() {
        let mut c = SafetyCounters::default();
        let q = HOME.map(|v| v as f32);
        let s = limits().apply(&q, [1.0; ACTION_DIM], &mut c);
        for i in 0..DOF {
            assert!((s.action[i] - limits().max_joint_step[i]).abs() < 1e-6);
        }
        assert!((s.action[DOF] - 0.01).abs() < 1e-6);
        assert_eq!((s.flags, c.clamped), (Command::FLAG_CLAMPED, 1));
    }

    #[test]
    fn setpoints_stay_inside_the_joint_limits() {
        let mut c = SafetyCounters::default();
        let mut q = HOME.map(|v| v as f32);
        q[3] = Q_MAX[3] as f32 - 0.01; // 1 cm of travel left on joint 4
        let s = limits().apply(&q, [0.5; ACTION_DIM], &mut c);
        assert!(q[3] + s.action[3] <= Q_MAX[3] as f32 + 1e-6);
        assert!((s.action[3] - 0.01).abs() < 1e-4);
        // Past the limit already: only motion back inside is allowed.
        q[3] = Q_MAX[3] as f32 + 0.05;
        let s = limits().apply(&q, [0.5; ACTION_DIM], &mut c);
        assert!(s.action[3] <= 0.0);
    }
}
