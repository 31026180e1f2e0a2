//! Axis ranges computed from the data.

use std::ops::Range;

/// Share of the data span left blank on each side, so extreme points do not sit on the frame.
const MARGIN_FRACTION: f64 = 0.05;
/// Axis ends stay within ±this, so the span plotters computes stays finite: with an infinite span
/// its tick search never ends. Points beyond it (only near `f64::MAX`) are clipped.
const AXIS_LIMIT: f64 = f64::MAX / 4.0;

/// The span of the finite `values`, padded; `None` when there is no finite value. Equal values
/// still get a nonzero span, since plotters cannot map a zero-width range.
pub(crate) fn padded_range(values: impl IntoIterator<Item = f64>) -> Option<Range<f64>> {
    let (min, max) =
        values.into_iter().filter(|value| value.is_finite()).fold(None, |bounds: Option<(f64, f64)>, value| {
            match bounds {
                None => Some((value, value)),
                Some((min, max)) => Some((min.min(value), max.max(value))),
            }
        })?;
    let (min, max) = (min.clamp(-AXIS_LIMIT, AXIS_LIMIT), max.clamp(-AXIS_LIMIT, AXIS_LIMIT));
    let span = max - min;
    let pad = if span > 0.0 { span * MARGIN_FRACTION } else { (min.abs() * MARGIN_FRACTION).max(0.5) };
    Some(min - pad..max + pad)
}
