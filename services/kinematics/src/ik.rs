//! Damped-least-squares (Levenberg-Marquardt) inverse kinematics.
//!
//! Each iteration solves `dq = J^T (J J^T + lambda^2 I)^-1 e` with a 6x6
//! Cholesky factorisation on the stack (no heap), where
//! `e = [p_target - p; w * log(R_target R^T)]` and the angular rows of the
//! Jacobian `J` carry the same orientation weight `w`.
//!
//! The damping `lambda^2` is the sum of
//! - a small floor ([`LAMBDA_FLOOR_SQ`]) that keeps the system positive
//!   definite;
//! - the error term `|e|^2 / 2` (Sugihara's choice): large far from the
//!   target or when the target is out of reach, vanishing near convergence
//!   so the last iterations are Gauss-Newton fast;
//! - a singularity term `damping^2 (1 - (s / s0)^2)` when the smallest
//!   singular value `s` of the weighted Jacobian drops below
//!   [`SINGULAR_THRESHOLD`] `s0` (Maciejewski-Klein / Chiaverini). `s` is
//!   estimated by three steps of inverse iteration on the already factored
//!   `J J^T`, followed by a Rayleigh quotient;
//! - a Levenberg-Marquardt term that grows (x8) whenever a step fails to
//!   reduce `|e|^2` (the step is then rejected and retried from the same
//!   configuration) and shrinks (/4) after each accepted step.
//!
//! Steps are scaled so that no joint moves more than `max_step` per
//! iteration, and the result is clamped into the joint limits after every
//! step. Joints that sit on a limit and would be pushed further into it are
//! taken out of the Jacobian for that step so the others make up for them.
//! Since only error-reducing steps are accepted, the returned configuration
//! is always the best iterate seen. The solve ends early once converged,
//! when an accepted step lowers `|e|^2` by less than 0.1 % (stalled: out of
//! reach or against a limit), or when no damping makes a step succeed.

use nalgebra::{Isometry3, Matrix3, Matrix6, Rotation3, UnitQuaternion, Vector3, Vector6};

use crate::fk::{Chain, chain};
use crate::jacobian::{Matrix6x7, jacobian_from_chain};
use crate::panda::{DOF, HOME, Q_MAX, Q_MIN};

/// Damping floor `lambda^2` (m^2): keeps `J J^T + lambda^2 I` positive definite.
pub const LAMBDA_FLOOR_SQ: f64 = 1e-6;

/// Smallest singular value of the weighted Jacobian below which the
/// singularity damping ([`IkConfig::damping`]) starts to act.
pub const SINGULAR_THRESHOLD: f64 = 0.04;

/// An accepted step that lowers `|e|^2` by less than this fraction ends the
/// solve: the target is out of reach or blocked by a limit.
const STALL_RATIO: f64 = 1e-3;
/// Smallest Levenberg-Marquardt increment of `lambda^2` after a rejected step.
const LM_MIN: f64 = 1e-4;
/// Levenberg-Marquardt term above which the solver gives up (no step helps).
const LM_MAX: f64 = 1e4;

/// Settings of the [`IkSolver`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkConfig {
    /// Largest number of iterations (accepted or rejected steps) per solve.
    pub max_iterations: usize,
    /// Largest damping `lambda` added at a singularity (see the module docs);
    /// 0 (or a non-finite value) turns the singularity term off.
    pub damping: f64,
    /// Converged when the TCP is closer than this to the target (m).
    pub position_tolerance: f64,
    /// ... and its orientation differs by less than this angle (rad).
    pub orientation_tolerance: f64,
    /// Weight of the orientation error (rad) against the position error (m)
    /// in the least-squares problem: 1 rad counts as this many metres
    /// (non-finite: the default is used; 0: orientation is ignored while
    /// iterating, though still needed for `converged`).
    pub orientation_weight: f64,
    /// Largest change of any joint in one iteration (rad); 0, negative or NaN
    /// means unlimited.
    pub max_step: f64,
}

impl Default for IkConfig {
    /// 20 iterations, singularity damping 0.05, tolerances 0.1 mm and 1 mrad,
    /// orientation weight 0.5 m/rad, at most 0.2 rad per joint and iteration.
    fn default() -> Self {
        Self {
            max_iterations: 20,
            damping: 0.05,
            position_tolerance: 1e-4,
            orientation_tolerance: 1e-3,
            orientation_weight: 0.5,
            max_step: 0.2,
        }
    }
}

