//! The hand pick-and-place plan: bring the open hand behind the can, move
//! in slowly until the palm touches it (backing off to aim again when
//! the palm pushed it away), wrap the fingers round it, lift, carry over
//! the tray, lower, open, retreat; retry a grasp that did not lift the can
//! while it still stands. A can lying down is not picked up again: the
//! plan has no grasp for it.
//!
//! The goal it steers is the wrist; the wrist is aimed relative to the can
//! it sees ([`GRASP_OFFSET`]): 3.5 cm behind the can's centre (the palm
//! pressed on it: an operator with its lag stops a few millimetres short,
//! and a wrap closed short of the palm tips the can) and 8 cm toward +y.
//! The offset was chosen on profile seeds 5, 11 and 21, 8 skilled episodes
//! each: (-0.042, 0.06) 1 of 6 before the IK's warm start; (-0.035, 0.06)
//! 4/8; (-0.035, 0.07) 10/16; (-0.035, 0.08) 22/24; (-0.035, 0.09)
//! 22/24; (-0.030, 0.07) 11/16; (-0.038, 0.08) 14/16. The orientation is
//! fixed: the palm vertical facing +x, thumb up.

use nalgebra::{UnitQuaternion, Vector3};
use shared_types::TaskId;

use crate::plan::{Intent, PlanContext, TaskPlan, close_in, hand_moved, on_the_way_in, paced, v3};
use crate::view::SceneView;

/// The wrist relative to the can's centre when grasping (m).
pub const GRASP_OFFSET: [f64; 3] = [-0.035, 0.08, 0.0];
/// How far behind the grasp point the approach starts (m, along -x).
const APPROACH_BACK: f64 = 0.06;
/// Wrist height while carrying (m).
const CARRY_HEIGHT: f64 = 0.20;
/// The can's bottom this high above the tray floor when released (m):
/// set down on the floor before the hand opens, so the opening fingers
/// do not sweep a falling can over the wall.
const RELEASE_CLEARANCE: f64 = 0.003;
/// Half the can's height (m): the wrist holds it at its centre.
const CAN_HALF_HEIGHT: f64 = 0.05;
/// The can this far above where it rested is off the table (m).
const LIFTED: f64 = 0.02;
/// Further than this from the grasp point, the can is not in the hand (m).
const CAN_IN_HAND: f64 = 0.05;
/// A can whose centre is this much below its upright height has fallen.
const FALLEN: f64 = 0.008;
/// How fast the operator moves a held can (m/s): a person carries a
/// wrapped can carefully; the goal it steers toward moves at this speed.
const CARRY_SPEED: f64 = 0.10;
/// A can pushed this far from where the approach was aimed is out of
/// the grasp: the operator backs off and aims again (m).
const CAN_MOVED: f64 = 0.015;
/// The lowest wrist the operator aims for (m): there the hand's edge
/// is on the table, and pressing lower would only drag it.
const LOWEST_WRIST: f64 = 0.048;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    ReachBehind,
    Approach,
    Close,
    Lift,
    Carry,
    Lower,
    Release,
    Retreat,
}

pub use teleop_kinematics::hand::side_grasp_orientation;

/// The hand pick-and-place phase plan.
#[derive(Debug, Clone)]
pub struct HandPickPlacePlan {
    phase: Phase,
    phase_time: f64,
    grip: f32,
    aim: Vector3<f64>,
    place_offset: Vector3<f64>,
    close_early: bool,
    anchor: Vector3<f64>,
    /// The grasp point the operator committed to on its approach.
    grasp: Vector3<f64>,
    /// Where the can was when the operator committed to that point.
    aimed_at: Vector3<f64>,
    can_rest_z: f64,
}

impl Default for HandPickPlacePlan {
    fn default() -> Self {
        Self {
            phase: Phase::ReachBehind,
            phase_time: 0.0,
            grip: 0.0,
            aim: Vector3::zeros(),
            place_offset: Vector3::zeros(),
            close_early: false,
            anchor: Vector3::zeros(),
            grasp: Vector3::zeros(),
            aimed_at: Vector3::zeros(),
            can_rest_z: CAN_HALF_HEIGHT,
        }
    }
}

struct Seen {
    can: Vector3<f64>,
    tray: Vector3<f64>,
    wrist: Vector3<f64>,
}

fn seen(view: &SceneView) -> Seen {
    Seen {
        can: v3(view.vector("object_position")),
        tray: v3(view.vector("container_position")),
        wrist: v3(view.tcp),
    }
}

fn in_tray(s: &Seen) -> bool {
    (s.can.xy() - s.tray.xy()).norm() < 0.09 && s.can.z < s.tray.z + CAN_HALF_HEIGHT + 0.02
}

impl HandPickPlacePlan {
    fn grasp_point(&self, can: Vector3<f64>) -> Vector3<f64> {
        let mut p = can + Vector3::from(GRASP_OFFSET) + self.aim;
        p.z = p.z.max(LOWEST_WRIST);
        p
    }

    fn can_in_hand(&self, s: &Seen) -> bool {
        (s.wrist - (s.can + Vector3::from(GRASP_OFFSET))).norm() < CAN_IN_HAND
    }

