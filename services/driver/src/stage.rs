//! The driver stage: one entry point per message (a command, a tick), for
//! the generic process runner and the in-process runner alike.

use shared_types::{Command, CommandReceipt, EpisodeEvent, RunAction, RunControl, Stage};
use teleop_stage_kit::{Resume, Throttle};

use crate::episodes::{Advanced, EpisodeRequest, EpisodeRunner, ResumeError, TickOutcome};
use crate::replay_log::{LoggedEpisode, ReplayLog};
use crate::robot::Robot;
use crate::scene_feed::SceneFeed;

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
/// The physics runs ahead of the tick: once a command is taken (and its
/// receipt sent), [`DriverStage::advance`] applies it and simulates the
/// coming control period at once, so the next tick publishes an
/// observation already computed. The result is the same as stepping at the
/// tick: command n acts over the period after tick n. Without a command
/// before the tick, the tick steps on the held setpoints as before.
///
/// Time budget: [`DriverStage::on_command`] is a few hundred nanoseconds;
/// [`DriverStage::advance`] is the robot's control period of physics (the
/// simulation: about 0.7 ms per 20 Hz tick, 60-70 us per 1 kHz tick) or one
/// UDP exchange (hardware); [`DriverStage::on_tick`] after an advance is
/// the observation only (microseconds; an episode's reset builds its world),
/// plus, with a replay log attached, one 2 us write per period.
#[derive(Debug)]
pub struct DriverStage<R: Robot> {
    pub(crate) runner: EpisodeRunner<R>,
    action_dim: usize,
    pending: Option<Command>,
    /// The period after the last observation, already stepped.
    advanced: Option<Advanced>,
    last_observed_tick: Option<u64>,
    counters: DriverCounters,
    /// The scene for viewers ([`Self::send_scene`]): a process's, which
    /// has them.
    pub(crate) scene: Option<SceneFeed>,
    /// Said before anything comes: the episode a predecessor left that
    /// cannot go on ([`Self::take_over`]).
    pub(crate) start_event: Option<EpisodeEvent>,
    /// The tick and episode of an observation whose poses the viewers may
    /// get once it is out.
    pub(crate) poses_due: Option<(u64, u64)>,
    pub(crate) stale_warning: Throttle,
    pub(crate) malformed_warning: Throttle,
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
            advanced: None,
            last_observed_tick: None,
            counters: DriverCounters::default(),
            scene: None,
            start_event: None,
            poses_due: None,
            stale_warning: Throttle::per_second(),
            malformed_warning: Throttle::per_second(),
        }
    }

    /// Also sends the scene for viewers as the graph drives it: the shapes
    /// when an episode starts, the poses at display rate
    /// ([`SceneFeed`]). A process does; the in-process runner, with no
    /// viewer, does not.
    pub fn send_scene(mut self) -> Self {
        self.scene = Some(SceneFeed::new());
        self
    }

    /// The episode runner (and through it the robot).
    pub fn runner(&self) -> &EpisodeRunner<R> {
        &self.runner
    }

    /// Logs every period to `log`, for a replacement to resume from.
    pub fn attach_log(&mut self, log: ReplayLog) {
        self.runner.attach_log(log);
    }

    /// Goes on with `logged`, the episode of a driver that died
    /// ([`EpisodeRunner::resume_episode`]).
    pub fn resume_episode(&mut self, logged: &LoggedEpisode) -> Result<(), ResumeError> {
        self.runner.resume_episode(logged)
    }

    /// The checks' counters so far.
    pub fn counters(&self) -> DriverCounters {
        self.counters
    }

    /// A person's reset or skip ([`RunAction`]): the episode in progress
    /// ends at the next tick ([`EpisodeRunner::request`]). Returns what was
    /// asked, when it is the driver's and an episode is running to end;
    /// pause and resume are the clock's.
    pub fn on_run_control(&mut self, control: &RunControl) -> Option<EpisodeRequest> {
        let request = match control.action()? {
            RunAction::ResetEpisode => EpisodeRequest::Reset,
            RunAction::SkipEpisode => EpisodeRequest::Skip,
            RunAction::Pause | RunAction::Resume => return None,
        };
        self.runner.request(request).then_some(request)
    }

    /// Checks `command` and keeps it for the next tick when it is good; the
    /// receipt (always, so a lockstep clock moves on) and what was done.
    pub fn on_command(&mut self, command: &Command) -> (CommandReceipt, CommandCheck) {
        // A second command for a period already stepped comes too late.
        let check = if Some(command.tick) != self.last_observed_tick || self.advanced.is_some() {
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

    /// Steps the coming control period now on the command taken (if any
    /// and an episode is running): call it once the receipt is out. The
    /// next [`Self::on_tick`] publishes the result.
    pub fn advance(&mut self) {
        if self.advanced.is_none()
            && self.runner.can_advance()
            && let Some(command) = self.pending.take()
        {
            self.advanced = Some(self.runner.advance(Some(command.action())));
        }
    }

    /// One tick: the period after the last observation ends (stepped ahead
    /// by [`Self::advance`], or now on the command kept since the last tick,
    /// if any), and the robot observes. No observation while the robot is
    /// not ready (a hardware robot whose reset is not acknowledged).
    pub fn on_tick(&mut self, tick: u64) -> TickOutcome {
        let mut outcome = match self.advanced.take() {
            Some(period) => self.runner.conclude(tick, Some(period)),
            None => {
                let command = self.pending.take();
                self.runner
                    .on_tick(tick, command.as_ref().map(|c| c.action()))
            }
        };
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
