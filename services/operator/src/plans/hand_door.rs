//! The hand door plan: bring the open hand below the lever handle, rise
//! in front of it, close the fingers over it (the wrap synergy hooks the
//! bar), turn the handle down with the wrist, swing the wrist out with the
//! door about its hinge; let go and try again when the handle slipped out
//! (the wrist and the grip point, seen in the same view, drifted apart:
//! comparing the door with the operator's own goal instead made a lagging
//! operator let go of a handle it still held, 0 of 40 unskilled episodes
//! against 37 of 40).
//!
//! The operator sees the handle's grip point and orientation and the
//! door's base (its hinge's foot). The hook pose is fixed relative to the
//! handle ([`HOOK_OFFSET`], the scripted grasp of the sim's door test):
//! the wrist 3 cm in front of the grip point and 7.5 cm below it, so the
//! knuckles sit 2 cm over the bar. The orientation follows the handle:
//! palm facing the door, fingers up, turned down with the lever and out
//! with the door.

use nalgebra::{UnitQuaternion, Vector3};
use shared_types::TaskId;

use crate::plan::{
    Intent, PlanContext, SETTLE_TIME, TaskPlan, close_in, hand_moved, on_the_way_in, v3,
};
use crate::view::SceneView;

pub use teleop_kinematics::hand::hook_orientation;

/// The wrist relative to the handle's grip point when hooked, in the
/// door's frame (m): in front of the bar and below it.
pub const HOOK_OFFSET: [f64; 3] = [-0.03, 0.0, -0.075];
/// How far below the hook the hand waits before rising in (m).
const BELOW: f64 = 0.06;
/// The grip point's distance along the bar from the spindle (m): the
/// operator sees the lever's length.
const LEVER_GRIP: f64 = 0.07;
/// How far the operator turns the handle down (rad): past where it feels
/// the latch go (0.5 rad).
const TURN_TARGET: f64 = 0.7;
/// Seen turned this far, the handle has let the latch go (rad).
const TURN_SEEN: f64 = 0.5;
/// How fast the operator turns the handle (rad/s).
const TURN_RATE: f64 = 0.6;
/// How far the operator swings the door open (rad).
const SWING_TARGET: f64 = 0.8;
/// How fast it swings the door (rad/s).
const SWING_RATE: f64 = 0.3;
/// The wrist seen this much further from the grip point than when it
/// hooked the handle, the handle slipped out (m).
const LOST_DISTANCE: f64 = 0.04;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Reach,
    RiseIn,
    Close,
    Turn,
    Pull,
    Release,
    Retreat,
}

/// What the operator sees of the door.
struct Seen {
    grip: Vector3<f64>,
    handle: UnitQuaternion<f64>,
    hinge: Vector3<f64>,
    wrist: Vector3<f64>,
}

fn seen(view: &SceneView) -> Seen {
    Seen {
        grip: v3(view.vector("handle_position")),
        handle: view.quaternion("handle_orientation"),
        hinge: v3(view.vector("door_base_position")),
        wrist: v3(view.tcp),
    }
}

impl Seen {
    /// The handle's bar direction (from the spindle toward the grip).
    fn bar(&self) -> Vector3<f64> {
        self.handle * Vector3::y()
    }

    /// How far the door is open (rad), from the bar's heading.
    fn door_angle(&self) -> f64 {
        let b = self.bar();
        b.x.atan2(b.y)
    }

    /// The door's turn from shut, about the hinge (-z).
    fn door_turn(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&-Vector3::z_axis(), self.door_angle())
    }

    /// How far the handle is turned down (rad), from the bar's slope.
    fn handle_angle(&self) -> f64 {
        let b = self.bar();
        (-b.z).atan2(b.xy().norm())
    }

    /// The spindle's axis point.
    fn pivot(&self) -> Vector3<f64> {
        self.grip - self.bar() * LEVER_GRIP
    }
}

