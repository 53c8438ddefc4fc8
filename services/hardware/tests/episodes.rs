//! The driver against the emulator, through the driver's own episode logic:
//! resets are acknowledged, the surrogate drives the task to success, and
//! without loss the episodes are the simulation's, step for step.

mod common;

use std::time::Duration;

use common::{PERIOD, drive, emulator, emulator_config, robot};
use shared_types::{DriverKind, EpisodeEventKind};
use teleop_driver::{EpisodeRunner, TickOutcome};
use teleop_sim::SimRobot;

fn ends(outcomes: &[TickOutcome]) -> Vec<(u64, u32, u64)> {
    outcomes
        .iter()
        .flat_map(|o| &o.events)
        .filter(|e| EpisodeEventKind::try_from(e.kind).is_ok_and(|k| k.is_end()))
        .map(|e| (e.episode, e.kind, e.steps))
        .collect()
}

#[test]
fn udp_episodes_are_the_simulations_step_for_step() {
    let emu = emulator(emulator_config(PERIOD));
    let hw = robot(emu.addr(), PERIOD, Duration::from_millis(500));
    let mut hw_runner = EpisodeRunner::new(hw, 3, 2);
    let hw_run = drive(&mut hw_runner, PERIOD, 2000);

    let sim = SimRobot::new(shared_types::TaskId::GripperPickPlace, PERIOD, 30.0).expect("sim");
    let mut sim_runner = EpisodeRunner::new(sim, 3, 2);
    let sim_run = drive(&mut sim_runner, PERIOD, 2000);

    let hw_ends = ends(&hw_run);
    assert_eq!(hw_ends.len(), 2, "{hw_ends:?}");
    assert!(
        hw_ends
            .iter()
            .all(|e| e.1 == EpisodeEventKind::Succeeded as u32),
        "the surrogate solves the task through the emulator: {hw_ends:?}"
    );
    assert_eq!(hw_ends, ends(&sim_run));
    assert_eq!(hw_run.len(), sim_run.len());
    for (h, s) in hw_run.iter().zip(&sim_run) {
        let (Some(h), Some(s)) = (&h.observation, &s.observation) else {
            assert_eq!(h.observation.is_none(), s.observation.is_none());
            continue;
        };
        assert_eq!(h.driver, DriverKind::Hardware as u32);
        assert_eq!(h.values(), s.values(), "tick {}", h.tick);
        assert_eq!(h.robot.joints(), s.robot.joints(), "tick {}", h.tick);
        assert_eq!(
            h.robot.tcp_position, s.robot.tcp_position,
            "tick {}",
            h.tick
        );
        assert_eq!(
            h.robot.gripper_width, s.robot.gripper_width,
            "tick {}",
            h.tick
        );
    }

    let robot = hw_runner.robot();
    let link = robot.link();
    assert_eq!(link.resets, 2, "one acknowledged reset per episode");
    assert_eq!(
        (link.reset_timeouts, link.watchdog_misses, link.safety_stops),
        (0, 0, 0)
    );
    assert_eq!(robot.counters().total(), 0, "{}", robot.counters());
    let steps: u64 = hw_ends.iter().map(|e| e.2).sum();
    assert_eq!(
        link.rtt_count(),
        steps,
        "every step's round trip is measured"
    );
    assert!(link.rtt_quantile(0.5) > Duration::ZERO);
    let last = robot.last_state().expect("states came");
    assert_eq!(last.reset_count, 2);
    println!(
        "udp episodes: {steps} steps, rtt p50 {:?} p99 {:?}",
        link.rtt_quantile(0.5),
        link.rtt_quantile(0.99)
    );

    let report = emu.stop().expect("emulator report");
    assert_eq!(report.counters.total(), 0, "{report}");
    assert_eq!(report.stats.resets, 2);
    assert_eq!(report.stats.steps, steps);
}

#[test]
fn an_unanswered_reset_times_out_and_leaves_no_observation() {
    // A bound socket that never answers.
    let silent = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
    let addr = silent.local_addr().expect("addr");
    let config = teleop_hardware::UdpRobotConfig {
        reset_timeout: Duration::from_millis(100),
        ..teleop_hardware::UdpRobotConfig::loopback(addr, PERIOD)
    };
    let mut robot = teleop_hardware::UdpRobot::new(config).expect("driver");
    use teleop_driver::Robot;
    robot.reset(1);
    assert_eq!(robot.link().reset_timeouts, 1);
    let mut obs = shared_types::Observation::default();
    robot.observe(&mut obs);
    assert!(obs.values().is_empty());
    assert_eq!(robot.step(), teleop_driver::StepStatus::Running);
    assert!(!robot.ready(), "still waiting for the reset");
}

#[test]
fn non_loopback_addresses_are_refused_unless_allowed() {
    let config =
        teleop_hardware::UdpRobotConfig::loopback("10.1.2.3:49200".parse().expect("addr"), PERIOD);
    let e = teleop_hardware::UdpRobot::new(config).expect_err("not loopback");
    assert!(e.to_string().contains("hardware.controller"), "{e}");
    let mut em = emulator_config(PERIOD);
    em.bind = "0.0.0.0:0".parse().expect("addr");
    let e = teleop_emulator::Emulator::bind(em.clone()).expect_err("not loopback");
    assert!(e.to_string().contains("not a loopback address"), "{e}");
    // Allowed, but without a key: still refused (an unauthenticated link
    // stays on loopback).
    em.allow_non_loopback = true;
    let e = teleop_emulator::Emulator::bind(em.clone()).expect_err("no key");
    assert!(e.to_string().contains("hardware.key-file"), "{e}");
    em.key = Some(teleop_hardware::LinkKey::from_bytes(&[3; 32]));
    teleop_emulator::Emulator::bind(em).expect("allowed with a key");
}
