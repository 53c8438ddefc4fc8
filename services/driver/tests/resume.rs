//! A driver killed mid-episode: its replacement rebuilds the episode from
//! the replay log and goes on with it, and the episode is the one an
//! uninterrupted driver would have run, bit for bit.

use shared_types::{Command, EpisodeEventKind, Observation, TaskId};
use teleop_driver::replay_log::{FILE_NAME, ReplayLog};
use teleop_driver::{CommandCheck, DriverStage, ResumeError, TickOutcome};
use teleop_sim::SimRobot;
use teleop_stage_kit::Resume;

const RUN_SEED: u64 = 21;

fn stage() -> DriverStage<SimRobot> {
    // 1.5 s episodes at 20 Hz: 30 periods.
    let robot = SimRobot::new(TaskId::GripperCubePush, 0.05, 1.5).expect("sim");
    DriverStage::new(robot, RUN_SEED, 0, &Resume::default())
}

fn logged_stage(path: &std::path::Path) -> DriverStage<SimRobot> {
    let mut s = stage();
    let (log, _) = ReplayLog::open(path, 7).expect("log");
    s.attach_log(log);
    s
}

/// The command answering the observation of `tick`, episode step `step`.
fn command(tick: u64, step: u64) -> Command {
    let mut c = Command {
        tick,
        ..Command::default()
    };
    let phase = step as f32 * 0.3;
    c.set_action(&[
        0.02 * phase.sin(),
        -0.01,
        0.015 * phase.cos(),
        0.01,
        0.0,
        -0.01,
        0.0,
    ]);
    c
}

/// The tick and episode step of an outcome's observation.
type Last = Option<(u64, u64)>;

fn last_of(o: &TickOutcome) -> Last {
    o.observation.as_ref().map(|o| (o.tick, o.episode_step))
}

/// One tick of a driver: the command for the last observation (after
/// every fifth step none: a held period), stepped ahead, then the tick.
/// The commands depend on the episode step only, as an operator's would
/// on what it sees.
fn drive(stage: &mut DriverStage<SimRobot>, last: Last, tick: u64) -> TickOutcome {
    if let Some((t, step)) = last
        && step % 5 != 4
    {
        assert_eq!(
            stage.on_command(&command(t, step)).1,
            CommandCheck::Accepted
        );
        stage.advance();
    }
    stage.on_tick(tick)
}

fn state(o: &TickOutcome) -> Option<(Vec<u32>, u64, u64, u32)> {
    o.observation.as_ref().map(|obs: &Observation| {
        (
            obs.values().iter().map(|v| v.to_bits()).collect(),
            obs.episode,
            obs.episode_step,
            obs.flags,
        )
    })
}

fn ends(o: &TickOutcome) -> Vec<(u64, u64, u32)> {
    o.events
        .iter()
        .filter(|e| e.kind != EpisodeEventKind::Started as u32)
        .map(|e| (e.episode, e.steps, e.flags))
        .collect()
}

/// Runs a logged driver to tick `kill_at` (its last tick), "kills" it,
/// resumes a replacement from the log at tick `kill_at + gap`, and checks
/// it against a driver that never died, to tick 75 (two more episodes).
fn killed_and_resumed(kill_at: u64, gap: u64) {
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join(FILE_NAME);
    let mut reference = stage();
    let mut doomed = logged_stage(&path);
    let mut last = None;
    let mut published = Vec::new();
    for tick in 0..=kill_at {
        let a = drive(&mut reference, last, tick);
        let b = drive(&mut doomed, last, tick);
        assert_eq!(state(&a), state(&b), "tick {tick}");
        last = last_of(&a);
        published.push(a);
    }
    let in_progress = published
        .last()
        .and_then(|o| o.observation.as_ref())
        .map(|o| o.episode)
        .expect("an episode in progress");
    drop(doomed);

    let mut replacement = logged_stage_resumed(&path, in_progress);
    // The first tick publishes the last state again, under its new tick.
    let first_tick = kill_at + gap;
    let again = replacement.on_tick(first_tick);
    assert!(again.events.is_empty());
    assert_eq!(state(&again), state(&published[kill_at as usize]));
    assert_eq!(again.observation.as_ref().map(|o| o.tick), Some(first_tick));

    // From there on it is the uninterrupted episode, period for period,
    // ends included.
    let mut last_reference = last;
    let mut last_replacement = last_of(&again);
    for k in 1..(75 - kill_at) {
        let a = drive(&mut reference, last_reference, kill_at + k);
        let b = drive(&mut replacement, last_replacement, first_tick + k);
        assert_eq!(state(&a), state(&b), "period {k} after the kill");
        assert_eq!(ends(&a), ends(&b), "period {k} after the kill");
        last_reference = last_of(&a);
        last_replacement = last_of(&b);
    }
}

