//! Episode management on top of any [`Robot`]: one call per tick.
//!
//! Each episode's first observation is the reset state. A command answers
//! the observation of its tick and is applied at the next tick, before the
//! step. When a step ends the episode, the end event goes out at that tick;
//! the next episode is reset at once and its first observation is that
//! tick's observation, unless the episode budget is used up, in which case
//! the tick has no observation and the loop comes to rest.

use shared_types::{ACTION_CAPACITY, EpisodeEvent, EpisodeEventKind, Observation, monotonic_ns};
use teleop_stage_kit::Resume;

use crate::replay_log::{LoggedEpisode, PeriodCommand, ReplayLog, observation_hash};
use crate::robot::{ApplyOutcome, Rejoin, Robot, StepStatus};

/// The seed of episode `episode` of a run seeded `run_seed`.
pub fn episode_seed(run_seed: u64, episode: u64) -> u64 {
    let mut z = run_seed
        .wrapping_mul(0x9e37_79b9_7f4a_7c15)
        .wrapping_add(episode);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A person's request to end the episode in progress early
/// ([`EpisodeRunner::request`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeRequest {
    /// End it and start it again from its first state (its seed).
    Reset,
    /// End it and start the next one.
    Skip,
}

/// What one tick produced.
#[derive(Debug, Clone, PartialEq)]
pub struct TickOutcome {
    /// Episode events of this tick, in order (an end, then a start).
    pub events: Vec<EpisodeEvent>,
    /// The tick's observation; None once the episode budget is used up.
    pub observation: Option<Observation>,
    /// The tick stepped on held setpoints (no fresh command).
    pub held: bool,
    /// The fresh command was refused.
    pub rejected: bool,
}

/// Runs episodes on a robot.
#[derive(Debug)]
pub struct EpisodeRunner<R: Robot> {
    robot: R,
    run_seed: u64,
    max_episodes: u64,
    episode: u64,
    completed: u64,
    step: u64,
    seed: u64,
    active: bool,
    done: bool,
    /// Where each period is logged, so a replacement can resume.
    log: Option<ReplayLog>,
    /// The first tick after a resume from the replay log.
    resumed: Option<Resumed>,
    /// An early end asked for, done at the next tick.
    requested: Option<EpisodeRequest>,
    /// The seed of the next episode, when it is not its own (a reset).
    next_seed: Option<u64>,
}

/// What the first tick after a resume does.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Resumed {
    /// Publishes the last logged state again (its observation may not
    /// have gone out); `held` says whether the period before it held.
    Reobserve {
        /// The period before the state held.
        held: bool,
    },
    /// The last logged period ended the episode: its end goes out.
    End(Advanced),
}

/// A logged episode could not be resumed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ResumeError {
    /// The log is of another run, task or episode.
    #[error("the replay log holds {what}")]
    NotThisEpisode {
        /// What the log holds instead.
        what: String,
    },
    /// The replay did not reproduce what was logged.
    #[error("the replay diverged at step {step}: {what}")]
    Diverged {
        /// The first step that differs.
        step: u64,
        /// What differs.
        what: String,
    },
    /// The robot, which outlives its driver, cannot go on with it.
    #[error("the robot refused to rejoin the episode: {why}")]
    Refused {
        /// Why, as the robot says.
        why: String,
    },
    /// An episode is running already.
    #[error("an episode is running already")]
    Busy,
}

impl<R: Robot> EpisodeRunner<R> {
    /// Episodes of `robot` seeded from `run_seed`; stops after
    /// `max_episodes` (0: never).
    pub fn new(robot: R, run_seed: u64, max_episodes: u64) -> Self {
        Self::resumed(robot, run_seed, max_episodes, &Resume::default())
    }

    /// Like [`new`](Self::new), for a driver that replaces one that
    /// stopped: the first episode is `resume.next_episode` (its seed is that
    /// of an uninterrupted run's episode of the same number) and the
    /// episodes already completed count toward the budget.
    pub fn resumed(robot: R, run_seed: u64, max_episodes: u64, resume: &Resume) -> Self {
        Self {
            robot,
            run_seed,
            max_episodes,
            episode: resume.next_episode,
            completed: resume.completed_episodes,
            step: 0,
            seed: 0,
            active: false,
            // A replacement for a driver that already ran the budget starts
            // nothing.
            done: max_episodes > 0 && resume.completed_episodes >= max_episodes,
            log: None,
            resumed: None,
            requested: None,
            next_seed: None,
        }
    }

