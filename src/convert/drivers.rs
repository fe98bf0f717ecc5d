//! The questionnaires: read from `profiles/*.json` (or the release's `personal_info/`, DMW's
//! `user_profile_data/personal_info/`, `--profiles DIR|CSV`), validated against the
//! questionnaire definition, and laid out as `drivers.parquet` with one typed column per
//! question plus the rendered profile text; a profile file of another shape becomes free text.

use super::diagnostics::{Action, Diagnostic};
use crate::questionnaire::{render_free_text, render_profile_text, AnswerType, Questionnaire};
use crate::raw::ProfileFile;
use arrow::array::{Array, ArrayRef, Int64Array, ListBuilder, StringArray, StringBuilder};
use arrow::datatypes::{DataType, Field, Schema};
use arrow::record_batch::RecordBatch;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// Where questionnaires are looked for under a raw root when none are given, in order: pdd's
/// raw layout, the PDD release's and DMW's loader's.
pub const PROFILE_DIRS: [&str; 3] = ["profiles", "personal_info", "user_profile_data/personal_info"];

/// The first of [`PROFILE_DIRS`] under `root` that holds a `.json` file.
pub fn profile_dir(root: &Path) -> Option<&'static str> {
    PROFILE_DIRS.into_iter().find(|d| {
        std::fs::read_dir(root.join(d)).is_ok_and(|rd| rd.filter_map(Result::ok).any(|e| e.path().extension().is_some_and(|x| x == "json")))
    })
}

/// One driver's profile: the answers of a questionnaire, or the free text of a profile file
/// pdd does not know the shape of.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverProfile {
    /// The questionnaire id (None for free text).
    pub questionnaire: Option<String>,
    pub answers: BTreeMap<String, Value>,
    /// The profile text of a free-text profile ([`render_free_text`]).
    pub free_text: Option<String>,
}

impl DriverProfile {
    /// The profile text P^m.
    pub fn text(&self) -> String {
        self.free_text.clone().unwrap_or_else(|| render_profile_text(&self.answers))
    }
}

/// The questionnaires read, and where from as diagnostics name it (the given path, else the
/// folder found under the root, else `profiles`).
#[derive(Debug, Clone, PartialEq)]
pub struct Profiles {
    pub by_driver: BTreeMap<String, DriverProfile>,
    pub shown: String,
}

/// Reads every questionnaire from `given` (a folder of JSON files, or a survey CSV export) or
/// else from the first of [`PROFILE_DIRS`] under `root`; invalid answers are set to null and
/// reported. A JSON file that is not a questionnaire (no `driver_id`, `questionnaire` and
/// `answers`) is the profile of the driver its file is named after, read as free text, with a
/// diagnostic naming the fields seen.
pub fn read_profiles(root: &Path, given: Option<&Path>, q: &Questionnaire, diags: &mut Vec<Diagnostic>) -> Profiles {
    // (where from, (driver id, profile)).
    let mut found: Vec<(String, (String, DriverProfile))> = Vec::new();
    let folder = match given {
        Some(path) if !path.is_dir() => {
            match std::fs::read_to_string(path) {
                Err(e) => diags.push(Diagnostic::new(path.display().to_string(), None, None, format!("cannot read: {e}"), Action::FileSkipped)),
                Ok(text) => match q.parse_csv(&text, &path.display().to_string()) {
                    Ok(list) => found.extend(list.into_iter().map(|p| (path.display().to_string(), known(p)))),
                    Err(e) => diags.push(Diagnostic::new(path.display().to_string(), None, None, e.to_string(), Action::FileSkipped)),
                },
            }
            None
        }
        Some(dir) => Some((dir.to_path_buf(), dir.display().to_string())),
        None => profile_dir(root).map(|d| (root.join(d), d.to_string())),
    };
    let shown = match (&folder, given) {
        (Some((_, shown)), _) => shown.clone(),
        (None, Some(csv)) => csv.display().to_string(),
        (None, None) => PROFILE_DIRS[0].to_string(),
    };
    if let Some((dir, shown)) = folder {
        let mut paths: Vec<_> = std::fs::read_dir(&dir).map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default();
        paths.sort();
        for p in paths.into_iter().filter(|p| p.extension().is_some_and(|x| x == "json")) {
            let rel = format!("{shown}/{}", p.file_name().unwrap_or_default().to_string_lossy());
            match std::fs::read(&p).map_err(|e| e.to_string()).and_then(|b| serde_json::from_slice::<Value>(&b).map_err(|e| e.to_string())) {
                Err(e) => diags.push(Diagnostic::new(rel, None, None, e, Action::FileSkipped)),
                Ok(v) => match serde_json::from_value::<ProfileFile>(v.clone()) {
                    Ok(pf) => found.push((rel, known(pf))),
                    Err(_) => {
                        let stem = p.file_stem().unwrap_or_default().to_string_lossy().to_string();
                        let fields: Vec<String> = v.as_object().map(|o| o.keys().cloned().collect()).unwrap_or_default();
                        let seen = if fields.is_empty() { "no fields".to_string() } else { format!("fields {}", fields.join(", ")) };
                        diags.push(Diagnostic::new(
                            &rel,
                            None,
                            None,
                            format!("not a questionnaire of answers ({seen}): read as free text into the profile text of {stem}"),
                            Action::Info,
                        ));
                        let text = render_free_text(&v);
                        found.push((rel, (stem, DriverProfile { questionnaire: None, answers: BTreeMap::new(), free_text: Some(text) })));
                    }
                },
            }
        }
    }
    let mut out = BTreeMap::new();
    for (src, (driver_id, mut p)) in found {
        // A free-text profile has no answers to check.
        let issues = if p.free_text.is_none() { q.validate(&p.answers) } else { Vec::new() };
        for issue in issues {
            let known = q.question(&issue.question).is_some();
            diags.push(Diagnostic::new(
                &src,
                None,
                Some(&format!("answers.{}", issue.question)),
                issue.reason,
                if known { Action::ValueSetToNull } else { Action::Kept },
            ));
            if known {
                p.answers.insert(issue.question, Value::Null);
            }
        }
        if out.contains_key(&driver_id) {
            diags.push(Diagnostic::new(&src, None, Some("driver_id"), format!("second questionnaire for {driver_id}"), Action::FileSkipped));
            continue;
        }
        out.insert(driver_id, p);
    }
    Profiles { by_driver: out, shown }
}

