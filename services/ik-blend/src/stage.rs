//! The ik-blend stage: one entry point per message, which its
//! [`teleop_stage_kit::Stage`] impl calls for both runners.
//!
//! Per tick: [`IkBlendStage::on_input`] turns the operator's input (paired
//! with the observation of its tick) into the human action message and,
//! when the agent has a say (gamma > 0, a valid input, an agent
//! connected), the assist request; [`IkBlendStage::on_reply`] blends the
//! agent's reply (or its absence) with the human action and builds the
//! command. [`IkBlendStage::on_missing_observation`] holds the robot when
//! an input has no observation. Time budget: about 2 us per tick (the IK
//! solve dominates), not counting the wait for the agent.

use shared_types::Embodiment;
use shared_types::{
    AssistReply, AssistRequest, Command, CommandSource, ControlUpdate, HumanAction, Observation,
    OperatorInput, TaskId,
};
use teleop_kinematics::panda::DOF;
use teleop_stage_kit::{Throttle, warn_throttled};

use crate::hand_blend::HandBlend;
use crate::{
    ACTION_DIM, HAND_ACTION_DIM, HandActionOutput, HandLimits, HumanActionOutput, IkBlend,
    IkBlendSettings, MeasuredArm, MeasuredHand, RecentObservations, Retargeting, SafetyCounters,
    SafetyLimits,
};

/// The task's action is neither the arm's (7 joint deltas with or without
/// the gripper's) nor the hand's 28 values, or a hand task was given the
/// arm's limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "ik-blend drives a 7-joint arm and its gripper, or the dexterous hand; task `{task}` has {action_dim} action values for that robot"
)]
pub struct UnsupportedTask {
    /// The task's name.
    pub task: &'static str,
    /// Its action dimension.
    pub action_dim: usize,
}

/// The gamma after a control update: the update's when it is a valid
/// control ratio, else the current one (the update is logged and ignored).
pub fn apply_control(current: f32, update: &ControlUpdate, tick: Option<u64>) -> f32 {
    if shared_types::is_valid_gamma(update.gamma) {
        if update.gamma != current {
            tracing::info!(tick = ?tick, from = current, to = update.gamma, "gamma changed");
        }
        update.gamma
    } else {
        tracing::warn!(tick = ?tick, gamma = update.gamma, "control update with a gamma outside [0, 1] ignored");
        current
    }
}

impl MeasuredArm {
    /// The measured arm in an observation.
    pub fn from_observation(obs: &Observation) -> Self {
        let mut q = [0.0; DOF];
        q.copy_from_slice(&obs.robot.joint_positions[..DOF]);
        Self {
            q,
            gripper_width: obs.robot.gripper_width,
        }
    }
}

/// What [`IkBlendStage::on_input`] produced.
#[derive(Debug, Clone, Copy)]
pub struct HumanStep {
    /// The human action message of the tick.
    pub human: HumanAction,
    /// The request to send the agent, when it has a say this tick (its
    /// deadline and stamps are the caller's to set).
    pub request: Option<AssistRequest>,
}

/// The robot's pipeline: the arm's or the hand's.
#[derive(Debug, Clone)]
enum Pipeline {
    Arm(IkBlend),
    Hand(HandBlend),
}

/// What the reply of the tick in progress is blended with.
// One per stage, replaced each tick: boxing the hand's would allocate on
// the realtime path.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
enum PendingHuman {
    Arm(MeasuredArm, HumanActionOutput),
    Hand(Option<MeasuredHand>, HandActionOutput),
}

/// The tick in progress.
#[derive(Debug, Clone, Copy)]
struct Pending {
    tick: u64,
    episode: u64,
    human: PendingHuman,
}

/// ik-blend's per-tick logic with its state: the retargeting clutch, the
/// control ratio, the safety counters.
#[derive(Debug, Clone)]
pub struct IkBlendStage {
    pipeline: Pipeline,
    action_dim: usize,
    gamma: f32,
    pending: Option<Pending>,
    /// The last command sent: the next request's previous command.
    last_command: Option<Command>,
    non_finite_warning: Throttle,
    pub(crate) missing_warning: Throttle,
    /// What handling the graph's messages one at a time keeps
    /// ([`teleop_stage_kit::Stage`]).
    pub(crate) messages: MessageState,
}

/// ik-blend's state between messages: the recent observations, whether an
/// assist is in the group, the tick whose reply it waits for.
#[derive(Debug, Clone, Default)]
pub(crate) struct MessageState {
    pub(crate) recent: RecentObservations,
    pub(crate) agent_connected: bool,
    pub(crate) awaiting: Option<u64>,
}

