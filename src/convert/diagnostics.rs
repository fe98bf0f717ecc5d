//! Diagnostics: one record per rejected or repaired input, written to `diagnostics.jsonl`.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What the converter did about a problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// The frame was left out; the rest of its route was kept.
    FrameRejected,
    /// The whole route was left out.
    RouteRejected,
    /// The value was stored as null.
    ValueSetToNull,
    /// Kept as it is, reported for the record (e.g. a gap in the frame sequence).
    Kept,
    /// The file was not read.
    FileSkipped,
    /// A driver's questionnaire is missing or has no logs.
    DriverIncomplete,
    /// Nothing wrong with the input: what the converter worked out from the files (a stride,
    /// a frame rate, a scenario from a folder name, a profile read as free text) or did as
    /// asked or as the layout implies (a resampling, derived actions, a box file written
    /// before the metric log's first step), for the record. It does not make the exit code 1
    /// and `--strict` does not refuse it.
    Info,
}

impl Action {
    /// Whether a diagnostic of this action reports a problem with the input (all but
    /// [`Action::Info`]).
    pub fn is_problem(self) -> bool {
        self != Action::Info
    }
}

/// One diagnostic record.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Diagnostic {
    /// Path relative to the raw root.
    pub path: String,
    pub frame: Option<i64>,
    pub field: Option<String>,
    pub reason: String,
    pub action: Action,
}

impl Diagnostic {
    pub fn new(path: impl Into<String>, frame: Option<i64>, field: Option<&str>, reason: impl Into<String>, action: Action) -> Self {
        Diagnostic { path: path.into(), frame, field: field.map(str::to_string), reason: reason.into(), action }
    }
}

/// Counts per action, for the manifest and the summary.
pub fn summary(diags: &[Diagnostic]) -> BTreeMap<Action, usize> {
    let mut m = BTreeMap::new();
    for d in diags {
        *m.entry(d.action).or_insert(0) += 1;
    }
    m
}
