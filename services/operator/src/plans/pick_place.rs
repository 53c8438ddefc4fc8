//! The pick-and-place plan: reach above the cube, descend, close, lift,
//! carry over the container, lower, release, retreat; retry a failed grasp
//! or a missed placement.

use nalgebra::Vector3;
use shared_types::TaskId;

use crate::plan::{Intent, PlanContext, TaskPlan, v3};
use crate::view::SceneView;

/// Height above the cube of the approach point (m).
const APPROACH_HEIGHT: f64 = 0.10;
/// Carry height of the TCP (m).
const CARRY_HEIGHT: f64 = 0.17;
/// TCP height above the target when releasing (m).
const RELEASE_HEIGHT: f64 = 0.035;
/// Further than this from the TCP, the cube is not in the hand (m).
const CUBE_IN_HAND: f64 = 0.045;
/// The cube this far above where it rested is off the table (m).
const LIFTED: f64 = 0.02;

/// Where the surrogate is in the task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    ReachAbove,
    Descend,
    Close,
    Lift,
    Carry,
    Lower,
    Release,
    Retreat,
}

/// The pick-and-place phase plan.
#[derive(Debug, Clone)]
pub struct PickPlacePlan {
    phase: Phase,
    phase_time: f64,
    grip: f32,
    aim: Vector3<f64>,
    place_offset: Vector3<f64>,
    close_early: bool,
    anchor: Vector3<f64>,
    /// Height of the cube's centre at rest on the table.
    cube_rest_z: f64,
}

impl Default for PickPlacePlan {
    fn default() -> Self {
        Self {
            phase: Phase::ReachAbove,
            phase_time: 0.0,
            grip: 0.0,
            aim: Vector3::zeros(),
            place_offset: Vector3::zeros(),
            close_early: false,
            anchor: Vector3::zeros(),
            cube_rest_z: 0.0,
        }
    }
}

/// What the plan reads off the observation.
struct Seen {
    cube: Vector3<f64>,
    target: Vector3<f64>,
    tcp: Vector3<f64>,
}

fn seen(view: &SceneView) -> Seen {
    let cube = view.vector("cube_position");
    let to_target = view.vector("target_from_cube");
    // Summed in f32, as the observation's own values.
    let target = [0, 1, 2].map(|i| cube[i] + to_target[i]);
    Seen {
        cube: v3(cube),
        target: v3(target),
        tcp: v3(view.tcp),
    }
}

fn placed(s: &Seen) -> bool {
    (s.cube.xy() - s.target.xy()).norm() < 0.06 && s.cube.z < s.target.z + 0.03
}

impl PickPlacePlan {
    fn enter(&mut self, phase: Phase, s: &Seen, cx: &mut PlanContext<'_>) {
        self.phase = phase;
        self.phase_time = 0.0;
        match phase {
            Phase::ReachAbove => {
                self.aim = cx.aim();
                self.close_early = cx.chance(cx.params.early_close);
                self.grip = 0.0;
            }
            Phase::Carry => {
                self.place_offset = cx.place_aim(cx.params.place_error);
            }
            Phase::Lift | Phase::Release | Phase::Retreat | Phase::Close => self.anchor = s.tcp,
            Phase::Descend | Phase::Lower => {}
        }
    }

    /// Moves the phase on to what the operator sees the robot has already
    /// done, whoever did it: under shared control the agent may grasp,
    /// lift or place ahead of the operator's own plan.
    fn follow_the_scene(&mut self, s: &Seen, cx: &mut PlanContext<'_>) {
        let cube_in_hand = (s.cube - s.tcp).norm() < CUBE_IN_HAND;
        let lifted = s.cube.z > self.cube_rest_z + LIFTED;
        match self.phase {
            Phase::ReachAbove | Phase::Descend | Phase::Close if cube_in_hand && lifted => {
                // The robot has the cube up: hold it and lift on.
                self.grip = 1.0;
                self.enter(Phase::Lift, s, cx);
            }
            Phase::Lift | Phase::Carry if !cube_in_hand && placed(s) => {
                self.enter(Phase::Retreat, s, cx);
            }
            _ => {}
        }
    }

    fn goal(&mut self, s: &Seen, cx: &mut PlanContext<'_>) -> Vector3<f64> {
        self.follow_the_scene(s, cx);
        let (cube, target, tcp) = (s.cube, s.target, s.tcp);
        let tol = cx.params.tolerance;
        let cube_in_hand = (cube - tcp).norm() < CUBE_IN_HAND;
        match self.phase {
            Phase::ReachAbove => {
                let goal =
                    cube + Vector3::new(self.aim.x, self.aim.y, 0.0) + cx.approach(APPROACH_HEIGHT);
                // Already over the cube and lower (the agent went first).
                let over = (tcp.xy() - goal.xy()).norm() < tol && tcp.z < goal.z;
                if over || (tcp - goal).norm() < tol {
                    self.enter(Phase::Descend, s, cx);
                }
                goal
            }
            Phase::Descend => {
                let goal = cube + self.aim;
                // An early closer grips while still well above the cube.
                let early = self.close_early && tcp.z - cube.z < 0.045;
                if early || (tcp - goal).norm() < 0.6 * tol {
                    self.enter(Phase::Close, s, cx);
                }
                goal
            }
            Phase::Close => {
                self.grip = 1.0;
                if self.phase_time >= cx.params.grip_wait {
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
                let goal = Vector3::new(self.anchor.x, self.anchor.y, carry);
                if self.phase_time > 0.6 && !cube_in_hand {
                    self.enter(Phase::ReachAbove, s, cx);
                } else if tcp.z > carry - tol {
                    self.enter(Phase::Carry, s, cx);
                }
                goal
            }
            Phase::Carry => {
                let over = target + self.place_offset;
                let goal = Vector3::new(over.x, over.y, cx.carry_height(CARRY_HEIGHT));
                if !cube_in_hand {
                    self.enter(Phase::ReachAbove, s, cx);
                } else if (tcp - goal).norm() < tol {
                    self.enter(Phase::Lower, s, cx);
                }
                goal
            }
            Phase::Lower => {
                let goal = target + self.place_offset + Vector3::new(0.0, 0.0, RELEASE_HEIGHT);
                if !cube_in_hand {
                    self.enter(Phase::Retreat, s, cx);
                } else if (tcp - goal).norm() < tol {
                    self.enter(Phase::Release, s, cx);
                }
                goal
            }
            Phase::Release => {
                self.grip = 0.0;
                if self.phase_time >= cx.params.grip_wait {
                    self.enter(Phase::Retreat, s, cx);
                }
                self.anchor
            }
            Phase::Retreat => {
                self.grip = 0.0;
                let goal = self.anchor + Vector3::new(0.0, 0.0, 0.10);
                // The cube is not in the container and not moving: try again.
                if self.phase_time > 1.5 && !placed(s) {
                    self.enter(Phase::ReachAbove, s, cx);
                }
                goal
            }
        }
    }
}

impl TaskPlan for PickPlacePlan {
    fn task(&self) -> TaskId {
        TaskId::GripperPickPlace
    }

    fn reset(&mut self, view: &SceneView, cx: &mut PlanContext<'_>) {
        let s = seen(view);
        self.grip = 0.0;
        self.cube_rest_z = s.cube.z;
        self.enter(Phase::ReachAbove, &s, cx);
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
            Phase::ReachAbove => "reach-above",
            Phase::Descend => "descend",
            Phase::Close => "close",
            Phase::Lift => "lift",
            Phase::Carry => "carry",
            Phase::Lower => "lower",
            Phase::Release => "release",
            Phase::Retreat => "retreat",
        }
    }
}
