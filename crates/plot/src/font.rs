//! Finds and registers the one font used for all plot text.
//!
//! plotters' `ab_glyph` feature draws only fonts registered from bytes, so the font file is read
//! once per process and leaked to get the `'static` bytes that `register_font` requires.

use crate::PlotError;
use plotters::style::{register_font, FontFamily, FontStyle};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Names a .ttf file to use instead of the system's DejaVu Sans; a path that does not exist is an
/// error, not a silent fallback, so a typo is noticed. Empty counts as unset.
pub const FONT_ENV_VAR: &str = "WGAIL_PLOT_FONT";

/// Where Debian's fonts-dejavu-core puts DejaVu Sans.
const SYSTEM_FONT_CANDIDATES: &[&str] = &["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"];

/// Registers the font on the first call; later calls return the first call's outcome.
pub(crate) fn ensure_font_registered() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<Result<(), PlotError>> = OnceLock::new();
    REGISTERED.get_or_init(register_found_font).clone()
}

fn register_found_font() -> Result<(), PlotError> {
    let candidates: Vec<&Path> = SYSTEM_FONT_CANDIDATES.iter().map(Path::new).collect();
    let path = find_font(std::env::var_os(FONT_ENV_VAR).as_deref(), &candidates)?;
    let bytes =
        std::fs::read(&path).map_err(|source| PlotError::FontRead { path: path.clone(), source: source.into() })?;
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    // Sans-serif is the family every text style here asks for; other styles fall back to Normal.
    register_font(FontFamily::SansSerif.as_str(), FontStyle::Normal, bytes).map_err(|_| PlotError::FontInvalid(path))
}

/// Picks the font file: the env var's path if it is set, else the first candidate that exists.
/// Pure (the env value is passed in), so tests need not mutate the process environment.
pub(crate) fn find_font(env_value: Option<&OsStr>, candidates: &[&Path]) -> Result<PathBuf, PlotError> {
    if let Some(env_path) = env_value.filter(|value| !value.is_empty()) {
        let env_path = PathBuf::from(env_path);
        return if env_path.is_file() { Ok(env_path) } else { Err(PlotError::FontNotFound { tried: vec![env_path] }) };
    }
    candidates
        .iter()
        .find(|candidate| candidate.is_file())
        .map(|found| found.to_path_buf())
        .ok_or_else(|| PlotError::FontNotFound { tried: candidates.iter().map(|path| path.to_path_buf()).collect() })
}
