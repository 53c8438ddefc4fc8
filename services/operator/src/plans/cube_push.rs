//! The cube-push plan: reach above a point behind the cube (seen from the
//! target), lower the closed fingers to the table there, push the cube
//! along the line to the target, back off; re-place the pusher when the
//! cube drifts off the line.

use nalgebra::{Vector2, Vector3};
use shared_types::TaskId;

use crate::plan::{Intent, PlanContext, TaskPlan, v3};
use crate::view::SceneView;

/// Half the cube's edge plus half the pusher's (the closed fingers) (m).
const CONTACT: f64 = 0.025 + 0.012;
/// Clearance behind the cube before a push starts (m).
const CLEARANCE: f64 = 0.03;
/// Height of the TCP while pushing (m): fingertips just off the table.
const PUSH_HEIGHT: f64 = 0.025;
/// Height of the approach above the table (m).
const APPROACH_HEIGHT: f64 = 0.12;
/// How far ahead of the contact point the hand leads while pushing (m).
const LEAD: f64 = 0.03;
/// The pusher this far off the cube-target line: re-place it (m).
const OFF_LINE: f64 = 0.018;
/// The cube this close to the target: done (m).
const CLOSE_ENOUGH: f64 = 0.008;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    ReachAbove,
    Descend,
    Push,
    BackOff,
}

/// The cube-push phase plan.
#[derive(Debug, Clone)]
pub struct CubePushPlan {
    phase: Phase,
    phase_time: f64,
    aim: Vector3<f64>,
    /// Where the operator believes the target is, relative to the real one.
    target_error: Vector3<f64>,
    anchor: Vector3<f64>,
    /// Push direction fixed when the push starts.
    direction: Vector2<f64>,
}

impl Default for CubePushPlan {
    fn default() -> Self {
        Self {
            phase: Phase::ReachAbove,
            phase_time: 0.0,
            aim: Vector3::zeros(),
            target_error: Vector3::zeros(),
            anchor: Vector3::zeros(),
            direction: Vector2::y(),
        }
    }
}

struct Seen {
    cube: Vector3<f64>,
    target: Vector3<f64>,
    tcp: Vector3<f64>,
}

fn seen(view: &SceneView) -> Seen {
    let cube = v3(view.from_tcp("cube_from_tcp"));
    Seen {
        cube,
        target: cube + v3(view.vector("target_from_cube")),
        tcp: v3(view.tcp),
    }
}

/// Unit vector from `from` to `to` in the table plane (+y when they meet).
fn toward(from: &Vector3<f64>, to: &Vector3<f64>) -> Vector2<f64> {
    let d = to.xy() - from.xy();
    if d.norm() > 1e-6 {
        d.normalize()
    } else {
        Vector2::y()
    }
}

impl CubePushPlan {
    fn enter(&mut self, phase: Phase, s: &Seen, cx: &mut PlanContext<'_>) {
        self.phase = phase;
        self.phase_time = 0.0;
        match phase {
            Phase::ReachAbove => {
                self.aim = cx.aim();
                let e = 0.2 * cx.params.place_error;
                self.target_error = Vector3::new(cx.gauss(e), cx.gauss(e), 0.0);
            }
            Phase::Push => self.direction = toward(&s.cube, &self.target(s)),
            Phase::BackOff => self.anchor = s.tcp,
            Phase::Descend => {}
        }
    }

    fn target(&self, s: &Seen) -> Vector3<f64> {
        s.target + self.target_error
    }

    /// The point behind the cube on the line from the target, at `height`.
    fn behind(&self, s: &Seen, height: f64) -> Vector3<f64> {
        let dir = toward(&s.cube, &self.target(s));
        let p = s.cube.xy() - dir * (CONTACT + CLEARANCE);
        Vector3::new(p.x, p.y, height) + self.aim
    }

    fn goal(&mut self, s: &Seen, cx: &mut PlanContext<'_>) -> Vector3<f64> {
        let tol = cx.params.tolerance;
        let target = self.target(s);
        match self.phase {
            Phase::ReachAbove => {
                let goal = self.behind(s, cx.approach(APPROACH_HEIGHT).z);
                if (s.tcp - goal).norm() < tol {
                    self.enter(Phase::Descend, s, cx);
                }
                goal
            }
            Phase::Descend => {
                let goal = self.behind(s, PUSH_HEIGHT);
                if (s.tcp - goal).norm() < 0.6 * tol {
                    self.enter(Phase::Push, s, cx);
                }
                goal
            }
            Phase::Push => {
                let dir = toward(&s.cube, &target);
                let to_go = (target.xy() - s.cube.xy()).norm();
                // The pusher's distance from the line through the cube.
                let rel = s.tcp.xy() - s.cube.xy();
                let off_line = (rel - dir * rel.dot(&dir)).norm();
                let behind = rel.dot(&dir) < 0.0;
                let lead = LEAD.min(to_go);
                let p = s.cube.xy() - dir * CONTACT + dir * lead;
                let goal = Vector3::new(p.x, p.y, PUSH_HEIGHT + self.aim.z);
                if to_go < CLOSE_ENOUGH {
                    self.enter(Phase::BackOff, s, cx);
                } else if off_line > OFF_LINE || !behind || dir.dot(&self.direction) < 0.7 {
                    // The cube turned off the line: lift and place again.
                    self.enter(Phase::BackOff, s, cx);
                }
                goal
            }
            Phase::BackOff => {
                let back = self.anchor.xy() - self.direction * 0.03;
                let goal = Vector3::new(back.x, back.y, APPROACH_HEIGHT);
                if self.phase_time > 0.8 {
                    let done = (s.target.xy() - s.cube.xy()).norm() < 0.015;
                    if !done {
                        self.enter(Phase::ReachAbove, s, cx);
                    }
                }
                goal
            }
        }
    }
}

impl TaskPlan for CubePushPlan {
    fn task(&self) -> TaskId {
        TaskId::GripperCubePush
    }

    fn reset(&mut self, view: &SceneView, cx: &mut PlanContext<'_>) {
        self.enter(Phase::ReachAbove, &seen(view), cx);
    }

    fn intent(&mut self, view: &SceneView, cx: &mut PlanContext<'_>) -> Intent {
        let goal = self.goal(&seen(view), cx);
        self.phase_time += cx.period;
        Intent { goal, grip: 1.0 }
    }

    fn phase(&self) -> &'static str {
        match self.phase {
            Phase::ReachAbove => "reach-above",
            Phase::Descend => "descend",
            Phase::Push => "push",
            Phase::BackOff => "back-off",
        }
    }
}
