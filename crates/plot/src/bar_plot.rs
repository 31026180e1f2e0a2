//! Bar plots of one number per category, e.g. the mean weight per operator.

use crate::axis::padded_range;
use crate::font::ensure_font_registered;
use crate::{create_parent_dir, drawing_failed, palette_color, start_chart, PlotError, FONT_SIZES, PLOT_SIZE};
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;

/// Blank pixels on each side of a bar, so neighbouring bars stay apart.
const BAR_GAP: u32 = 12;

/// Writes one bar per `(label, value)` as a PNG of [`PLOT_SIZE`] at `path`, creating its
/// directory. A NaN or infinite value keeps its label but draws no bar, so the gap shows.
pub fn write_bar_plot(path: &Path, title: &str, y_label: &str, bars: &[(String, f64)]) -> Result<(), PlotError> {
    let Some(y_range) = bar_value_range(bars) else {
        return Err(PlotError::NoData(path.to_path_buf()));
    };
    ensure_font_registered()?;
    create_parent_dir(path)?;
    let root = BitMapBackend::new(path, PLOT_SIZE).into_drawing_area();
    let draw = || -> Result<(), DrawingAreaErrorKind<_>> {
        let categories = (0..bars.len() - 1).into_segmented();
        let mut chart = start_chart(&root, title)?.build_cartesian_2d(categories, y_range)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .label_style((FontFamily::SansSerif, FONT_SIZES.ticks))
            .axis_desc_style((FontFamily::SansSerif, FONT_SIZES.axis_labels))
            .x_labels(bars.len())
            .x_label_formatter(&|segment| match segment {
                SegmentValue::CenterOf(index) => bars.get(*index).map(|(label, _)| label.clone()).unwrap_or_default(),
                _ => String::new(),
            })
            .y_desc(y_label)
            .draw()?;
        chart.draw_series(bars.iter().enumerate().filter(|(_, (_, value))| value.is_finite()).map(
            |(index, &(_, value))| {
                // No `Exact` position lies past the last category, so that bar ends at `Last`.
                let right = if index + 1 < bars.len() { SegmentValue::Exact(index + 1) } else { SegmentValue::Last };
                let mut bar =
                    Rectangle::new([(SegmentValue::Exact(index), 0.0), (right, value)], palette_color(index).filled());
                bar.set_margin(0, 0, BAR_GAP, BAR_GAP);
                bar
            },
        ))?;
        root.present()
    };
    draw().map_err(drawing_failed(path))
}

/// The value axis always includes zero, where bars start, and starts (or ends) exactly there
/// when no value is on the other side; `None` when no value is finite.
fn bar_value_range(bars: &[(String, f64)]) -> Option<Range<f64>> {
    let finite: Vec<f64> = bars.iter().map(|&(_, value)| value).filter(|value| value.is_finite()).collect();
    if finite.is_empty() {
        return None;
    }
    let padded = padded_range(finite.iter().copied().chain([0.0]))?;
    Some(if finite.iter().all(|&value| value >= 0.0) {
        0.0..padded.end
    } else if finite.iter().all(|&value| value <= 0.0) {
        padded.start..0.0
    } else {
        padded
    })
}
