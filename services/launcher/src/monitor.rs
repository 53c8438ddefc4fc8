//! What the launcher watches: ticks, receipts (latency), episodes and the
//! recorder's progress, folded into the numbers of the status line.

use hdrhistogram::Histogram;
use shared_types::graph::{Process, Role};
use shared_types::{
    CommandReceipt, CommandSource, EpisodeEvent, EpisodeEventKind, GroupStatus, RecorderStatus,
    RunAction, RunControl, Stage, Tick,
};
use teleop_runtime::Resume;

use crate::breakdown::Percentiles;

/// A counter a service reports as its own running total, summed over the
/// service's restarts (a replacement counts from 0 again).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RestartSum {
    base: u64,
    current: u64,
}

impl RestartSum {
    /// The running process reports its total `value`.
    pub fn report(&mut self, value: u64) {
        self.current = self.current.max(value);
    }

    /// The process was replaced: what it counted stays in the sum.
    pub fn restarted(&mut self) {
        self.base += self.current;
        self.current = 0;
    }

    /// The total over every process so far.
    pub fn total(&self) -> u64 {
        self.base + self.current
    }
}

/// Commands that reached the driver, by what they were made from
/// ([`CommandReceipt::source`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct SourceCounts {
    /// The human action (gamma 0, or no assist connected).
    pub human: u64,
    /// The agent's shared action.
    pub shared: u64,
    /// The human action because the assist reply was late, missing or
    /// invalid.
    pub fallback_human: u64,
    /// A zero action (invalid or missing operator input).
    pub hold: u64,
    /// A source value this launcher does not know.
    pub unknown: u64,
}

impl SourceCounts {
    /// Counts one command of `source` (a [`CommandSource`] as u32).
    pub fn count(&mut self, source: u32) {
        match CommandSource::try_from(source) {
            Ok(CommandSource::Human) => self.human += 1,
            Ok(CommandSource::Shared) => self.shared += 1,
            Ok(CommandSource::FallbackHuman) => self.fallback_human += 1,
            Ok(CommandSource::Hold) => self.hold += 1,
            // Held is a recorded source, never sent: a sender that uses it
            // is as wrong as an unknown value.
            Ok(CommandSource::Held) | Err(_) => self.unknown += 1,
        }
    }
}

/// Running totals of a run.
#[derive(Debug)]
pub struct Monitor {
    /// Last tick seen.
    pub last_tick: Option<Tick>,
    /// Ticks seen.
    pub ticks: u64,
    /// Deadline misses reported by the clock(s).
    pub deadline_misses: RestartSum,
    latency: Histogram<u64>,
    /// The command's delivery to the driver (ik-blend's send to the
    /// driver's receipt), from every receipt: the one hop the episode files
    /// cannot hold, and across two hosts a crossing.
    pub delivery: crate::breakdown::StageBreakdown,
    /// Episodes ended (completed or aborted), in order.
    pub episodes: Vec<EpisodeEvent>,
    /// The episode started and not ended yet.
    pub episode_in_progress: Option<u64>,
    /// The highest episode number seen.
    pub last_episode: Option<u64>,
    /// The recorder's latest status.
    pub recorder: RecorderStatus,
    /// Episodes written, over every recorder of the run.
    pub episodes_written: RestartSum,
    /// Episodes discarded, over every recorder of the run.
    pub episodes_discarded: RestartSum,
    /// Commands the driver(s) rejected so far.
    pub rejected_commands: RestartSum,
    /// Ticks the driver(s) stepped on a held setpoint.
    pub held_ticks: RestartSum,
    /// The last tick a receipt was for.
    pub last_receipt_tick: Option<u64>,
    /// When the last command reached the driver (monotonic ns).
    pub last_command_ns: Option<u64>,
    /// The largest gap between two commands reaching the driver (ns).
    pub max_command_gap_ns: u64,
    /// Whether the current recorder has reported an episode it handled.
    recorder_reported: bool,
    rate_window: (u64, u64),
    /// Ticks per second over the last status interval.
    pub tick_rate: f64,
    /// Commands by source.
    pub sources: SourceCounts,
    /// When the optional assist process was lost (s since the first tick).
    pub assist_lost_at_s: Option<f64>,
    /// Services restarted by the launcher so far.
    pub restarts: u64,
    /// Services down right now (waiting for their restart).
    pub down: Vec<Process>,
    /// The last driver swap, as the status line shows it.
    pub last_swap: Option<String>,
    /// Since when the group is paused on request (monotonic ns).
    pub paused_since_ns: Option<u64>,
    /// Pauses on request so far.
    pub pauses: u64,
    /// Time spent paused, not counting a pause in progress (ns).
    pub paused_ns: u64,
}