    /// Ends the episode in progress at the next tick, as aborted on
    /// request ([`EpisodeEvent::ON_REQUEST`]: not recorded, not counted
    /// toward the budget), and starts the next one: for a reset, again
    /// from the same seed, under the next number. Returns false when no
    /// episode is running (nothing to end). An episode that ends by itself
    /// at that tick ends as it would have, and the request is dropped.
    pub fn request(&mut self, request: EpisodeRequest) -> bool {
        if !self.active || self.done {
            tracing::info!(
                ?request,
                "no episode running to end; the request is dropped"
            );
            return false;
        }
        self.requested = Some(request);
        true
    }

    /// Whether `seed` is one this run gives an episode numbered up to
    /// `episode`: its own, or an earlier one's that it was reset to.
    fn is_run_seed(&self, seed: u64, episode: u64) -> bool {
        (0..=episode)
            .rev()
            .any(|e| episode_seed(self.run_seed, e) == seed)
    }

    /// Logs every period from now on to `log` (see [`ReplayLog`]).
    pub fn attach_log(&mut self, log: ReplayLog) {
        self.log = Some(log);
    }

    /// Goes on with `logged`, the episode a driver that died was running:
    /// the next tick publishes its last state again (or, if its last
    /// period ended it, its end). A robot that outlives its driver
    /// (hardware) is taken over where it is ([`Robot::rejoin`]); a
    /// simulation is rebuilt by replaying the logged periods from the
    /// seed, and every period's outcome and observation must come out as
    /// logged, bit for bit, or nothing is resumed (the robot is then left
    /// in an unspecified state: start an episode).
    pub fn resume_episode(&mut self, logged: &LoggedEpisode) -> Result<(), ResumeError> {
        if self.active {
            return Err(ResumeError::Busy);
        }
        let seed = logged.seed;
        if !self.is_run_seed(seed, logged.episode) || logged.task != self.robot.task() as u32 {
            return Err(ResumeError::NotThisEpisode {
                what: format!(
                    "episode {} seeded {} of task {}, not this run's (seed {}, task {})",
                    logged.episode,
                    logged.seed,
                    logged.task,
                    episode_seed(self.run_seed, logged.episode),
                    self.robot.task() as u32
                ),
            });
        }
        let logged_last = logged.periods.last().map(|p| p.status);
        let last = match self.robot.rejoin(seed) {
            Rejoin::Unsupported => self.replay(seed, logged)?,
            Rejoin::Rejoined => logged_last,
            // An end that was logged still goes out: the next episode's
            // reset brings the robot back whatever state it is in.
            Rejoin::Refused(_) if logged_last.is_some_and(|s| s != StepStatus::Running) => {
                logged_last
            }
            Rejoin::Refused(why) => return Err(ResumeError::Refused { why }),
        };
        self.episode = logged.episode;
        self.seed = seed;
        self.step = logged.periods.len() as u64;
        self.active = true;
        let held = logged
            .periods
            .last()
            .is_some_and(|p| p.command != PeriodCommand::Applied);
        self.resumed = Some(match last {
            Some(status) if status != StepStatus::Running => Resumed::End(Advanced {
                status,
                held,
                rejected: logged
                    .periods
                    .last()
                    .is_some_and(|p| p.command == PeriodCommand::Rejected),
                command: PeriodCommand::Held,
                action: [0.0; ACTION_CAPACITY],
            }),
            _ => Resumed::Reobserve { held },
        });
        Ok(())
    }

