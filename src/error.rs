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
    /// The path the parameter named, where it names one (a missing input file).
    pub path: Option<PathBuf>,
}

impl ParamError {
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        ParamError { field: field.into(), reason: reason.into(), path: None }
    }

    /// This error about the path `path` the parameter gave.
    pub fn at(mut self, path: &Path) -> Self {
        self.path = Some(path.to_path_buf());
        self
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
    Err(ParamError::new(field, format!("{} {state}; expected {what}", path.display())).at(path))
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
    let mut out = String::new();
    if let Some(o) = nearest(given, options) {
        out.push_str(&format!(" (did you mean {o}?)"));
    }
    let shown: Vec<&str> = options.iter().take(30).map(String::as_str).collect();
    let more = if options.len() > 30 { format!(", ... ({} in all)", options.len()) } else { String::new() };
    out.push_str(&format!("; there are: {}{more}", shown.join(", ")));
    out
}

/// The option nearest to `given` by edit distance (case aside), where one is close: within a
/// third of its length.
pub fn nearest<'a>(given: &str, options: &'a [String]) -> Option<&'a String> {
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
    options.iter().map(|o| (dist(given, o), o)).min().filter(|(d, o)| *d <= (o.len() / 3).max(1)).map(|(_, o)| o)
}

/// A serde message `unknown field `x`, expected one of `a`, `b`` with the nearest expected
/// name added (` (did you mean `a`?)`) where one is close; other messages unchanged.
pub fn suggest_field(reason: &str) -> String {
    let Some((given, tail)) = reason.strip_prefix("unknown field `").and_then(|r| r.split_once('`')) else {
        return reason.to_string();
    };
    let Some(list) = tail.strip_prefix(", expected one of ").or_else(|| tail.strip_prefix(", expected ")) else {
        return reason.to_string();
    };
    let options: Vec<String> = list.split(", ").map(|o| o.trim_matches('`').to_string()).collect();
    match nearest(given, &options) {
        Some(o) => format!("{reason} (did you mean `{o}`?)"),
        None => reason.to_string(),
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_field_gets_the_nearest_expected_name() {
        let m = "unknown field `restart`, expected one of `k`, `restarts`, `seed`";
        assert_eq!(suggest_field(m), format!("{m} (did you mean `restarts`?)"));
        let far = "unknown field `zzzzzz`, expected one of `k`, `restarts`";
        assert_eq!(suggest_field(far), far);
        assert_eq!(suggest_field("invalid type: string \"x\""), "invalid type: string \"x\"");
        let options: Vec<String> = ["R01", "R02"].map(String::from).to_vec();
        assert_eq!(nearest("r1", &options).map(String::as_str), Some("R01"));
        assert_eq!(nearest_names("R02", &options), "");
    }
}