impl IkBlendStage {
    /// The stage for the arm task `task` at control ratio `gamma`, with
    /// per-tick `limits` (a hand task: [`Self::for_hand`]), orientation
    /// mapped relative.
    pub fn new(task: TaskId, gamma: f32, limits: SafetyLimits) -> Result<Self, UnsupportedTask> {
        Self::arm(task, gamma, limits, Retargeting::default())
    }

    fn arm(
        task: TaskId,
        gamma: f32,
        limits: SafetyLimits,
        retargeting: Retargeting,
    ) -> Result<Self, UnsupportedTask> {
        let action_dim = task.spec().action_dim;
        if task.embodiment() != Embodiment::ArmGripper
            || (action_dim != DOF && action_dim != ACTION_DIM)
        {
            return Err(UnsupportedTask {
                task: task.spec().name,
                action_dim,
            });
        }
        let ik_blend = IkBlend::with_action_dim(retargeting, limits, action_dim);
        Ok(Self::with(Pipeline::Arm(ik_blend), action_dim, gamma))
    }

    /// The stage for the hand task `task` at control ratio `gamma`, with
    /// per-tick `limits`, the wrist mapped relative.
    pub fn for_hand(task: TaskId, gamma: f32, limits: HandLimits) -> Result<Self, UnsupportedTask> {
        Self::hand(task, gamma, limits, Retargeting::default())
    }

    fn hand(
        task: TaskId,
        gamma: f32,
        limits: HandLimits,
        retargeting: Retargeting,
    ) -> Result<Self, UnsupportedTask> {
        let action_dim = task.spec().action_dim;
        if task.embodiment() != Embodiment::DexterousHand || action_dim != HAND_ACTION_DIM {
            return Err(UnsupportedTask {
                task: task.spec().name,
                action_dim,
            });
        }
        Ok(Self::with(
            Pipeline::Hand(HandBlend::with_retargeting(retargeting, limits)),
            action_dim,
            gamma,
        ))
    }

    fn with(pipeline: Pipeline, action_dim: usize, gamma: f32) -> Self {
        Self {
            pipeline,
            action_dim,
            gamma,
            pending: None,
            last_command: None,
            non_finite_warning: Throttle::per_second(),
            missing_warning: Throttle::per_second(),
            messages: MessageState::default(),
        }
    }

    /// The stage for `task` at control ratio `gamma` at `period` seconds
    /// per tick: the arm with the `[ik-blend]` limits of `settings`, the
    /// hand with the hand model's speeds
    /// ([`HandLimits::default_for_period`]), both with its orientation
    /// mapping.
    pub fn from_settings(
        task: TaskId,
        gamma: f32,
        settings: &IkBlendSettings,
        period: f64,
    ) -> Result<Self, UnsupportedTask> {
        let retargeting = settings.retargeting();
        match task.embodiment() {
            Embodiment::DexterousHand => Self::hand(
                task,
                gamma,
                HandLimits::default_for_period(period),
                retargeting,
            ),
            Embodiment::ArmGripper => Self::arm(task, gamma, settings.limits(period), retargeting),
        }
    }

    /// The control ratio in force.
    pub fn gamma(&self) -> f32 {
        self.gamma
    }

    /// Applies a control update (`teleop set-gamma`); an invalid gamma is
    /// ignored. `tick` is for the log.
    pub fn on_control(&mut self, update: &ControlUpdate, tick: Option<u64>) {
        self.gamma = apply_control(self.gamma, update, tick);
    }

    /// The safety counters so far.
    pub fn counters(&self) -> &SafetyCounters {
        match &self.pipeline {
            Pipeline::Arm(p) => p.counters(),
            Pipeline::Hand(p) => p.counters(),
        }
    }

    /// The human action for `input` at `obs` (the observation of the same
    /// tick), and the assist request when the agent has a say:
    /// gamma > 0, a valid human action, and `agent_connected`.
    pub fn on_input(
        &mut self,
        obs: &Observation,
        input: &OperatorInput,
        agent_connected: bool,
    ) -> HumanStep {
        let dim = self.action_dim;
        let mut values = [0.0f32; HAND_ACTION_DIM];
        let (human, converged, valid) = match &mut self.pipeline {
            Pipeline::Arm(p) => {
                let arm = MeasuredArm::from_observation(obs);
                let h = p.human_action(&arm, input);
                values[..dim].copy_from_slice(&h.action[..dim]);
                (PendingHuman::Arm(arm, h), h.converged, h.valid)
            }
            Pipeline::Hand(p) => {
                let hand = MeasuredHand::from_observation(obs);
                let h = p.human_action(hand.as_ref(), input);
                values.copy_from_slice(&h.action);
                (PendingHuman::Hand(hand, h), h.converged, h.valid)
            }
        };
        let mut msg = HumanAction {
            tick: input.tick,
            episode: input.episode,
            ik_converged: u32::from(converged),
            stamps: input.stamps,
            ..HumanAction::default()
        };
        msg.set_action(&values[..dim]);
        let request = (self.gamma > 0.0 && valid && agent_connected).then(|| {
            let mut r = AssistRequest {
                tick: obs.tick,
                episode: obs.episode,
                gamma: self.gamma,
                stamps: input.stamps,
                ..AssistRequest::default()
            };
            r.set(obs.values(), &values[..dim]);
            // The command of the tick before in this episode, as sent (the
            // driver may still have dropped it as late: it cannot tell us).
            let before = obs.tick.checked_sub(1);
            if let Some(c) = self
                .last_command
                .filter(|c| c.episode == obs.episode && Some(c.tick) == before)
            {
                r.set_previous_command(c.action());
            }
            r
        });
        self.pending = Some(Pending {
            tick: input.tick,
            episode: input.episode,
            human,
        });
        HumanStep {
            human: msg,
            request,
        }
    }