    /// Replays `logged` on the robot from `seed`, checking each period
    /// against the log; returns the last period's status.
    fn replay(
        &mut self,
        seed: u64,
        logged: &LoggedEpisode,
    ) -> Result<Option<StepStatus>, ResumeError> {
        self.robot.reset(seed);
        let mut last = None;
        for (i, period) in logged.periods.iter().enumerate() {
            let step = i as u64 + 1;
            if last.is_some_and(|s| s != StepStatus::Running) {
                return Err(ResumeError::Diverged {
                    step,
                    what: "logged after the episode ended".to_owned(),
                });
            }
            let outcome = match period.command {
                PeriodCommand::Held => PeriodCommand::Held,
                _ => match self.robot.apply(&period.action) {
                    ApplyOutcome::Applied { .. } => PeriodCommand::Applied,
                    ApplyOutcome::Rejected => PeriodCommand::Rejected,
                },
            };
            let status = self.robot.step();
            let mut after = Observation::default();
            self.robot.observe(&mut after);
            if outcome != period.command || status != period.status {
                return Err(ResumeError::Diverged {
                    step,
                    what: format!(
                        "{outcome:?} and {status:?}, logged {:?} and {:?}",
                        period.command, period.status
                    ),
                });
            }
            if observation_hash(&after) != period.observation_hash {
                return Err(ResumeError::Diverged {
                    step,
                    what: "the state differs".to_owned(),
                });
            }
            last = Some(status);
        }
        Ok(last)
    }

    /// The robot.
    pub fn robot(&self) -> &R {
        &self.robot
    }

    /// Whether the episode budget is used up.
    pub fn done(&self) -> bool {
        self.done
    }

    /// The aborted-episode event for `episode`, which an earlier driver
    /// started and never ended.
    pub fn aborted_event(&self, episode: u64, tick: u64) -> EpisodeEvent {
        EpisodeEvent {
            episode,
            seed: episode_seed(self.run_seed, episode),
            tick,
            steps: 0,
            kind: EpisodeEventKind::Aborted as u32,
            task: self.robot.task() as u32,
            time_ns: monotonic_ns(),
            ..EpisodeEvent::default()
        }
    }

    fn event(&self, kind: EpisodeEventKind, tick: u64) -> EpisodeEvent {
        EpisodeEvent {
            episode: self.episode,
            seed: self.seed,
            tick,
            steps: if kind.is_end() { self.step } else { 0 },
            kind: kind as u32,
            task: self.robot.task() as u32,
            time_ns: monotonic_ns(),
            ..EpisodeEvent::default()
        }
    }

    fn start(&mut self, tick: u64, events: &mut Vec<EpisodeEvent>) {
        self.seed = self
            .next_seed
            .take()
            .unwrap_or_else(|| episode_seed(self.run_seed, self.episode));
        self.requested = None;
        self.robot.reset(self.seed);
        if let Some(log) = &mut self.log {
            log.start(self.episode, self.seed, self.robot.task() as u32);
        }
        self.step = 0;
        self.active = true;
        events.push(self.event(EpisodeEventKind::Started, tick));
    }

    /// Whether an episode is running, so [`Self::advance`] can step it.
    pub fn can_advance(&self) -> bool {
        // After a resume, the first tick republishes the last state (or
        // ends the episode): nothing to step before it.
        self.active && !self.done && self.resumed.is_none()
    }

    /// The physics of the coming control period, ahead of its tick:
    /// applies `command` (the answer to the last observation, if one came)
    /// and steps. [`Self::conclude`] finishes the period at its tick. Only
    /// while [`Self::can_advance`].
    pub fn advance(&mut self, command: Option<&[f32]>) -> Advanced {
        let done = match command.map(|c| self.robot.apply(c)) {
            Some(ApplyOutcome::Applied { .. }) => PeriodCommand::Applied,
            Some(ApplyOutcome::Rejected) => PeriodCommand::Rejected,
            None => PeriodCommand::Held,
        };
        let mut action = [0.0; ACTION_CAPACITY];
        if let Some(c) = command {
            let n = c.len().min(ACTION_CAPACITY);
            action[..n].copy_from_slice(&c[..n]);
        }
        self.step += 1;
        Advanced {
            status: self.robot.step(),
            held: done != PeriodCommand::Applied,
            rejected: done == PeriodCommand::Rejected,
            command: done,
            action,
        }
    }

