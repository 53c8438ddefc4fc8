//! What an evaluation measures besides success, per episode: the
//! operator's effort (the path their hand travelled) and the preference
//! alignment of the agent's output with the operator's action (seed
//! section III, Fig. 4: the normalised dot product) over the episode and,
//! for Fig. 4, over its tenths and the operator's phases, and the 95%
//! interval of a success rate.

use shared_types::{Command, CommandSource, HumanAction, OperatorInput};

/// Tenths of an episode the alignment is binned into (Fig. 4's time axis).
pub const ALIGNMENT_BINS: usize = 10;

/// Phases of the operator's plan kept apart per episode; later ones share
/// the last bin (no plan has more).
pub const MAX_PHASES: usize = 8;

/// A sum of cosines over some ticks.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AlignmentBin {
    /// Sum of the cosines.
    pub sum: f64,
    /// Ticks summed.
    pub ticks: u64,
}

impl AlignmentBin {
    /// Adds one tick's cosine.
    pub fn add(&mut self, cosine: f64) {
        self.sum += cosine;
        self.ticks += 1;
    }

    /// Adds another bin's ticks.
    pub fn merge(&mut self, other: &AlignmentBin) {
        self.sum += other.sum;
        self.ticks += other.ticks;
    }

    /// The mean cosine; None without ticks.
    pub fn mean(&self) -> Option<f64> {
        (self.ticks > 0).then(|| self.sum / self.ticks as f64)
    }
}

/// The alignment in one phase of the operator's plan.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseAlignment {
    /// The phase's name (the plan's, e.g. `reach`, `pull`).
    pub phase: &'static str,
    /// Its ticks' cosines.
    pub bin: AlignmentBin,
}

/// One episode's measures.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EpisodeMetrics {
    /// Length of the path of the operator's wrist (m), over the inputs
    /// that were valid.
    pub hand_path_m: f64,
    /// Sum over the shared ticks of the cosine between the human action
    /// and the command the agent made of it.
    pub alignment_sum: f64,
    /// Ticks where the agent shared control (and both actions were
    /// nonzero).
    pub aligned_ticks: u64,
    /// The shared ticks' cosines by the tenth of the episode they fell in.
    pub by_tenth: [AlignmentBin; ALIGNMENT_BINS],
    /// The shared ticks' cosines by the operator's phase, in the order the
    /// phases first came; unused entries have an empty name.
    pub by_phase: [PhaseAlignment; MAX_PHASES],
}

impl EpisodeMetrics {
    /// Mean preference alignment in [-1, 1]; None when the agent never
    /// shared control.
    pub fn alignment(&self) -> Option<f64> {
        (self.aligned_ticks > 0).then(|| self.alignment_sum / self.aligned_ticks as f64)
    }
}

/// Builds [`EpisodeMetrics`] tick by tick.
#[derive(Debug, Default)]
pub struct MetricsAccumulator {
    episode: Option<u64>,
    current: EpisodeMetrics,
    last_wrist: Option<[f32; 3]>,
    /// Ticks of the episode so far.
    ticks: u64,
    /// `(tick in the episode, cosine)` of its shared ticks, binned into
    /// tenths once its length is known.
    cosines: Vec<(u64, f64)>,
}

impl MetricsAccumulator {
    /// One tick's input, human action and command (of one episode), with
    /// the operator's phase at that tick.
    pub fn on_tick(
        &mut self,
        input: &OperatorInput,
        human: &HumanAction,
        command: &Command,
        phase: &'static str,
    ) {
        if self.episode != Some(input.episode) {
            self.episode = Some(input.episode);
            self.current = EpisodeMetrics::default();
            self.last_wrist = None;
            self.ticks = 0;
            self.cosines.clear();
        }
        let tick = self.ticks;
        self.ticks += 1;
        if input.valid != 0 && input.wrist_position.iter().all(|v| v.is_finite()) {
            if let Some(last) = self.last_wrist {
                self.current.hand_path_m += distance(&last, &input.wrist_position);
            }
            self.last_wrist = Some(input.wrist_position);
        }
        if command.source == CommandSource::Shared as u32
            && let Some(c) = cosine(human.action(), command.action())
        {
            self.current.alignment_sum += c;
            self.current.aligned_ticks += 1;
            self.cosines.push((tick, c));
            self.phase_bin(phase).add(c);
        }
    }

    /// The bin of `phase`: its own, a free one, or the last.
    fn phase_bin(&mut self, phase: &'static str) -> &mut AlignmentBin {
        let phases = &mut self.current.by_phase;
        let i = phases
            .iter()
            .position(|p| p.phase == phase || p.phase.is_empty())
            .unwrap_or(MAX_PHASES - 1);
        if phases[i].phase.is_empty() {
            phases[i].phase = phase;
        }
        &mut phases[i].bin
    }

    /// The measures of `episode`, which just ended (zero if none of its
    /// ticks came).
    pub fn finish(&mut self, episode: u64) -> EpisodeMetrics {
        if self.episode != Some(episode) {
            return EpisodeMetrics::default();
        }
        self.episode = None;
        let ticks = self.ticks.max(1);
        for &(tick, c) in &self.cosines {
            let tenth = (tick * ALIGNMENT_BINS as u64 / ticks) as usize;
            self.current.by_tenth[tenth.min(ALIGNMENT_BINS - 1)].add(c);
        }
        self.cosines.clear();
        std::mem::take(&mut self.current)
    }
}

