//! The questionnaires: read from `profiles/*.json` or a survey CSV, validated against the
//! questionnaire definition, and laid out as `drivers.parquet` with one typed column per
//! question plus the rendered profile text.

use super::diagnostics::{Action, Diagnostic};
use crate::questionnaire::{render_profile_text, AnswerType, Questionnaire};
use crate::raw::ProfileFile;
use arrow::array::{Array, ArrayRef, Int64Array, ListBuilder, StringArray, StringBuilder};
use arrow::datatypes::{DataType, Field, Schema};
use arrow::record_batch::RecordBatch;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// Reads every questionnaire; invalid answers are set to null and reported.
pub fn read_profiles(root: &Path, folder: &str, csv: Option<&Path>, q: &Questionnaire, diags: &mut Vec<Diagnostic>) -> BTreeMap<String, ProfileFile> {
    let mut found: Vec<(String, ProfileFile)> = Vec::new();
    match csv {
        Some(path) => match std::fs::read_to_string(path) {
            Err(e) => diags.push(Diagnostic::new(path.display().to_string(), None, None, format!("cannot read: {e}"), Action::FileSkipped)),
            Ok(text) => match q.parse_csv(&text, &path.display().to_string()) {
                Ok(list) => found.extend(list.into_iter().map(|p| (path.display().to_string(), p))),
                Err(e) => diags.push(Diagnostic::new(path.display().to_string(), None, None, e.to_string(), Action::FileSkipped)),
            },
        },
        None => {
            let dir = root.join(folder);
            let mut paths: Vec<_> = std::fs::read_dir(&dir).map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default();
            paths.sort();
            for p in paths.into_iter().filter(|p| p.extension().is_some_and(|x| x == "json")) {
                let rel = format!("{folder}/{}", p.file_name().unwrap_or_default().to_string_lossy());
                let parsed =
                    std::fs::read(&p).map_err(|e| e.to_string()).and_then(|b| serde_json::from_slice::<ProfileFile>(&b).map_err(|e| e.to_string()));
                match parsed {
                    Ok(pf) => found.push((rel, pf)),
                    Err(e) => diags.push(Diagnostic::new(rel, None, None, e, Action::FileSkipped)),
                }
            }
        }
    }
    let mut out = BTreeMap::new();
    for (src, mut p) in found {
        for issue in q.validate(&p.answers) {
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
        if out.contains_key(&p.driver_id) {
            diags.push(Diagnostic::new(&src, None, Some("driver_id"), format!("second questionnaire for {}", p.driver_id), Action::FileSkipped));
            continue;
        }
        out.insert(p.driver_id.clone(), p);
    }
    out
}

/// `drivers.parquet`: one row per driver with logs or a questionnaire.
pub fn drivers_batch(
    q: &Questionnaire,
    drivers: &[String],
    profiles: &BTreeMap<String, ProfileFile>,
) -> Result<RecordBatch, arrow::error::ArrowError> {
    let mut fields = vec![Field::new("driver_id", DataType::Utf8, false), Field::new("questionnaire", DataType::Utf8, true)];
    let mut cols: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from_iter_values(drivers.iter())),
        Arc::new(drivers.iter().map(|d| profiles.get(d).map(|p| p.questionnaire.clone())).collect::<StringArray>()),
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
    cols.push(Arc::new(drivers.iter().map(|d| profiles.get(d).map(|p| render_profile_text(&p.answers))).collect::<StringArray>()));
    RecordBatch::try_new(Arc::new(Schema::new(fields)), cols)
}
