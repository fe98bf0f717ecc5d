//! The failures every stage shares, in one place that each stage's error wraps: an output
//! that exists without `--force`, I/O at a path, a JSON (or TOML) file that does not parse or
//! does not have the expected form, and a parameter out of range ([`ParamError`], what every
//! `check()` returns).
//!
//! Messages name the path once: the underlying cause is part of the message and is not also
//! given as the error's source, so a printed error chain does not repeat it.

use std::path::{Path, PathBuf};

/// A parameter out of range: its field (dotted for nested configs, `train.lr`) and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid parameter `{field}`: {reason}")]
pub struct ParamError {
    pub field: String,
    pub reason: String,
}

impl ParamError {
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        ParamError { field: field.into(), reason: reason.into() }
    }
}

/// `Err(ParamError)` unless `ok`.
pub fn ensure(ok: bool, field: &str, reason: impl FnOnce() -> String) -> Result<(), ParamError> {
    if ok {
        Ok(())
    } else {
        Err(ParamError::new(field, reason()))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum CommonError {
    #[error("{0} exists; pass --force to replace it")]
    Exists(PathBuf),
    #[error("{path}: {cause}")]
    Io { path: PathBuf, cause: std::io::Error },
    #[error("{path}: no interrupted run to resume ({marker} missing)")]
    NothingToResume { path: PathBuf, marker: String },
    /// A JSON or TOML file that does not parse, or whose content is not what was expected.
    #[error("{path}: {reason}")]
    Json { path: PathBuf, reason: String },
}

/// Maps an I/O error to [`CommonError::Io`] at `path`.
pub fn io_at(path: &Path) -> impl FnOnce(std::io::Error) -> CommonError {
    let path = path.to_path_buf();
    move |cause| CommonError::Io { path, cause }
}

/// A [`CommonError::Json`] at `path`.
pub fn json_at(path: &Path, reason: impl Into<String>) -> CommonError {
    CommonError::Json { path: path.to_path_buf(), reason: reason.into() }
}