impl Default for Monitor {
    fn default() -> Self {
        Self::new()
    }
}

impl Monitor {
    /// An empty monitor.
    pub fn new() -> Self {
        Self {
            last_tick: None,
            ticks: 0,
            deadline_misses: RestartSum::default(),
            // 1 ns .. 60 s at 3 significant digits; the bounds are constants.
            latency: crate::breakdown::latency_histogram(),
            delivery: crate::breakdown::StageBreakdown::default(),
            episodes: Vec::new(),
            episode_in_progress: None,
            last_episode: None,
            recorder: RecorderStatus::default(),
            episodes_written: RestartSum::default(),
            episodes_discarded: RestartSum::default(),
            rejected_commands: RestartSum::default(),
            held_ticks: RestartSum::default(),
            last_receipt_tick: None,
            last_command_ns: None,
            max_command_gap_ns: 0,
            recorder_reported: false,
            rate_window: (0, 0),
            tick_rate: 0.0,
            sources: SourceCounts::default(),
            assist_lost_at_s: None,
            restarts: 0,
            down: Vec::new(),
            last_swap: None,
            paused_since_ns: None,
            pauses: 0,
            paused_ns: 0,
        }
    }

    /// A person asked to pause or resume (reset and skip show as the
    /// episode's end). A pause is no gap in the commands: the gap counts
    /// again from the first command after it.
    pub fn on_run_control(&mut self, control: &RunControl, now_ns: u64) {
        match control.action() {
            Some(RunAction::Pause) if self.paused_since_ns.is_none() => {
                self.paused_since_ns = Some(now_ns);
                self.pauses += 1;
            }
            Some(RunAction::Resume) => {
                if let Some(since) = self.paused_since_ns.take() {
                    self.paused_ns += now_ns.saturating_sub(since);
                }
                self.last_command_ns = None;
            }
            _ => {}
        }
    }

    /// Episodes ended on a person's request (reset or skip).
    pub fn episodes_on_request(&self) -> u64 {
        self.episodes
            .iter()
            .filter(|e| e.flags & EpisodeEvent::ON_REQUEST != 0)
            .count() as u64
    }

    /// A tick went out.
    pub fn on_tick(&mut self, tick: &Tick) {
        self.ticks += 1;
        self.deadline_misses.report(tick.deadline_misses);
        self.last_tick = Some(*tick);
    }

    /// The recorder reported its progress.
    pub fn on_recorder_status(&mut self, status: &RecorderStatus) {
        self.recorder = *status;
        // The status a recorder sends when it starts handles no episode:
        // `last_episode` 0 means "none yet" there, not episode 0.
        self.recorder_reported |= status.episodes_handled() > 0;
        self.episodes_written.report(status.episodes_written);
        self.episodes_discarded.report(status.episodes_discarded);
    }

    /// `process` died or was swapped: its running totals stay in the
    /// sums, and its replacement counts from 0.
    pub fn on_service_replaced(&mut self, process: Process) {
        match process.role() {
            Role::Clock => self.deadline_misses.restarted(),
            Role::Recorder => {
                self.episodes_written.restarted();
                self.episodes_discarded.restarted();
                self.recorder = RecorderStatus::default();
                self.recorder_reported = false;
            }
            Role::Driver => {
                self.rejected_commands.restarted();
                self.held_ticks.restarted();
            }
            _ => {}
        }
    }

    /// Whether the recorder has handled (written or discarded) the last
    /// episode that ended. A restarted recorder that missed the end of the
    /// last episode never will: the caller bounds the wait.
    pub fn recorder_caught_up(&self) -> bool {
        match self.episodes.iter().map(|e| e.episode).max() {
            None => true,
            Some(last) => self.recorder_reported && self.recorder.last_episode >= last,
        }
    }

    /// Where a replacement service picks up.
    pub fn resume(&self) -> Resume {
        let next_tick = self
            .last_tick
            .map(|t| t.tick)
            .max(self.last_receipt_tick)
            .map_or(0, |t| t + 1);
        Resume {
            next_tick,
            next_episode: self.last_episode.map_or(0, |e| e + 1),
            completed_episodes: self.episodes_completed(),
            lost_episode: self.episode_in_progress,
            paused: self.paused_since_ns.is_some(),
        }
    }