fn logged_stage_resumed(path: &std::path::Path, episode: u64) -> DriverStage<SimRobot> {
    let mut s = stage();
    let (log, logged) = ReplayLog::open(path, 7).expect("log");
    let logged = logged.expect("the log holds an episode");
    assert_eq!(logged.episode, episode);
    s.resume_episode(&logged).expect("replays bit for bit");
    s.attach_log(log);
    s
}

#[test]
fn a_replacement_goes_on_with_the_episode_bit_for_bit() {
    // Mid-episode, right after a held period, and at an episode's first
    // step.
    killed_and_resumed(13, 7);
    killed_and_resumed(5, 1);
    killed_and_resumed(30, 3);
}

#[test]
fn a_replacement_ends_an_episode_whose_last_period_was_logged_but_not_published() {
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join(FILE_NAME);
    // A budget of one episode: the driver logs the last period and starts
    // nothing after it, so the log holds the episode up to its end, as
    // when a kill comes between the end's record and its event.
    let robot = SimRobot::new(TaskId::GripperCubePush, 0.05, 1.5).expect("sim");
    let mut doomed = DriverStage::new(robot, RUN_SEED, 1, &Resume::default());
    let (log, _) = ReplayLog::open(&path, 7).expect("log");
    doomed.attach_log(log);
    let mut reference = stage();
    let mut last = None;
    let mut end = Vec::new();
    let mut next_episode = None;
    for tick in 0..40 {
        let a = drive(&mut reference, last, tick);
        let b = drive(&mut doomed, last, tick);
        last = last_of(&a);
        if !ends(&b).is_empty() {
            assert_eq!(ends(&a), ends(&b));
            end = ends(&b);
            next_episode = state(&a);
            break;
        }
    }
    assert_eq!(end.len(), 1, "the episode ended");
    drop(doomed);

    let (_, logged) = ReplayLog::open(&path, 7).expect("log");
    let mut replacement = stage();
    replacement
        .resume_episode(&logged.expect("episode 0"))
        .expect("replays");
    let first = replacement.on_tick(100);
    assert_eq!(ends(&first), end, "the end goes out at the first tick");
    // And the next episode starts as it would have.
    assert_eq!(state(&first), next_episode);
    assert_eq!(next_episode.map(|s| (s.1, s.2)), Some((1, 0)));
}

#[test]
fn a_log_that_does_not_replay_is_refused() {
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join(FILE_NAME);
    let mut doomed = logged_stage(&path);
    let mut last = None;
    for tick in 0..10 {
        let o = drive(&mut doomed, last, tick);
        last = last_of(&o);
    }
    drop(doomed);
    let (_, logged) = ReplayLog::open(&path, 7).expect("log");
    let logged = logged.expect("episode 0");

    let mut tampered = logged.clone();
    // Step 4 applied a command (step 5 held).
    tampered.periods[3].action[0] += 1e-3;
    let err = stage().resume_episode(&tampered).expect_err("diverges");
    assert!(
        matches!(err, ResumeError::Diverged { step: 4, .. }),
        "{err}"
    );

    let mut other_run = logged.clone();
    other_run.seed ^= 1;
    assert!(matches!(
        stage().resume_episode(&other_run),
        Err(ResumeError::NotThisEpisode { .. })
    ));

    let robot = SimRobot::new(TaskId::GripperCubePush, 0.05, 1.5).expect("sim");
    let mut other_seed = DriverStage::new(robot, RUN_SEED + 1, 0, &Resume::default());
    assert!(other_seed.resume_episode(&logged).is_err());
}