    /// The command of the tick [`Self::on_input`] started, from the
    /// agent's `reply` (None: none came in time, or none was asked). A reply
    /// for another tick, or one that is not OK, counts as none. Its stamps
    /// are the input's; the caller adds its own.
    ///
    /// # Panics
    /// If called without a preceding [`Self::on_input`].
    pub fn on_reply(&mut self, reply: Option<&AssistReply>) -> Command {
        let p = self
            .pending
            .take()
            .expect("on_reply follows on_input for the same tick");
        let reply = reply.filter(|r| r.tick == p.tick && r.status == 0);
        let shared = reply.map(|r| r.action());
        let mut values = [0.0f32; HAND_ACTION_DIM];
        let (source, flags) = match (&mut self.pipeline, &p.human) {
            (Pipeline::Arm(ik), PendingHuman::Arm(arm, human)) => {
                let out = ik.command(arm, human, self.gamma, shared);
                values[..ACTION_DIM].copy_from_slice(&out.command);
                (out.source, out.flags)
            }
            (Pipeline::Hand(hb), PendingHuman::Hand(hand, human)) => {
                let out = hb.command(hand.as_ref(), human, self.gamma, shared);
                values.copy_from_slice(&out.command);
                (out.source, out.flags)
            }
            _ => unreachable!("a stage's pending tick is of its own robot"),
        };
        // A shared action was made at the reply's gamma (the agent's own
        // choice with adaptive gamma); anything else at the ceiling.
        let gamma = match reply {
            Some(r) if source == CommandSource::Shared && shared_types::is_valid_gamma(r.gamma) => {
                r.gamma.min(self.gamma)
            }
            _ => self.gamma,
        };
        let mut command = Command {
            tick: p.tick,
            episode: p.episode,
            source: source as u32,
            gamma,
            flags,
            ..Command::default()
        };
        command.set_action(&values[..self.action_dim]);
        self.last_command = Some(command);
        if flags & Command::FLAG_NON_FINITE != 0 {
            warn_throttled!(
                self.non_finite_warning,
                tick = p.tick,
                "non-finite action rejected, holding"
            );
        }
        command
    }