    fn enter(&mut self, phase: Phase, s: &Seen, cx: &mut PlanContext<'_>) {
        self.phase = phase;
        self.phase_time = 0.0;
        match phase {
            Phase::ReachBehind => {
                self.aim = cx.aim();
                self.close_early = cx.chance(cx.params.early_close);
                self.grip = 0.0;
            }
            Phase::Carry => {
                self.place_offset = cx.place_aim(cx.params.place_error);
                self.anchor = s.wrist;
            }
            Phase::Close | Phase::Release | Phase::Retreat => self.anchor = s.wrist,
            Phase::Lift | Phase::Lower => self.anchor = s.wrist,
            Phase::Approach => {
                self.grasp = self.grasp_point(s.can);
                self.anchor = s.wrist;
                self.aimed_at = s.can;
            }
        }
    }

    /// Moves the phase on to what the robot has already done, whoever did
    /// it (the agent may grasp, lift or place ahead of the operator).
    fn follow_the_scene(&mut self, s: &Seen, cx: &mut PlanContext<'_>) {
        let lifted = s.can.z > self.can_rest_z + LIFTED;
        match self.phase {
            Phase::ReachBehind | Phase::Approach | Phase::Close
                if lifted && self.can_in_hand(s) =>
            {
                self.grip = 1.0;
                self.enter(Phase::Lift, s, cx);
            }
            Phase::Lift | Phase::Carry | Phase::Lower if in_tray(s) && !self.can_in_hand(s) => {
                self.enter(Phase::Retreat, s, cx);
            }
            _ => {}
        }
    }

    fn goal(&mut self, s: &Seen, cx: &mut PlanContext<'_>) -> Vector3<f64> {
        self.follow_the_scene(s, cx);
        let tol = cx.params.tolerance;
        let standing = s.can.z > self.can_rest_z - FALLEN;
        match self.phase {
            Phase::ReachBehind => {
                let grasp = self.grasp_point(s.can);
                let goal = grasp - Vector3::new(APPROACH_BACK, 0.0, 0.0);
                if on_the_way_in(goal, grasp, s.wrist, tol) {
                    self.enter(Phase::Approach, s, cx);
                }
                goal
            }
            Phase::Approach => {
                // Committed to the grasp point chosen behind the can: aiming
                // at the can as the palm nudges it would chase it away.
                let (goal, close) = close_in(
                    self.anchor,
                    self.grasp,
                    s.wrist,
                    self.phase_time,
                    self.close_early,
                    tol,
                );
                if (s.can - self.aimed_at).norm() > CAN_MOVED && standing {
                    // The palm pushed the can away: back off, aim again.
                    self.enter(Phase::ReachBehind, s, cx);
                } else if close {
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
            Phase::Lift | Phase::Carry | Phase::Lower if cx.per_second(cx.params.drop_rate) => {
                // A slip of the hand: it opens while carrying.
                self.enter(Phase::Release, s, cx);
                self.anchor
            }
            Phase::Lift => {
                let carry = cx.carry_height(CARRY_HEIGHT);
                let top = Vector3::new(self.anchor.x, self.anchor.y, carry);
                let goal = paced(self.anchor, top, CARRY_SPEED, self.phase_time);
                if self.phase_time > 0.8 && !self.can_in_hand(s) {
                    self.enter(Phase::Retreat, s, cx);
                } else if s.wrist.z > carry - tol {
                    self.enter(Phase::Carry, s, cx);
                }
                goal
            }
            Phase::Carry => {
                let over = self.over_tray(s);
                let end = Vector3::new(over.x, over.y, cx.carry_height(CARRY_HEIGHT));
                let goal = paced(self.anchor, end, CARRY_SPEED, self.phase_time);
                if !self.can_in_hand(s) {
                    self.enter(Phase::Retreat, s, cx);
                } else if (s.wrist - end).norm() < tol {
                    self.enter(Phase::Lower, s, cx);
                }
                goal
            }
            Phase::Lower => {
                let end = self.over_tray(s);
                let goal = paced(self.anchor, end, CARRY_SPEED, self.phase_time);
                if !self.can_in_hand(s) {
                    self.enter(Phase::Retreat, s, cx);
                } else if (s.wrist - end).norm() < tol {
                    self.enter(Phase::Release, s, cx);
                }
                goal
            }
            Phase::Release => {
                self.grip = 0.0;
                if hand_moved(self.phase_time, cx.params) {
                    self.enter(Phase::Retreat, s, cx);
                }
                self.anchor
            }
            Phase::Retreat => {
                self.grip = 0.0;
                let goal = self.anchor + Vector3::new(-0.08, 0.0, 0.06);
                // The can is not in the tray but still stands: try again.
                if self.phase_time > 1.5 && !in_tray(s) && standing {
                    self.enter(Phase::ReachBehind, s, cx);
                }
                goal
            }
        }
    }

    /// Where the wrist releases the can over the tray.
    fn over_tray(&self, s: &Seen) -> Vector3<f64> {
        let can_centre = s.tray + Vector3::new(0.0, 0.0, RELEASE_CLEARANCE + CAN_HALF_HEIGHT);
        can_centre + Vector3::from(GRASP_OFFSET) + self.place_offset
    }
}

impl TaskPlan for HandPickPlacePlan {
    fn task(&self) -> TaskId {
        TaskId::HandPickPlace
    }

    fn reset(&mut self, view: &SceneView, cx: &mut PlanContext<'_>) {
        let s = seen(view);
        self.grip = 0.0;
        self.can_rest_z = s.can.z;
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
            Phase::Lower => "lower",
            Phase::Release => "release",
            Phase::Retreat => "retreat",
        }
    }

    fn wrist_orientation(&self) -> Option<UnitQuaternion<f64>> {
        Some(side_grasp_orientation())
    }
}
