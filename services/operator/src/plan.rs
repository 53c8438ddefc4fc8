//! The task seam of the surrogate operator: a task's phase plan.
//!
//! The surrogate ([`crate::SurrogateOperator`]) owns what every task shares:
//! the hand's dynamics, the reaction lag, noise and tremor, hesitations and
//! wrong moves, and its belief of where the robot's TCP is. A task adds its
//! plan: from what the operator sees, where the TCP should go next and how
//! closed the hand is ([`TaskPlan::intent`]), moving through the task's
//! phases. [`crate::plan_for`] maps a task to its plan.

use nalgebra::{UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use shared_types::TaskId;

use crate::params::OperatorParams;
use crate::persona::Style;
use crate::view::SceneView;

/// What the plan may use of the operator: its profile, its persona's way
/// of doing the task, and its randomness.
#[derive(Debug)]
pub struct PlanContext<'a> {
    /// The operator's profile (errors, tolerances, waits).
    pub params: &'a OperatorParams,
    /// The persona's approach, grasp, place and carry (the demonstrator's:
    /// all zero).
    pub style: &'a Style,
    /// The operator's seeded randomness (shared with the hand, in order).
    pub rng: &'a mut ChaCha8Rng,
    /// Seconds per tick.
    pub period: f64,
}

impl PlanContext<'_> {
    /// A normal sample with standard deviation `std` (0 draws nothing).
    pub fn gauss(&mut self, std: f64) -> f64 {
        gauss(self.rng, std)
    }

    /// True with probability `p` (always draws, so the stream does not
    /// depend on `p`).
    pub fn chance(&mut self, p: f64) -> bool {
        self.rng.random_bool(p.clamp(0.0, 1.0))
    }

    /// True on this tick for an event happening `rate` times a second (a
    /// rate of 0 draws nothing).
    pub fn per_second(&mut self, rate: f64) -> bool {
        rate > 0.0 && self.rng.random_bool((rate * self.period).min(1.0))
    }

    /// Where the operator aims on what it grasps, from the plan's grasp
    /// point: the persona's bias plus the profile's grasp error (x, y
    /// horizontal, z height).
    pub fn aim(&mut self) -> Vector3<f64> {
        let (dz, dxy) = self.params.grasp_error;
        let g = self.style.grasp_offset;
        let x = self.gauss(dxy);
        let y = self.gauss(dxy);
        let z = self.gauss(dz);
        Vector3::new(g[0] + x, g[1] + y, g[2] + z)
    }

    /// The approach point's offset from above what is grasped, for the
    /// plan's approach `height`: the persona's side and height.
    pub fn approach(&self, height: f64) -> Vector3<f64> {
        let o = self.style.approach_offset;
        Vector3::new(o[0], o[1], height + self.style.approach_height)
    }

    /// The carry height for the plan's `height`.
    pub fn carry_height(&self, height: f64) -> f64 {
        height + self.style.carry_height
    }

    /// Where over the target the operator places, from its centre: the
    /// persona's bias plus a horizontal error of std `error`.
    pub fn place_aim(&mut self, error: f64) -> Vector3<f64> {
        let p = self.style.place_offset;
        let x = self.gauss(error);
        let y = self.gauss(error);
        Vector3::new(p[0] + x, p[1] + y, 0.0)
    }
}

/// What the operator intends this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intent {
    /// Where the robot's TCP should go (base frame, m).
    pub goal: Vector3<f64>,
    /// Hand closure, 0 (open) to 1 (closed): the gripper's command, or the
    /// dexterous hand's closure the surrogate's fingers move toward;
    /// ignored by tasks that hold the gripper.
    pub grip: f32,
}

/// A task's phase plan for the surrogate operator.
pub trait TaskPlan: Send + core::fmt::Debug {
    /// The task it plans for.
    fn task(&self) -> TaskId;