/// Result of one [`IkSolver::solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Joint angles (rad), always finite and within the joint limits.
    pub q: [f64; DOF],
    /// Distance of the TCP at `q` from the target position (m); infinite
    /// when the target was not finite.
    pub position_error: f64,
    /// Angle between the TCP orientation at `q` and the target's (rad);
    /// infinite when the target was not finite.
    pub orientation_error: f64,
    /// Iterations used (0 when the seed already met the tolerances or the
    /// input was rejected).
    pub iterations: usize,
    /// Whether both tolerances were met.
    pub converged: bool,
}

/// Damped-least-squares IK solver for the Panda (see the module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct IkSolver {
    config: IkConfig,
}

/// The task-space error at one configuration.
#[derive(Debug, Clone, Copy)]
struct TaskError {
    /// `[dp; w * dtheta]`.
    e: Vector6<f64>,
    /// `|dp|` (m).
    position: f64,
    /// `|dtheta|` (rad).
    orientation: f64,
    /// `|e|^2`.
    cost: f64,
}

impl TaskError {
    fn new(ch: &Chain, p_t: &Vector3<f64>, r_t: &Matrix3<f64>, weight: f64) -> Self {
        let dp = p_t - ch.tcp_pos;
        let dth = rotation_log(&(r_t * ch.tcp_rot.transpose()));
        let e = Vector6::new(
            dp.x,
            dp.y,
            dp.z,
            weight * dth.x,
            weight * dth.y,
            weight * dth.z,
        );
        Self {
            e,
            position: dp.norm(),
            orientation: dth.norm(),
            cost: e.norm_squared(),
        }
    }
}

/// The rotation vector (axis * angle, angle in [0, pi]) of a rotation matrix.
fn rotation_log(m: &Matrix3<f64>) -> Vector3<f64> {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*m));
    let (mut w, mut v) = (q.w, q.imag());
    if w < 0.0 {
        w = -w;
        v = -v;
    }
    let s = v.norm();
    if s == 0.0 {
        return Vector3::zeros();
    }
    v * (2.0 * s.atan2(w) / s)
}

/// The Jacobian with its angular rows weighted, and `J J^T`.
#[derive(Debug, Clone, Copy)]
struct Linearisation {
    j: Matrix6x7<f64>,
    jjt: Matrix6<f64>,
    /// Estimate of the smallest squared singular value of `j`, once known.
    sigma_min_sq: Option<f64>,
}

impl Linearisation {
    fn new(ch: &Chain, weight: f64) -> Self {
        let mut j = jacobian_from_chain(ch);
        for r in 3..6 {
            for c in 0..DOF {
                j[(r, c)] *= weight;
            }
        }
        Self {
            j,
            jjt: gram(&j),
            sigma_min_sq: None,
        }
    }
}

/// `J J^T`, computed on the lower triangle and mirrored.
#[inline]
fn gram(j: &Matrix6x7<f64>) -> Matrix6<f64> {
    let mut g = Matrix6::zeros();
    for r in 0..6 {
        for c in 0..=r {
            let mut s = 0.0;
            for k in 0..DOF {
                s += j[(r, k)] * j[(c, k)];
            }
            g[(r, c)] = s;
            g[(c, r)] = s;
        }
    }
    g
}

/// Cholesky factor `L` of a symmetric positive definite 6x6 matrix
/// (`A = L L^T`), keeping the reciprocals of the diagonal so that solves
/// multiply instead of divide.
#[derive(Debug, Clone, Copy)]
struct Chol6 {
    /// Row-major lower triangle of `L` (the diagonal included).
    l: [[f64; 6]; 6],
    /// `1 / L_ii`.
    inv_diag: [f64; 6],
}

impl Chol6 {
    /// Factorises `a + shift I` (only the lower triangle of `a` is read);
    /// `None` if that is not numerically positive definite.
    #[inline]
    #[allow(clippy::needless_range_loop)] // index form mirrors the textbook recurrence
    fn new(a: &Matrix6<f64>, shift: f64) -> Option<Self> {
        let mut l = [[0.0; 6]; 6];
        let mut inv_diag = [0.0; 6];
        for i in 0..6 {
            for j in 0..=i {
                let mut s = a[(i, j)];
                for k in 0..j {
                    s -= l[i][k] * l[j][k];
                }
                if i == j {
                    s += shift;
                    // Also rejects NaN.
                    if !(s > 0.0 && s.is_finite()) {
                        return None;
                    }
                    let d = s.sqrt();
                    l[i][i] = d;
                    inv_diag[i] = 1.0 / d;
                } else {
                    l[i][j] = s * inv_diag[j];
                }
            }
        }
        Some(Self { l, inv_diag })
    }

