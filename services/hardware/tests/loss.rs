//! Configured packet loss, both directions: the driver counts the misses,
//! resets get through by retrying, and nothing panics.

mod common;

use std::time::Duration;

use common::{PERIOD, drive, emulator, emulator_config, robot};
use teleop_driver::EpisodeRunner;
use teleop_hardware::UdpRobotConfig;

#[test]
fn twenty_percent_loss_is_survived_and_counted() {
    let mut config = emulator_config(PERIOD);
    config.loss = 0.2;
    config.seed = 9;
    config.latency = Duration::from_micros(300);
    config.jitter = Duration::from_micros(200);
    let emu = emulator(config);
    let robot = teleop_hardware::UdpRobot::new(UdpRobotConfig {
        state_timeout: Duration::from_millis(20),
        reset_timeout: Duration::from_millis(1000),
        ..UdpRobotConfig::loopback(emu.addr(), PERIOD)
    })
    .expect("driver");
    let mut runner = EpisodeRunner::new(robot, 5, 3);
    let ticks = drive(&mut runner, PERIOD, 400).len() as u64;

    let robot = runner.robot();
    let link = robot.link();
    let report = emu.stop().expect("report");
    println!("loss 0.2: {ticks} ticks, link {link:?}\nemulator {report}");
    // A step misses when either its command or its state is lost: about
    // 1 - 0.8^2 = 36 % of them.
    let steps = link.rtt_count() + link.watchdog_misses;
    let miss_rate = link.watchdog_misses as f64 / steps as f64;
    assert!((0.2..0.55).contains(&miss_rate), "miss rate {miss_rate}");
    assert!(
        report.stats.lost_in > 0 && report.stats.lost_out > 0,
        "{report}"
    );
    assert_eq!(link.reset_timeouts, 0, "retried resets get through");
    assert!(link.resets >= 1);
    // Loss is not a validation failure on either side.
    assert_eq!(robot.counters().total(), 0, "{}", robot.counters());
    assert_eq!(report.counters.total(), 0, "{report}");
}

#[test]
fn total_silence_after_a_reset_holds_the_last_state() {
    let emu = emulator(emulator_config(PERIOD));
    let mut robot = robot(emu.addr(), PERIOD, Duration::from_millis(10));
    use teleop_driver::{Robot, StepStatus};
    robot.reset(2);
    let reset_state = *robot.last_state().expect("ack");
    emu.stop().expect("report");
    for _ in 0..5 {
        assert_eq!(robot.step(), StepStatus::Running);
    }
    assert_eq!(robot.link().watchdog_misses, 5);
    assert_eq!(robot.last_state(), Some(&reset_state));
    let mut obs = shared_types::Observation::default();
    robot.observe(&mut obs);
    assert_eq!(obs.values(), &reset_state.observation[..]);
}
