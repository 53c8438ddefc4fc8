//! `latency.png` beside `summary.json`: the tick-to-command histogram at the
//! driver with its percentiles, and every hop's distribution (from the
//! stage stamps) as a cumulative curve on a log time axis.

use std::path::Path;

use hdrhistogram::Histogram;
use plotters::prelude::*;

use crate::breakdown::StageBreakdown;

/// The plot's size in pixels.
const SIZE: (u32, u32) = (1200, 900);

/// Errors drawing the plot.
#[derive(Debug, thiserror::Error)]
#[error("drawing the latency plot: {0}")]
pub struct PlotError(String);

fn err(e: impl std::fmt::Display) -> PlotError {
    PlotError(e.to_string())
}

/// Draws `latency.png` at `path`: `tick_to_command` (ns) on top, `hops`
/// below. `title` heads it (the run id and its rate). Returns whether the
/// plot has text (a font was found).
pub fn write(
    path: &Path,
    title: &str,
    tick_to_command: &Histogram<u64>,
    hops: &StageBreakdown,
) -> Result<bool, PlotError> {
    let text = teleop_plots::font_registered();
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, bottom) = root.split_vertically(SIZE.1 / 2);
    histogram_panel(&top, title, tick_to_command, text)?;
    hops_panel(&bottom, hops, text)?;
    root.present().map_err(err)?;
    Ok(text)
}

/// The tick-to-command histogram in microseconds, log count axis, with
/// p50, p99 and p99.9 marked.
fn histogram_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    title: &str,
    h: &Histogram<u64>,
    text: bool,
) -> Result<(), PlotError> {
    let us = |ns: u64| ns as f64 / 1e3;
    // Up to a little past p99.9 so the tail is readable; the max is in
    // the caption.
    let x_max = (us(h.value_at_quantile(0.999)) * 1.3).max(10.0);
    let bins = 120usize;
    let width = x_max / bins as f64;
    let mut counts = vec![0u64; bins];
    for v in h.iter_recorded() {
        let i = ((us(v.value_iterated_to()) / width) as usize).min(bins - 1);
        counts[i] += v.count_at_value();
    }
    let y_max = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 2.0;
    let mut chart = ChartBuilder::on(area);
    chart.margin(15);
    if text {
        chart
            .caption(
                format!(
                    "{title}: tick->command at the driver ({} commands, max {:.0} us)",
                    h.len(),
                    us(h.max())
                ),
                ("sans-serif", 20),
            )
            .x_label_area_size(40)
            .y_label_area_size(60);
    }
    let mut chart = chart
        .build_cartesian_2d(0.0..x_max, (0.5..y_max).log_scale())
        .map_err(err)?;
    if text {
        chart
            .configure_mesh()
            .x_desc("tick->command (us)")
            .y_desc("commands (log)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(err)?;
    }
    chart
        .draw_series(
            counts
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0)
                .map(|(i, c)| {
                    let x0 = i as f64 * width;
                    Rectangle::new([(x0, 0.5), (x0 + width, *c as f64)], BLUE.mix(0.6).filled())
                }),
        )
        .map_err(err)?;
    for (q, name, color) in [
        (0.5, "p50", GREEN),
        (0.99, "p99", RED),
        (0.999, "p99.9", MAGENTA),
    ] {
        let x = us(h.value_at_quantile(q));
        let series = chart
            .draw_series(LineSeries::new(
                [(x, 0.5), (x, y_max)],
                color.stroke_width(2),
            ))
            .map_err(err)?;
        if text {
            series
                .label(format!("{name} {x:.0} us"))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color));
        }
    }
    if text {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// Each hop's cumulative distribution over a log microsecond axis.
fn hops_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    breakdown: &StageBreakdown,
    text: bool,
) -> Result<(), PlotError> {
    let hops = breakdown.hops();
    let x_max = hops
        .iter()
        .map(|(_, h)| h.max() as f64 / 1e3)
        .fold(10.0, f64::max)
        * 1.2;
    let mut chart = ChartBuilder::on(area);
    chart.margin(15);
    if text {
        chart
            .caption(
                format!(
                    "per hop, from the stage stamps of {} recorded episodes",
                    breakdown.episodes
                ),
                ("sans-serif", 20),
            )
            .x_label_area_size(40)
            .y_label_area_size(60);
    }
    let mut chart = chart
        .build_cartesian_2d((1.0..x_max).log_scale(), 0.0..1.0)
        .map_err(err)?;
    if text {
        chart
            .configure_mesh()
            .x_desc("hop latency (us, log)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_desc("fraction of ticks at or below")
            .draw()
            .map_err(err)?;
    }
    for (i, (hop, h)) in hops.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let total = h.len().max(1) as f64;
        let mut below = 0u64;
        let points: Vec<(f64, f64)> = h
            .iter_recorded()
            .map(|v| {
                below += v.count_at_value();
                (
                    (v.value_iterated_to() as f64 / 1e3).max(1.0),
                    below as f64 / total,
                )
            })
            .collect();
        let series = chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))
            .map_err(err)?;
        if text {
            series
                .label(format!(
                    "{hop}: p50 {:.0} / p99 {:.0} us",
                    h.value_at_quantile(0.5) as f64 / 1e3,
                    h.value_at_quantile(0.99) as f64 / 1e3
                ))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color));
        }
    }
    if text && !hops.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::breakdown::latency_histogram;
    use shared_types::Stage;

    #[test]
    fn writes_a_png_of_the_run() {
        let mut h = latency_histogram();
        let mut b = StageBreakdown::default();
        for i in 0..2_000u64 {
            h.record(300_000 + (i % 97) * 5_000).expect("in range");
            let mut stamps = [0u64; Stage::COUNT];
            stamps[Stage::Tick as usize] = 1_000_000;
            stamps[Stage::Observation as usize] = 1_100_000 + i;
            stamps[Stage::Command as usize] = 1_400_000 + i * 2;
            b.add_tick(&stamps);
        }
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("latency.png");
        write(&path, "test", &h, &b).expect("plot");
        let bytes = std::fs::read(&path).expect("written");
        assert_eq!(&bytes[1..4], b"PNG", "a PNG file");
        assert!(bytes.len() > 5_000, "a drawn plot, not an empty image");
    }
}
