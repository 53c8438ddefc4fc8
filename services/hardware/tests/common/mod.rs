//! Shared by the integration tests: an in-thread emulator on an ephemeral
//! loopback port, a driver for it, and the surrogate operator + ik-blend
//! that answer observations as the process group would.

#![allow(dead_code)]

use std::net::SocketAddr;
use std::time::Duration;

use shared_types::{Observation, TaskId};
use teleop_driver::{EpisodeRunner, Robot, TickOutcome};
use teleop_emulator::EmulatorThread;
use teleop_hardware::wire::{self, Header, JointState};
use teleop_hardware::{EmulatorConfig, UdpRobot, UdpRobotConfig};
use teleop_ik_blend::{IkBlendSettings, IkBlendStage};
use teleop_operator::{OperatorParams, OperatorSkill, OperatorStage};
use teleop_sim::SimRobot;

/// 10 Hz, as the paper's real robot.
pub const PERIOD: f64 = 0.1;

/// An emulator config on an ephemeral loopback port: no latency, no loss,
/// a one-second watchdog.
pub fn emulator_config(period: f64) -> EmulatorConfig {
    EmulatorConfig {
        episode_timeout: 30.0,
        watchdog_cycles: (1.0 / period).ceil() as u32,
        ..EmulatorConfig::loopback(period)
    }
}

/// Starts an emulator.
pub fn emulator(config: EmulatorConfig) -> EmulatorThread {
    EmulatorThread::spawn(config).expect("emulator starts")
}

/// A driver for the controller at `addr`, with a generous state timeout
/// (the machines running the tests are shared and slow).
pub fn robot(addr: SocketAddr, period: f64, state_timeout: Duration) -> UdpRobot {
    let config = UdpRobotConfig {
        state_timeout,
        ..UdpRobotConfig::loopback(addr, period)
    };
    UdpRobot::new(config).expect("driver socket binds")
}

/// The surrogate operator and ik-blend stages, answering observations as
/// their processes do.
pub struct Answerer {
    operator: OperatorStage,
    ik_blend: IkBlendStage,
}

impl Answerer {
    /// The skilled surrogate at `period`, ik-blend at the default limits.
    pub fn new(period: f64) -> Self {
        let task = TaskId::GripperPickPlace;
        Self {
            operator: OperatorStage::new(
                task,
                OperatorParams::for_skill(OperatorSkill::Skilled),
                period,
            )
            .expect("operator"),
            ik_blend: IkBlendStage::from_settings(task, 0.0, &IkBlendSettings::default(), period)
                .expect("ik-blend"),
        }
    }

    /// The command answering `obs` (a hold when the scene is not visible).
    pub fn answer(&mut self, obs: &Observation) -> Vec<f32> {
        let input = self.operator.on_observation(obs);
        self.ik_blend.on_input(obs, &input, false);
        self.ik_blend.on_reply(None).action().to_vec()
    }
}

/// Runs `runner` with the surrogate until its budget is used up or
/// `max_ticks` pass; returns every tick's outcome.
pub fn drive<R: Robot>(
    runner: &mut EpisodeRunner<R>,
    period: f64,
    max_ticks: u64,
) -> Vec<TickOutcome> {
    let mut answerer = Answerer::new(period);
    let mut command: Option<Vec<f32>> = None;
    let mut out = Vec::new();
    for tick in 0..max_ticks {
        let outcome = runner.on_tick(tick, command.as_deref());
        command = outcome.observation.as_ref().map(|o| answerer.answer(o));
        let done = outcome.observation.is_none();
        out.push(outcome);
        if done {
            break;
        }
    }
    out
}

/// A plausible state from the emulator's own physics, at [`PERIOD`].
pub fn sim_state(session: u32, seq: u64, command_seq: u64, seed: u64) -> JointState {
    let mut sim = SimRobot::new(shared_types::TaskId::GripperPickPlace, PERIOD, 30.0).expect("sim");
    sim.reset(seed);
    let r = sim.sim().robot_state();
    JointState {
        header: Header {
            session,
            flags: 0,
            seq,
            send_time_ns: 1,
        },
        command_seq,
        command_send_time_ns: 0,
        episode_seed: seed,
        episode_tick: 0,
        reset_count: 1,
        status: wire::WireStatus::Running,
        q: r.arm_q(),
        qd: core::array::from_fn(|i| r.qd[i]),
        gripper_width: r.gripper_width,
        tcp_position: r.tcp_position,
        tcp_orientation: r.tcp_orientation,
        flange_position: r.flange_position,
        observation: sim.sim().observation().try_into().expect("27 values"),
    }
}
