//! Line plots over training: learning curves, the weight of each demonstration.

use crate::axis::padded_range;
use crate::font::ensure_font_registered;
use crate::{create_parent_dir, drawing_failed, palette_color, start_chart, PlotError, FONT_SIZES, PLOT_SIZE};
use plotters::prelude::*;
use std::path::Path;

/// Opacity of a band's fill, low enough that the lines over it stay readable.
const BAND_OPACITY: f64 = 0.2;
/// Line width in pixels: thick enough to tell colors apart at a glance.
const LINE_WIDTH: u32 = 2;
/// Radius of the dot that stands in for a line when a series has a single point.
const SINGLE_POINT_RADIUS: u32 = 4;

/// One line: `(x, y)` points in drawing order; points with NaN or infinity are left out.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// A shaded band, `(x, low, high)` in x order (e.g. min..max, mean ± std); points with NaN or
/// infinity are left out. The i-th band takes the i-th series' color, so a line and its band match.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    pub label: String,
    pub points: Vec<(f64, f64, f64)>,
}

/// What one line plot shows; borrowed, so callers keep ownership of their training history.
#[derive(Debug, Clone, Copy)]
pub struct LinePlot<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: &'a [Series],
    pub bands: &'a [Band],
}

/// Writes `plot` as a PNG of [`PLOT_SIZE`] at `path`, creating its directory; axes span the
/// finite data, and a legend appears once there is more than one line or band to tell apart.
pub fn write_line_plot(path: &Path, plot: &LinePlot) -> Result<(), PlotError> {
    let series: Vec<Vec<(f64, f64)>> = plot
        .series
        .iter()
        .map(|series| series.points.iter().copied().filter(|&(x, y)| x.is_finite() && y.is_finite()).collect())
        .collect();
    let bands: Vec<Vec<(f64, f64, f64)>> = plot
        .bands
        .iter()
        .map(|band| {
            band.points
                .iter()
                .copied()
                .filter(|&(x, low, high)| x.is_finite() && low.is_finite() && high.is_finite())
                .collect()
        })
        .collect();
    let xs = series.iter().flatten().map(|&(x, _)| x).chain(bands.iter().flatten().map(|&(x, _, _)| x));
    let ys =
        series.iter().flatten().map(|&(_, y)| y).chain(bands.iter().flatten().flat_map(|&(_, low, high)| [low, high]));
    let (Some(x_range), Some(y_range)) = (padded_range(xs), padded_range(ys)) else {
        return Err(PlotError::NoData(path.to_path_buf()));
    };
    ensure_font_registered()?;
    create_parent_dir(path)?;
    let root = BitMapBackend::new(path, PLOT_SIZE).into_drawing_area();
    let draw = || -> Result<(), DrawingAreaErrorKind<_>> {
        let mut chart = start_chart(&root, plot.title)?.build_cartesian_2d(x_range, y_range)?;
        chart
            .configure_mesh()
            .label_style((FontFamily::SansSerif, FONT_SIZES.ticks))
            .axis_desc_style((FontFamily::SansSerif, FONT_SIZES.axis_labels))
            .x_desc(plot.x_label)
            .y_desc(plot.y_label)
            .draw()?;
        // Bands first, so the lines are drawn over them.
        for (index, (band, points)) in plot.bands.iter().zip(&bands).enumerate() {
            let fill = palette_color(index).mix(BAND_OPACITY).filled();
            let upper = points.iter().map(|&(x, _, high)| (x, high));
            let lower = points.iter().rev().map(|&(x, low, _)| (x, low));
            chart
                .draw_series(std::iter::once(Polygon::new(upper.chain(lower).collect::<Vec<_>>(), fill)))?
                .label(band.label.as_str())
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], fill));
        }
        for (index, (series, points)) in plot.series.iter().zip(&series).enumerate() {
            let color = palette_color(index);
            let stroke = color.stroke_width(LINE_WIDTH);
            let drawn = match points.as_slice() {
                [single] => {
                    chart.draw_series(std::iter::once(Circle::new(*single, SINGLE_POINT_RADIUS, color.filled())))?
                }
                _ => chart.draw_series(LineSeries::new(points.iter().copied(), stroke))?,
            };
            drawn
                .label(series.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], stroke));
        }
        if plot.series.len() + plot.bands.len() > 1 {
            chart
                .configure_series_labels()
                // Learning curves rise and level off, which leaves the lower right emptiest.
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FontFamily::SansSerif, FONT_SIZES.legend))
                .draw()?;
        }
        root.present()
    };
    draw().map_err(drawing_failed(path))
}
