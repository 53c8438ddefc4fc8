//! The pacing logic of the clock, free of I/O so it can be tested alone.

use shared_types::ClockMode;

/// What the clock loop should do next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PacerDecision {
    /// Publish this tick now.
    Emit(u64),
    /// Nothing to do until the next wake-up.
    Wait,
    /// The episode budget is used up: stop ticking.
    Finished,
}

/// Decides when ticks go out and counts deadline misses: the clock stage
/// (one entry point per wake-up: a timer expiry or a receipt).
///
/// Time budget: each decision is a few comparisons (nanoseconds); the
/// clock's latency is its wake-up.
#[derive(Debug, Clone)]
pub struct Pacer {
    mode: ClockMode,
    next_tick: u64,
    /// The last tick emitted and whether its receipt arrived.
    outstanding: Option<(u64, bool)>,
    misses: u64,
    episodes_ended: u64,
    max_episodes: u64,
    paused: bool,
}

impl Pacer {
    /// A pacer in `mode` that stops after `max_episodes` ended episodes
    /// (0: never).
    pub fn new(mode: ClockMode, max_episodes: u64) -> Self {
        Self::resumed(mode, max_episodes, 0, 0)
    }

    /// A pacer for a clock that replaces one that stopped: ticks go on from
    /// `next_tick` and `episodes_ended` episodes of the budget are done.
    pub fn resumed(
        mode: ClockMode,
        max_episodes: u64,
        next_tick: u64,
        episodes_ended: u64,
    ) -> Self {
        Self {
            mode,
            next_tick,
            outstanding: None,
            misses: 0,
            episodes_ended,
            max_episodes,
            paused: false,
        }
    }

    /// Stops emitting until [`Self::resume`]: periods that pass meanwhile
    /// are neither ticks nor misses.
    pub fn pause(&mut self) {
        self.paused = true;
    }

    /// Emits again: fixed-rate at the next period, lockstep at once when
    /// the last tick's receipt is in.
    pub fn resume(&mut self) {
        self.paused = false;
    }

    /// Whether it is paused.
    pub fn paused(&self) -> bool {
        self.paused
    }

    /// Deadline misses so far.
    pub fn misses(&self) -> u64 {
        self.misses
    }

    /// The number of the next tick (the ticks emitted so far, for a clock
    /// that was not restarted).
    pub fn ticks(&self) -> u64 {
        self.next_tick
    }

    /// Whether the episode budget is used up.
    pub fn finished(&self) -> bool {
        self.max_episodes > 0 && self.episodes_ended >= self.max_episodes
    }

    /// The driver's receipt for `tick` arrived.
    pub fn on_receipt(&mut self, tick: u64) {
        if let Some((t, received)) = &mut self.outstanding
            && *t == tick
        {
            *received = true;
        }
    }

    /// An episode completed (succeeded or timed out; an aborted episode
    /// does not count toward the budget).
    pub fn on_episode_end(&mut self) {
        self.episodes_ended += 1;
    }

    /// Whether the last emitted tick still waits for its receipt.
    pub fn awaiting_receipt(&self) -> bool {
        matches!(self.outstanding, Some((_, false)))
    }

    /// Fixed-rate: the period elapsed `periods` times since the last call
    /// (more than once when the clock itself was descheduled). Lockstep:
    /// called when a receipt arrived or the lockstep timeout passed, with
    /// `periods` = 1 for a timeout and 0 otherwise.
    pub fn decide(&mut self, periods: u64) -> PacerDecision {
        if self.finished() {
            return PacerDecision::Finished;
        }
        if self.paused {
            return PacerDecision::Wait;
        }
        match self.mode {
            ClockMode::FixedRate => {
                if periods == 0 {
                    return PacerDecision::Wait;
                }
                if self.awaiting_receipt() {
                    self.misses += 1;
                }
                // Periods the clock slept through had no tick at all.
                self.misses += periods - 1;
                self.emit()
            }
            ClockMode::Lockstep => {
                if self.awaiting_receipt() {
                    if periods == 0 {
                        return PacerDecision::Wait;
                    }
                    self.misses += 1;
                }
                self.emit()
            }
        }
    }

