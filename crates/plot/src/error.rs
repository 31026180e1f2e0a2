//! What can go wrong while plotting, naming the output file (or, for the font, the font files).

use std::path::PathBuf;
use std::sync::Arc;

/// Sources are behind `Arc` so the error is `Clone`: the one-time font setup hands its failure
/// to every later caller.
#[derive(Debug, Clone, thiserror::Error)]
pub enum PlotError {
    #[error("{}: nothing to plot (no series, or no finite point in any of them)", .0.display())]
    NoData(PathBuf),
    #[error("{}: cannot create the parent directory: {source}", path.display())]
    CreateDir { path: PathBuf, source: Arc<std::io::Error> },
    #[error("{}: drawing or writing the PNG failed: {source}", path.display())]
    Draw { path: PathBuf, source: Arc<dyn std::error::Error + Send + Sync> },
    #[error(
        "no font file for plot text (tried {}); set {} to an existing .ttf file, or install DejaVu Sans with `apt-get install fonts-dejavu-core`",
        display_paths(tried),
        crate::FONT_ENV_VAR
    )]
    FontNotFound { tried: Vec<PathBuf> },
    #[error("{}: cannot read the font file: {source}", path.display())]
    FontRead { path: PathBuf, source: Arc<std::io::Error> },
    #[error("{}: not a TrueType or OpenType font file", .0.display())]
    FontInvalid(PathBuf),
}

/// Lists paths the way a person would retype them, comma-separated.
fn display_paths(paths: &[PathBuf]) -> String {
    paths.iter().map(|path| path.display().to_string()).collect::<Vec<_>>().join(", ")
}