    /// Solves `(L L^T) x = b`.
    #[inline]
    fn solve(&self, b: &Vector6<f64>) -> Vector6<f64> {
        let l = &self.l;
        let mut y = [0.0; 6];
        for i in 0..6 {
            let mut s = b[i];
            for k in 0..i {
                s -= l[i][k] * y[k];
            }
            y[i] = s * self.inv_diag[i];
        }
        for i in (0..6).rev() {
            let mut s = y[i];
            for k in i + 1..6 {
                s -= l[k][i] * y[k];
            }
            y[i] = s * self.inv_diag[i];
        }
        Vector6::from(y)
    }
}

/// Smallest squared singular value of `j`, by inverse iteration with the
/// factor of `j j^T + lambda2 I` (same eigenvectors as `j j^T`) and a final
/// Rayleigh quotient `|j^T x|^2`.
fn smallest_sigma_sq(j: &Matrix6x7<f64>, chol: &Chol6) -> f64 {
    // A fixed start that is not orthogonal to any particular axis pattern.
    let mut x = Vector6::new(0.61, -0.43, 0.37, 0.29, -0.41, 0.23);
    for _ in 0..3 {
        x = chol.solve(&x);
        let n = x.norm();
        if !(n.is_finite() && n > 0.0) {
            return 0.0;
        }
        x /= n;
    }
    (j.transpose() * x).norm_squared()
}

fn is_finite_pose(t: &Isometry3<f64>) -> bool {
    t.translation.vector.iter().all(|v| v.is_finite())
        && t.rotation.coords.iter().all(|v| v.is_finite())
}

/// Replaces non-finite entries of `q` with [`HOME`] and clamps into the limits.
fn sanitize(q: &[f64; DOF]) -> ([f64; DOF], bool) {
    let mut out = *q;
    let mut finite = true;
    for i in 0..DOF {
        if !out[i].is_finite() {
            out[i] = HOME[i];
            finite = false;
        }
        out[i] = out[i].clamp(Q_MIN[i], Q_MAX[i]);
    }
    (out, finite)
}

impl IkSolver {
    /// A solver with the given settings.
    pub fn new(config: IkConfig) -> Self {
        Self { config }
    }

    /// The solver's settings.
    pub fn config(&self) -> &IkConfig {
        &self.config
    }

