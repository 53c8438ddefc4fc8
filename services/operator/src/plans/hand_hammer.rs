//! The hand hammer plan: bring the open hand behind the hammer's handle,
//! close in slowly, wrap the fingers round it, lift the hammer out of its
//! holder, carry it over the nail, then raise and strike, again and again,
//! until the nail is in (the episode ends there). A hammer that did not
//! come up with the hand is grasped again while it stands in its holder;
//! one that fell is not picked up again: the plan has no grasp for it.
//!
//! The operator sees the hammer's striking face (its frame) and
//! orientation and the nail's head. It grasps the handle at a fixed place
//! relative to the face ([`GRASP_OFFSET`] from the grip point, the sim's
//! scripted wrap: next to the head; wrapped 12 cm up the handle, the head
//! swung out of the hand, 0 of 6), and once the hammer is up it aims the
//! hand so the face comes down on the nail, the hammer held as it was seen
//! before the blow (it may hang a little tilted in the hand). A blow is
//! thrown ([`TaskPlan::thrown_speed`]): the hand moves straight at
//! [`STRIKE_SPEED`] to 2 cm below the nail's head, where the profile's
//! spring-damper hand would reach 0.13 m/s on the 9 cm step and never sink
//! the nail; the operator raises again once it sees the face at the nail.

use nalgebra::{UnitQuaternion, Vector3};
use shared_types::TaskId;

use crate::hand_shape::HAND_MOTION_TIME;
use crate::plan::{Intent, PlanContext, TaskPlan, close_in, hand_moved, on_the_way_in, paced, v3};
use crate::view::SceneView;

pub use teleop_kinematics::hand::side_grasp_orientation;

/// Where the hand wraps the handle: this far above the striking face,
/// along the handle (m); the operator knows its tool.
const GRIP_HEIGHT: f64 = 0.085;
/// The wrist relative to the grip point when grasping (m): the palm
/// pressed on the handle's near side (an operator with its lag stops a
/// few millimetres short), the knuckles past its far side.
pub const GRASP_OFFSET: [f64; 3] = [-0.035, 0.08, 0.0];
/// How far behind the grasp point the approach starts (m, along -x).
const APPROACH_BACK: f64 = 0.06;
/// How high the hand lifts the hammer out of its holder (m).
const LIFT_HEIGHT: f64 = 0.12;
/// The face this high above the table is out of the holder (m).
const LIFTED: f64 = 0.04;
/// How fast the operator moves the held hammer (m/s).
const CARRY_SPEED: f64 = 0.10;
/// How high above the nail's head the face is raised before a blow (m).
const RAISE_HEIGHT: f64 = 0.06;
/// The blow's goal: this far below the nail's head (m), so the hand is
/// still at speed when the face meets it, and stops soon after.
const STRIKE_THROUGH: f64 = 0.02;
/// How fast a blow is thrown (m/s): the robot wrist's top speed.
const STRIKE_SPEED: f64 = 0.5;
/// The face seen this close above the nail's head has struck it (m).
const STRUCK: f64 = 0.005;
/// A blow seen this long without reaching the nail is over (s).
const STRIKE_TIME: f64 = 0.8;
/// A raise this long is done even if not quite reached (s).
const RAISE_TIME: f64 = 1.0;
/// The handle seen this far from where the hand wraps it has slipped out
/// of the hand (m).
const LOST_DISTANCE: f64 = 0.06;
/// The handle's span along the hammer's axis, from the striking face (m).
const HANDLE_SPAN: (f64, f64) = (0.04, 0.20);
/// A hammer tilted less than this (rad) and this low (m) still stands in
/// its holder: it can be grasped again.
const STANDING: (f64, f64) = (0.3, 0.03);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    ReachBehind,
    Approach,
    Close,
    Lift,
    Carry,
    Raise,
    Strike,
    Release,
}

/// What the operator sees of the hammer and the nail.
struct Seen {
    face: Vector3<f64>,
    hammer: UnitQuaternion<f64>,
    nail: Vector3<f64>,
    wrist: Vector3<f64>,
}

