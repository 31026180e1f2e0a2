//! Tests that decode the written PNGs, so they fail when nothing (or the wrong thing) is drawn.

use crate::axis::padded_range;
use crate::font::find_font;
use crate::{palette_color, write_bar_plot, write_line_plot, Band, LinePlot, PlotError, Series, PLOT_SIZE};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
const WHITE: [u8; 3] = [255, 255, 255];

/// A decoded PNG as RGB pixels.
struct Image {
    width: u32,
    height: u32,
    pixels: Vec<[u8; 3]>,
}

impl Image {
    fn read(path: &Path) -> Image {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(bytes[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
        let mut reader = png::Decoder::new(bytes.as_slice()).read_info().unwrap();
        let mut buffer = vec![0; reader.output_buffer_size()];
        let frame = reader.next_frame(&mut buffer).unwrap();
        assert_eq!(frame.color_type, png::ColorType::Rgb, "plotters writes 8-bit RGB");
        assert_eq!(frame.bit_depth, png::BitDepth::Eight);
        let pixels = buffer[..frame.buffer_size()].chunks_exact(3).map(|rgb| [rgb[0], rgb[1], rgb[2]]).collect();
        Image { width: frame.width, height: frame.height, pixels }
    }

    fn count(&self, color: [u8; 3]) -> usize {
        self.pixels.iter().filter(|&&pixel| pixel == color).count()
    }

    fn non_white(&self) -> usize {
        self.pixels.len() - self.count(WHITE)
    }
}

fn palette_rgb(index: usize) -> [u8; 3] {
    let color = palette_color(index);
    [color.0, color.1, color.2]
}

fn series(label: &str, points: &[(f64, f64)]) -> Series {
    Series { label: label.to_string(), points: points.to_vec() }
}

fn learning_curve() -> Vec<Series> {
    let train: Vec<(f64, f64)> = (0..50).map(|step| (step as f64 * 2048.0, -500.0 + 10.0 * step as f64)).collect();
    let eval: Vec<(f64, f64)> = (0..10).map(|step| (step as f64 * 10240.0, -450.0 + 40.0 * step as f64)).collect();
    vec![series("train return", &train), series("eval return (deterministic)", &eval)]
}

fn line_plot<'a>(series: &'a [Series], bands: &'a [Band]) -> LinePlot<'a> {
    LinePlot { title: "PPO on Pendulum", x_label: "env steps", y_label: "episode return", series, bands }
}

fn expect_no_data(result: Result<(), PlotError>, path: &Path) {
    match result {
        Err(PlotError::NoData(named)) => assert_eq!(named, path),
        other => panic!("expected NoData, got {other:?}"),
    }
}

#[test]
fn line_plot_is_a_png_of_the_plot_size_with_each_series_in_its_color() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("curve.png");
    write_line_plot(&path, &line_plot(&learning_curve(), &[])).unwrap();

    let image = Image::read(&path);
    assert_eq!((image.width, image.height), PLOT_SIZE);
    assert_eq!(PLOT_SIZE, (1000, 600));
    assert!(image.non_white() > 1000, "only {} pixels drawn", image.non_white());
    // Thresholds above what a 20-pixel legend swatch covers, so the lines themselves must be there.
    assert!(image.count(palette_rgb(0)) > 200, "train line missing");
    assert!(image.count(palette_rgb(1)) > 200, "eval line missing");
    assert_eq!(image.count(palette_rgb(2)), 0, "a third color with only two series");
}

#[test]
fn palette_cycles_past_its_end() {
    assert_eq!(palette_rgb(0), palette_rgb(crate::PALETTE.len()));
    assert_ne!(palette_rgb(0), palette_rgb(1));
}

#[test]
fn nothing_to_plot_is_no_data() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.png");
    expect_no_data(write_line_plot(&path, &line_plot(&[], &[])), &path);
    expect_no_data(write_line_plot(&path, &line_plot(&[series("no points", &[])], &[])), &path);
    let not_finite = [series("not finite", &[(f64::NAN, 1.0), (2.0, f64::INFINITY), (f64::NEG_INFINITY, 0.0)])];
    expect_no_data(write_line_plot(&path, &line_plot(&not_finite, &[])), &path);
    assert!(!path.exists(), "no file for a failed plot");
    let message = write_line_plot(&path, &line_plot(&[], &[])).unwrap_err().to_string();
    assert!(message.contains(&path.display().to_string()), "{message}");
}

