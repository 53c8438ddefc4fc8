//! What the launcher watches: ticks, receipts (latency), episodes and the
//! recorder's progress, folded into the numbers of the status line.

use hdrhistogram::Histogram;
use shared_types::{CommandReceipt, EpisodeEvent, EpisodeEventKind, RecorderStatus, Tick};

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
        format!(
            "{elapsed_s:6.1}s  ticks {} ({:.0}/s)  misses {}  tick->cmd p50 {:.2} p99 {:.2} p99.9 {:.2} max {:.2} ms  episodes {ended}{budget}  success {success:.0}%  gamma {gamma:.2}",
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
    }
}
