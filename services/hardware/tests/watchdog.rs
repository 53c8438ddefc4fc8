//! The emulator's watchdog: commands stop, the robot halts and says so;
//! motion commands are refused while halted; a reset clears it.

mod common;

use std::time::Duration;

use common::{emulator, emulator_config, robot};
use teleop_driver::{ApplyOutcome, Robot, StepStatus};

/// 100 Hz with a 20-cycle watchdog: halts after 200 ms without commands
/// (long enough that a loaded test machine does not trip it early).
const PERIOD: f64 = 0.01;

#[test]
fn the_robot_halts_when_commands_stop_and_a_reset_clears_it() {
    let mut config = emulator_config(PERIOD);
    config.watchdog_cycles = 20;
    let emu = emulator(config);
    let mut robot = robot(emu.addr(), PERIOD, Duration::from_millis(500));
    robot.reset(4);
    for _ in 0..20 {
        assert_eq!(robot.step(), StepStatus::Running);
        assert!(!robot.last_state().expect("state").safety_stop());
    }

    // The driver stalls for three watchdog periods.
    std::thread::sleep(Duration::from_millis(600));
    let before = *robot.last_state().expect("state");
    let move_joint_1 = [0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert!(matches!(
        robot.apply(&move_joint_1),
        ApplyOutcome::Applied { .. }
    ));
    assert_eq!(
        robot.step(),
        StepStatus::Aborted,
        "a safety stop aborts the episode"
    );
    let halted = *robot.last_state().expect("state");
    assert!(halted.safety_stop());
    assert_eq!(
        halted.episode_tick, before.episode_tick,
        "no physics while halted"
    );
    assert_eq!(halted.q, before.q, "position held");
    for _ in 0..3 {
        robot.apply(&move_joint_1);
        assert_eq!(robot.step(), StepStatus::Aborted);
    }
    assert_eq!(robot.last_state().expect("state").q, before.q);
    assert_eq!(robot.link().safety_stops, 4);

    robot.reset(5);
    let cleared = *robot.last_state().expect("state");
    assert!(!cleared.safety_stop());
    assert_eq!((cleared.episode_seed, cleared.episode_tick), (5, 0));
    robot.apply(&move_joint_1);
    assert_eq!(robot.step(), StepStatus::Running);
    let moved = robot.last_state().expect("state");
    assert!(!moved.safety_stop() && moved.episode_tick == 1);

    let report = emu.stop().expect("report");
    assert_eq!(report.stats.safety_stops, 1, "{report}");
    assert_eq!(report.stats.refused_in_stop, 4, "{report}");
    assert_eq!(report.counters.total(), 0, "{report}");
}

#[test]
fn motion_before_any_reset_is_refused() {
    let emu = emulator(emulator_config(PERIOD));
    let mut robot = robot(emu.addr(), PERIOD, Duration::from_millis(50));
    // No session yet: the emulator drops the command, no state comes.
    robot.apply(&[0.0; 8]);
    assert_eq!(robot.step(), StepStatus::Running);
    assert!(robot.last_state().is_none());
    assert_eq!(robot.link().watchdog_misses, 1);
    let report = emu.stop().expect("report");
    assert_eq!(report.counters.sequence, 1, "{report}");
}