fn distance(a: &[f32; 3], b: &[f32; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| f64::from(x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The cosine of the angle between `a` and `b`; None when either is zero
/// or they differ in length.
pub fn cosine(a: &[f32], b: &[f32]) -> Option<f64> {
    if a.len() != b.len() {
        return None;
    }
    let dot: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| f64::from(*x) * f64::from(*y))
        .sum();
    let na: f64 = a.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
    let nb: f64 = b.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
    (na > 0.0 && nb > 0.0 && dot.is_finite()).then(|| (dot / (na * nb)).clamp(-1.0, 1.0))
}

/// The Wilson score interval at 95% for `successes` of `n` (0, 1 when n
/// is 0): unlike the normal approximation it stays inside [0, 1] and is
/// not empty at 0% or 100%.
pub fn wilson_95(successes: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.959_963_984_540_054_f64;
    let n = n as f64;
    let p = successes as f64 / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    // Exactly 0 and 1 at the ends (in floating point the sums miss them).
    let lo = if successes == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if successes as f64 == n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(
        episode: u64,
        wrist: [f32; 3],
        human: &[f32],
        command: &[f32],
        shared: bool,
    ) -> (OperatorInput, HumanAction, Command) {
        let input = OperatorInput {
            episode,
            wrist_position: wrist,
            valid: 1,
            ..OperatorInput::default()
        };
        let mut h = HumanAction::default();
        h.set_action(human);
        let mut c = Command {
            source: if shared {
                CommandSource::Shared as u32
            } else {
                CommandSource::Human as u32
            },
            ..Command::default()
        };
        c.set_action(command);
        (input, h, c)
    }

    #[test]
    fn the_hand_path_and_the_alignment_of_an_episode() {
        let mut m = MetricsAccumulator::default();
        let steps = [
            tick(3, [0.0, 0.0, 0.0], &[1.0, 0.0], &[1.0, 0.0], true),
            tick(3, [0.3, 0.0, 0.0], &[1.0, 0.0], &[2.0, 0.0], true),
            tick(3, [0.3, 0.4, 0.0], &[1.0, 0.0], &[-1.0, 0.0], true),
            // Not shared: no alignment; a zero human action: none either.
            tick(3, [0.3, 0.4, 0.0], &[1.0, 0.0], &[0.0, 1.0], false),
            tick(3, [0.3, 0.4, 0.0], &[0.0, 0.0], &[0.0, 1.0], true),
        ];
        for (n, (i, h, c)) in steps.iter().enumerate() {
            m.on_tick(i, h, c, if n < 2 { "reach" } else { "pull" });
        }
        let e = m.finish(3);
        assert!((e.hand_path_m - 0.7).abs() < 1e-6, "{e:?}");
        assert_eq!(e.aligned_ticks, 3);
        assert!((e.alignment().expect("shared") - 1.0 / 3.0).abs() < 1e-9);
        // Ticks 0, 1, 2 of 5 fall in tenths 0, 2 and 4.
        let tenths: Vec<_> = e.by_tenth.iter().map(AlignmentBin::mean).collect();
        assert_eq!(tenths[0], Some(1.0));
        assert_eq!(tenths[2], Some(1.0));
        assert_eq!(tenths[4], Some(-1.0));
        assert_eq!(tenths.iter().flatten().count(), 3);
        // By phase: reach (two aligned ticks), then pull (one opposed).
        assert_eq!(e.by_phase[0].phase, "reach");
        assert_eq!(e.by_phase[0].bin.mean(), Some(1.0));
        assert_eq!(e.by_phase[1].phase, "pull");
        assert_eq!(e.by_phase[1].bin.mean(), Some(-1.0));
        assert!(e.by_phase[2].phase.is_empty());
        // The next episode starts from nothing.
        let (i, h, c) = tick(4, [5.0, 5.0, 5.0], &[1.0, 0.0], &[1.0, 0.0], false);
        m.on_tick(&i, &h, &c, "reach");
        let e = m.finish(4);
        assert_eq!(e.hand_path_m, 0.0);
        assert_eq!(e.alignment(), None);
        assert_eq!(m.finish(9), EpisodeMetrics::default());
    }

    #[test]
    fn wilson_intervals_hold_the_rate_and_stay_in_the_unit_interval() {
        let (lo, hi) = wilson_95(0, 40);
        assert_eq!(lo, 0.0);
        assert!(hi > 0.05 && hi < 0.1, "{hi}");
        let (lo, hi) = wilson_95(40, 40);
        assert!(lo > 0.9 && lo < 0.95 && hi == 1.0, "{lo}");
        // 20 of 40: the textbook 0.352..0.648.
        let (lo, hi) = wilson_95(20, 40);
        assert!(
            (lo - 0.352).abs() < 0.002 && (hi - 0.648).abs() < 0.002,
            "{lo} {hi}"
        );
        assert_eq!(wilson_95(0, 0), (0.0, 1.0));
    }
}
