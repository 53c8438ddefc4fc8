//! The drawer plan: reach above the gap behind the handle bar, lower the
//! closed fingers into it, pull the drawer out to its target opening,
//! lift out; retry when the fingers land on the bar or slip off it.
//!
//! The operator is told how far to open the drawer ([`TOLD_OPENING`]) and
//! judges how far it is open by how far it has seen the handle move since
//! the episode began, as a person would: it does not read the
//! simulation's remaining opening.

use nalgebra::Vector3;
use shared_types::TaskId;

use crate::plan::{Intent, PlanContext, TaskPlan, v3};
use crate::view::SceneView;

/// The gap the fingers hook into lies this far from the bar's centre
/// toward the cabinet (+x) (m): what a person sees of the handle.
const HOOK_OFFSET_X: f64 = 0.0325;
/// The TCP this far below the bar's centre is hooked (m).
const HOOK_DEPTH: f64 = 0.01;
/// Height above the hook point of the approach point (m).
const APPROACH_HEIGHT: f64 = 0.08;
/// Further than this from the hook point while pulling, the fingers have
/// slipped off the handle (m).
const SLIPPED: f64 = 0.03;
/// Stuck this long on the way down (fingers on the bar): try again (s).
const DESCEND_PATIENCE: f64 = 2.0;
/// Remaining opening at which the operator judges the drawer open (m).
const OPEN_ENOUGH: f64 = 0.004;
/// How far the operator is told to open the drawer (m): the task's
/// instruction (the simulation's target opening; a test checks they
/// agree).
pub const TOLD_OPENING: f64 = 0.15;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    ReachAbove,
    Descend,
    Pull,
    LiftOut,
}

/// The drawer phase plan.
#[derive(Debug, Clone)]
pub struct DrawerPlan {
    phase: Phase,
    phase_time: f64,
    aim: Vector3<f64>,
    /// How far off the operator judges the target opening (m).
    judgement: f64,
    anchor: Vector3<f64>,
    /// Where it saw the handle when the episode began (the drawer shut).
    handle_at_start: Vector3<f64>,
}

impl Default for DrawerPlan {
    fn default() -> Self {
        Self {
            phase: Phase::ReachAbove,
            phase_time: 0.0,
            aim: Vector3::zeros(),
            judgement: 0.0,
            anchor: Vector3::zeros(),
            handle_at_start: Vector3::zeros(),
        }
    }
}

struct Seen {
    /// Where the fingers go: in the gap behind the bar, below its centre.
    hook: Vector3<f64>,
    /// How much further it should open, as the operator judges it from
    /// the handle's travel (the drawer opens toward -x).
    remaining: f64,
    tcp: Vector3<f64>,
}

/// Where the handle bar's centre is.
fn handle(view: &SceneView) -> Vector3<f64> {
    v3(view.from_tcp("handle_from_tcp"))
}

fn seen(view: &SceneView, handle_at_start: &Vector3<f64>) -> Seen {
    let handle = handle(view);
    Seen {
        hook: handle + Vector3::new(HOOK_OFFSET_X, 0.0, -HOOK_DEPTH),
        remaining: TOLD_OPENING - (handle_at_start.x - handle.x),
        tcp: v3(view.tcp),
    }
}

impl DrawerPlan {
    fn enter(&mut self, phase: Phase, s: &Seen, cx: &mut PlanContext<'_>) {
        self.phase = phase;
        self.phase_time = 0.0;
        match phase {
            Phase::ReachAbove => {
                self.aim = cx.aim();
                // A sloppy operator misjudges where "open" is.
                self.judgement = cx.gauss(0.3 * cx.params.place_error);
            }
            Phase::LiftOut => self.anchor = s.tcp,
            Phase::Descend | Phase::Pull => {}
        }
    }

    fn goal(&mut self, s: &Seen, cx: &mut PlanContext<'_>) -> Vector3<f64> {
        let tol = cx.params.tolerance;
        let open = (s.remaining - self.judgement).abs() < OPEN_ENOUGH;
        match self.phase {
            Phase::ReachAbove => {
                let goal = s.hook + self.aim + cx.approach(APPROACH_HEIGHT);
                if (s.tcp - goal).norm() < tol {
                    self.enter(Phase::Descend, s, cx);
                }
                goal
            }
            Phase::Descend => {
                let goal = s.hook + self.aim;
                if (s.tcp - goal).norm() < 0.6 * tol {
                    self.enter(Phase::Pull, s, cx);
                } else if self.phase_time > DESCEND_PATIENCE {
                    self.enter(Phase::ReachAbove, s, cx);
                }
                goal
            }
            Phase::Pull if cx.per_second(cx.params.drop_rate) => {
                // A slip of the hand: it lets go of the handle.
                self.enter(Phase::LiftOut, s, cx);
                self.anchor
            }
            Phase::Pull => {
                // The hand and the drawer move together now: where the TCP
                // is once the drawer is at the opening the operator aims
                // for (the drawer opens toward -x), at the hook's height.
                let hooked = s.hook + self.aim;
                let goal =
                    Vector3::new(s.tcp.x - (s.remaining - self.judgement), hooked.y, hooked.z);
                if (s.tcp - s.hook).norm() > SLIPPED {
                    self.enter(Phase::ReachAbove, s, cx);
                } else if open && self.phase_time > 0.3 {
                    self.enter(Phase::LiftOut, s, cx);
                }
                goal
            }
            Phase::LiftOut => {
                let goal = self.anchor + Vector3::new(0.0, 0.0, APPROACH_HEIGHT);
                // Not open after all (pulled too little or too far): again.
                if self.phase_time > 1.5 && s.remaining.abs() > 0.01 {
                    self.enter(Phase::ReachAbove, s, cx);
                }
                goal
            }
        }
    }
}

impl TaskPlan for DrawerPlan {
    fn task(&self) -> TaskId {
        TaskId::GripperArticulated
    }

    fn reset(&mut self, view: &SceneView, cx: &mut PlanContext<'_>) {
        self.handle_at_start = handle(view);
        self.enter(Phase::ReachAbove, &seen(view, &self.handle_at_start), cx);
    }

    fn intent(&mut self, view: &SceneView, cx: &mut PlanContext<'_>) -> Intent {
        let goal = self.goal(&seen(view, &self.handle_at_start), cx);
        self.phase_time += cx.period;
        Intent { goal, grip: 1.0 }
    }

    fn phase(&self) -> &'static str {
        match self.phase {
            Phase::ReachAbove => "reach-above",
            Phase::Descend => "descend",
            Phase::Pull => "pull",
            Phase::LiftOut => "lift-out",
        }
    }
}
