//! When a service that died is started again: exponential backoff that
//! resets once a replacement has recovered (its own output reached the
//! loop) or stayed up, and a limit on restarts in a row so a service that
//! cannot start ends the run instead of flapping. A service killed again
//! and again from outside that comes back each time is restarted at once
//! each time: while the recorder is down, the publishers' history is the
//! only copy of what it has not recorded.

use std::time::{Duration, Instant};

/// The restart policy of every supervised service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RestartPolicy {
    /// Wait before the first restart.
    pub initial: Duration,
    /// The wait doubles per quick death up to this.
    pub max: Duration,
    /// A replacement that ran this long resets the backoff.
    pub stable_after: Duration,
    /// Deaths in a row (each before `stable_after`, none recovered in
    /// between) that end the run.
    pub max_quick_deaths: u32,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        Self {
            initial: Duration::from_millis(50),
            max: Duration::from_secs(5),
            stable_after: Duration::from_secs(10),
            max_quick_deaths: 8,
        }
    }
}

/// Backoff state of one service.
#[derive(Debug, Clone)]
pub struct Backoff {
    policy: RestartPolicy,
    quick_deaths: u32,
    started_at: Instant,
}

/// What to do about a service that just died.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Start it again at this instant.
    RestartAt(Instant),
    /// It died too often in a row: give up.
    GiveUp {
        /// Deaths in a row.
        deaths: u32,
    },
}

impl Backoff {
    /// Backoff for a service started at `started_at`.
    pub fn new(policy: RestartPolicy, started_at: Instant) -> Self {
        Self {
            policy,
            quick_deaths: 0,
            started_at,
        }
    }

    /// The service died at `now`.
    pub fn on_death(&mut self, now: Instant) -> Verdict {
        if now.duration_since(self.started_at) >= self.policy.stable_after {
            self.quick_deaths = 0;
        }
        self.quick_deaths += 1;
        if self.quick_deaths > self.policy.max_quick_deaths {
            return Verdict::GiveUp {
                deaths: self.quick_deaths,
            };
        }
        let doublings = (self.quick_deaths - 1).min(16);
        let wait = self
            .policy
            .initial
            .saturating_mul(1 << doublings)
            .min(self.policy.max);
        Verdict::RestartAt(now + wait)
    }

    /// A replacement was started at `now`.
    pub fn on_start(&mut self, now: Instant) {
        self.started_at = now;
    }

    /// The replacement recovered: its own first output reached the loop.
    /// It is no longer a service that cannot start.
    pub fn on_recovered(&mut self) {
        self.quick_deaths = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy() -> RestartPolicy {
        RestartPolicy {
            initial: Duration::from_millis(100),
            max: Duration::from_millis(500),
            stable_after: Duration::from_secs(10),
            max_quick_deaths: 4,
        }
    }

    fn wait(v: Verdict, now: Instant) -> Duration {
        match v {
            Verdict::RestartAt(t) => t - now,
            Verdict::GiveUp { .. } => panic!("gave up"),
        }
    }

    #[test]
    fn quick_deaths_double_the_wait_up_to_the_cap_then_give_up() {
        let t0 = Instant::now();
        let mut b = Backoff::new(policy(), t0);
        let mut now = t0;
        let mut waits = Vec::new();
        for _ in 0..4 {
            now += Duration::from_millis(10);
            let w = wait(b.on_death(now), now);
            waits.push(w.as_millis());
            now += w;
            b.on_start(now);
        }
        assert_eq!(waits, [100, 200, 400, 500]);
        assert_eq!(
            b.on_death(now + Duration::from_millis(1)),
            Verdict::GiveUp { deaths: 5 }
        );
    }

    #[test]
    fn a_replacement_that_stayed_up_resets_the_backoff() {
        let t0 = Instant::now();
        let mut b = Backoff::new(policy(), t0);
        let now = t0 + Duration::from_secs(1);
        assert_eq!(wait(b.on_death(now), now).as_millis(), 100);
        b.on_start(now);
        let later = now + Duration::from_millis(50);
        assert_eq!(wait(b.on_death(later), later).as_millis(), 200);
        b.on_start(later);
        let much_later = later + Duration::from_secs(11);
        assert_eq!(wait(b.on_death(much_later), much_later).as_millis(), 100);
    }

    #[test]
    fn a_replacement_that_recovered_is_restarted_at_once_however_often_it_is_killed() {
        let t0 = Instant::now();
        let mut b = Backoff::new(policy(), t0);
        let mut now = t0;
        // Killed 2.5 s after each start, more often than the policy's
        // quick deaths, each replacement recovered in between.
        for _ in 0..10 {
            now += Duration::from_millis(2500);
            assert_eq!(wait(b.on_death(now), now).as_millis(), 100);
            b.on_start(now);
            b.on_recovered();
        }
    }
}