    /// One tick: applies `command` (the answer to the previous tick's
    /// observation, if one came), steps, and observes.
    pub fn on_tick(&mut self, tick: u64, command: Option<&[f32]>) -> TickOutcome {
        let advanced = self.can_advance().then(|| self.advance(command));
        self.conclude(tick, advanced)
    }

    /// Tick `tick` on the period `advanced` already stepped (None: step it
    /// now on the held setpoints): the episode's end and the next one's
    /// start, and the observation.
    pub fn conclude(&mut self, tick: u64, advanced: Option<Advanced>) -> TickOutcome {
        let mut out = TickOutcome {
            events: Vec::new(),
            observation: None,
            held: false,
            rejected: false,
        };
        if self.done {
            return out;
        }
        let mut observed = None;
        if !self.active {
            self.start(tick, &mut out.events);
        } else if let Some(Resumed::Reobserve { held }) = self.resumed {
            // The last logged state again, as it was published (or was
            // about to be) before the driver died.
            self.resumed = None;
            out.held = held;
        } else {
            let period = match self.resumed.take() {
                Some(Resumed::End(period)) => period,
                // Logged as it is stepped, before anything of it is
                // published: a replacement never misses a period that
                // went out.
                _ => {
                    let period = advanced.unwrap_or_else(|| self.advance(None));
                    let mut after = Observation::default();
                    self.robot.observe(&mut after);
                    if let Some(log) = &mut self.log {
                        let n = self.robot.task().spec().action_dim.min(ACTION_CAPACITY);
                        log.period(
                            self.step,
                            period.command,
                            &period.action[..n],
                            period.status,
                            &after,
                        );
                    }
                    observed = Some(after);
                    period
                }
            };
            out.held = period.held;
            out.rejected = period.rejected;
            let requested = self.requested.take();
            if let Some(request) = requested
                && period.status != StepStatus::Running
            {
                tracing::info!(
                    ?request,
                    episode = self.episode,
                    "the episode ended by itself at the tick asked for; the request is dropped"
                );
            }
            let end = match period.status {
                StepStatus::Running if requested.is_some() => Some(EpisodeEventKind::Aborted),
                StepStatus::Running => None,
                StepStatus::Succeeded => Some(EpisodeEventKind::Succeeded),
                StepStatus::TimedOut => Some(EpisodeEventKind::TimedOut),
                StepStatus::Aborted => Some(EpisodeEventKind::Aborted),
            };
            if let Some(kind) = end {
                let mut event = self.event(kind, tick);
                if period.held {
                    event.flags |= EpisodeEvent::LAST_PERIOD_HELD;
                }
                if period.status == StepStatus::Running {
                    event.flags |= EpisodeEvent::ON_REQUEST;
                    if requested == Some(EpisodeRequest::Reset) {
                        self.next_seed = Some(self.seed);
                    }
                }
                out.events.push(event);
                self.episode += 1;
                self.completed += u64::from(kind.counts_as_completed());
                self.active = false;
                if self.max_episodes > 0 && self.completed >= self.max_episodes {
                    self.done = true;
                    return out;
                }
                self.start(tick, &mut out.events);
                observed = None;
            }
        }
        let mut obs = observed.unwrap_or_else(|| {
            let mut obs = Observation::default();
            self.robot.observe(&mut obs);
            obs
        });
        obs.tick = tick;
        obs.episode = self.episode;
        obs.episode_step = self.step;
        obs.episode_seed = self.seed;
        // The period before a step-0 observation was the last episode's.
        obs.flags = if out.held && self.step > 0 {
            Observation::HELD_BEFORE
        } else {
            0
        };
        out.observation = Some(obs);
        out
    }
}