#[test]
fn non_finite_points_are_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gaps.png");
    let gappy = [series(
        "with gaps",
        &[(0.0, 1.0), (1.0, f64::NAN), (f64::INFINITY, 2.0), (3.0, 4.0), (4.0, f64::NEG_INFINITY), (5.0, 2.0)],
    )];
    let band = [Band { label: "range".into(), points: vec![(0.0, 0.0, 2.0), (1.0, f64::NAN, 3.0), (5.0, 1.0, 3.0)] }];
    write_line_plot(&path, &line_plot(&gappy, &band)).unwrap();
    let image = Image::read(&path);
    assert!(image.count(palette_rgb(0)) > 200);
}

#[test]
fn all_equal_y_and_a_single_point_are_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let flat = dir.path().join("flat.png");
    write_line_plot(&flat, &line_plot(&[series("flat", &[(0.0, 3.0), (10.0, 3.0), (20.0, 3.0)])], &[])).unwrap();
    assert!(Image::read(&flat).count(palette_rgb(0)) > 200, "flat line missing");

    let single = dir.path().join("single.png");
    write_line_plot(&single, &line_plot(&[series("one", &[(5.0, 0.0)])], &[])).unwrap();
    assert!(Image::read(&single).count(palette_rgb(0)) > 20, "single point's dot missing");
}

#[test]
fn huge_values_neither_panic_nor_hang() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.png");
    write_line_plot(&path, &line_plot(&[series("huge", &[(f64::MIN, f64::MAX), (f64::MAX, f64::MIN)])], &[])).unwrap();
    Image::read(&path);
}

#[test]
fn bands_are_shaded_in_their_series_color() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("weights.png");
    let mean = [series("operator A", &[(0.0, 1.0), (100.0, 1.2), (200.0, 0.9)])];
    let band = [Band {
        label: "operator A min..max".into(),
        points: vec![(0.0, 0.5, 1.5), (100.0, 0.8, 1.8), (200.0, 0.2, 1.4)],
    }];
    write_line_plot(&path, &line_plot(&mean, &band)).unwrap();

    let image = Image::read(&path);
    let [red, green, blue] = palette_rgb(0);
    let over_white = |channel: u8| (255.0 * 0.8 + f64::from(channel) * 0.2).round() as i32;
    let shaded = image
        .pixels
        .iter()
        .filter(|pixel| {
            pixel
                .iter()
                .zip([red, green, blue])
                .all(|(&got, channel)| (i32::from(got) - over_white(channel)).abs() <= 2)
        })
        .count();
    assert!(shaded > 10_000, "band fill covers only {shaded} pixels");
}

#[test]
fn missing_parent_directories_are_created() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run-7").join("plots").join("curve.png");
    write_line_plot(&path, &line_plot(&learning_curve(), &[])).unwrap();
    assert_eq!(Image::read(&path).width, PLOT_SIZE.0);
}

#[test]
fn unwritable_path_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("not-a-dir");
    std::fs::write(&file, b"").unwrap();
    let under_file = file.join("curve.png");
    let error = write_line_plot(&under_file, &line_plot(&learning_curve(), &[])).unwrap_err();
    assert!(matches!(error, PlotError::CreateDir { .. }), "{error:?}");
    assert!(error.to_string().contains(&under_file.display().to_string()), "{error}");

    let a_directory = dir.path().to_path_buf();
    let error = write_bar_plot(&a_directory, "t", "y", &[("a".into(), 1.0)]).unwrap_err();
    assert!(matches!(error, PlotError::Draw { .. }), "{error:?}");
    assert!(error.to_string().contains(&a_directory.display().to_string()), "{error}");
}

#[test]
fn bar_plot_draws_one_colored_bar_per_finite_value() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bars.png");
    let bars = [("operator A".to_string(), 0.8), ("operator B".to_string(), f64::NAN), ("operator C".to_string(), 1.4)];
    write_bar_plot(&path, "mean weight per operator", "weight", &bars).unwrap();

    let image = Image::read(&path);
    assert_eq!((image.width, image.height), PLOT_SIZE);
    assert!(image.count(palette_rgb(0)) > 5_000, "bar A missing");
    assert_eq!(image.count(palette_rgb(1)), 0, "NaN bar B drawn");
    assert!(image.count(palette_rgb(2)) > image.count(palette_rgb(0)), "bar C should be taller than bar A");
}

