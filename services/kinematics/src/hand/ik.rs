//! Damped-least-squares IK of the hand over its wrist and five fingertips.
//!
//! The base is a free 6-DoF body and each fingertip depends only on the
//! base and its own finger's joints, so the 28-DoF problem separates
//! exactly: the base takes the wrist target's pose, then each finger is
//! solved on its own in the palm frame. Per finger, each iteration solves
//! `dq = J^T (J J^T + lambda^2 I)^-1 e` (3x3, on the stack) for the tip
//! error `e`, with the coupled J1 folded into J2's column (they move
//! together). `lambda^2` is a floor plus `|e|^2 / 2` (large far away or
//! out of reach, vanishing near convergence) plus a Levenberg-Marquardt
//! term that grows when a step does not reduce the error (the step is
//! then retried from the same configuration) and shrinks after each
//! accepted one; near a singularity (a straight finger asked to reach
//! further) the error term keeps the step bounded. Steps are scaled so no
//! joint moves more than `max_step`; joints are clamped into their limits
//! after every step, and one pinned on a limit and pushed further is left
//! out of that step so the others make up for it. Only error-reducing
//! steps are accepted, so the result is the best configuration seen. A
//! finger that stops short of its target is solved once more from the
//! middle of its ranges, and the better of the two kept.

use nalgebra::{Isometry3, Matrix3, Matrix3x5, Point3, Vector3, Vector5};

use super::fk::{finger_frames, jacobian_of};
use super::model::{Chain, FINGER_JOINTS, FINGERS, Finger, couple};

/// Damping floor `lambda^2` (m^2).
const LAMBDA_FLOOR_SQ: f64 = 1e-8;
/// An accepted step that lowers `|e|^2` by less than this fraction ends a
/// finger's solve (out of reach or against a limit).
const STALL_RATIO: f64 = 1e-3;
const LM_MIN: f64 = 1e-6;
const LM_MAX: f64 = 1.0;

/// Settings of [`solve_hand`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandIkConfig {
    /// Largest number of iterations per finger.
    pub max_iterations: usize,
    /// A fingertip closer than this to its target is converged (m).
    pub tolerance: f64,
    /// Largest change of any joint in one iteration (rad).
    pub max_step: f64,
}

impl Default for HandIkConfig {
    /// 20 iterations, 0.1 mm, 0.3 rad a step.
    fn default() -> Self {
        Self {
            max_iterations: 20,
            tolerance: 1e-4,
            max_step: 0.3,
        }
    }
}

/// Where the hand should be: the wrist (base) pose and the five fingertips
/// ([`FINGERS`] order), in one frame (the robot's base frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandTargets {
    /// The wrist.
    pub wrist: Isometry3<f64>,
    /// The fingertips.
    pub tips: [Point3<f64>; 5],
}

/// The result of [`solve_hand`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandIkSolution {
    /// The base pose (the wrist target's).
    pub base: Isometry3<f64>,
    /// The finger joints, within limits and coupled.
    pub q: [f64; FINGER_JOINTS],
    /// Each fingertip's remaining distance to its target (m).
    pub tip_errors: [f64; 5],
    /// Iterations of all fingers together.
    pub iterations: usize,
}

impl HandIkSolution {
    /// Whether every fingertip is within `tolerance` of its target.
    pub fn converged(&self, tolerance: f64) -> bool {
        self.tip_errors.iter().all(|&e| e <= tolerance)
    }
}

/// Solves for `targets` starting from the finger joints `q_start` (the
/// measured ones: each finger moves as little as it can). Non-finite
/// targets leave that finger where it starts (its error is then NaN).
pub fn solve_hand(
    targets: &HandTargets,
    q_start: &[f64; FINGER_JOINTS],
    config: &HandIkConfig,
) -> HandIkSolution {
    let mut q = *q_start;
    couple(&mut q);
    let base = targets.wrist;
    let to_palm = base.inverse();
    let mut tip_errors = [0.0; 5];
    let mut iterations = 0;
    for (f, finger) in FINGERS.into_iter().enumerate() {
        let target = to_palm * targets.tips[f];
        let (mut err, n) = solve_finger(finger, &target, &mut q, config);
        iterations += n;
        if err > config.tolerance {
            // Stuck (a limit, or the other branch of a bent finger): once
            // more from the middle of the finger's ranges, keeping the
            // better.
            let mut again = q;
            let chain = finger.chain();
            for (k, j) in chain.joints[..chain.len].iter().enumerate() {
                again[chain.first + k] = 0.5 * (j.min + j.max);
            }
            couple(&mut again);
            let (e2, n2) = solve_finger(finger, &target, &mut again, config);
            iterations += n2;
            if e2 < err {
                err = e2;
                q = again;
            }
        }
        tip_errors[f] = err;
    }
    HandIkSolution {
        base,
        q,
        tip_errors,
        iterations,
    }
}

