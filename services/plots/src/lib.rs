//! The PNG figures of runs and jobs, drawn with plotters' bitmap backend:
//! the font (found once per process), and a line chart for the jobs'
//! curves (a training's loss by epoch, an evaluation's success against
//! gamma). The run's latency plot and the report's figures use the font.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;

/// Where Debian and most distributions keep a sans-serif TTF; the first
/// found labels the plots (`TELEOP_PLOT_FONT` names another).
const FONT_CANDIDATES: [&str; 5] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
];

/// The font plotters draws text with, registered once per process: `false`
/// when none was found (plots are drawn without text).
pub fn font_registered() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        let named = std::env::var("TELEOP_PLOT_FONT").ok();
        let paths = named.iter().map(String::as_str).chain(FONT_CANDIDATES);
        for path in paths {
            if let Ok(bytes) = std::fs::read(path) {
                // plotters keeps fonts for the process's lifetime.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// A plot could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("drawing {path}: {why}")]
pub struct PlotError {
    /// The file.
    pub path: String,
    /// What plotters said.
    pub why: String,
}

/// One labelled line of a [`line_chart`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Its legend.
    pub label: String,
    /// Its points, in x order.
    pub points: Vec<(f64, f64)>,
    /// Vertical intervals `(x, low, high)` drawn as error bars (a success
    /// rate's 95% interval).
    pub intervals: Vec<(f64, f64, f64)>,
    /// Points drawn as small hollow markers without a line (each agent's
    /// figure beside the agents' mean).
    pub scatter: Vec<(f64, f64)>,
}

/// The axes of a [`line_chart`].
#[derive(Debug, Clone, PartialEq)]
pub struct Axes {
    /// The caption above the chart.
    pub caption: String,
    /// The x axis's label.
    pub x: String,
    /// The y axis's label.
    pub y: String,
    /// The y range; `None` fits the points (from 0).
    pub y_range: Option<(f64, f64)>,
}

const COLORS: [RGBColor; 6] = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];

/// Draws `series` as lines with dots into the PNG `path` (800 x 500).
/// Returns whether it has text (a font was found).
pub fn line_chart(path: &Path, axes: &Axes, series: &[Series]) -> Result<bool, PlotError> {
    let fail = |why: String| PlotError {
        path: path.display().to_string(),
        why,
    };
    let text = font_registered();
    let all = || {
        series.iter().flat_map(|s| {
            s.points
                .iter()
                .copied()
                .chain(s.scatter.iter().copied())
                .chain(s.intervals.iter().map(|&(x, _, hi)| (x, hi)))
        })
    };
    let (x_min, x_max) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (x, _)| {
        (lo.min(x), hi.max(x))
    });
    let (x_min, x_max) = if x_min.is_finite() && x_max > x_min {
        let pad = (x_max - x_min) * 0.04;
        (x_min - pad, x_max + pad)
    } else if x_min.is_finite() {
        (x_min - 0.5, x_min + 0.5)
    } else {
        (0.0, 1.0)
    };
    let (y_min, y_max) = axes.y_range.unwrap_or_else(|| {
        let top = all()
            .map(|(_, y)| y)
            .filter(|y| y.is_finite())
            .fold(0.0, f64::max);
        (0.0, if top > 0.0 { top * 1.1 } else { 1.0 })
    });
    let root = BitMapBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(15);
    if text {
        builder
            .caption(&axes.caption, ("sans-serif", 20))
            .x_label_area_size(40)
            .y_label_area_size(60);
    }
    let mut chart = builder
        .build_cartesian_2d(x_min..x_max, y_min..y_max)
        .map_err(|e| fail(e.to_string()))?;
    if text {
        chart
            .configure_mesh()
            .x_desc(axes.x.as_str())
            .y_desc(axes.y.as_str())
            .draw()
            .map_err(|e| fail(e.to_string()))?;
    }
    for (s, color) in series.iter().zip(COLORS.iter().cycle()) {
        let color = *color;
        let points: Vec<_> = s
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let drawn = chart
            .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))
            .map_err(|e| fail(e.to_string()))?;
        if text {
            drawn.label(s.label.as_str()).legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2))
            });
        }
        let finite = |v: &[f64]| v.iter().all(|v| v.is_finite());
        chart
            .draw_series(
                s.intervals
                    .iter()
                    .filter(|&&(x, lo, hi)| finite(&[x, lo, hi]))
                    .map(|&(x, lo, hi)| {
                        PathElement::new([(x, lo), (x, hi)], color.stroke_width(1))
                    }),
            )
            .map_err(|e| fail(e.to_string()))?;
        chart
            .draw_series(
                s.scatter
                    .iter()
                    .filter(|&&(x, y)| finite(&[x, y]))
                    .map(|&p| Circle::new(p, 3, color.stroke_width(1))),
            )
            .map_err(|e| fail(e.to_string()))?;
        if points.len() <= 60 {
            chart
                .draw_series(
                    points
                        .into_iter()
                        .map(|p| Circle::new(p, 4, color.filled())),
                )
                .map_err(|e| fail(e.to_string()))?;
        }
    }
    if text && !series.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| fail(e.to_string()))?;
    }
    root.present().map_err(|e| fail(e.to_string()))?;
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chart_is_a_png_of_its_size() {
        let dir = std::env::temp_dir().join(format!("teleop-plots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("curve.png");
        let series = [Series {
            label: "loss".into(),
            points: (0..50)
                .map(|i| (i as f64, 1.0 / (1.0 + i as f64)))
                .collect(),
            intervals: vec![(10.0, 0.05, 0.15), (20.0, f64::NAN, 0.1)],
            scatter: vec![(30.0, 0.04)],
        }];
        let axes = Axes {
            caption: "training".into(),
            x: "epoch".into(),
            y: "loss".into(),
            y_range: None,
        };
        line_chart(&path, &axes, &series).expect("drawn");
        let png = std::fs::read(&path).expect("written");
        assert_eq!(&png[1..4], b"PNG");
        // The IHDR chunk's width and height.
        let width = u32::from_be_bytes([png[16], png[17], png[18], png[19]]);
        let height = u32::from_be_bytes([png[20], png[21], png[22], png[23]]);
        assert_eq!((width, height), (800, 500));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
