//! Each stage's message checks, fed hostile messages: non-finite and huge
//! values, `len` beyond capacity, stale, future and foreign ticks, wrong
//! episodes. Every refusal is counted by the stage, and no bad value
//! reaches a motor: the simulated arm's setpoints stay finite and inside
//! the joint limits, and every command ik-blend builds is finite and within
//! its per-tick limits.

use std::cell::RefCell;

use proptest::prelude::*;
use shared_types::{
    ACTION_CAPACITY, AssistReply, Command, CommandSource, EpisodeEvent, HumanAction, Observation,
    OperatorInput, STATE_CAPACITY, TaskId,
};
use teleop_driver::{CommandCheck, DriverStage};
use teleop_fuzz::{Tally, action_values, hostile_f32, runner};
use teleop_ik_blend::{IkBlendSettings, IkBlendStage};
use teleop_kinematics::panda::{DOF, GRIPPER_MAX_WIDTH, Q_MAX, Q_MIN};
use teleop_operator::{OperatorSettings, OperatorStage};
use teleop_recorder::{EpisodeAssembler, EpisodeMeta};
use teleop_runtime::Resume;
use teleop_sim::SimRobot;

const TASK: TaskId = TaskId::GripperPickPlace;

/// `len` as a sender might set it: right, off by a little, or anything.
fn hostile_len(right: u32) -> impl Strategy<Value = u32> {
    prop_oneof![
        6 => Just(right),
        2 => 0u32..=(ACTION_CAPACITY as u32 + 8),
        1 => any::<u32>(),
    ]
}

/// A tick relative to `now`: the current one mostly, else stale, future or
/// anything.
fn tick_choice() -> impl Strategy<Value = (u8, u64)> {
    (0u8..12, any::<u64>())
}

fn pick_tick(now: u64, (choice, any): (u8, u64)) -> u64 {
    match choice {
        0..=7 => now,
        8 => now.wrapping_sub(1),
        9 => now + 1,
        10 => now.wrapping_sub(100),
        _ => any,
    }
}

fn arm_in_limits(q: &[f32], width: f32) -> bool {
    q.iter().zip(Q_MIN.iter().zip(&Q_MAX)).all(|(q, (lo, hi))| {
        q.is_finite() && f64::from(*q) >= lo - 0.05 && f64::from(*q) <= hi + 0.05
    }) && width.is_finite()
        && (-0.005..=GRIPPER_MAX_WIDTH as f32 + 0.005).contains(&width)
}

#[test]
fn the_driver_takes_only_sound_commands_and_its_arm_stays_in_its_limits() {
    // 1 kHz: one physics step per input, so 10^5 inputs stay affordable.
    let robot = SimRobot::new(TASK, 0.001, 3600.0).expect("sim");
    let mut stage = DriverStage::new(robot, 1, 0, &Resume::default());
    stage.on_tick(0);
    let now = RefCell::new((stage, 0u64));
    let inputs = (tick_choice(), hostile_len(8), action_values(), any::<u64>());
    let tally = Tally::default();
    runner()
        .run(&inputs, |(tick, len, values, episode)| {
            let mut guard = now.borrow_mut();
            let (stage, now) = &mut *guard;
            let mut command = Command {
                tick: pick_tick(*now, tick),
                episode,
                len,
                ..Command::default()
            };
            command.values[..8].copy_from_slice(&values);
            let sound = command.tick == *now && len == 8 && values.iter().all(|v| v.is_finite());
            let before = stage.counters().rejected;
            let (_, check) = stage.on_command(&command);
            prop_assert_eq!(check == CommandCheck::Accepted, sound, "{:?}", command);
            let rejected = check != CommandCheck::Accepted;
            prop_assert_eq!(stage.counters().rejected, before + u64::from(rejected));
            tally.record(rejected);
            *now += 1;
            stage.on_tick(*now);
            let state = stage.runner().robot().sim().robot_state();
            if !arm_in_limits(&state.q, state.gripper_width) {
                tally.reached_motor.set(tally.reached_motor.get() + 1);
            }
            prop_assert_eq!(tally.reached_motor.get(), 0, "{:?}", state);
            Ok(())
        })
        .expect("no command moves the arm out of its limits");
    tally.report("driver commands");
}

/// A real observation of the task at its first tick.
fn base_observation(period: f64) -> Observation {
    let robot = SimRobot::new(TASK, period, 30.0).expect("sim");
    let mut stage = DriverStage::new(robot, 5, 0, &Resume::default());
    stage.on_tick(0).observation.expect("the first observation")
}

/// `base` with some of its values replaced by hostile ones.
fn hostile_observation() -> impl Strategy<Value = (Vec<(usize, f32)>, u32, u32)> {
    (
        proptest::collection::vec((0usize..STATE_CAPACITY + 8 + DOF, hostile_f32()), 0..4),
        hostile_len(27),
        prop_oneof![8 => Just(TASK as u32), 1 => any::<u32>()],
    )
}

fn apply(
    base: &Observation,
    tick: u64,
    (edits, len, task): &(Vec<(usize, f32)>, u32, u32),
) -> Observation {
    let mut obs = *base;
    obs.tick = tick;
    obs.len = *len;
    obs.task = *task;
    for (at, v) in edits {
        if *at < STATE_CAPACITY {
            obs.values[*at] = *v;
        } else if *at < STATE_CAPACITY + 8 {
            obs.robot.gripper_width = *v;
        } else {
            obs.robot.joint_positions[at - STATE_CAPACITY - 8] = *v;
        }
    }
    obs
}

