//! The hand's per-tick pipeline, as [`crate::IkBlend`] is the arm's:
//! the hand tracker's input retargeted to the 28-value `a_h`
//! ([`crate::hand_retarget`]), the blend with the agent's reply
//! ([`crate::blend::choose`]), the hand's safety limits
//! ([`crate::hand_safety`]).

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use shared_types::{CommandSource, Observation, OperatorInput};
use teleop_kinematics::hand::FINGER_JOINTS;

use crate::blend::choose;
use crate::hand_retarget::{HandActionOutput, HandActionSolver, MeasuredHand};
use crate::hand_safety::{HAND_ACTION_DIM, HandLimits};
use crate::retarget::Retargeting;
use crate::safety::SafetyCounters;

/// The operator's hand is taken to be the robot hand's size: the
/// Shadow-like hand is human-sized.
pub const HAND_SCALE: f64 = 1.0;

impl MeasuredHand {
    /// The measured hand in an observation: the wrist is the robot state's
    /// TCP pose, the finger joints its first 22 joints. None when the
    /// orientation is degenerate.
    pub fn from_observation(obs: &Observation) -> Option<Self> {
        let r = &obs.robot;
        let o = r.tcp_orientation.map(f64::from);
        let quat = Quaternion::new(o[3], o[0], o[1], o[2]);
        let norm = quat.norm();
        if !norm.is_finite() || norm <= 1e-6 {
            return None;
        }
        let t = r.tcp_position.map(f64::from);
        Some(Self {
            wrist: Isometry3::from_parts(
                Translation3::new(t[0], t[1], t[2]),
                UnitQuaternion::from_quaternion(quat),
            ),
            q: core::array::from_fn(|i| f64::from(r.joint_positions[i])),
        })
    }

    fn q_f32(&self) -> [f32; FINGER_JOINTS] {
        self.q.map(|v| v as f32)
    }
}

/// One tick's hand command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandCommand {
    /// The command to send (28 values).
    pub command: [f32; HAND_ACTION_DIM],
    /// What the command was made from.
    pub source: CommandSource,
    /// `shared_types::Command::FLAG_*` bits.
    pub flags: u32,
}

/// The hand's pipeline with its state (the clutch, the counters).
#[derive(Debug, Clone)]
pub struct HandBlend {
    solver: HandActionSolver,
    limits: HandLimits,
    counters: SafetyCounters,
}

impl HandBlend {
    /// The pipeline for ticks within `limits`, the wrist retargeted by
    /// default (relative).
    pub fn new(limits: HandLimits) -> Self {
        Self::with_retargeting(Retargeting::default(), limits)
    }

    /// The pipeline with the wrist mapped by `retargeting`.
    pub fn with_retargeting(retargeting: Retargeting, limits: HandLimits) -> Self {
        Self {
            solver: HandActionSolver::new(retargeting, HAND_SCALE, limits),
            limits,
            counters: SafetyCounters::default(),
        }
    }

    /// The safety counters so far.
    pub fn counters(&self) -> &SafetyCounters {
        &self.counters
    }

    /// `a_h` for `input` from the measured hand (None: the observation had
    /// no usable wrist, and the action is invalid). Call once per input,
    /// in order: the wrist is clutched.
    pub fn human_action(
        &mut self,
        hand: Option<&MeasuredHand>,
        input: &OperatorInput,
    ) -> HandActionOutput {
        match hand {
            Some(hand) => self.solver.solve(hand, input),
            None => {
                self.solver.declutch();
                HandActionOutput {
                    action: [0.0; HAND_ACTION_DIM],
                    converged: false,
                    valid: false,
                }
            }
        }
    }

    /// The command from `human` and the agent's `shared` action at
    /// `gamma`, made safe at the measured hand (an invalid human action,
    /// or a non-finite one, holds still).
    pub fn command(
        &mut self,
        hand: Option<&MeasuredHand>,
        human: &HandActionOutput,
        gamma: f32,
        shared: Option<&[f32]>,
    ) -> HandCommand {
        let hold = HandCommand {
            command: [0.0; HAND_ACTION_DIM],
            source: CommandSource::Hold,
            flags: 0,
        };
        let Some(hand) = hand.filter(|_| human.valid) else {
            return hold;
        };
        let mut action = [0.0f32; HAND_ACTION_DIM];
        let source = choose(&human.action, gamma, shared, &mut action);
        if source == CommandSource::FallbackHuman {
            self.counters.assist_fallbacks += 1;
        }
        match self
            .limits
            .apply(&hand.q_f32(), &action, &mut self.counters)
        {
            Some((command, flags)) => HandCommand {
                command,
                source,
                flags,
            },
            None => HandCommand {
                flags: shared_types::Command::FLAG_NON_FINITE,
                ..hold
            },
        }
    }

    /// Counts an operator input that had no observation of its tick.
    pub fn count_stale_input(&mut self) {
        self.counters.stale_inputs += 1;
    }
}