    /// Starts an episode from its first view.
    fn reset(&mut self, view: &SceneView, cx: &mut PlanContext<'_>);

    /// One tick: the intent for what the operator sees (with its lag), and
    /// the phase moved on when its goal is reached.
    fn intent(&mut self, view: &SceneView, cx: &mut PlanContext<'_>) -> Intent;

    /// The current phase's name (kebab-case).
    fn phase(&self) -> &'static str;

    /// The wrist orientation the operator holds; None for the gripper's
    /// top-down one.
    fn wrist_orientation(&self) -> Option<UnitQuaternion<f64>> {
        None
    }

    /// The speed of a thrown motion under way (m/s): the hand moves
    /// straight at it to the goal and stops there, without the profile's
    /// tracking dynamics or top speed (a hammer blow is thrown, not
    /// steered). None while the hand reaches as the profile does.
    fn thrown_speed(&self) -> Option<f64> {
        None
    }
}

/// How fast an operator closes in on what it grasps (m/s): the last few
/// centimetres to an object a person moves slowly, so an operator that
/// overshoots a step goal does not strike it.
pub(crate) const APPROACH_SPEED: f64 = 0.05;
/// How long an operator waits, once its paced goal reached the grasp
/// point, for the hand to settle there before it closes anyway (s).
pub(crate) const SETTLE_TIME: f64 = 1.0;

/// The goal `elapsed` seconds on the way from `from` to `end` at `speed`
/// (m/s), then `end`: a goal a person moves steadily instead of in one
/// jump.
pub(crate) fn paced(
    from: Vector3<f64>,
    end: Vector3<f64>,
    speed: f64,
    elapsed: f64,
) -> Vector3<f64> {
    let way = end - from;
    let done = (elapsed * speed / way.norm().max(1e-9)).min(1.0);
    from + way * done
}

/// Whether `wrist` is already on the way in from the waiting point `from`
/// to the grasp point `to` (within `tolerance` of the segment between
/// them): the agent brought the hand past the operator's waypoint, and an
/// operator that sees it goes on from there instead of backing off to
/// wait where it planned to.
pub(crate) fn on_the_way_in(
    from: Vector3<f64>,
    to: Vector3<f64>,
    wrist: Vector3<f64>,
    tolerance: f64,
) -> bool {
    let way = to - from;
    let along = ((wrist - from).dot(&way) / way.norm_squared().max(1e-12)).clamp(0.0, 1.0);
    (from + way * along - wrist).norm() < tolerance
}

/// How far from its grasp point an operator that closes early closes (m).
const EARLY_CLOSE_DISTANCE: f64 = 0.03;

/// The last, paced approach of the hand tasks from `from` to the grasp
/// point `to`: the goal `elapsed` seconds on at [`APPROACH_SPEED`], and
/// whether the operator closes the hand now: the wrist there (within 0.3
/// of its `tolerance`), its goal arrived [`SETTLE_TIME`] ago, or, for an
/// operator that closes early, the wrist within 3 cm.
pub(crate) fn close_in(
    from: Vector3<f64>,
    to: Vector3<f64>,
    wrist: Vector3<f64>,
    elapsed: f64,
    close_early: bool,
    tolerance: f64,
) -> (Vector3<f64>, bool) {
    let goal = paced(from, to, APPROACH_SPEED, elapsed);
    let left = (wrist - to).norm();
    let settled = elapsed > (to - from).norm() / APPROACH_SPEED + SETTLE_TIME;
    let early = close_early && left < EARLY_CLOSE_DISTANCE;
    (goal, early || left < 0.3 * tolerance || settled)
}

/// Whether a hand that began closing or opening `elapsed` seconds ago has
/// done so and the operator has waited its `grip_wait` after.
pub(crate) fn hand_moved(elapsed: f64, params: &OperatorParams) -> bool {
    elapsed >= crate::hand_shape::HAND_MOTION_TIME + params.grip_wait
}

/// A normal sample with standard deviation `std` from `rng` (0 draws
/// nothing): the operator's one source of Gaussian error.
pub(crate) fn gauss(rng: &mut ChaCha8Rng, std: f64) -> f64 {
    if std <= 0.0 {
        return 0.0;
    }
    let z: f64 = StandardNormal.sample(rng);
    z * std
}

/// `[f32; 3]` as a vector.
pub(crate) fn v3(a: [f32; 3]) -> Vector3<f64> {
    Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]))
}
