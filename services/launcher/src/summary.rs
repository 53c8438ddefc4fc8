//! The run's summary: printed at the end and written to
//! `<run dir>/summary.json`, which tests and the pipeline bench read.

use std::path::PathBuf;

use serde::Serialize;
use shared_types::EpisodeEventKind;

use crate::breakdown::HopLatency;
use crate::breakdown::Percentiles;
use crate::group::{ServiceRecord, SwapRecord};
use crate::monitor::{Monitor, SourceCounts};

/// One finished episode.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct EpisodeOutcome {
    /// Episode index.
    pub episode: u64,
    /// Its seed.
    pub seed: u64,
    /// `succeeded`, `timed-out` or `aborted`.
    pub outcome: String,
    /// Whether it was aborted on a person's request (reset or skip),
    /// not because its driver stopped.
    pub on_request: bool,
    /// Ticks it lasted.
    pub steps: u64,
}

/// Everything a run measured.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// The run directory.
    pub run_dir: PathBuf,
    /// The iceoryx2 prefix.
    pub prefix: String,
    /// Why the run ended: `completed` (episode budget), `interrupted`
    /// (signal) or `failed: ...`.
    pub ended: String,
    /// Wall time from the first tick (s).
    pub duration_s: f64,
    /// Ticks seen.
    pub ticks: u64,
    /// Ticks per second over the whole run.
    pub ticks_per_s: f64,
    /// Deadline misses reported by the clock.
    pub deadline_misses: u64,
    /// Tick-to-command latency at the driver (ns).
    pub tick_to_command_ns: Percentiles,
    /// Every hop of the loop (ns): from the stage stamps of the episodes
    /// this run recorded, then the command's delivery to the driver
    /// (`command->command_received`) from every command receipt.
    pub stage_breakdown: Vec<HopLatency>,
    /// Episodes the breakdown was read from.
    pub stage_breakdown_episodes: usize,
    /// The latency histogram beside this file (`latency.png`), when drawn.
    pub latency_plot: Option<PathBuf>,
    /// Commands the driver rejected.
    pub rejected_commands: u64,
    /// Ticks stepped on a held setpoint.
    pub held_ticks: u64,
    /// Episodes, in order (aborted ones included).
    pub episodes: Vec<EpisodeOutcome>,
    /// Episodes aborted because their driver stopped or on a person's
    /// request (not in the budget).
    pub episodes_aborted: u64,
    /// Of those, ended on request (reset or skip).
    pub episodes_on_request: u64,
    /// Pauses on request.
    pub pauses: u64,
    /// Time spent paused (s); the command gap leaves it out.
    pub paused_s: f64,
    /// Fraction of the completed (not aborted) episodes that succeeded.
    pub success_rate: f64,
    /// Episodes of the run on disk in the dataset when it ended (what the
    /// recorders wrote, each once).
    pub episodes_written: u64,
    /// Completed episodes the recorders could not write.
    pub episodes_discarded: u64,
    /// Rows of the written episodes with a part the recorder never
    /// received (marked in the episodes' `gaps`).
    pub rows_with_gaps: u64,
    /// Commands that reached the driver, by source (human, shared,
    /// fallback-human, hold).
    pub command_sources: SourceCounts,
    /// Whether the run had the optional assist process.
    pub assist: bool,
    /// When the assist process exited or was killed during the run (s since
    /// the first tick); the run went on with human-only control. `None`
    /// when it ran to the end or was not started.
    pub assist_lost_at_s: Option<f64>,
    /// Per service: restarts and recovery times.
    pub services: Vec<ServiceRecord>,
    /// Driver swaps, in order.
    pub swaps: Vec<SwapRecord>,
    /// Times this host's link tunnel was restarted after it exited.
    pub link_restarts: u64,
    /// The largest gap between two commands reaching the driver (ms).
    pub max_command_gap_ms: f64,
    /// Services that had to be killed at shutdown.
    pub killed: Vec<String>,
    /// Process ids of the services (all reaped when the run ends).
    pub service_pids: Vec<u32>,
    /// CPU time (user + system) all services used, in seconds.
    pub services_cpu_s: f64,
    /// That CPU time as a share of one core over the run's wall time (%).
    pub services_cpu_percent: f64,
    /// Shared-memory files of the run left after cleanup.
    pub leftover_shared_memory: usize,
}

