//! ik-blend: from the operator's input to the command the driver applies.
//!
//! Each tick: the operator's hand motion since the previous tick moves the
//! measured TCP pose to a TCP target (relative, clutched retargeting) and
//! the damped-least-squares IK turns it into the human delta action `a_h`
//! (7 joint deltas + gripper width delta) — [`retarget`]; the blend picks the
//! command from `a_h` and the agent's shared action `a_s` when one arrived in
//! time — [`blend`]; safety limits make the result fit to send to a motor —
//! [`safety`]. [`IkBlend`] chains the three; [`IkBlendStage`] is what both
//! runners drive (the generic process runner, `teleop_processes::runner`,
//! and the in-process one). For the hand
//! tasks, [`hand_retarget`] turns a hand tracker's wrist pose and
//! fingertips into the hand's 28-value `a_h`, [`hand_safety`] bounds it
//! and [`hand_blend`] chains them as [`IkBlend`] does for the arm;
//! [`IkBlendStage`] runs whichever the task's robot needs.

#![warn(missing_docs)]

pub mod blend;
mod clutch;
mod graph_stage;
pub mod hand_blend;
pub mod hand_retarget;
pub mod hand_safety;
mod recent;
pub mod retarget;
pub mod safety;
mod settings;
mod stage;

pub use blend::{BlendDecision, blend, choose};
pub use hand_blend::{HAND_SCALE, HandBlend, HandCommand};
pub use hand_retarget::{HandActionOutput, HandActionSolver, MeasuredHand};
pub use hand_safety::{HAND_ACTION_DIM, HandLimits};
pub use recent::{RECENT_OBSERVATIONS, RecentObservations};
pub use retarget::{HumanActionOutput, HumanActionSolver, OrientationMapping, Retargeting};
pub use safety::{SafetyCounters, SafetyLimits};
pub use settings::IkBlendSettings;
pub use stage::{HumanStep, IkBlendStage, UnsupportedTask, apply_control};

use shared_types::{CommandSource, OperatorInput};
use teleop_kinematics::panda::DOF;

/// The widest gripper-task action: 7 joint deltas + the gripper width
/// delta. A task whose action has no gripper uses the first 7 values (its
/// gripper value is always 0 here).
pub const ACTION_DIM: usize = DOF + 1;

/// What the robot measured, as far as ik-blend needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredArm {
    /// Joint positions (rad).
    pub q: [f32; DOF],
    /// Gripper opening (m).
    pub gripper_width: f32,
}

/// The outcome of one tick of ik-blend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput {
    /// The human action `a_h` (after the per-tick limits of retargeting).
    pub human_action: [f32; ACTION_DIM],
    /// Whether the IK met its tolerance.
    pub ik_converged: bool,
    /// The command to send.
    pub command: [f32; ACTION_DIM],
    /// What the command was made from.
    pub source: CommandSource,
    /// `shared_types::Command::FLAG_*` bits.
    pub flags: u32,
}

/// The whole per-tick pipeline of ik-blend, without I/O.
#[derive(Debug, Clone)]
pub struct IkBlend {
    solver: HumanActionSolver,
    limits: SafetyLimits,
    counters: SafetyCounters,
    action_dim: usize,
}

impl IkBlend {
    /// An ik-blend with `retargeting` and per-tick `limits`, for a task
    /// whose action is 7 joint deltas and the gripper's.
    pub fn new(retargeting: Retargeting, limits: SafetyLimits) -> Self {
        Self::with_action_dim(retargeting, limits, ACTION_DIM)
    }

    /// Like [`IkBlend::new`] for a task whose action is the first
    /// `action_dim` values (7: joints only, the gripper held by the task;
    /// 8: joints and gripper).
    ///
    /// # Panics
    /// If `action_dim` is not 7 or 8 (see [`IkBlendStage::new`] for the
    /// checked way).
    pub fn with_action_dim(
        retargeting: Retargeting,
        limits: SafetyLimits,
        action_dim: usize,
    ) -> Self {
        assert!(
            action_dim == DOF || action_dim == ACTION_DIM,
            "ik-blend drives 7 joints and optionally the gripper, not {action_dim} values"
        );
        Self {
            solver: HumanActionSolver::new(retargeting, limits),
            limits,
            counters: SafetyCounters::default(),
            action_dim,
        }
    }

    /// How many values of [`TickOutput`]'s actions the task uses.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// The safety counters so far.
    pub fn counters(&self) -> &SafetyCounters {
        &self.counters
    }

    /// The human action for `input` at the measured state, without blending.
    /// The mapping is relative to the previous input's hand pose, so call
    /// this once per input, in order (as [`IkBlend::tick`] does).
    /// A task without a gripper value ignores the grip channel (a NaN
    /// there does not invalidate the hand pose).
    pub fn human_action(&mut self, arm: &MeasuredArm, input: &OperatorInput) -> HumanActionOutput {
        let mut out = if self.action_dim == ACTION_DIM {
            self.solver.solve(arm, input)
        } else {
            let input = OperatorInput {
                grip: 0.0,
                ..*input
            };
            self.solver.solve(arm, &input)
        };
        out.action[self.action_dim..].fill(0.0);
        out
    }

    /// One tick: `a_h` from the input, blended with `shared` (the agent's
    /// reply, when it came in time) at `gamma`, then made safe.
    pub fn tick(
        &mut self,
        arm: &MeasuredArm,
        input: &OperatorInput,
        gamma: f32,
        shared: Option<&[f32]>,
    ) -> TickOutput {
        let human = self.human_action(arm, input);
        self.command(arm, &human, gamma, shared)
    }

    /// The second half of [`IkBlend::tick`], for callers that ask the agent
    /// for `shared` after seeing `human`.
    pub fn command(
        &mut self,
        arm: &MeasuredArm,
        human: &HumanActionOutput,
        gamma: f32,
        shared: Option<&[f32]>,
    ) -> TickOutput {
        let decision = if human.valid {
            blend(&human.action, self.action_dim, gamma, shared)
        } else {
            BlendDecision {
                action: [0.0; ACTION_DIM],
                source: CommandSource::Hold,
            }
        };
        if decision.source == CommandSource::FallbackHuman {
            self.counters.assist_fallbacks += 1;
        }
        let mut safe = self
            .limits
            .apply(&arm.q, decision.action, &mut self.counters);
        safe.action[self.action_dim..].fill(0.0);
        TickOutput {
            human_action: human.action,
            ik_converged: human.converged,
            command: safe.action,
            source: if safe.rejected {
                CommandSource::Hold
            } else {
                decision.source
            },
            flags: safe.flags,
        }
    }

    /// Counts an operator input that had no observation of its tick.
    pub fn count_stale_input(&mut self) {
        self.counters.stale_inputs += 1;
    }
}