    fn emit(&mut self) -> PacerDecision {
        let tick = self.next_tick;
        self.next_tick += 1;
        self.outstanding = Some((tick, false));
        PacerDecision::Emit(tick)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lockstep_waits_for_the_receipt_of_the_previous_tick() {
        let mut p = Pacer::new(ClockMode::Lockstep, 0);
        assert_eq!(p.decide(0), PacerDecision::Emit(0));
        assert_eq!(p.decide(0), PacerDecision::Wait);
        p.on_receipt(7); // a stale receipt does not release tick 1
        assert_eq!(p.decide(0), PacerDecision::Wait);
        p.on_receipt(0);
        assert_eq!(p.decide(0), PacerDecision::Emit(1));
        assert_eq!(p.misses(), 0);
    }

    #[test]
    fn lockstep_timeout_counts_a_miss_and_moves_on() {
        let mut p = Pacer::new(ClockMode::Lockstep, 0);
        assert_eq!(p.decide(0), PacerDecision::Emit(0));
        assert_eq!(p.decide(1), PacerDecision::Emit(1));
        assert_eq!(p.misses(), 1);
    }

    #[test]
    fn fixed_rate_never_waits_for_a_late_stage() {
        let mut p = Pacer::new(ClockMode::FixedRate, 0);
        assert_eq!(p.decide(1), PacerDecision::Emit(0));
        p.on_receipt(0);
        assert_eq!(p.decide(0), PacerDecision::Wait);
        assert_eq!(p.decide(1), PacerDecision::Emit(1));
        assert_eq!(p.misses(), 0);
        // No receipt for tick 1: tick 2 still goes out, one miss.
        assert_eq!(p.decide(1), PacerDecision::Emit(2));
        assert_eq!(p.misses(), 1);
        // The clock overslept three periods: two had no tick.
        p.on_receipt(2);
        assert_eq!(p.decide(3), PacerDecision::Emit(3));
        assert_eq!(p.misses(), 3);
    }

    #[test]
    fn a_pause_emits_nothing_and_misses_nothing() {
        let mut p = Pacer::new(ClockMode::FixedRate, 0);
        assert_eq!(p.decide(1), PacerDecision::Emit(0));
        p.pause();
        p.on_receipt(0);
        // Periods pass (also several at a wake-up): no tick, no miss.
        assert_eq!(p.decide(1), PacerDecision::Wait);
        assert_eq!(p.decide(5), PacerDecision::Wait);
        p.resume();
        assert_eq!(p.decide(0), PacerDecision::Wait, "the next period, not now");
        assert_eq!(p.decide(1), PacerDecision::Emit(1));
        assert_eq!(p.misses(), 0);

        let mut p = Pacer::new(ClockMode::Lockstep, 0);
        assert_eq!(p.decide(0), PacerDecision::Emit(0));
        p.pause();
        p.on_receipt(0);
        assert_eq!(p.decide(0), PacerDecision::Wait);
        assert_eq!(p.decide(1), PacerDecision::Wait, "a timeout while paused");
        assert!(p.paused());
        p.resume();
        assert_eq!(p.decide(0), PacerDecision::Emit(1));
        assert_eq!(p.misses(), 0);
    }

    #[test]
    fn a_resumed_pacer_continues_the_ticks_and_the_budget() {
        let mut p = Pacer::resumed(ClockMode::Lockstep, 2, 500, 1);
        assert_eq!(p.decide(0), PacerDecision::Emit(500));
        p.on_episode_end();
        p.on_receipt(500);
        assert_eq!(p.decide(0), PacerDecision::Finished);
    }

    #[test]
    fn stops_after_the_episode_budget() {
        let mut p = Pacer::new(ClockMode::Lockstep, 2);
        assert_eq!(p.decide(0), PacerDecision::Emit(0));
        p.on_episode_end();
        p.on_receipt(0);
        assert_eq!(p.decide(0), PacerDecision::Emit(1));
        p.on_episode_end();
        p.on_receipt(1);
        assert_eq!(p.decide(0), PacerDecision::Finished);
        assert!(p.finished());
    }
}
