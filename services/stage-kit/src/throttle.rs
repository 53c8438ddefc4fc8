//! Rate-limited warnings: a fault that repeats every tick (a stale command
//! at 1 kHz, a device sending NaN) logs once per interval with the count of
//! what it held back, instead of flooding the console and the run's logs.
//!
//! ```
//! use teleop_stage_kit::throttle::Throttle;
//! let mut stale = Throttle::per_second();
//! for tick in 0..1000u64 {
//!     teleop_stage_kit::warn_throttled!(stale, tick, "stale command dropped");
//! }
//! ```

use std::time::Duration;

use shared_types::monotonic_ns;

/// One call site's gate: lets the first occurrence through, then one per
/// interval, and counts the ones it held back in between.
#[derive(Debug, Clone)]
pub struct Throttle {
    interval_ns: u64,
    last_ns: Option<u64>,
    suppressed: u64,
}

impl Throttle {
    /// A gate that lets one occurrence through per `interval`.
    pub const fn new(interval: Duration) -> Self {
        Self {
            interval_ns: interval.as_nanos() as u64,
            last_ns: None,
            suppressed: 0,
        }
    }

    /// One per second: the default for every warning in a loop.
    pub const fn per_second() -> Self {
        Self::new(Duration::from_secs(1))
    }

    /// Whether an occurrence at `now_ns` is logged: `Some(n)` with the
    /// number held back since the last logged one, or `None` (counted).
    pub fn allow(&mut self, now_ns: u64) -> Option<u64> {
        match self.last_ns {
            Some(last) if now_ns.saturating_sub(last) < self.interval_ns => {
                self.suppressed += 1;
                None
            }
            _ => {
                self.last_ns = Some(now_ns);
                Some(std::mem::take(&mut self.suppressed))
            }
        }
    }

    /// [`Self::allow`] at the monotonic clock's now.
    pub fn allow_now(&mut self) -> Option<u64> {
        self.allow(monotonic_ns())
    }
}

/// `tracing::warn!` through a [`Throttle`]: the same fields and message,
/// plus `suppressed`, the number of occurrences held back since the last
/// one logged.
#[macro_export]
macro_rules! warn_throttled {
    ($throttle:expr, $($rest:tt)+) => {
        if let Some(suppressed) = $throttle.allow_now() {
            $crate::__tracing::warn!(suppressed, $($rest)+);
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lets_one_through_per_interval_and_counts_the_rest() {
        let mut t = Throttle::new(Duration::from_millis(100));
        let ms = 1_000_000;
        assert_eq!(t.allow(0), Some(0), "the first occurrence is logged");
        for i in 1..=9 {
            assert_eq!(t.allow(i * 10 * ms), None);
        }
        assert_eq!(t.allow(100 * ms), Some(9), "then with what it held back");
        assert_eq!(t.allow(150 * ms), None);
        assert_eq!(t.allow(250 * ms), Some(1));
    }

    #[test]
    fn a_quiet_spell_resets_the_gate() {
        let mut t = Throttle::per_second();
        assert_eq!(t.allow(5), Some(0));
        assert_eq!(t.allow(10_000_000_000), Some(0));
    }
}