    /// A command reached the driver.
    pub fn on_receipt(&mut self, receipt: &CommandReceipt) {
        if receipt.tick_to_command_ns > 0 {
            self.latency.saturating_record(receipt.tick_to_command_ns);
        }
        self.rejected_commands.report(receipt.rejected_commands);
        self.held_ticks.report(receipt.held_ticks);
        self.sources.count(receipt.source);
        self.last_receipt_tick = self.last_receipt_tick.max(Some(receipt.tick));
        if let Some(at) = receipt.stamps.get(Stage::CommandReceived) {
            if let Some(sent) = receipt.stamps.get(Stage::Command)
                && at >= sent
            {
                self.delivery
                    .record_hop(Stage::Command, Stage::CommandReceived, at - sent);
            }
            if let Some(last) = self.last_command_ns {
                self.max_command_gap_ns = self.max_command_gap_ns.max(at.saturating_sub(last));
            }
            self.last_command_ns = Some(at);
        }
    }

    /// An episode started or ended.
    pub fn on_episode(&mut self, event: &EpisodeEvent) {
        self.last_episode = self.last_episode.max(Some(event.episode));
        match EpisodeEventKind::try_from(event.kind) {
            Ok(EpisodeEventKind::Started) => self.episode_in_progress = Some(event.episode),
            Ok(_) => {
                if self.episode_in_progress == Some(event.episode) {
                    self.episode_in_progress = None;
                }
                self.episodes.push(*event);
            }
            Err(_) => {}
        }
    }

    /// Episodes completed (succeeded or timed out) so far: what the budget
    /// counts.
    pub fn episodes_completed(&self) -> u64 {
        self.episodes
            .iter()
            .filter(|e| {
                EpisodeEventKind::try_from(e.kind).is_ok_and(EpisodeEventKind::counts_as_completed)
            })
            .count() as u64
    }

    /// Episodes aborted so far (their driver stopped).
    pub fn episodes_aborted(&self) -> u64 {
        self.episodes.len() as u64 - self.episodes_completed()
    }

    /// Episodes that succeeded.
    pub fn successes(&self) -> u64 {
        self.episodes
            .iter()
            .filter(|e| e.kind == EpisodeEventKind::Succeeded as u32)
            .count() as u64
    }

    /// Tick-to-command percentiles so far.
    pub fn latency(&self) -> Percentiles {
        Percentiles::of(&self.latency)
    }

    /// The tick-to-command histogram itself (ns), for the latency plot.
    pub fn latency_histogram(&self) -> &Histogram<u64> {
        &self.latency
    }

    /// Updates the tick rate; it is measured over windows of at least a
    /// second, so a 10 Hz loop reads 10/s rather than 8 or 12.
    pub fn update_rate(&mut self, now_ns: u64) {
        let (t0, n0) = self.rate_window;
        if t0 == 0 {
            self.rate_window = (now_ns, self.ticks);
        } else if now_ns >= t0 + 1_000_000_000 {
            self.tick_rate = (self.ticks - n0) as f64 * 1e9 / (now_ns - t0) as f64;
            self.rate_window = (now_ns, self.ticks);
        }
    }

    /// The status line's figures as a message for viewers (the console).
    pub fn group_status(&self, elapsed_s: f64, episodes_budget: u64, gamma: f32) -> GroupStatus {
        let l = self.latency();
        GroupStatus {
            elapsed_ns: (elapsed_s.max(0.0) * 1e9) as u64,
            ticks: self.ticks,
            deadline_misses: self.deadline_misses.total(),
            latency_p50_ns: l.p50,
            latency_p99_ns: l.p99,
            latency_p999_ns: l.p999,
            latency_max_ns: l.max,
            episodes_ended: self.episodes_completed(),
            successes: self.successes(),
            episodes_budget,
            episode: self.last_episode.unwrap_or(0),
            commands_human: self.sources.human,
            commands_shared: self.sources.shared,
            commands_fallback: self.sources.fallback_human,
            restarts: self.restarts,
            tick_rate: self.tick_rate as f32,
            gamma,
            down: self.down.len() as u32,
            assist_lost: u32::from(self.assist_lost_at_s.is_some()),
            paused: u32::from(self.paused_since_ns.is_some()),
            _reserved: 0,
        }
    }