#[test]
fn ik_blend_builds_only_finite_commands_within_its_limits() {
    let period = 0.05;
    let settings = IkBlendSettings::default();
    let limits = settings.limits(period);
    let base = base_observation(period);
    let stage = IkBlendStage::from_settings(TASK, 0.5, &settings, period).expect("stage");
    let state = RefCell::new((stage, 0u64));
    let input = (
        prop_oneof![
            8 => proptest::array::uniform3(-1.0f32..1.0),
            2 => proptest::array::uniform3(hostile_f32()),
        ],
        prop_oneof![
            8 => Just(base.robot.tcp_orientation),
            2 => proptest::array::uniform4(hostile_f32()),
        ],
        hostile_f32(),
        prop_oneof![8 => Just(1u32), 1 => any::<u32>()],
    );
    let reply = proptest::option::of((
        tick_choice(),
        prop_oneof![6 => Just(0u32), 1 => any::<u32>()],
        hostile_len(8),
        action_values(),
    ));
    let inputs = (hostile_observation(), input, reply, any::<bool>());
    let tally = Tally::default();
    runner()
        .run(
            &inputs,
            |(obs_edits, (wrist, orientation, grip, valid), reply, agent)| {
                let mut guard = state.borrow_mut();
                let (stage, tick) = &mut *guard;
                *tick += 1;
                let obs = apply(&base, *tick, &obs_edits);
                // A plausible hand pose near the TCP, with hostile parts.
                let input = OperatorInput {
                    tick: *tick,
                    episode: obs.episode,
                    wrist_position: std::array::from_fn(|i| {
                        base.robot.tcp_position[i] + wrist[i] * 0.01
                    }),
                    wrist_orientation: orientation,
                    grip,
                    valid,
                    ..OperatorInput::default()
                };
                stage.on_input(&obs, &input, agent);
                let reply = reply.map(|(t, status, len, values)| {
                    let mut r = AssistReply {
                        tick: pick_tick(*tick, t),
                        episode: obs.episode,
                        status,
                        len,
                        ..AssistReply::default()
                    };
                    r.values[..8].copy_from_slice(&values);
                    r
                });
                let command = stage.on_reply(reply.as_ref());
                let action = command.action();
                let within = action.len() == 8
                    && action[..DOF]
                        .iter()
                        .zip(&limits.max_joint_step)
                        .all(|(a, max)| a.is_finite() && a.abs() <= max * (1.0 + 1e-5))
                    && action[DOF].is_finite()
                    && action[DOF].abs() <= limits.max_gripper_step * (1.0 + 1e-5);
                if !within {
                    tally.reached_motor.set(tally.reached_motor.get() + 1);
                }
                prop_assert!(within, "{:?}", action);
                let source = CommandSource::try_from(command.source).ok();
                tally.record(matches!(
                    source,
                    Some(CommandSource::Hold | CommandSource::FallbackHuman)
                ));
                Ok(())
            },
        )
        .expect("every command is finite and within the limits");
    tally.report("ik-blend inputs and replies");
}

#[test]
fn the_operator_answers_hostile_observations_with_finite_or_invalid_input() {
    let period = 0.05;
    let base = base_observation(period);
    let stage =
        OperatorStage::from_settings(TASK, &OperatorSettings::default(), period).expect("operator");
    let state = RefCell::new((stage, 0u64));
    let tally = Tally::default();
    runner()
        .run(&hostile_observation(), |edits| {
            let mut guard = state.borrow_mut();
            let (stage, tick) = &mut *guard;
            *tick += 1;
            let obs = apply(&base, *tick, &edits);
            let input = stage.on_observation(&obs);
            let finite = input
                .wrist_position
                .iter()
                .chain(&input.wrist_orientation)
                .chain(std::iter::once(&input.grip))
                .all(|v| v.is_finite());
            prop_assert!(input.valid == 0 || finite, "{:?}", input);
            tally.record(input.valid == 0);
            Ok(())
        })
        .expect("the operator never emits a non-finite valid input");
    tally.report("operator observations");
}

#[test]
fn the_recorder_assembles_hostile_streams_without_panicking() {
    let assembler = RefCell::new(EpisodeAssembler::new(TASK, EpisodeMeta::example()));
    let base = base_observation(0.05);
    let message = (
        0u8..5,
        0u64..64,
        0u64..3,
        hostile_len(8),
        any::<u32>(),
        0u64..70,
    );
    let tally = Tally::default();
    runner()
        .run(&message, |(kind, tick, episode, len, event_kind, steps)| {
            let mut a = assembler.borrow_mut();
            let mut rejected = false;
            match kind {
                0 => {
                    let mut obs = base;
                    (obs.tick, obs.episode, obs.len, obs.episode_step) =
                        (tick, episode, len, tick % 7);
                    a.on_observation(&obs);
                }
                1 => a.on_operator_input(&OperatorInput {
                    tick,
                    episode,
                    ..OperatorInput::default()
                }),
                2 => a.on_human_action(&HumanAction {
                    tick,
                    episode,
                    len,
                    ..HumanAction::default()
                }),
                3 => a.on_command(&Command {
                    tick,
                    episode,
                    len,
                    ..Command::default()
                }),
                _ => {
                    let event = EpisodeEvent {
                        episode,
                        tick,
                        steps,
                        kind: event_kind % 6,
                        ..EpisodeEvent::default()
                    };
                    match a.on_episode_event(&event) {
                        Some(Ok(record)) => prop_assert_eq!(record.len() as u64, steps),
                        Some(Err(_)) => rejected = true,
                        None => {}
                    }
                }
            }
            tally.record(rejected);
            Ok(())
        })
        .expect("the assembler survives any stream");
    tally.report("recorder streams");
}
