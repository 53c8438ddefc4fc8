//! The report's PNG figures: Fig. 1 (success against gamma, the diffusion
//! assist and BC blending, one panel per task), Fig. 4 (the assist's
//! alignment with the operator over the episode, one line per gamma) and
//! the time per successful episode with and without the assist.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::plan::{ModelKind, SHARED_GAMMAS, dp_name, model_name, shared_cell};
use super::results::TaskResults;
use super::tables::{collection_rows, fig1_series};
use teleop_plots::font_registered;
use teleop_profile::OperatorSkill;

/// One panel's size in pixels.
const PANEL: (u32, u32) = (520, 420);

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Chart<'a> = ChartContext<'a, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("drawing: {e}")
}

/// Draws one panel per task side by side into `path`.
fn panels(
    path: &Path,
    tasks: &[TaskResults],
    mut draw: impl FnMut(&Area<'_>, &TaskResults, bool) -> Result<()>,
) -> Result<()> {
    let text = font_registered();
    let width = PANEL.0 * tasks.len().max(1) as u32;
    let root = BitMapBackend::new(path, (width, PANEL.1)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((1, tasks.len().max(1)));
    for (area, task) in areas.iter().zip(tasks) {
        draw(area, task, text)?;
    }
    root.present()
        .map_err(err)
        .with_context(|| format!("writing {}", path.display()))
}

/// A chart on `area` with a caption and axis labels (when there is text).
fn chart<'a>(
    area: &Area<'a>,
    caption: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    x_desc: &str,
    y_desc: &str,
    text: bool,
) -> Result<Chart<'a>> {
    let mut builder = ChartBuilder::on(area);
    builder.margin(12);
    if text {
        builder
            .caption(caption, ("sans-serif", 18))
            .x_label_area_size(36)
            .y_label_area_size(48);
    }
    let mut chart = builder.build_cartesian_2d(x, y).map_err(err)?;
    if text {
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .draw()
            .map_err(err)?;
    }
    Ok(chart)
}

/// A line with dots, labelled in the legend.
fn line<'a>(
    chart: &mut Chart<'a>,
    points: Vec<(f64, f64)>,
    color: RGBColor,
    label: &str,
    text: bool,
) -> Result<()> {
    let series = chart
        .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))
        .map_err(err)?;
    if text {
        series
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    chart
        .draw_series(
            points
                .into_iter()
                .map(|p| Circle::new(p, 4, color.filled())),
        )
        .map_err(err)?;
    Ok(())
}

fn legend<'a>(chart: &mut Chart<'a>, text: bool) -> Result<()> {
    if text {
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

/// `fig1.png`: the unskilled operator's success against gamma (0: alone;
/// 1: the policy alone), with the 95% intervals.
pub fn fig1(path: &Path, tasks: &[TaskResults]) -> Result<()> {
    let models = [
        (dp_name("skilled", 0.1), "diffusion assist", BLUE),
        (model_name(ModelKind::Bc, "skilled"), "BC blending", RED),
    ];
    panels(path, tasks, |area, task, text| {
        let mut c = chart(
            area,
            &format!("{} ({} Hz)", task.task, task.rate_hz),
            -0.05..1.05,
            0.0..1.0,
            "gamma",
            "success",
            text,
        )?;
        for (i, (model, label, color)) in models.iter().enumerate() {
            // The two series side by side at each gamma.
            let dx = (i as f64 - 0.5) * 0.015;
            let series = fig1_series(task, model);
            let points: Vec<_> = series
                .iter()
                .filter_map(|(g, cell)| cell.map(|c| (f64::from(*g) + dx, c.success_rate)))
                .collect();
            c.draw_series(series.iter().filter_map(|(g, cell)| {
                cell.map(|c| {
                    PathElement::new(
                        [
                            (f64::from(*g) + dx, c.ci95_low),
                            (f64::from(*g) + dx, c.ci95_high),
                        ],
                        color.mix(0.6).stroke_width(1),
                    )
                })
            }))
            .map_err(err)?;
            line(&mut c, points, *color, label, text)?;
        }
        legend(&mut c, text)
    })
}

/// `fig4.png`: the assist's mean alignment with the unskilled operator by
/// tenth of the episode, one line per gamma.
pub fn fig4(path: &Path, tasks: &[TaskResults]) -> Result<()> {
    let dp = dp_name("skilled", 0.1);
    let colors = [RED, GREEN, BLUE];
    panels(path, tasks, |area, task, text| {
        let mut c = chart(
            area,
            &format!("{}: preference alignment", task.task),
            0.0..1.0,
            -1.0..1.0,
            "fraction of the episode",
            "cos(a_h, a_s)",
            text,
        )?;
        for (g, color) in SHARED_GAMMAS.iter().zip(colors) {
            let Some(cell) = task.cell(&shared_cell(OperatorSkill::Unskilled, Some(&dp), *g))
            else {
                continue;
            };
            let bins = cell.alignment_by_tenth.len().max(1) as f64;
            let points: Vec<_> = cell
                .alignment_by_tenth
                .iter()
                .enumerate()
                .filter_map(|(i, v)| v.map(|v| ((i as f64 + 0.5) / bins, v)))
                .collect();
            line(&mut c, points, color, &format!("gamma {g}"), text)?;
        }
        legend(&mut c, text)
    })
}

/// `collection.png`: seconds per successful episode for each operator
/// alone and with the assist.
pub fn collection(path: &Path, tasks: &[TaskResults]) -> Result<()> {
    panels(path, tasks, |area, task, text| {
        let rows = collection_rows(task);
        let y_max = rows
            .iter()
            .filter_map(|(_, c)| c.and_then(|c| c.seconds_per_success))
            .fold(1.0, f64::max)
            * 1.15;
        let mut c = chart(
            area,
            &format!("{}: time per successful episode", task.task),
            0.0..rows.len() as f64,
            0.0..y_max,
            "0 unskilled, 1-3 assist 0.25/0.5/0.75, 4 skilled, 5 skilled+0.5",
            "s per success",
            text,
        )?;
        c.draw_series(rows.iter().enumerate().filter_map(|(i, (label, cell))| {
            let s = cell.and_then(|c| c.seconds_per_success)?;
            let color = if label.contains("assist") {
                BLUE
            } else {
                BLACK
            };
            Some(Rectangle::new(
                [(i as f64 + 0.15, 0.0), (i as f64 + 0.85, s)],
                color.mix(0.6).filled(),
            ))
        }))
        .map_err(err)?;
        Ok(())
    })
}
