//! PNG plots of training runs, without ROS: PPO learning curves and demonstration weights.
//!
//! [`write_line_plot`] draws lines and shaded bands over env steps; [`write_bar_plot`] draws one
//! bar per category. Both write a [`PLOT_SIZE`] PNG and report failures as [`PlotError`].
//!
//! Text is drawn with a font file read at run time (DejaVu Sans, or `WGAIL_PLOT_FONT`), so the
//! crate needs neither fontconfig nor a font vendored into the repository.

mod axis;
mod bar_plot;
mod error;
mod font;
mod line_plot;
#[cfg(test)]
mod tests;

pub use bar_plot::write_bar_plot;
pub use error::PlotError;
pub use font::FONT_ENV_VAR;
pub use line_plot::{write_line_plot, Band, LinePlot, Series};

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Width and height of every PNG, in pixels: one size keeps plots of different runs comparable.
pub const PLOT_SIZE: (u32, u32) = (1000, 600);

/// Text sizes in pixels, one set for every plot so they read alike side by side.
struct FontSizes {
    title: u32,
    axis_labels: u32,
    ticks: u32,
    legend: u32,
}

const FONT_SIZES: FontSizes = FontSizes { title: 26, axis_labels: 18, ticks: 14, legend: 16 };

/// Tableau 10 (matplotlib's default cycle): ten colors that stay distinct, cycled past the tenth.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The `index`-th palette color, cycling, so any number of series gets a color.
fn palette_color(index: usize) -> RGBColor {
    PALETTE[index % PALETTE.len()]
}

/// Creates the output's parent directory, so callers can name a file in a run folder not made yet.
fn create_parent_dir(path: &Path) -> Result<(), PlotError> {
    match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => std::fs::create_dir_all(parent)
            .map_err(|source| PlotError::CreateDir { path: path.to_path_buf(), source: source.into() }),
        _ => Ok(()),
    }
}

/// Clears the canvas to white and lays out the title and the room for axis labels.
fn start_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
) -> Result<ChartBuilder<'a, 'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let mut builder = ChartBuilder::on(root);
    builder
        .caption(title, (FontFamily::SansSerif, FONT_SIZES.title))
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(80);
    Ok(builder)
}

/// Wraps a plotters failure (drawing, or saving the PNG) with the output path it concerns.
fn drawing_failed<E: std::error::Error + Send + Sync + 'static>(
    path: &Path,
) -> impl FnOnce(DrawingAreaErrorKind<E>) -> PlotError + '_ {
    move |source| PlotError::Draw { path: path.to_path_buf(), source: std::sync::Arc::new(source) }
}
