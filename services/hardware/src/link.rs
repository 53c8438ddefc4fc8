//! What the driver measured about its link to the controller.

use std::time::Duration;

use hdrhistogram::Histogram;

/// Link counters and the command -> state round-trip times.
#[derive(Clone)]
pub struct LinkStats {
    /// Commands sent (motion and reset).
    pub commands_sent: u64,
    /// Valid states accepted.
    pub states_accepted: u64,
    /// Control periods whose state did not come in time (last one reused).
    pub watchdog_misses: u64,
    /// Resets acknowledged.
    pub resets: u64,
    /// Resets that were never acknowledged within the reset timeout.
    pub reset_timeouts: u64,
    /// Episodes ended by a controller safety stop.
    pub safety_stops: u64,
    rtt_ns: Histogram<u64>,
}

impl Default for LinkStats {
    fn default() -> Self {
        Self {
            commands_sent: 0,
            states_accepted: 0,
            watchdog_misses: 0,
            resets: 0,
            reset_timeouts: 0,
            safety_stops: 0,
            // 1 ns .. 60 s, 3 significant digits.
            rtt_ns: Histogram::new_with_bounds(1, 60_000_000_000, 3)
                .expect("constant histogram bounds are valid"),
        }
    }
}

impl std::fmt::Debug for LinkStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkStats")
            .field("commands_sent", &self.commands_sent)
            .field("states_accepted", &self.states_accepted)
            .field("watchdog_misses", &self.watchdog_misses)
            .field("resets", &self.resets)
            .field("reset_timeouts", &self.reset_timeouts)
            .field("safety_stops", &self.safety_stops)
            .field("rtt_count", &self.rtt_count())
            .field("rtt_p50", &self.rtt_quantile(0.5))
            .field("rtt_p99", &self.rtt_quantile(0.99))
            .finish()
    }
}

impl LinkStats {
    /// Records one round trip.
    pub(crate) fn record_rtt(&mut self, ns: u64) {
        self.rtt_ns.saturating_record(ns.max(1));
    }

    /// Round trips measured.
    pub fn rtt_count(&self) -> u64 {
        self.rtt_ns.len()
    }

    /// The `q` quantile (0..=1) of the round-trip time; zero before any.
    pub fn rtt_quantile(&self, q: f64) -> Duration {
        if self.rtt_ns.is_empty() {
            return Duration::ZERO;
        }
        Duration::from_nanos(self.rtt_ns.value_at_quantile(q))
    }

    /// Clears the round-trip histogram (to measure a phase on its own).
    pub fn clear_rtt(&mut self) {
        self.rtt_ns.reset();
    }
}