#[test]
fn a_single_bar_fills_its_category() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("one-bar.png");
    write_bar_plot(&path, "one operator", "weight", &[("only".into(), 0.3)]).unwrap();
    // A bar spanning the whole plot width and height covers far more than a thin sliver would.
    assert!(Image::read(&path).count(palette_rgb(0)) > 200_000, "single bar not spread over its category");
}

#[test]
fn bar_plot_without_finite_values_is_no_data() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bars.png");
    expect_no_data(write_bar_plot(&path, "t", "y", &[]), &path);
    expect_no_data(write_bar_plot(&path, "t", "y", &[("a".into(), f64::NAN)]), &path);
}

#[test]
fn bar_plot_of_zeros_and_negatives_works() {
    let dir = tempfile::tempdir().unwrap();
    let zeros = dir.path().join("zeros.png");
    write_bar_plot(&zeros, "t", "y", &[("a".into(), 0.0), ("b".into(), 0.0)]).unwrap();
    let negative = dir.path().join("negative.png");
    write_bar_plot(&negative, "t", "y", &[("a".into(), -2.0), ("b".into(), 1.0)]).unwrap();
    assert!(Image::read(&negative).count(palette_rgb(0)) > 5_000, "negative bar missing");
}

#[test]
fn padded_range_gives_equal_values_a_span_and_ignores_non_finite() {
    assert_eq!(padded_range([]), None);
    assert_eq!(padded_range([f64::NAN, f64::INFINITY]), None);
    let equal = padded_range([3.0, 3.0, f64::NAN]).unwrap();
    assert!(equal.start < 3.0 && 3.0 < equal.end, "{equal:?}");
    let spread = padded_range([0.0, 10.0]).unwrap();
    assert!(spread.start < 0.0 && spread.end > 10.0 && spread.end < 11.0, "{spread:?}");
}

mod font {
    use super::*;

    const NONEXISTENT: &str = "/nonexistent.ttf";

    /// A real (if empty) file, so the tests do not depend on which fonts this machine has.
    fn existing_file(dir: &Path, name: &str) -> PathBuf {
        let path = dir.join(name);
        std::fs::write(&path, b"").unwrap();
        path
    }

    #[test]
    fn env_path_that_does_not_exist_is_an_error_not_a_fallback() {
        let dir = tempfile::tempdir().unwrap();
        let system = existing_file(dir.path(), "DejaVuSans.ttf");
        let error = find_font(Some(OsStr::new(NONEXISTENT)), &[&system]).unwrap_err();
        match &error {
            PlotError::FontNotFound { tried } => assert_eq!(tried, &[PathBuf::from(NONEXISTENT)]),
            other => panic!("expected FontNotFound, got {other:?}"),
        }
        let message = error.to_string();
        assert!(message.contains(NONEXISTENT), "{message}");
        assert!(message.contains("WGAIL_PLOT_FONT"), "{message}");
        assert!(message.contains("apt-get install fonts-dejavu-core"), "{message}");
    }

    #[test]
    fn env_path_wins_over_system_fonts() {
        let dir = tempfile::tempdir().unwrap();
        let system = existing_file(dir.path(), "DejaVuSans.ttf");
        let chosen = existing_file(dir.path(), "Other.ttf");
        assert_eq!(find_font(Some(chosen.as_os_str()), &[&system]).unwrap(), chosen);
    }

    #[test]
    fn unset_or_empty_env_takes_the_first_existing_candidate() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing.ttf");
        let present = existing_file(dir.path(), "present.ttf");
        assert_eq!(find_font(None, &[&missing, &present]).unwrap(), present);
        assert_eq!(find_font(Some(OsStr::new("")), &[&missing, &present]).unwrap(), present);
    }

    #[test]
    fn no_candidate_found_names_every_path_tried() {
        let first = Path::new("/nonexistent/a.ttf");
        let second = Path::new("/nonexistent/b.ttf");
        let message = find_font(None, &[first, second]).unwrap_err().to_string();
        assert!(message.contains("/nonexistent/a.ttf, /nonexistent/b.ttf"), "{message}");
        assert!(message.contains("apt-get install fonts-dejavu-core"), "{message}");
    }

    #[test]
    fn a_directory_is_not_a_font_file() {
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(find_font(Some(dir.path().as_os_str()), &[]), Err(PlotError::FontNotFound { .. })));
    }
}