fn known(p: ProfileFile) -> (String, DriverProfile) {
    (p.driver_id, DriverProfile { questionnaire: Some(p.questionnaire), answers: p.answers, free_text: None })
}

/// `drivers.parquet`: one row per driver with logs or a questionnaire.
pub fn drivers_batch(
    q: &Questionnaire,
    drivers: &[String],
    profiles: &BTreeMap<String, DriverProfile>,
) -> Result<RecordBatch, arrow::error::ArrowError> {
    let mut fields = vec![Field::new("driver_id", DataType::Utf8, false), Field::new("questionnaire", DataType::Utf8, true)];
    let mut cols: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from_iter_values(drivers.iter())),
        Arc::new(drivers.iter().map(|d| profiles.get(d).and_then(|p| p.questionnaire.clone())).collect::<StringArray>()),
    ];
    let answer = |d: &String, id: &str| profiles.get(d).and_then(|p| p.answers.get(id)).filter(|v| !v.is_null()).cloned();
    for question in &q.questions {
        match question.answer_type {
            AnswerType::Integer | AnswerType::Likert => {
                fields.push(Field::new(&question.id, DataType::Int64, true));
                cols.push(Arc::new(drivers.iter().map(|d| answer(d, &question.id).and_then(|v| v.as_i64())).collect::<Int64Array>()));
            }
            AnswerType::Single | AnswerType::Text => {
                fields.push(Field::new(&question.id, DataType::Utf8, true));
                cols.push(Arc::new(
                    drivers.iter().map(|d| answer(d, &question.id).and_then(|v| v.as_str().map(str::to_string))).collect::<StringArray>(),
                ));
            }
            AnswerType::Multiple => {
                let mut b = ListBuilder::new(StringBuilder::new());
                for d in drivers {
                    match answer(d, &question.id).and_then(|v| v.as_array().cloned()) {
                        Some(items) => {
                            for i in items.iter().filter_map(Value::as_str) {
                                b.values().append_value(i);
                            }
                            b.append(true);
                        }
                        None => b.append(false),
                    }
                }
                let arr = b.finish();
                fields.push(Field::new(&question.id, arr.data_type().clone(), true));
                cols.push(Arc::new(arr));
            }
        }
    }
    fields.push(Field::new("profile_text", DataType::Utf8, true));
    cols.push(Arc::new(drivers.iter().map(|d| profiles.get(d).map(DriverProfile::text)).collect::<StringArray>()));
    RecordBatch::try_new(Arc::new(Schema::new(fields)), cols)
}