fn seen(view: &SceneView) -> Seen {
    Seen {
        face: v3(view.vector("hammer_position")),
        hammer: view.quaternion("hammer_orientation"),
        nail: v3(view.vector("nail_position")),
        wrist: v3(view.tcp),
    }
}

impl Seen {
    /// Where the handle is wrapped.
    fn grip(&self) -> Vector3<f64> {
        self.face + self.hammer * Vector3::new(0.0, 0.0, GRIP_HEIGHT)
    }

    /// Whether the hammer stands in its holder, as it started.
    fn standing(&self) -> bool {
        self.hammer.angle() < STANDING.0 && self.face.z < STANDING.1
    }
}

/// The hand hammer phase plan.
#[derive(Debug, Clone)]
pub struct HandHammerPlan {
    phase: Phase,
    phase_time: f64,
    grip: f32,
    aim: Vector3<f64>,
    close_early: bool,
    anchor: Vector3<f64>,
    /// The grasp point the operator committed to on its approach.
    grasp: Vector3<f64>,
    /// The wrist relative to the face as the hammer hung after the lift.
    held: Vector3<f64>,
    /// This blow's aiming error (m, horizontal).
    blow_aim: Vector3<f64>,
}

impl Default for HandHammerPlan {
    fn default() -> Self {
        Self {
            phase: Phase::ReachBehind,
            phase_time: 0.0,
            grip: 0.0,
            aim: Vector3::zeros(),
            close_early: false,
            anchor: Vector3::zeros(),
            grasp: Vector3::zeros(),
            held: Vector3::new(GRASP_OFFSET[0], GRASP_OFFSET[1], GRIP_HEIGHT),
            blow_aim: Vector3::zeros(),
        }
    }
}

impl HandHammerPlan {
    fn grasp_point(&self, s: &Seen) -> Vector3<f64> {
        s.grip() + Vector3::from(GRASP_OFFSET) + self.aim
    }

    /// Whether the handle still runs through where the hand wraps it (it
    /// may have slid along it or turned a little in the hand).
    fn in_hand(&self, s: &Seen) -> bool {
        let wrapped = s.wrist - Vector3::from(GRASP_OFFSET);
        let axis = s.hammer * Vector3::z();
        let (low, high) = HANDLE_SPAN;
        let along = (wrapped - s.face).dot(&axis).clamp(low, high);
        let d = (s.face + axis * along - wrapped).norm();
        d < LOST_DISTANCE
    }

    /// The wrist goal that puts the face `dz` above the nail's head.
    fn over_nail(&self, s: &Seen, dz: f64) -> Vector3<f64> {
        s.nail + self.held + self.blow_aim + Vector3::new(0.0, 0.0, dz)
    }

    fn enter(&mut self, phase: Phase, s: &Seen, cx: &mut PlanContext<'_>) {
        self.phase = phase;
        self.phase_time = 0.0;
        self.anchor = s.wrist;
        match phase {
            Phase::ReachBehind => {
                self.aim = cx.aim();
                self.close_early = cx.chance(cx.params.early_close);
                self.grip = 0.0;
            }
            Phase::Approach => self.grasp = self.grasp_point(s),
            Phase::Carry => self.held = s.wrist - s.face,
            Phase::Raise => {
                // Each blow is aimed afresh, as carefully as a grasp, for
                // the hammer as it hangs now (a blow may turn it a little
                // in the hand).
                self.held = s.wrist - s.face;
                let (_, dxy) = cx.params.grasp_error;
                self.blow_aim = Vector3::new(cx.gauss(dxy), cx.gauss(dxy), 0.0);
            }
            Phase::Close | Phase::Lift | Phase::Strike | Phase::Release => {}
        }
    }

