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

    /// The field a rendered error message names as invalid, if it holds a `ParamError`
    /// (stage errors wrap it transparently, so its message is how it shows).
    pub fn field_in(message: &str) -> Option<String> {
        let rest = &message[message.find("invalid parameter `")? + "invalid parameter `".len()..];
        Some(rest[..rest.find('`')?].to_string())
    }
}

/// `Err(ParamError)` on `field` unless `path` is a file (`what` says what it should hold).
pub fn input_file(field: &str, path: &Path, what: &str) -> Result<(), ParamError> {
    let state = if path.is_file() {
        return Ok(());
    } else if path.is_dir() {
        "is a folder"
    } else {
        "does not exist"
    };
    Err(ParamError::new(field, format!("{} {state}; expected {what}", path.display())))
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
    /// An input folder of another kind than the one asked for (`what` it is instead).
    #[error("{path} {what}, expected {expected}")]
    WrongKind { path: PathBuf, what: String, expected: String },
}

/// `given` among `options`: "" when it is one, else ` (did you mean X?)` naming the nearest
/// by edit distance where one is close, and the options (the first 30).
pub fn nearest_names(given: &str, options: &[String]) -> String {
    if options.iter().any(|o| o == given) {
        return String::new();
    }
    let dist = |a: &str, b: &str| {
        let (a, b): (Vec<char>, Vec<char>) = (a.to_lowercase().chars().collect(), b.to_lowercase().chars().collect());
        let mut row: Vec<usize> = (0..=b.len()).collect();
        for i in 1..=a.len() {
            let mut prev = row[0];
            row[0] = i;
            for j in 1..=b.len() {
                let cur = row[j];
                row[j] = (row[j] + 1).min(row[j - 1] + 1).min(prev + usize::from(a[i - 1] != b[j - 1]));
                prev = cur;
            }
        }
        row[b.len()]
    };
    let best = options.iter().map(|o| (dist(given, o), o)).min();
    let mut out = String::new();
    if let Some((d, o)) = best.filter(|(d, o)| *d <= (o.len() / 3).max(1)) {
        let _ = d;
        out.push_str(&format!(" (did you mean {o}?)"));
    }
    let shown: Vec<&str> = options.iter().take(30).map(String::as_str).collect();
    let more = if options.len() > 30 { format!(", ... ({} in all)", options.len()) } else { String::new() };
    out.push_str(&format!("; there are: {}{more}", shown.join(", ")));
    out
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