    /// The status line.
    pub fn status_line(&self, elapsed_s: f64, episodes_budget: u64, gamma: f32) -> String {
        let l = self.latency();
        let ended = self.episodes_completed();
        let success = if ended > 0 {
            100.0 * self.successes() as f64 / ended as f64
        } else {
            0.0
        };
        let budget = if episodes_budget > 0 {
            format!("/{episodes_budget}")
        } else {
            String::new()
        };
        let mut agent = String::new();
        if self.sources.shared + self.sources.fallback_human > 0 {
            agent = format!(
                "  shared {} fallback {}",
                self.sources.shared, self.sources.fallback_human
            );
        }
        if let Some(t) = self.assist_lost_at_s {
            agent.push_str(&format!("  assist LOST at {t:.1}s"));
        }
        if self.restarts > 0 {
            agent.push_str(&format!("  restarts {}", self.restarts));
        }
        if !self.down.is_empty() {
            let down: Vec<&str> = self.down.iter().map(|p| p.name()).collect();
            agent.push_str(&format!("  DOWN {}", down.join(",")));
        }
        if let Some(swap) = &self.last_swap {
            agent.push_str(&format!("  {swap}"));
        }
        if self.paused_since_ns.is_some() {
            agent.push_str("  PAUSED");
        }
        format!(
            "{elapsed_s:6.1}s  ticks {} ({:.0}/s)  misses {}  tick->cmd p50 {:.2} p99 {:.2} p99.9 {:.2} max {:.2} ms  episodes {ended}{budget}  success {success:.0}%  gamma {gamma:.2}{agent}",
            self.ticks,
            self.tick_rate,
            self.deadline_misses.total(),
            l.p50 as f64 / 1e6,
            l.p99 as f64 / 1e6,
            l.p999 as f64 / 1e6,
            l.max as f64 / 1e6,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folds_ticks_receipts_and_episodes() {
        let mut m = Monitor::new();
        for n in 0..4 {
            m.on_tick(&Tick {
                tick: n,
                deadline_misses: n / 2,
                ..Tick::default()
            });
            m.on_receipt(&CommandReceipt {
                tick: n,
                tick_to_command_ns: 1_000_000 * (n + 1),
                source: (n % 3) as u32,
                ..Default::default()
            });
        }
        m.on_episode(&EpisodeEvent {
            kind: EpisodeEventKind::Started as u32,
            ..Default::default()
        });
        m.on_episode(&EpisodeEvent {
            kind: EpisodeEventKind::Succeeded as u32,
            ..Default::default()
        });
        m.on_episode(&EpisodeEvent {
            kind: EpisodeEventKind::TimedOut as u32,
            ..Default::default()
        });
        assert_eq!(
            (
                m.ticks,
                m.deadline_misses.total(),
                m.episodes_completed(),
                m.successes()
            ),
            (4, 1, 2, 1)
        );
        let l = m.latency();
        assert_eq!(l.count, 4);
        assert!((1_990_000..=2_010_000).contains(&l.p50), "{l:?}");
        assert!((3_990_000..=4_010_000).contains(&l.max), "{l:?}");
        let line = m.status_line(1.0, 5, 0.0);
        assert!(
            line.contains("episodes 2/5") && line.contains("success 50%"),
            "{line}"
        );
        // Sources 0, 1, 2, 0: human, shared, fallback-human, human.
        assert_eq!(
            (m.sources.human, m.sources.shared, m.sources.fallback_human),
            (2, 1, 1)
        );
        assert!(line.contains("shared 1 fallback 1"), "{line}");
        m.assist_lost_at_s = Some(2.5);
        let line = m.status_line(3.0, 5, 0.5);
        assert!(line.contains("assist LOST at 2.5s"), "{line}");
        m.restarts = 2;
        m.down = vec![Process::Clock];
        assert!(
            m.status_line(3.0, 5, 0.5)
                .contains("restarts 2  DOWN clock"),
            "{line}"
        );
        // The console's figures are the status line's.
        let g = m.group_status(3.0, 5, 0.5);
        assert_eq!(
            (g.ticks, g.episodes_ended, g.successes, g.episodes_budget),
            (4, 2, 1, 5)
        );
        assert_eq!(
            (g.deadline_misses, g.latency_max_ns),
            (m.deadline_misses.total(), l.max)
        );
        assert_eq!(
            (g.commands_human, g.commands_shared, g.commands_fallback),
            (2, 1, 1)
        );
        assert_eq!((g.restarts, g.down, g.assist_lost, g.gamma), (2, 1, 1, 0.5));
        assert_eq!(g.elapsed_ns, 3_000_000_000);
    }

    #[test]
    fn a_replacement_resumes_after_what_the_group_did() {
        let mut m = Monitor::new();
        let event = |kind: EpisodeEventKind, episode| EpisodeEvent {
            kind: kind as u32,
            episode,
            ..Default::default()
        };
        m.on_episode(&event(EpisodeEventKind::Started, 0));
        m.on_episode(&event(EpisodeEventKind::Succeeded, 0));
        m.on_episode(&event(EpisodeEventKind::Started, 1));
        m.on_tick(&Tick {
            tick: 41,
            deadline_misses: 3,
            ..Tick::default()
        });
        let mut receipt = CommandReceipt {
            tick: 42,
            ..Default::default()
        };
        receipt.stamps.mark(Stage::CommandReceived, 1_000);
        m.on_receipt(&receipt);
        receipt.stamps.mark(Stage::CommandReceived, 251_000);
        m.on_receipt(&receipt);
        assert_eq!(m.max_command_gap_ns, 250_000);
        assert_eq!(
            m.resume(),
            Resume {
                next_tick: 43,
                next_episode: 2,
                completed_episodes: 1,
                lost_episode: Some(1),
                paused: false,
            }
        );
        // The replacement clock counts its misses from 0 again.
        m.on_service_replaced(Process::Clock);
        m.on_tick(&Tick {
            tick: 43,
            deadline_misses: 2,
            ..Tick::default()
        });
        assert_eq!(m.deadline_misses.total(), 5);
        // The new driver aborts episode 1: not counted, not in progress.
        m.on_episode(&event(EpisodeEventKind::Aborted, 1));
        assert_eq!((m.episodes_completed(), m.episodes_aborted()), (1, 1));
        assert_eq!(m.resume().lost_episode, None);
        // The recorder must have handled the last episode that ended.
        m.on_service_replaced(Process::Recorder);
        assert!(
            !m.recorder_caught_up(),
            "no report from the new recorder yet"
        );
        m.on_recorder_status(&RecorderStatus {
            episodes_aborted: 1,
            last_episode: 1,
            ..Default::default()
        });
        assert!(m.recorder_caught_up());
        m.on_episode(&event(EpisodeEventKind::TimedOut, 2));
        assert!(!m.recorder_caught_up());
        m.on_recorder_status(&RecorderStatus {
            episodes_written: 1,
            episodes_aborted: 1,
            last_episode: 2,
            ..Default::default()
        });
        assert!(m.recorder_caught_up());
    }

    #[test]
    fn a_pause_is_counted_said_and_no_command_gap() {
        let mut m = Monitor::new();
        let control = |action: RunAction| RunControl {
            action: action as u32,
            ..Default::default()
        };
        let mut receipt = CommandReceipt::default();
        receipt.stamps.mark(Stage::CommandReceived, 1_000_000);
        m.on_receipt(&receipt);
        m.on_run_control(&control(RunAction::Pause), 2_000_000);
        assert!(m.resume().paused, "a replacement clock starts paused");
        assert_eq!(m.group_status(1.0, 0, 0.0).paused, 1);
        assert!(m.status_line(1.0, 0, 0.0).contains("PAUSED"));
        m.on_run_control(&control(RunAction::Resume), 3_002_000_000);
        receipt.stamps.mark(Stage::CommandReceived, 3_003_000_000);
        m.on_receipt(&receipt);
        receipt.stamps.mark(Stage::CommandReceived, 3_004_000_000);
        m.on_receipt(&receipt);
        assert_eq!(m.max_command_gap_ns, 1_000_000, "the pause is not a gap");
        assert_eq!((m.pauses, m.paused_ns), (1, 3_000_000_000));
        assert!(!m.resume().paused && !m.status_line(1.0, 0, 0.0).contains("PAUSED"));
        // Skipped and reset episodes are told apart from a driver's abort.
        m.on_episode(&EpisodeEvent {
            kind: EpisodeEventKind::Aborted as u32,
            flags: EpisodeEvent::ON_REQUEST,
            ..Default::default()
        });
        m.on_episode(&EpisodeEvent {
            kind: EpisodeEventKind::Aborted as u32,
            episode: 1,
            ..Default::default()
        });
        assert_eq!((m.episodes_aborted(), m.episodes_on_request()), (2, 1));
    }
}