/// The hand door phase plan.
#[derive(Debug, Clone)]
pub struct HandDoorPlan {
    phase: Phase,
    phase_time: f64,
    grip: f32,
    aim: Vector3<f64>,
    close_early: bool,
    anchor: Vector3<f64>,
    /// The hook point committed to on the way in.
    hook: Vector3<f64>,
    /// The spindle's axis point and the door's axis (-x turned with the
    /// door) when the turn started.
    pivot: Vector3<f64>,
    turn_axis: Vector3<f64>,
    hinge: Vector3<f64>,
    /// The door's angle when the turn started.
    swing_from: f64,
    /// How far the wrist was from the grip point when it hooked it (m).
    hook_reach: f64,
    /// The orientation the operator holds now.
    orientation: UnitQuaternion<f64>,
}

impl Default for HandDoorPlan {
    fn default() -> Self {
        Self {
            phase: Phase::Reach,
            phase_time: 0.0,
            grip: 0.0,
            aim: Vector3::zeros(),
            close_early: false,
            anchor: Vector3::zeros(),
            hook: Vector3::zeros(),
            pivot: Vector3::zeros(),
            turn_axis: -Vector3::x(),
            hinge: Vector3::zeros(),
            swing_from: 0.0,
            hook_reach: 0.0,
            orientation: hook_orientation(),
        }
    }
}

/// `p` turned by `angle` about the line through `point` along `axis`.
fn turned(p: Vector3<f64>, point: Vector3<f64>, axis: Vector3<f64>, angle: f64) -> Vector3<f64> {
    let r = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
    point + r * (p - point)
}

impl HandDoorPlan {
    /// Where the wrist hooks the handle it sees (with the operator's aim).
    fn hook_point(&self, s: &Seen) -> Vector3<f64> {
        s.grip + s.door_turn() * Vector3::from(HOOK_OFFSET) + self.aim
    }

    fn enter(&mut self, phase: Phase, s: &Seen, cx: &mut PlanContext<'_>) {
        self.phase = phase;
        self.phase_time = 0.0;
        self.anchor = s.wrist;
        match phase {
            Phase::Reach => {
                self.aim = cx.aim();
                self.close_early = cx.chance(cx.params.early_close);
                self.grip = 0.0;
                self.orientation = s.door_turn() * hook_orientation();
            }
            Phase::RiseIn => self.hook = self.hook_point(s),
            Phase::Turn => {
                self.pivot = s.pivot();
                self.turn_axis = s.door_turn() * -Vector3::x();
                self.hinge = s.hinge;
                self.swing_from = s.door_angle();
                self.hook_reach = (s.wrist - s.grip).norm();
            }
            Phase::Close | Phase::Pull | Phase::Release | Phase::Retreat => {}
        }
    }

    /// The wrist's goal and orientation with the handle turned by `turn`
    /// and the door swung by `swing` from where they started.
    fn hooked(&self, turn: f64, swing: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let t = turned(self.hook, self.pivot, self.turn_axis, turn);
        let p = turned(t, self.hinge, -Vector3::z(), swing);
        let r_turn =
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(self.turn_axis), turn);
        let r_swing = UnitQuaternion::from_axis_angle(&-Vector3::z_axis(), swing);
        let start = UnitQuaternion::from_axis_angle(&-Vector3::z_axis(), self.swing_from);
        (p, r_swing * r_turn * start * hook_orientation())
    }

    fn goal(&mut self, s: &Seen, cx: &mut PlanContext<'_>) -> Vector3<f64> {
        let tol = cx.params.tolerance;
        match self.phase {
            Phase::Reach => {
                let hook = self.hook_point(s);
                let goal = hook - Vector3::new(0.0, 0.0, BELOW);
                if on_the_way_in(goal, hook, s.wrist, tol) {
                    self.enter(Phase::RiseIn, s, cx);
                }
                goal
            }
            Phase::RiseIn => {
                let (goal, close) = close_in(
                    self.anchor,
                    self.hook,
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
                    self.enter(Phase::Turn, s, cx);
                }
                self.anchor
            }
            Phase::Turn | Phase::Pull if cx.per_second(cx.params.drop_rate) => {
                // A slip of the hand: it opens while turning or pulling.
                self.enter(Phase::Release, s, cx);
                self.anchor
            }
            Phase::Turn => {
                let turn = (self.phase_time * TURN_RATE).min(TURN_TARGET);
                let (goal, orientation) = self.hooked(turn, 0.0);
                self.orientation = orientation;
                let turned_in = turn >= TURN_TARGET;
                if turned_in && s.handle_angle() >= TURN_SEEN {
                    self.enter(Phase::Pull, s, cx);
                } else if turned_in && self.phase_time > TURN_TARGET / TURN_RATE + SETTLE_TIME {
                    // The handle did not turn with the hand: it slipped.
                    self.enter(Phase::Release, s, cx);
                }
                goal
            }
            Phase::Pull => {
                let swing = (self.phase_time * SWING_RATE).min(SWING_TARGET);
                let (goal, orientation) = self.hooked(TURN_TARGET, swing);
                self.orientation = orientation;
                // The hand and the handle as seen in the same view: a
                // lagging operator's goal runs ahead of both.
                if (s.wrist - s.grip).norm() > self.hook_reach + LOST_DISTANCE {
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
                let back = s.door_turn() * Vector3::new(-0.06, 0.0, -0.06);
                if self.phase_time > 1.5 {
                    self.enter(Phase::Reach, s, cx);
                }
                self.anchor + back
            }
        }
    }
}

