//! Physics ahead of the tick: stepping the period when the command comes
//! in (`advance`) gives the same episode, bit for bit, as stepping it at
//! the tick; a second command for a period already stepped is refused.

use shared_types::{Command, TaskId};
use teleop_driver::{CommandCheck, DriverStage};
use teleop_sim::SimRobot;
use teleop_stage_kit::Resume;

fn stage() -> DriverStage<SimRobot> {
    let robot = SimRobot::new(TaskId::GripperCubePush, 0.05, 2.0).expect("sim");
    DriverStage::new(robot, 11, 2, &Resume::default())
}

fn command(tick: u64, k: u64) -> Command {
    let mut c = Command {
        tick,
        ..Command::default()
    };
    let phase = k as f32 * 0.05;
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

#[test]
fn stepping_ahead_gives_the_same_episodes_as_stepping_at_the_tick() {
    let (mut at_tick, mut ahead) = (stage(), stage());
    let mut observed = [at_tick.on_tick(0), ahead.on_tick(0)];
    let mut events = 0;
    let mut duplicates = 0;
    // Two 2 s episodes (timeouts) at 20 Hz, with their resets.
    for tick in 1..90u64 {
        let last = observed[0].observation.map(|o| o.tick);
        assert_eq!(last, observed[1].observation.map(|o| o.tick));
        if let Some(t) = last
            && tick % 7 != 0
        {
            let c = command(t, tick);
            assert_eq!(at_tick.on_command(&c).1, CommandCheck::Accepted);
            assert_eq!(ahead.on_command(&c).1, CommandCheck::Accepted);
            ahead.advance();
            // The period is stepped: a second command for it is late.
            assert_eq!(ahead.on_command(&c).1, CommandCheck::Stale);
            duplicates += 1;
        }
        observed = [at_tick.on_tick(tick), ahead.on_tick(tick)];
        let [a, b] = &observed;
        assert_eq!(
            a.observation.map(|o| o.values),
            b.observation.map(|o| o.values),
            "tick {tick}"
        );
        assert_eq!(
            a.observation.map(|o| o.robot),
            b.observation.map(|o| o.robot)
        );
        assert_eq!(a.held, b.held);
        let kinds = |o: &teleop_driver::TickOutcome| {
            o.events
                .iter()
                .map(|e| (e.kind, e.tick, e.steps))
                .collect::<Vec<_>>()
        };
        assert_eq!(kinds(a), kinds(b), "tick {tick}");
        events += a.events.len();
    }
    assert!(events >= 3, "episodes ended and started: {events}");
    assert_eq!(at_tick.counters().held, ahead.counters().held);
    assert!(duplicates > 50);
    assert_eq!(
        ahead.counters().rejected,
        at_tick.counters().rejected + duplicates
    );
}