    fn goal(&mut self, s: &Seen, cx: &mut PlanContext<'_>) -> Vector3<f64> {
        let tol = cx.params.tolerance;
        match self.phase {
            Phase::ReachBehind => {
                let grasp = self.grasp_point(s);
                let goal = grasp - Vector3::new(APPROACH_BACK, 0.0, 0.0);
                if on_the_way_in(goal, grasp, s.wrist, tol) {
                    self.enter(Phase::Approach, s, cx);
                }
                goal
            }
            Phase::Approach => {
                let (goal, close) = close_in(
                    self.anchor,
                    self.grasp,
                    s.wrist,
                    self.phase_time,
                    self.close_early,
                    tol,
                );
                if close {
                    self.enter(Phase::Close, s, cx);
                }
                goal
            }
            Phase::Close => {
                self.grip = 1.0;
                if hand_moved(self.phase_time, cx.params) {
                    self.enter(Phase::Lift, s, cx);
                }
                self.anchor
            }
            Phase::Lift | Phase::Carry | Phase::Raise | Phase::Strike
                if cx.per_second(cx.params.drop_rate) =>
            {
                // A slip of the hand: it opens while holding the hammer.
                self.enter(Phase::Release, s, cx);
                self.anchor
            }
            Phase::Lift => {
                let top = self.anchor + Vector3::new(0.0, 0.0, LIFT_HEIGHT);
                let goal = paced(self.anchor, top, CARRY_SPEED, self.phase_time);
                if s.wrist.z > top.z - tol {
                    let next = if s.face.z > LIFTED {
                        Phase::Carry
                    } else {
                        // The hammer stayed behind: let go and grasp again.
                        Phase::Release
                    };
                    self.enter(next, s, cx);
                }
                goal
            }
            Phase::Carry => {
                let end = self.over_nail(s, RAISE_HEIGHT);
                let goal = paced(self.anchor, end, CARRY_SPEED, self.phase_time);
                if !self.in_hand(s) {
                    self.enter(Phase::Release, s, cx);
                } else if (s.wrist - end).norm() < tol {
                    self.enter(Phase::Raise, s, cx);
                }
                goal
            }
            Phase::Raise => {
                let goal = self.over_nail(s, RAISE_HEIGHT);
                if !self.in_hand(s) {
                    self.enter(Phase::Release, s, cx);
                } else if (s.wrist - goal).norm() < tol || self.phase_time > RAISE_TIME {
                    self.enter(Phase::Strike, s, cx);
                }
                goal
            }
            Phase::Strike => {
                let goal = self.over_nail(s, -STRIKE_THROUGH);
                if !self.in_hand(s) {
                    self.enter(Phase::Release, s, cx);
                } else if s.face.z < s.nail.z + STRUCK || self.phase_time > STRIKE_TIME {
                    self.enter(Phase::Raise, s, cx);
                }
                goal
            }
            Phase::Release => {
                self.grip = 0.0;
                if !hand_moved(self.phase_time, cx.params) {
                    return self.anchor;
                }
                let opened = HAND_MOTION_TIME + cx.params.grip_wait;
                if self.phase_time > opened + 1.5 && s.standing() {
                    self.enter(Phase::ReachBehind, s, cx);
                }
                // Back off and up, clear of the hammer.
                self.anchor + Vector3::new(-0.06, 0.0, 0.06)
            }
        }
    }
}

impl TaskPlan for HandHammerPlan {
    fn task(&self) -> TaskId {
        TaskId::HandToolUse
    }

    fn reset(&mut self, view: &SceneView, cx: &mut PlanContext<'_>) {
        let s = seen(view);
        *self = Self::default();
        self.enter(Phase::ReachBehind, &s, cx);
    }

    fn intent(&mut self, view: &SceneView, cx: &mut PlanContext<'_>) -> Intent {
        let s = seen(view);
        let goal = self.goal(&s, cx);
        self.phase_time += cx.period;
        Intent {
            goal,
            grip: self.grip,
        }
    }

    fn phase(&self) -> &'static str {
        match self.phase {
            Phase::ReachBehind => "reach-behind",
            Phase::Approach => "approach",
            Phase::Close => "close",
            Phase::Lift => "lift",
            Phase::Carry => "carry",
            Phase::Raise => "raise",
            Phase::Strike => "strike",
            Phase::Release => "release",
        }
    }

    fn wrist_orientation(&self) -> Option<UnitQuaternion<f64>> {
        Some(side_grasp_orientation())
    }

    fn thrown_speed(&self) -> Option<f64> {
        (self.phase == Phase::Strike).then_some(STRIKE_SPEED)
    }
}
