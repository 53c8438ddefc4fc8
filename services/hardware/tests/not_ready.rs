//! A controller that is not there yet: the driver's reset goes
//! unacknowledged, the robot reports not ready and observes nothing (no
//! stage may act on a stale or made-up state), and each step asks for the
//! reset again, so the robot becomes ready as soon as the controller
//! answers; a controller that goes silent mid-episode aborts the episode.

mod common;

use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::time::Duration;

use shared_types::Observation;
use teleop_driver::{Robot, StepStatus};
use teleop_hardware::{EmulatorConfig, SILENT_PERIODS_ABORT, UdpRobot, UdpRobotConfig};

use common::{PERIOD, emulator, emulator_config};

#[test]
fn the_robot_is_not_ready_until_its_controller_acknowledges_the_reset() {
    // A free port nobody listens on yet.
    let addr = UdpSocket::bind(SocketAddr::from((Ipv4Addr::LOCALHOST, 0)))
        .and_then(|s| s.local_addr())
        .expect("a free port");
    let mut robot = UdpRobot::new(UdpRobotConfig {
        state_timeout: Duration::from_millis(50),
        reset_timeout: Duration::from_millis(300),
        ..UdpRobotConfig::loopback(addr, PERIOD)
    })
    .expect("driver socket binds");

    robot.reset(5);
    assert!(!robot.ready(), "no controller, no acknowledged reset");
    assert_eq!(robot.step(), StepStatus::Running);
    let mut obs = Observation::default();
    robot.observe(&mut obs);
    assert!(obs.values().is_empty(), "no made-up observation");

    // The controller comes up: the next step's reset request is answered.
    let emu = emulator(EmulatorConfig {
        bind: addr,
        ..emulator_config(PERIOD)
    });
    let mut steps = 0;
    while !robot.ready() {
        steps += 1;
        assert!(steps <= 40, "the late reset was never acknowledged");
        robot.step();
    }
    robot.observe(&mut obs);
    assert_eq!(obs.values().len(), 27);
    assert_eq!(robot.link().reset_timeouts, 1);

    // The controller goes away mid-episode: the last state is no longer
    // the robot's, so after enough silent periods the episode is aborted.
    emu.stop().expect("emulator report");
    let statuses: Vec<StepStatus> = (0..SILENT_PERIODS_ABORT).map(|_| robot.step()).collect();
    assert_eq!(statuses.last(), Some(&StepStatus::Aborted), "{statuses:?}");
    assert!(
        statuses[..statuses.len() - 1]
            .iter()
            .all(|s| *s == StepStatus::Running)
    );
}
