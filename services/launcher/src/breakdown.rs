//! The per-stage latency breakdown of a run: every hop of the loop (tick ->
//! observation -> operator input -> ... -> command), from the stage stamps
//! of the episodes the run recorded, and the command's delivery to the
//! driver from its receipts (the recorder never sees the receipt's stamp).

use std::path::Path;

use hdrhistogram::Histogram;
use serde::Serialize;
use shared_types::Stage;
use teleop_recorder::{Dataset, RecordError, read_episode};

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

impl Percentiles {
    /// The percentiles of a histogram.
    pub fn of(h: &Histogram<u64>) -> Self {
        Self {
            count: h.len(),
            p50: h.value_at_quantile(0.5),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            max: h.max(),
        }
    }
}

/// One hop's latency over every recorded tick of the run (ns).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HopLatency {
    /// `from->to`, by the stages' names (`tick->observation`, ...).
    pub hop: String,
    /// Its percentiles.
    pub ns: Percentiles,
}

/// Every hop's latency histogram, in loop order.
#[derive(Debug, Clone, Default)]
pub struct StageBreakdown {
    /// Episodes of the run the breakdown read.
    pub episodes: usize,
    /// Their rows with a part the recorder never received.
    pub rows_with_gaps: usize,
    hops: Vec<(String, Histogram<u64>)>,
}

impl StageBreakdown {
    /// The breakdown over the episodes that run `run_id` wrote to `dataset`
    /// (other runs' episodes in the same directory are left out). A missing
    /// directory is an empty breakdown: the run recorded nothing.
    pub fn of_run(dataset: &Path, run_id: &str) -> Result<Self, RecordError> {
        let mut breakdown = Self::default();
        if !dataset.is_dir() {
            return Ok(breakdown);
        }
        let prefix = format!("{run_id}-");
        for path in Dataset::open(dataset)?.files() {
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if !name.starts_with(&prefix) {
                continue;
            }
            let record = read_episode(path)?;
            breakdown.episodes += 1;
            breakdown.rows_with_gaps += record.rows_with_gaps();
            for t in 0..record.len() {
                breakdown.add_tick(record.stamps_of(t));
            }
        }
        Ok(breakdown)
    }

    /// Adds one tick's stamps (indexed by [`Stage`], 0 where a stage did
    /// not stamp it): each stamped stage to the next stamped one.
    pub fn add_tick(&mut self, stamps: &[u64]) {
        let mut last: Option<(Stage, u64)> = None;
        for stage in Stage::ALL {
            let ns = stamps.get(stage as usize).copied().unwrap_or(0);
            if ns == 0 {
                continue;
            }
            if let Some((from, at)) = last
                && ns >= at
            {
                self.record_hop(from, stage, ns - at);
            }
            last = Some((stage, ns));
        }
    }

    /// Records one sample of the hop `from -> to` (also for a hop no
    /// episode file holds: the command's delivery to the driver, which only
    /// its receipt stamps).
    pub fn record_hop(&mut self, from: Stage, to: Stage, ns: u64) {
        self.histogram(&format!("{}->{}", from.name(), to.name()))
            .saturating_record(ns.max(1));
    }

    /// Adds `other`'s hops (after this one's, those both have merged).
    pub fn merge(&mut self, other: &StageBreakdown) {
        for (hop, h) in &other.hops {
            // Both histograms share latency_histogram()'s bounds.
            let _ = self.histogram(hop).add(h);
        }
    }

    fn histogram(&mut self, hop: &str) -> &mut Histogram<u64> {
        let i = match self.hops.iter().position(|(n, _)| n == hop) {
            Some(i) => i,
            None => {
                self.hops.push((hop.to_owned(), latency_histogram()));
                self.hops.len() - 1
            }
        };
        &mut self.hops[i].1
    }

    /// The hops with their histograms, in the order they were first seen
    /// (loop order).
    pub fn hops(&self) -> &[(String, Histogram<u64>)] {
        &self.hops
    }

    /// Each hop's percentiles, for `summary.json`.
    pub fn percentiles(&self) -> Vec<HopLatency> {
        self.hops
            .iter()
            .map(|(hop, h)| HopLatency {
                hop: hop.clone(),
                ns: Percentiles::of(h),
            })
            .collect()
    }
}

/// A latency histogram from 1 ns to 60 s at 3 significant digits.
pub fn latency_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_stamped_stage_to_the_next_stamped_one() {
        let mut b = StageBreakdown::default();
        let mut stamps = [0u64; Stage::COUNT];
        stamps[Stage::Tick as usize] = 1_000;
        stamps[Stage::Observation as usize] = 1_200;
        stamps[Stage::OperatorInput as usize] = 1_500;
        stamps[Stage::HumanAction as usize] = 1_600;
        // No assist this tick: human action straight to the command.
        stamps[Stage::Command as usize] = 1_700;
        stamps[Stage::CommandReceived as usize] = 1_750;
        b.add_tick(&stamps);
        let got: Vec<(String, u64)> = b
            .percentiles()
            .into_iter()
            .map(|h| (h.hop, h.ns.p50))
            .collect();
        let want = [
            ("tick->observation", 200),
            ("observation->operator_input", 300),
            ("operator_input->human_action", 100),
            ("human_action->command", 100),
            ("command->command_received", 50),
        ];
        assert_eq!(got.len(), want.len(), "{got:?}");
        for ((hop, ns), (want_hop, want_ns)) in got.iter().zip(want) {
            assert_eq!(hop, want_hop);
            assert_eq!(*ns, want_ns, "{hop}");
        }
    }

    #[test]
    fn a_stamp_earlier_than_the_last_is_not_a_hop() {
        let mut b = StageBreakdown::default();
        let mut stamps = [0u64; Stage::COUNT];
        stamps[Stage::Tick as usize] = 5_000;
        stamps[Stage::Observation as usize] = 4_000;
        b.add_tick(&stamps);
        assert!(b.hops().is_empty());
    }

    #[test]
    fn the_receipts_delivery_hop_follows_the_recorded_ones() {
        let mut recorded = StageBreakdown::default();
        let mut stamps = [0u64; Stage::COUNT];
        stamps[Stage::Tick as usize] = 1_000;
        stamps[Stage::Observation as usize] = 1_200;
        recorded.add_tick(&stamps);
        let mut receipts = StageBreakdown::default();
        for ns in [40, 50, 60] {
            receipts.record_hop(Stage::Command, Stage::CommandReceived, ns);
        }
        recorded.merge(&receipts);
        let hops: Vec<(String, u64, u64)> = recorded
            .percentiles()
            .into_iter()
            .map(|h| (h.hop, h.ns.count, h.ns.p50))
            .collect();
        assert_eq!(
            hops,
            [
                ("tick->observation".to_owned(), 1, 200),
                ("command->command_received".to_owned(), 3, 50),
            ]
        );
    }
}