    /// Solves for joint angles that put the TCP at `target` (base frame),
    /// starting from `q_seed`.
    ///
    /// The seed is clamped into the joint limits first. Returns the best
    /// iterate found within [`IkConfig::max_iterations`]; `converged` tells
    /// whether it meets both tolerances. A target with non-finite
    /// components, or a seed with non-finite entries (replaced by the
    /// [`HOME`] values), yields the clamped seed with `converged = false`
    /// and no iterations. Never allocates.
    pub fn solve(&self, target: &Isometry3<f64>, q_seed: &[f64; DOF]) -> IkSolution {
        let cfg = &self.config;
        let weight = if cfg.orientation_weight.is_finite() {
            cfg.orientation_weight.abs()
        } else {
            IkConfig::default().orientation_weight
        };
        let damping_sq = if cfg.damping.is_finite() {
            cfg.damping * cfg.damping
        } else {
            0.0
        };
        let max_step = if cfg.max_step > 0.0 {
            cfg.max_step
        } else {
            f64::INFINITY
        };
        let converged = |err: &TaskError| {
            err.position < cfg.position_tolerance && err.orientation < cfg.orientation_tolerance
        };

        let (mut q, seed_finite) = sanitize(q_seed);
        if !is_finite_pose(target) {
            return IkSolution {
                q,
                position_error: f64::INFINITY,
                orientation_error: f64::INFINITY,
                iterations: 0,
                converged: false,
            };
        }
        let p_t = target.translation.vector;
        let r_t = *target.rotation.to_rotation_matrix().matrix();
        // Two chain buffers: the current configuration's and the trial's,
        // swapped by index on acceptance (no 800-byte copies).
        let first = chain(&q);
        let mut chains = [first, first];
        let mut cur = 0;
        let mut err = TaskError::new(&chains[cur], &p_t, &r_t, weight);
        if !seed_finite {
            return IkSolution {
                q,
                position_error: err.position,
                orientation_error: err.orientation,
                iterations: 0,
                converged: false,
            };
        }

        let mut lin: Option<Linearisation> = None;
        let mut lm = 0.0_f64;
        let mut iterations = 0;
        while iterations < cfg.max_iterations && !converged(&err) {
            iterations += 1;
            let l = lin.get_or_insert_with(|| Linearisation::new(&chains[cur], weight));
            let mut lambda2 = LAMBDA_FLOOR_SQ + 0.5 * err.cost + lm;
            let Some(mut chol) = Chol6::new(&l.jjt, lambda2) else {
                break;
            };
            let sigma_sq = *l
                .sigma_min_sq
                .get_or_insert_with(|| smallest_sigma_sq(&l.j, &chol));
            let s0_sq = SINGULAR_THRESHOLD * SINGULAR_THRESHOLD;
            if sigma_sq < s0_sq && damping_sq > 0.0 {
                lambda2 += damping_sq * (1.0 - sigma_sq / s0_sq);
                match Chol6::new(&l.jjt, lambda2) {
                    Some(c) => chol = c,
                    None => break,
                }
            }
            let mut dq = l.j.transpose() * chol.solve(&err.e);

            // Joints on a limit that the step pushes further out: drop them
            // from the Jacobian and solve again without them.
            let mut blocked = [false; DOF];
            let mut any_blocked = false;
            for i in 0..DOF {
                if (q[i] <= Q_MIN[i] && dq[i] < 0.0) || (q[i] >= Q_MAX[i] && dq[i] > 0.0) {
                    blocked[i] = true;
                    any_blocked = true;
                }
            }
            if any_blocked {
                let mut jm = l.j;
                for (i, &b) in blocked.iter().enumerate() {
                    if b {
                        jm.column_mut(i).fill(0.0);
                    }
                }
                let Some(cm) = Chol6::new(&gram(&jm), lambda2) else {
                    break;
                };
                dq = jm.transpose() * cm.solve(&err.e);
            }

            let largest = dq.amax();
            if !largest.is_finite() {
                break;
            }
            if largest > max_step {
                dq *= max_step / largest;
            }
            let mut q_new = q;
            for i in 0..DOF {
                q_new[i] = (q[i] + dq[i]).clamp(Q_MIN[i], Q_MAX[i]);
            }
            if q_new == q {
                break;
            }
            let trial = 1 - cur;
            chains[trial] = chain(&q_new);
            let err_new = TaskError::new(&chains[trial], &p_t, &r_t, weight);
            if err_new.cost < err.cost {
                let stalled = err_new.cost > err.cost * (1.0 - STALL_RATIO);
                q = q_new;
                cur = trial;
                err = err_new;
                lin = None;
                lm *= 0.25;
                if lm < LM_MIN * 1e-3 {
                    lm = 0.0;
                }
                if stalled {
                    break;
                }
            } else {
                lm = (lm * 8.0).max(LM_MIN);
                if lm > LM_MAX {
                    break;
                }
            }
        }

        IkSolution {
            q,
            position_error: err.position,
            orientation_error: err.orientation,
            iterations,
            converged: converged(&err),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_log_recovers_axis_angle_up_to_pi() {
        for (axis, angle) in [
            (Vector3::new(1.0, 2.0, -0.5), 0.0),
            (Vector3::new(1.0, 2.0, -0.5), 1e-9),
            (Vector3::new(0.3, -1.0, 0.2), 1.3),
            (Vector3::new(0.0, 0.0, 1.0), 3.0),
            (Vector3::new(-0.7, 0.1, 0.4), core::f64::consts::PI - 1e-7),
        ] {
            let v = axis.normalize() * angle;
            let m = *Rotation3::from_scaled_axis(v).matrix();
            let got = rotation_log(&m);
            assert!((got - v).amax() < 1e-9, "{v:?} -> {got:?}");
        }
    }

    #[test]
    fn chol6_solves_like_a_dense_solver() {
        let j = Matrix6x7::from_fn(|r, c| ((r * 7 + c) as f64 * 0.37).sin());
        let a = gram(&j);
        assert!((a - j * j.transpose()).amax() < 1e-14);
        let b = Vector6::new(0.3, -1.0, 0.5, 0.2, 0.9, -0.4);
        let chol = Chol6::new(&a, 0.01).expect("positive definite");
        let x = chol.solve(&b);
        let residual = (a + Matrix6::identity() * 0.01) * x - b;
        assert!(residual.amax() < 1e-12, "{residual:?}");
        assert!(Chol6::new(&Matrix6::zeros(), 0.0).is_none());
        assert!(Chol6::new(&(Matrix6::identity() * f64::NAN), 1.0).is_none());
    }

    #[test]
    fn smallest_sigma_estimate_is_close() {
        let q = [0.3, -0.4, 0.2, -2.0, 0.25, 1.9, 0.4];
        for weight in [0.5, 1.0] {
            let lin = Linearisation::new(&chain(&q), weight);
            let chol = Chol6::new(&lin.jjt, 1e-6).expect("positive definite");
            let est = smallest_sigma_sq(&lin.j, &chol).sqrt();
            let exact = lin.j.singular_values().min();
            assert!(
                est >= exact - 1e-12 && est < exact * 1.2,
                "{est} vs {exact}"
            );
        }
    }
}
