//! A hardware driver that dies mid-episode costs no episode: its
//! replacement attaches to the controller in the episode in progress (the
//! robot is still there, where it was left) and goes on; the episode comes
//! out as an uninterrupted one. A controller that halted meanwhile, or is
//! on another episode, refuses, and the episode is given up.

mod common;

use std::path::Path;
use std::time::Duration;

use common::{Answerer, PERIOD, emulator, emulator_config, robot};
use shared_types::{EpisodeEventKind, Observation, TaskId};
use teleop_driver::replay_log::{HARDWARE_FILE_NAME, ReplayLog};
use teleop_driver::{EpisodeRunner, ResumeError, Robot, TickOutcome};
use teleop_hardware::UdpRobot;
use teleop_sim::SimRobot;
use teleop_stage_kit::Resume;

const RUN_SEED: u64 = 5;

/// The replacement's view of the group: episode 0 was lost by its driver.
fn lost_first_episode(next_tick: u64) -> Resume {
    Resume {
        next_tick,
        next_episode: 1,
        completed_episodes: 0,
        lost_episode: Some(0),
        paused: false,
    }
}

/// A driver on a fresh session with the episode log at `path`.
fn runner_with_log(robot: UdpRobot, resume: &Resume, path: &Path) -> EpisodeRunner<UdpRobot> {
    let mut runner = EpisodeRunner::resumed(robot, RUN_SEED, 1, resume);
    let (log, _) = ReplayLog::open(path, 8).expect("log opens");
    runner.attach_log(log);
    runner
}

/// The end events of `outcomes`: (episode, kind, steps).
fn ends(outcomes: &[TickOutcome]) -> Vec<(u64, u32, u64)> {
    outcomes
        .iter()
        .flat_map(|o| &o.events)
        .filter(|e| EpisodeEventKind::try_from(e.kind).is_ok_and(|k| k.is_end()))
        .map(|e| (e.episode, e.kind, e.steps))
        .collect()
}

/// Ticks `runner` from `first` with `answerer` until the budget is used
/// up or `ticks` pass.
fn drive_from<R: Robot>(
    runner: &mut EpisodeRunner<R>,
    answerer: &mut Answerer,
    command: &mut Option<Vec<f32>>,
    first: u64,
    ticks: u64,
) -> Vec<TickOutcome> {
    let mut out = Vec::new();
    for tick in first..first + ticks {
        let outcome = runner.on_tick(tick, command.as_deref());
        *command = outcome.observation.as_ref().map(|o| answerer.answer(o));
        let done = outcome.observation.is_none();
        out.push(outcome);
        if done {
            break;
        }
    }
    out
}

fn values(outcomes: &[TickOutcome]) -> Vec<(u64, Vec<f32>)> {
    outcomes
        .iter()
        .filter_map(|o| o.observation.as_ref())
        .map(|o: &Observation| (o.episode_step, o.values().to_vec()))
        .collect()
}