/// The palm-frame tip error of `finger` at `q`.
fn tip_error(finger: Finger, target: &Point3<f64>, q: &[f64; FINGER_JOINTS]) -> Vector3<f64> {
    target - finger_frames(&Isometry3::identity(), finger, q).tip
}

/// Solves one finger toward the palm-frame `target` in place; returns its
/// final distance and the iterations taken.
fn solve_finger(
    finger: Finger,
    target: &Point3<f64>,
    q: &mut [f64; FINGER_JOINTS],
    config: &HandIkConfig,
) -> (f64, usize) {
    if !target.coords.iter().all(|v| v.is_finite()) {
        return (f64::NAN, 0);
    }
    let chain = finger.chain();
    let palm = Isometry3::identity();
    let mut frames = finger_frames(&palm, finger, q);
    let mut e = target - frames.tip;
    let mut err2 = e.norm_squared();
    let mut lm = 0.0;
    let mut n = 0;
    while n < config.max_iterations && err2.sqrt() > config.tolerance {
        n += 1;
        let j = free_jacobian(chain, q, &jacobian_of(&frames, chain.len), &e);
        let lambda2 = LAMBDA_FLOOR_SQ + err2 / 2.0 + lm;
        let jjt = j * j.transpose() + Matrix3::identity() * lambda2;
        let Some(chol) = jjt.cholesky() else { break };
        let mut dq: Vector5<f64> = j.transpose() * chol.solve(&e);
        let biggest = dq.amax();
        if config.max_step > 0.0 && biggest > config.max_step {
            dq *= config.max_step / biggest;
        }
        let mut trial = *q;
        apply(chain, &dq, &mut trial);
        let trial_e = tip_error(finger, target, &trial);
        let trial_err2 = trial_e.norm_squared();
        if trial_err2 < err2 {
            let gain = (err2 - trial_err2) / err2;
            *q = trial;
            frames = finger_frames(&palm, finger, q);
            e = trial_e;
            err2 = trial_err2;
            lm /= 4.0;
            if gain < STALL_RATIO {
                break;
            }
        } else {
            lm = (lm * 8.0).max(LM_MIN);
            if lm > LM_MAX {
                break;
            }
        }
    }
    (err2.sqrt(), n)
}

/// The Jacobian over the chain's free joints: J1's column folded into
/// J2's when coupled (J1 itself not free), and a joint on a limit that the
/// plain gradient `J^T e` pushes further out left out.
fn free_jacobian(
    chain: &Chain,
    q: &[f64; FINGER_JOINTS],
    full: &Matrix3x5<f64>,
    e: &Vector3<f64>,
) -> Matrix3x5<f64> {
    let mut j = *full;
    if chain.coupled {
        let (j2, j1) = (chain.len - 2, chain.len - 1);
        let sum = j.column(j2) + j.column(j1);
        j.set_column(j2, &sum);
        j.column_mut(j1).fill(0.0);
    }
    for k in 0..chain.len {
        let joint = &chain.joints[k];
        let v = q[chain.first + k];
        let push = j.column(k).dot(e);
        if (v <= joint.min && push < 0.0) || (v >= joint.max && push > 0.0) {
            j.column_mut(k).fill(0.0);
        }
    }
    j
}

/// Adds `dq` to the chain's joints, then clamps and couples.
fn apply(chain: &Chain, dq: &Vector5<f64>, q: &mut [f64; FINGER_JOINTS]) {
    for k in 0..chain.len {
        q[chain.first + k] += dq[k];
    }
    couple(q);
}