impl TaskPlan for HandDoorPlan {
    fn task(&self) -> TaskId {
        TaskId::HandArticulated
    }

    fn reset(&mut self, view: &SceneView, cx: &mut PlanContext<'_>) {
        let s = seen(view);
        self.swing_from = 0.0;
        self.enter(Phase::Reach, &s, cx);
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
            Phase::Reach => "reach",
            Phase::RiseIn => "rise-in",
            Phase::Close => "close",
            Phase::Turn => "turn",
            Phase::Pull => "pull",
            Phase::Release => "release",
            Phase::Retreat => "retreat",
        }
    }

    fn wrist_orientation(&self) -> Option<UnitQuaternion<f64>> {
        Some(self.orientation)
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::params::OperatorParams;
    use crate::persona::Style;

    const GRIP: [f32; 3] = [0.55, 0.05, 0.95];

    /// The door shut, its handle level at [`GRIP`], the wrist at `wrist`.
    fn door_with_wrist_at(wrist: [f64; 3]) -> SceneView {
        let mut values = [0.0f32; 32];
        values[15..18].copy_from_slice(&wrist.map(|v| v as f32));
        values[18..21].copy_from_slice(&GRIP);
        values[21..25].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
        values[25..28].copy_from_slice(&[0.6, -0.4, 0.0]);
        values[28..32].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
        SceneView::new(
            TaskId::HandArticulated,
            values[15..18].try_into().unwrap(),
            0.0,
            &values,
        )
    }

    /// The phase after one tick of a skilled operator that starts reaching
    /// with the wrist at the hook point plus `from_hook`.
    fn phase_after_reset_at(from_hook: [f64; 3]) -> &'static str {
        let hook = Vector3::from(GRIP.map(f64::from)) + Vector3::from(HOOK_OFFSET);
        let wrist = hook + Vector3::from(from_hook);
        let view = door_with_wrist_at([wrist.x, wrist.y, wrist.z]);
        let (params, style) = (OperatorParams::SKILLED, Style::default());
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut cx = PlanContext {
            params: &params,
            style: &style,
            rng: &mut rng,
            period: 0.05,
        };
        let mut plan = HandDoorPlan::default();
        plan.reset(&view, &mut cx);
        plan.intent(&view, &mut cx);
        plan.phase()
    }

    #[test]
    fn a_wrist_the_agent_brought_to_the_bar_rises_in_without_going_below_first() {
        // At the hook, or between the wait below it and the hook.
        assert_eq!(phase_after_reset_at([0.0, 0.0, 0.0]), "rise-in");
        assert_eq!(phase_after_reset_at([0.0, 0.0, -0.03]), "rise-in");
        // Below the bar as planned.
        assert_eq!(phase_after_reset_at([0.0, 0.0, -BELOW]), "rise-in");
        // Elsewhere, the reach goes on: beside the bar, over it, far below.
        assert_eq!(phase_after_reset_at([0.0, 0.05, 0.0]), "reach");
        assert_eq!(phase_after_reset_at([0.0, 0.0, 0.04]), "reach");
        assert_eq!(phase_after_reset_at([0.0, 0.0, -0.15]), "reach");
    }
}