impl RunSummary {
    /// Builds the summary from what `monitor` saw.
    pub fn from_monitor(
        monitor: &Monitor,
        run_dir: PathBuf,
        prefix: String,
        ended: String,
        duration_s: f64,
    ) -> Self {
        let episodes: Vec<EpisodeOutcome> = monitor
            .episodes
            .iter()
            .map(|e| EpisodeOutcome {
                episode: e.episode,
                seed: e.seed,
                outcome: EpisodeEventKind::try_from(e.kind)
                    .map(|k| k.name())
                    .unwrap_or("unknown")
                    .to_owned(),
                steps: e.steps,
                on_request: e.flags & shared_types::EpisodeEvent::ON_REQUEST != 0,
            })
            .collect();
        let completed = monitor.episodes_completed();
        let success_rate = if completed == 0 {
            0.0
        } else {
            monitor.successes() as f64 / completed as f64
        };
        Self {
            run_dir,
            prefix,
            ended,
            duration_s,
            ticks: monitor.ticks,
            ticks_per_s: if duration_s > 0.0 {
                monitor.ticks as f64 / duration_s
            } else {
                0.0
            },
            deadline_misses: monitor.deadline_misses.total(),
            tick_to_command_ns: monitor.latency(),
            stage_breakdown: Vec::new(),
            stage_breakdown_episodes: 0,
            latency_plot: None,
            rejected_commands: monitor.rejected_commands.total(),
            held_ticks: monitor.held_ticks.total(),
            episodes,
            episodes_aborted: monitor.episodes_aborted(),
            episodes_on_request: monitor.episodes_on_request(),
            pauses: monitor.pauses,
            paused_s: monitor.paused_ns as f64 / 1e9,
            success_rate,
            episodes_written: monitor.episodes_written.total(),
            episodes_discarded: monitor.episodes_discarded.total(),
            rows_with_gaps: 0,
            command_sources: monitor.sources,
            assist: false,
            assist_lost_at_s: monitor.assist_lost_at_s,
            services: Vec::new(),
            swaps: Vec::new(),
            link_restarts: 0,
            max_command_gap_ms: monitor.max_command_gap_ns as f64 / 1e6,
            killed: Vec::new(),
            service_pids: Vec::new(),
            services_cpu_s: 0.0,
            services_cpu_percent: 0.0,
            leftover_shared_memory: 0,
        }
    }

    /// The human-readable closing lines.
    pub fn report(&self) -> String {
        let l = &self.tick_to_command_ns;
        let c = &self.command_sources;
        let mut agent = String::new();
        if self.assist || c.shared + c.fallback_human > 0 {
            agent = format!(
                "\n  commands: {} shared, {} fallback-human, {} human, {} hold",
                c.shared, c.fallback_human, c.human, c.hold
            );
        }
        if let Some(t) = self.assist_lost_at_s {
            agent.push_str(&format!(
                "\n  assist lost at {t:.1} s: human-only control until it was back"
            ));
        }
        for s in self.services.iter().filter(|s| s.restarts > 0) {
            agent.push_str(&format!(
                "\n  {} restarted {} times, recovery {} ms",
                s.name,
                s.restarts,
                s.recovery_ms
                    .iter()
                    .map(|ms| format!("{ms:.0}"))
                    .collect::<Vec<_>>()
                    .join("/")
            ));
        }
        for s in &self.swaps {
            agent.push_str(&format!(
                "\n  driver swap {} -> {}: gap {}",
                s.from,
                s.to,
                s.gap_ms
                    .map_or("- (no command after it)".to_owned(), |g| format!(
                        "{g:.0} ms"
                    ))
            ));
        }
        if !self.stage_breakdown.is_empty() {
            let hops: Vec<String> = self
                .stage_breakdown
                .iter()
                .map(|h| {
                    format!(
                        "{} {:.0}/{:.0}/{:.0}",
                        h.hop,
                        h.ns.p50 as f64 / 1e3,
                        h.ns.p99 as f64 / 1e3,
                        h.ns.p999 as f64 / 1e3
                    )
                })
                .collect();
            agent.push_str(&format!(
                "\n  per hop (us p50/p99/p99.9; {} episodes, the last hop every receipt): {}",
                self.stage_breakdown_episodes,
                hops.join(", ")
            ));
        }
        if let Some(plot) = &self.latency_plot {
            agent.push_str(&format!("\n  latency plot: {}", plot.display()));
        }
        if self.episodes_aborted > self.episodes_on_request {
            agent.push_str(&format!(
                "\n  {} episodes aborted (driver stopped), not counted",
                self.episodes_aborted - self.episodes_on_request
            ));
        }
        if self.episodes_on_request > 0 {
            agent.push_str(&format!(
                "\n  {} episodes reset or skipped on request, not counted",
                self.episodes_on_request
            ));
        }
        if self.pauses > 0 {
            agent.push_str(&format!(
                "\n  paused {} times, {:.1} s in all",
                self.pauses, self.paused_s
            ));
        }
        if self.rows_with_gaps > 0 {
            agent.push_str(&format!(
                "\n  {} rows written with a part missing (a stage down or restarting), marked in the episodes' gaps",
                self.rows_with_gaps
            ));
        }
        format!(
            "run {}: {}\n  services used {:.1}% of one core\n  {} episodes, success {:.0}%, {} written, {} discarded\n  {} ticks in {:.1} s ({:.0} ticks/s), {} deadline misses\n  tick->command p50 {:.3} ms, p99 {:.3} ms, p99.9 {:.3} ms, max {:.3} ms{}\n  summary: {}",
            self.run_dir.display(),
            self.ended,
            self.services_cpu_percent,
            self.episodes.len(),
            self.success_rate * 100.0,
            self.episodes_written,
            self.episodes_discarded,
            self.ticks,
            self.duration_s,
            self.ticks_per_s,
            self.deadline_misses,
            l.p50 as f64 / 1e6,
            l.p99 as f64 / 1e6,
            l.p999 as f64 / 1e6,
            l.max as f64 / 1e6,
            agent,
            self.run_dir.join("summary.json").display(),
        )
    }
}