/// One control period stepped ahead of its tick ([`EpisodeRunner::advance`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Advanced {
    status: StepStatus,
    held: bool,
    rejected: bool,
    /// What was done with the command, and its values, for the log.
    command: PeriodCommand,
    action: [f32; ACTION_CAPACITY],
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{DriverKind, TaskId};

    /// A robot whose episodes succeed after `length` steps.
    struct Scripted {
        length: u64,
        steps: u64,
        applied: Vec<f32>,
        seeds: Vec<u64>,
    }

    impl Robot for Scripted {
        fn kind(&self) -> DriverKind {
            DriverKind::Sim
        }
        fn task(&self) -> TaskId {
            TaskId::GripperPickPlace
        }
        fn reset(&mut self, seed: u64) {
            self.steps = 0;
            self.seeds.push(seed);
        }
        fn apply(&mut self, action: &[f32]) -> ApplyOutcome {
            if action.iter().all(|v| v.is_finite()) {
                self.applied.push(action[0]);
                ApplyOutcome::Applied { clamped: false }
            } else {
                ApplyOutcome::Rejected
            }
        }
        fn step(&mut self) -> StepStatus {
            self.steps += 1;
            if self.steps >= self.length {
                StepStatus::Succeeded
            } else {
                StepStatus::Running
            }
        }
        fn observe(&self, out: &mut Observation) {
            out.set_values(&[self.steps as f32]);
        }
    }

    fn runner(max: u64) -> EpisodeRunner<Scripted> {
        EpisodeRunner::new(
            Scripted {
                length: 3,
                steps: 0,
                applied: vec![],
                seeds: vec![],
            },
            5,
            max,
        )
    }

    fn kinds(o: &TickOutcome) -> Vec<EpisodeEventKind> {
        o.events
            .iter()
            .map(|e| EpisodeEventKind::try_from(e.kind).expect("kind"))
            .collect()
    }

    #[test]
    fn episodes_start_end_and_chain_on_the_same_tick() {
        let mut r = runner(0);
        let first = r.on_tick(0, None);
        assert_eq!(kinds(&first), [EpisodeEventKind::Started]);
        assert_eq!(first.observation.as_ref().map(|o| o.episode_step), Some(0));
        r.on_tick(1, Some(&[0.1]));
        r.on_tick(2, Some(&[0.2]));
        let end = r.on_tick(3, Some(&[0.3]));
        assert_eq!(
            kinds(&end),
            [EpisodeEventKind::Succeeded, EpisodeEventKind::Started]
        );
        assert_eq!((end.events[0].episode, end.events[0].steps), (0, 3));
        let obs = end.observation.expect("next episode's first observation");
        assert_eq!((obs.episode, obs.episode_step), (1, 0));
        assert_eq!(r.robot().applied, [0.1, 0.2, 0.3]);
    }

    #[test]
    fn the_budget_ends_the_loop_without_a_new_episode() {
        let mut r = runner(1);
        for t in 0..3 {
            assert!(r.on_tick(t, Some(&[0.0])).observation.is_some());
        }
        let last = r.on_tick(3, Some(&[0.0]));
        assert_eq!(kinds(&last), [EpisodeEventKind::Succeeded]);
        assert!(last.observation.is_none() && r.done());
        assert!(r.on_tick(4, None).events.is_empty());
    }

    #[test]
    fn a_resumed_runner_continues_the_numbering_and_the_budget() {
        let resume = Resume {
            next_tick: 40,
            next_episode: 3,
            completed_episodes: 1,
            lost_episode: Some(2),
            paused: false,
        };
        let mut r = EpisodeRunner::resumed(runner(0).robot, 5, 2, &resume);
        let first = r.on_tick(40, None);
        assert_eq!(first.events[0].episode, 3);
        assert_eq!(first.events[0].seed, episode_seed(5, 3));
        assert_eq!(r.robot().seeds, [episode_seed(5, 3)]);
        let aborted = r.aborted_event(2, 40);
        assert_eq!(aborted.kind, EpisodeEventKind::Aborted as u32);
        for t in 41..43 {
            assert!(
                !r.on_tick(t, Some(&[0.0]))
                    .events
                    .iter()
                    .any(|e| e.kind != 0)
            );
        }
        // One completed before the restart plus this one: the budget of 2.
        let end = r.on_tick(43, Some(&[0.0]));
        assert_eq!(kinds(&end), [EpisodeEventKind::Succeeded]);
        assert!(r.done());
    }

    #[test]
    fn a_reset_runs_the_same_seed_again_and_a_skip_the_next_neither_counted() {
        let mut r = EpisodeRunner::new(
            Scripted {
                length: 10,
                steps: 0,
                applied: vec![],
                seeds: vec![],
            },
            5,
            1,
        );
        r.on_tick(0, None);
        r.on_tick(1, Some(&[0.1]));
        assert!(r.request(EpisodeRequest::Reset));
        let reset = r.on_tick(2, Some(&[0.2]));
        assert_eq!(
            kinds(&reset),
            [EpisodeEventKind::Aborted, EpisodeEventKind::Started]
        );
        let (end, start) = (reset.events[0], reset.events[1]);
        assert_eq!((end.episode, end.steps), (0, 2));
        assert_ne!(end.flags & EpisodeEvent::ON_REQUEST, 0);
        assert_eq!((start.episode, start.seed), (1, episode_seed(5, 0)));
        let obs = reset.observation.expect("the retry's first observation");
        assert_eq!((obs.episode, obs.episode_step), (1, 0));

        assert!(r.request(EpisodeRequest::Skip));
        let skip = r.on_tick(3, Some(&[0.3]));
        assert_eq!(
            skip.events[1].seed,
            episode_seed(5, 2),
            "the next one's own seed"
        );
        assert_eq!(skip.events[1].episode, 2);
        // Neither counted toward the budget of 1.
        assert!(!r.done());
        assert_eq!(
            r.robot().seeds,
            [episode_seed(5, 0), episode_seed(5, 0), episode_seed(5, 2)]
        );
        // An episode that ends by itself at the request's tick ends as it would.
        for t in 4..13 {
            r.on_tick(t, Some(&[0.0]));
        }
        assert!(r.request(EpisodeRequest::Skip));
        let natural = r.on_tick(13, Some(&[0.0]));
        assert_eq!(kinds(&natural), [EpisodeEventKind::Succeeded]);
        assert_eq!(natural.events[0].flags & EpisodeEvent::ON_REQUEST, 0);
        assert!(r.done() && !r.request(EpisodeRequest::Reset));
    }

    #[test]
    fn missing_and_rejected_commands_hold() {
        let mut r = runner(0);
        r.on_tick(0, None);
        let held = r.on_tick(1, None);
        assert!(held.held && !held.rejected);
        let bad = r.on_tick(2, Some(&[f32::NAN]));
        assert!(bad.held && bad.rejected);
        assert!(r.robot().applied.is_empty());
        // The observations say which periods held, for the recorder.
        let flags = |o: &TickOutcome| o.observation.as_ref().map(|o| o.held_before());
        assert_eq!((flags(&held), flags(&bad)), (Some(true), Some(true)));
    }

    #[test]
    fn held_periods_are_flagged_on_the_observation_after_them_or_the_end() {
        let mut r = runner(0);
        assert_eq!(r.on_tick(0, None).observation.map(|o| o.flags), Some(0));
        let applied = r.on_tick(1, Some(&[0.1])).observation.expect("step 1");
        assert!(!applied.held_before());
        r.on_tick(2, Some(&[0.2]));
        // The last period holds: the end says so, not the next episode's
        // first observation.
        let end = r.on_tick(3, None);
        assert!(end.events[0].last_period_held());
        assert_eq!(end.events[0].steps, 3);
        assert!(!end.observation.expect("next episode").held_before());
    }

    #[test]
    fn steps_count_the_periods_stepped_not_the_ticks_seen() {
        // A stalled driver misses ticks 2..=5: the episode has the rows of
        // the periods it stepped.
        let mut r = runner(0);
        r.on_tick(0, None);
        r.on_tick(1, Some(&[0.1]));
        r.on_tick(6, Some(&[0.2]));
        let end = r.on_tick(7, Some(&[0.3]));
        assert_eq!((end.events[0].tick, end.events[0].steps), (7, 3));
    }

    #[test]
    fn episode_seeds_are_distinct_and_reproducible() {
        let seeds: Vec<u64> = (0..100).map(|e| episode_seed(7, e)).collect();
        let mut unique = seeds.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), 100);
        assert_eq!(episode_seed(7, 3), seeds[3]);
        assert_ne!(episode_seed(8, 3), seeds[3]);
    }
}
