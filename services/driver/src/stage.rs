//! The driver stage: one entry point per message (a command, a tick), for
//! the process loop and the in-process runner alike.

use shared_types::{Command, CommandReceipt, Stage};
use teleop_runtime::Resume;

use crate::episodes::{EpisodeRunner, TickOutcome};
use crate::robot::Robot;

/// Counters of the driver's input checks.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct DriverCounters {
    /// Commands refused (stale, wrong size, not finite).
    pub rejected: u64,
    /// Ticks stepped on held setpoints (no fresh command).
    pub held: u64,
    /// Commands for another tick than the last observation's.
    pub stale: u64,
    /// Ticks the robot was not ready (no observation published).
    pub not_ready: u64,
}

/// What a command did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandCheck {
    /// Taken: applied at the next tick.
    Accepted,
    /// Not for the last observation's tick: dropped.
    Stale,
    /// Wrong size or not finite: dropped, the setpoint holds.
    Malformed,
}

/// The episode runner with the driver's checks of what arrives: a command
/// is taken only if it answers the last observation published, has the
/// task's size and is finite; every command gets a receipt.
///
/// Time budget: [`DriverStage::on_command`] is a few hundred nanoseconds;
/// [`DriverStage::on_tick`] is the robot's control period of physics (the
/// simulation: about 0.7 ms per 20 Hz tick, 60-70 us per 1 kHz tick) or one
/// UDP exchange (hardware).
#[derive(Debug)]
pub struct DriverStage<R: Robot> {
    runner: EpisodeRunner<R>,
    action_dim: usize,
    pending: Option<Command>,
    last_observed_tick: Option<u64>,
    counters: DriverCounters,
}

impl<R: Robot> DriverStage<R> {
    /// The stage for `robot`, episodes seeded from `run_seed`, a budget of
    /// `max_episodes` (0: none), going on from `resume`.
    pub fn new(robot: R, run_seed: u64, max_episodes: u64, resume: &Resume) -> Self {
        let action_dim = robot.task().spec().action_dim;
        Self {
            runner: EpisodeRunner::resumed(robot, run_seed, max_episodes, resume),
            action_dim,
            pending: None,
            last_observed_tick: None,
            counters: DriverCounters::default(),
        }
    }

    /// The episode runner (and through it the robot).
    pub fn runner(&self) -> &EpisodeRunner<R> {
        &self.runner
    }

    /// The checks' counters so far.
    pub fn counters(&self) -> DriverCounters {
        self.counters
    }

    /// Checks `command` and keeps it for the next tick when it is good; the
    /// receipt (always, so a lockstep clock moves on) and what was done.
    pub fn on_command(&mut self, command: &Command) -> (CommandReceipt, CommandCheck) {
        let check = if Some(command.tick) != self.last_observed_tick {
            self.counters.stale += 1;
            self.counters.rejected += 1;
            CommandCheck::Stale
        } else {
            let values = command.action();
            if values.len() != self.action_dim || !values.iter().all(|v| v.is_finite()) {
                self.counters.rejected += 1;
                CommandCheck::Malformed
            } else {
                self.pending = Some(*command);
                CommandCheck::Accepted
            }
        };
        let receipt = CommandReceipt {
            tick: command.tick,
            episode: command.episode,
            tick_to_command_ns: command
                .stamps
                .between(Stage::Tick, Stage::CommandReceived)
                .unwrap_or(0),
            rejected_commands: self.counters.rejected,
            held_ticks: self.counters.held,
            source: command.source,
            driver: self.runner.robot().kind() as u32,
            stamps: command.stamps,
        };
        (receipt, check)
    }

    /// One tick: the command kept since the last tick (if any) is applied,
    /// the robot steps and observes. No observation while the robot is not
    /// ready (a hardware robot whose reset is not acknowledged).
    pub fn on_tick(&mut self, tick: u64) -> TickOutcome {
        let command = self.pending.take();
        let mut outcome = self
            .runner
            .on_tick(tick, command.as_ref().map(|c| c.action()));
        if outcome.held && self.last_observed_tick.is_some() && !self.runner.done() {
            self.counters.held += 1;
        }
        if !self.runner.robot().ready() {
            self.counters.not_ready += 1;
            outcome.observation = None;
        }
        self.last_observed_tick = outcome.observation.as_ref().map(|o| o.tick);
        outcome
    }
}
