//! Each stage as a run of a profile sets it up: the one place that reads
//! a profile's sections into the stages' constructors, for the process
//! mains and the in-process runner alike.

use teleop_assist::AssistStage;
use teleop_clock::ClockRun;
use teleop_driver::{DriverStage, Robot};
use teleop_hardware::{EmulatorConfig, HardwareError, UdpRobot, UdpRobotConfig};
use teleop_ik_blend::{IkBlendStage, OrientationMapping, UnsupportedTask};
use teleop_operator::{OperatorSetupError, OperatorStage};
use teleop_recorder::EpisodeAssembler;
use teleop_runtime::resume::Resume;
use teleop_sim::SimError;
use teleop_sim::SimRobot;

use crate::{Profile, ProfileError};

/// A stage could not be set up for a profile.
#[derive(Debug, thiserror::Error)]
pub enum StageSetupError {
    /// The profile's task is unknown.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// The surrogate has no plan for the task, or `[operator]` is wrong.
    #[error(transparent)]
    Operator(#[from] OperatorSetupError),
    /// ik-blend cannot drive the task's action.
    #[error(transparent)]
    IkBlend(#[from] UnsupportedTask),
    /// The simulation of the task could not be built.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The hardware driver refused the task or its socket.
    #[error(transparent)]
    Hardware(#[from] HardwareError),
}

/// The clock: `[clock]`, the episode budget, the group it waits for.
pub fn clock(p: &Profile) -> ClockRun {
    ClockRun {
        settings: p.clock.clone(),
        episodes: p.episodes,
        group: p.group_options(),
        elsewhere: p.roles_elsewhere(),
        outside: p.roles_played_outside(),
    }
}

/// The surrogate operator of `[operator]` for the task at the tick period,
/// steering the gripper's orientation as `[ik-blend]` maps it.
pub fn operator(p: &Profile) -> Result<OperatorStage, StageSetupError> {
    let mut stage = OperatorStage::from_settings(p.task, &p.operator, p.tick_period_s())?;
    stage.set_orientation_feedback(p.ik_blend.orientation == OrientationMapping::Relative);
    Ok(stage)
}

/// ik-blend for the task at `agent.gamma`, with the `[ik-blend]` limits at
/// the tick period.
pub fn ik_blend(p: &Profile) -> Result<IkBlendStage, StageSetupError> {
    Ok(IkBlendStage::from_settings(
        p.task,
        p.agent.gamma,
        &p.ik_blend,
        p.tick_period_s(),
    )?)
}

/// How long ik-blend waits for each assist reply before it falls back to
/// the operator's action: `agent.assist-deadline-ms` at a fixed rate. A
/// lockstep loop has no period to keep, and the same seed must give the
/// same episodes however loaded the machine is, so there it waits half the
/// clock's `lockstep-timeout-ms` (the clock counts a tick without a receipt
/// in that time as a miss; the other half leaves the command time to reach
/// the driver), or the deadline when that is longer.
pub fn assist_wait(p: &Profile) -> std::time::Duration {
    let deadline = p.agent.assist_deadline();
    match p.clock.mode {
        crate::ClockModeSetting::Lockstep => {
            deadline.max(std::time::Duration::from_millis(p.clock.lockstep_timeout_ms) / 2)
        }
        crate::ClockModeSetting::FixedRate => deadline,
    }
}

/// The simulated robot of the task, at the tick period, with the
/// `[driver]` episode timeout.
pub fn sim_robot(p: &Profile) -> Result<SimRobot, StageSetupError> {
    Ok(SimRobot::new(
        p.task,
        p.tick_period_s(),
        p.driver.episode_timeout_s,
    )?)
}

/// The driver of `robot` for the run: the profile's seed and episode
/// budget, going on from `resume` (the group's progress when it replaces
/// a driver that stopped; the default for a first one).
pub fn driver<R: Robot>(p: &Profile, robot: R, resume: &Resume) -> DriverStage<R> {
    DriverStage::new(robot, p.seed, p.episodes, resume)
}

/// The recorder's episode assembler for run `run_id` of a `source` loop
/// (the clock mode, or "in-process"): the profile's episode metadata, and
/// each episode's persona when the operator is a surrogate.
pub fn assembler(
    p: &Profile,
    source: &str,
    run_id: String,
) -> Result<EpisodeAssembler, StageSetupError> {
    let assembler = EpisodeAssembler::new(p.task, p.episode_meta(source, run_id));
    Ok(match p.persona_of()? {
        Some(f) => assembler.with_persona_of(f),
        None => assembler,
    })
}

/// The hardware driver's link of `[hardware]`, with its key (refused for
/// tasks the wire format does not carry).
pub fn udp_robot(p: &Profile) -> Result<UdpRobot, StageSetupError> {
    let key = p.hardware.key().map_err(HardwareError::from)?;
    let config = UdpRobotConfig::from_settings(&p.hardware, p.tick_period_s(), key);
    Ok(UdpRobot::for_task(p.task, config)?)
}

/// The emulated controller of `[emulator]`, at the tick period, with the
/// `[driver]` episode timeout, sharing the `[hardware]` key.
pub fn emulator(p: &Profile) -> Result<EmulatorConfig, StageSetupError> {
    let key = p.hardware.key().map_err(HardwareError::from)?;
    Ok(EmulatorConfig::from_settings(
        &p.emulator,
        p.tick_period_s(),
        p.driver.episode_timeout_s,
        key,
    ))
}

/// The assist with the `agent.model` of the profile, checked against its
/// task and rate, seeded from the run's seed.
pub fn assist(p: &Profile) -> anyhow::Result<AssistStage> {
    teleop_assist::load_stage(&p.agent, p.task, p.clock.rate_hz, p.seed)
}

/// The assist answering with `policy` (already loaded) in `mode`, with the
/// profile's `[agent]` sampler and gamma mode at its rate, seeded from the
/// run's seed: the in-process runner's assist.
pub fn assist_with(
    p: &Profile,
    policy: teleop_assist::Policy,
    mode: teleop_assist::AssistMode,
) -> anyhow::Result<AssistStage> {
    teleop_assist::configured_stage(policy, mode, &p.agent, p.clock.rate_hz, p.seed)
}

/// The `agent.model` of the profile, either kind, checked against its
/// task, rate and `agent.mode`.
pub fn policy(p: &Profile) -> anyhow::Result<teleop_assist::Policy> {
    teleop_assist::load_policy(&p.agent, p.task, p.clock.rate_hz)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lockstep_run_waits_for_the_assist_whatever_its_fixed_rate_deadline() {
        let text = |mode: &str, deadline_ms: u64| {
            format!(
                "task = \"gripper-pick-place\"\n[clock]\nmode = \"{mode}\"\nlockstep-timeout-ms = 800\n\
                 [agent]\nassist-deadline-ms = {deadline_ms}\n"
            )
        };
        let ms = std::time::Duration::from_millis;
        let wait = |mode, deadline| {
            assist_wait(&Profile::from_toml_str(&text(mode, deadline)).expect("profile"))
        };
        assert_eq!(wait("fixed-rate", 3), ms(3));
        // Half the clock's patience, or a longer deadline asked for.
        assert_eq!(wait("lockstep", 3), ms(400));
        assert_eq!(wait("lockstep", 600), ms(600));
    }
}