#[test]
fn a_replacement_driver_goes_on_with_the_episode_where_the_robot_is() {
    let emu = emulator(emulator_config(PERIOD));
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join(HARDWARE_FILE_NAME);
    let timeout = Duration::from_millis(500);

    // The first driver runs 30 periods of episode 0 and dies (its socket
    // and session go with it; the controller holds the arm).
    let mut answerer = Answerer::new(PERIOD);
    let mut command = None;
    let mut first = runner_with_log(
        robot(emu.addr(), PERIOD, timeout),
        &Resume::default(),
        &path,
    );
    let before = drive_from(&mut first, &mut answerer, &mut command, 0, 31);
    let last_seen = before
        .last()
        .and_then(|o| o.observation)
        .expect("an observation");
    drop(first);

    // Its replacement attaches and goes on; the command that answered the
    // last observation was lost with the driver, as in the process group.
    let (_, logged) = ReplayLog::open(&path, 8).expect("log reads");
    let logged = logged.expect("the episode is logged");
    assert_eq!((logged.episode, logged.periods.len()), (0, 30));
    let mut second = runner_with_log(
        robot(emu.addr(), PERIOD, timeout),
        &lost_first_episode(31),
        &path,
    );
    second.resume_episode(&logged).expect("the driver rejoins");
    let after = drive_from(&mut second, &mut answerer, &mut None, 31, 1000);
    let again = after[0].observation.expect("the first tick observes");
    assert!(after[0].events.is_empty(), "no new episode: {:?}", after[0]);
    assert_eq!(again.episode, 0);
    assert_eq!(again.episode_step, last_seen.episode_step);
    assert_eq!(again.values(), last_seen.values(), "the robot did not move");
    let hw_ends = ends(&after);
    assert_eq!(hw_ends.len(), 1, "{hw_ends:?}");
    assert_eq!(hw_ends[0].1, EpisodeEventKind::Succeeded as u32);

    // The same episode without the restart, in the simulation, where the
    // operator answers the last observation twice as it did above (once
    // for the driver that died, once when the replacement published it
    // again): step for step the same.
    let sim = SimRobot::new(TaskId::GripperPickPlace, PERIOD, 30.0).expect("sim");
    let mut sim_runner = EpisodeRunner::new(sim, RUN_SEED, 1);
    let mut answerer = Answerer::new(PERIOD);
    let mut command = None;
    let mut sim_run = drive_from(&mut sim_runner, &mut answerer, &mut command, 0, 31);
    // The replacement's copy of the last observation came a tick later.
    let mut again = sim_run
        .last()
        .and_then(|o| o.observation)
        .expect("an observation");
    again.tick = 31;
    let mut command = Some(answerer.answer(&again));
    sim_run.extend(drive_from(
        &mut sim_runner,
        &mut answerer,
        &mut command,
        32,
        1000,
    ));
    assert_eq!(hw_ends, ends(&sim_run));
    let mut hw_values = values(&before);
    hw_values.extend(values(&after).into_iter().skip(1));
    let sim_values = values(&sim_run);
    assert_eq!(hw_values.len(), sim_values.len());
    for (h, s) in hw_values.iter().zip(&sim_values) {
        assert_eq!(h, s, "step {}", h.0);
    }

    let report = emu.stop().expect("report");
    assert_eq!(report.stats.attaches, 1, "{report}");
    assert_eq!(report.stats.resets, 1, "one episode, reset once: {report}");
    assert_eq!(report.stats.safety_stops, 0, "{report}");
}

#[test]
fn a_controller_that_halted_or_moved_on_refuses_and_the_episode_is_given_up() {
    // 100 Hz with a 20-cycle watchdog: halts 200 ms after the last command.
    let period = 0.01;
    let mut config = emulator_config(period);
    config.watchdog_cycles = 20;
    let emu = emulator(config);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join(HARDWARE_FILE_NAME);
    let timeout = Duration::from_millis(500);
    let mut answerer = Answerer::new(period);

    // Back after the watchdog fired: refused, the robot holds in its stop.
    let mut first = runner_with_log(
        robot(emu.addr(), period, timeout),
        &Resume::default(),
        &path,
    );
    drive_from(&mut first, &mut answerer, &mut None, 0, 10);
    drop(first);
    std::thread::sleep(Duration::from_millis(500));
    let (_, logged) = ReplayLog::open(&path, 8).expect("log reads");
    let logged = logged.expect("logged");
    let mut late = runner_with_log(
        robot(emu.addr(), period, timeout),
        &lost_first_episode(10),
        &path,
    );
    let e = late.resume_episode(&logged).expect_err("halted");
    assert!(
        matches!(&e, ResumeError::Refused { why } if why.contains("safety stop")),
        "{e}"
    );
    drop(late);

    // Another driver reset the controller to another episode meanwhile:
    // the attach is dropped and the replacement gives up after the reset
    // timeout.
    let mut other = robot(emu.addr(), period, timeout);
    other.reset(12_345);
    drop(other);
    let mut replacement = runner_with_log(
        robot(emu.addr(), period, timeout),
        &lost_first_episode(10),
        &path,
    );
    let e = replacement
        .resume_episode(&logged)
        .expect_err("another episode");
    assert!(
        matches!(&e, ResumeError::Refused { why } if why.contains("did not take the attach")),
        "{e}"
    );
    let report = emu.stop().expect("report");
    assert_eq!(report.stats.attaches, 1, "only the halted one: {report}");
    assert!(report.counters.sequence >= 1, "{report}");
}