    /// The command for an input that has no observation of its tick: hold
    /// still (the loop keeps flowing: the driver and the recorder expect a
    /// command per tick). Counted as a stale input.
    pub fn on_missing_observation(&mut self, input: &OperatorInput) -> Command {
        match &mut self.pipeline {
            Pipeline::Arm(p) => p.count_stale_input(),
            Pipeline::Hand(p) => p.count_stale_input(),
        }
        let mut command = Command {
            tick: input.tick,
            episode: input.episode,
            stamps: input.stamps,
            ..Command::default()
        };
        command.set_action(&[0.0; HAND_ACTION_DIM][..self.action_dim]);
        self.last_command = Some(command);
        command
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_valid_update_sets_gamma_and_a_bad_one_is_ignored() {
        let update = |gamma| ControlUpdate {
            sequence: 1,
            gamma,
            _reserved: 0,
        };
        assert_eq!(apply_control(0.0, &update(0.5), Some(3)), 0.5);
        for bad in [f32::NAN, -0.1, 1.5, f32::INFINITY] {
            assert_eq!(apply_control(0.25, &update(bad), None), 0.25, "{bad}");
        }
    }

    #[test]
    fn each_robot_gets_its_own_pipeline() {
        let limits = SafetyLimits::for_period(0.05, 0.5, 0.1);
        let hand = HandLimits::default_for_period(0.05);
        assert!(IkBlendStage::new(TaskId::HandPickPlace, 0.0, limits).is_err());
        assert!(IkBlendStage::for_hand(TaskId::HandPickPlace, 0.0, hand).is_ok());
        assert!(IkBlendStage::for_hand(TaskId::GripperPickPlace, 0.0, hand).is_err());
        for task in [
            TaskId::GripperPickPlace,
            TaskId::GripperArticulated,
            TaskId::GripperCubePush,
        ] {
            assert!(IkBlendStage::new(task, 0.0, limits).is_ok());
        }
    }

    #[test]
    fn commands_and_requests_have_the_tasks_action_size() {
        let limits = SafetyLimits::for_period(0.05, 0.5, 0.1);
        let mut stage = IkBlendStage::new(TaskId::GripperCubePush, 0.5, limits).expect("stage");
        let mut obs = Observation::default();
        obs.set_values(&[0.0; 22]);
        let home = teleop_kinematics::panda::HOME;
        for (q, h) in obs.robot.joint_positions.iter_mut().zip(home) {
            *q = h as f32;
        }
        let tcp = teleop_kinematics::fk::forward_kinematics(&home);
        let mut input = OperatorInput {
            valid: 1,
            ..OperatorInput::default()
        };
        let p = tcp.translation.vector;
        input.wrist_position = [p.x as f32, p.y as f32, p.z as f32];
        let r = tcp.rotation;
        input.wrist_orientation = [r.i as f32, r.j as f32, r.k as f32, r.w as f32];
        let step = stage.on_input(&obs, &input, true);
        assert_eq!(step.human.action().len(), 7);
        let request = step.request.expect("the agent has a say");
        assert_eq!(request.human_action().len(), 7);
        assert_eq!(stage.on_reply(None).action().len(), 7);
        // No agent connected: no request.
        assert!(stage.on_input(&obs, &input, false).request.is_none());
        stage.on_reply(None);
        // The grip channel is unused here: a NaN in it changes nothing.
        input.tick += 1;
        let clean = stage.on_input(&obs, &input, false).human;
        stage.on_reply(None);
        let mut stage2 = stage.clone();
        input.tick += 1;
        input.wrist_position[2] -= 0.01; // the hand moved down 1 cm
        let a = stage.on_input(&obs, &input, false).human;
        assert!(
            a.action().iter().any(|v| v.abs() > 1e-3),
            "{:?}",
            a.action()
        );
        input.grip = f32::NAN;
        let b = stage2.on_input(&obs, &input, false).human;
        assert_eq!(a.action(), b.action());
        assert_eq!(clean.action().len(), 7);
    }

    #[test]
    fn a_request_carries_the_command_of_the_tick_before_in_its_episode() {
        let limits = SafetyLimits::for_period(0.05, 0.5, 0.1);
        let mut stage = IkBlendStage::new(TaskId::GripperPickPlace, 0.5, limits).expect("stage");
        let home = teleop_kinematics::panda::HOME;
        let mut obs = Observation::default();
        obs.set_values(&[0.0; 27]);
        for (q, h) in obs.robot.joint_positions.iter_mut().zip(home) {
            *q = h as f32;
        }
        let tcp = teleop_kinematics::fk::forward_kinematics(&home);
        let (p, r) = (tcp.translation.vector, tcp.rotation);
        let mut input = OperatorInput {
            valid: 1,
            wrist_position: [p.x as f32, p.y as f32, p.z as f32],
            wrist_orientation: [r.i as f32, r.j as f32, r.k as f32, r.w as f32],
            ..OperatorInput::default()
        };
        let mut tick = |stage: &mut IkBlendStage, episode: u64, t: u64, reply: Option<[f32; 8]>| {
            (obs.tick, obs.episode, input.tick, input.episode) = (t, episode, t, episode);
            let request = stage.on_input(&obs, &input, true).request.expect("request");
            let answer = reply.map(|a| {
                let mut r = AssistReply {
                    tick: t,
                    episode,
                    ..AssistReply::default()
                };
                r.set_action(&a);
                r
            });
            let command = stage.on_reply(answer.as_ref());
            (request, command)
        };
        let agent = [0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.0];
        let (first, _) = tick(&mut stage, 0, 0, Some(agent));
        assert!(first.previous_command().is_none(), "nothing before");
        // Tick 1 carries the command sent for tick 0: the agent's.
        let (second, _) = tick(&mut stage, 0, 1, None);
        assert_eq!(second.previous_command(), Some(&agent[..]));
        // Tick 3 after tick 1, or another episode: none.
        let (gap, _) = tick(&mut stage, 0, 3, None);
        assert!(gap.previous_command().is_none());
        let (other, sent) = tick(&mut stage, 1, 4, None);
        assert!(other.previous_command().is_none());
        let (next, _) = tick(&mut stage, 1, 5, None);
        assert_eq!(next.previous_command(), Some(sent.action()));
    }
}
