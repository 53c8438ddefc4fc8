//! What the launcher watches: ticks, receipts (latency), episodes and the
//! recorder's progress, folded into the numbers of the status line.

use hdrhistogram::Histogram;
use shared_types::{
    CommandReceipt, CommandSource, EpisodeEvent, EpisodeEventKind, RecorderStatus, Tick,
};

/// Latency percentiles (ns).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Largest.
    pub max: u64,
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
            Err(_) => self.unknown += 1,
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
    /// Deadline misses reported by the clock.
    pub deadline_misses: u64,
    latency: Histogram<u64>,
    /// Episodes ended, in order.
    pub episodes: Vec<EpisodeEvent>,
    /// The recorder's latest status.
    pub recorder: RecorderStatus,
    /// Commands the driver rejected so far.
    pub rejected_commands: u64,
    /// Ticks the driver stepped on a held setpoint.
    pub held_ticks: u64,
    rate_window: (u64, u64),
    /// Ticks per second over the last status interval.
    pub tick_rate: f64,
    /// Commands by source.
    pub sources: SourceCounts,
    /// When the optional assist process was lost (s since the first tick).
    pub assist_lost_at_s: Option<f64>,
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
            deadline_misses: 0,
            // 1 ns .. 60 s at 3 significant digits; the bounds are constants.
            latency: Histogram::new_with_bounds(1, 60_000_000_000, 3)
                .expect("valid histogram bounds"),
            episodes: Vec::new(),
            recorder: RecorderStatus::default(),
            rejected_commands: 0,
            held_ticks: 0,
            rate_window: (0, 0),
            tick_rate: 0.0,
            sources: SourceCounts::default(),
            assist_lost_at_s: None,
        }
    }

    /// A tick went out.
    pub fn on_tick(&mut self, tick: &Tick) {
        self.ticks += 1;
        self.deadline_misses = self.deadline_misses.max(tick.deadline_misses);
        self.last_tick = Some(*tick);
    }

    /// A command reached the driver.
    pub fn on_receipt(&mut self, receipt: &CommandReceipt) {
        if receipt.tick_to_command_ns > 0 {
            self.latency.saturating_record(receipt.tick_to_command_ns);
        }
        self.rejected_commands = receipt.rejected_commands;
        self.held_ticks = receipt.held_ticks;
        self.sources.count(receipt.source);
    }

    /// An episode started or ended.
    pub fn on_episode(&mut self, event: &EpisodeEvent) {
        if EpisodeEventKind::try_from(event.kind).is_ok_and(EpisodeEventKind::is_end) {
            self.episodes.push(*event);
        }
    }

    /// Episodes ended so far.
    pub fn episodes_ended(&self) -> u64 {
        self.episodes.len() as u64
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
        let h = &self.latency;
        Percentiles {
            count: h.len(),
            p50: h.value_at_quantile(0.5),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            max: h.max(),
        }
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

    /// The status line.
    pub fn status_line(&self, elapsed_s: f64, episodes_budget: u64, gamma: f32) -> String {
        let l = self.latency();
        let ended = self.episodes_ended();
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
        format!(
            "{elapsed_s:6.1}s  ticks {} ({:.0}/s)  misses {}  tick->cmd p50 {:.2} p99 {:.2} p99.9 {:.2} max {:.2} ms  episodes {ended}{budget}  success {success:.0}%  gamma {gamma:.2}{agent}",
            self.ticks,
            self.tick_rate,
            self.deadline_misses,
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
                m.deadline_misses,
                m.episodes_ended(),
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
    }
}
