//! Bench2Drive's metrics: leaderboard scores from a result file ([`score`]), and Comfort
//! ("smoothness") from per-frame ego signals ([`comfort`]), with the Savitzky–Golay filter
//! both use ([`savgol`]). Shared by `pdd stats`, `pdd b2d` and the evaluation stages.

pub mod abilities;
pub mod comfort;
pub mod savgol;
pub mod score;

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum B2dError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// The result file given does not exist or is a folder.
    #[error("{path} {what}, expected a Bench2Drive / CARLA leaderboard result file (JSON with `_checkpoint.records`)")]
    NotAResultFile { path: PathBuf, what: &'static str },
    #[error("{path}: {}{reason}", if field == "." { String::new() } else { format!("field `{field}`: ") })]
    Parse { path: PathBuf, field: String, reason: String },
    #[error("route {route}: field `{field}`: {reason}")]
    Field { route: String, field: String, reason: String },
    #[error("{0}")]
    Params(String),
}
