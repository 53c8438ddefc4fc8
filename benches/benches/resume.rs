//! What a driver restart costs with the replay log: one period's log
//! record on the tick's path, and the replay a replacement runs before it
//! goes on with the episode (20 Hz pick-and-place, 8 s and 30 s in).

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use shared_types::{Command, Observation, TaskId};
use teleop_driver::replay_log::{FILE_NAME, PeriodCommand};
use teleop_driver::{DriverStage, LoggedEpisode, ReplayLog, StepStatus};
use teleop_runtime::Resume;
use teleop_sim::SimRobot;

const RUN_SEED: u64 = 3;

fn stage() -> DriverStage<SimRobot> {
    let robot = SimRobot::new(TaskId::GripperPickPlace, 0.05, 60.0).expect("sim");
    DriverStage::new(robot, RUN_SEED, 0, &Resume::default())
}

/// The log of `periods` periods of a 20 Hz episode with a slow motion.
fn logged_episode(dir: &std::path::Path, periods: u64) -> LoggedEpisode {
    let path = dir.join(FILE_NAME);
    let mut s = stage();
    let (log, _) = ReplayLog::open(&path, 8).expect("log");
    s.attach_log(log);
    let mut last = s.on_tick(0).observation.map(|o| o.tick);
    for tick in 1..=periods {
        if let Some(t) = last {
            let mut c = Command {
                tick: t,
                ..Command::default()
            };
            let phase = tick as f32 * 0.1;
            c.set_action(&[
                0.003 * phase.sin(),
                0.002,
                0.0,
                -0.002,
                0.0,
                0.002,
                0.0,
                0.0,
            ]);
            s.on_command(&c);
            s.advance();
        }
        last = s.on_tick(tick).observation.map(|o| o.tick);
    }
    drop(s);
    let (_, logged) = ReplayLog::open(&path, 8).expect("reopen");
    let logged = logged.expect("episode");
    assert_eq!(logged.periods.len() as u64, periods);
    logged
}

fn log_record(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("dir");
    let (mut log, _) = ReplayLog::open(&dir.path().join(FILE_NAME), 8).expect("log");
    let obs = Observation::default();
    let action = [0.001f32; 8];
    let mut step = 0;
    c.bench_function("replay_log_period", |b| {
        b.iter(|| {
            if step % 10_000 == 0 {
                log.start(0, 1, 1);
                step = 0;
            }
            step += 1;
            log.period(
                step,
                PeriodCommand::Applied,
                black_box(&action),
                StepStatus::Running,
                black_box(&obs),
            );
        })
    });
}

fn resume(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("dir");
    let mut group = c.benchmark_group("resume_20hz_pick_place");
    group.sample_size(10);
    for seconds in [1u64, 8, 30] {
        let logged = logged_episode(dir.path(), seconds * 20);
        group.bench_function(format!("{seconds}s_into_the_episode"), |b| {
            // The stage (the world built once) is the process start's
            // cost; the resume is the reset and the replay.
            b.iter_batched(
                stage,
                |mut s| {
                    s.resume_episode(black_box(&logged)).expect("replays");
                    s
                },
                BatchSize::PerIteration,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, log_record, resume);
criterion_main!(benches);
