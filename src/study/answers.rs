//! Answers: one rating of one clip on one criterion by one evaluator. The server appends
//! them to `answers.jsonl` (one JSON line each, flushed to disk before the page is told
//! they are saved), the static pages export them as CSV (`evaluator,trial,clip,criterion,
//! rating`), the simulated panel writes `answers-simulated.jsonl`. Reading tolerates what a
//! crash can leave (a last line cut short) and names every line it refuses.

use super::design::Assignment;
use super::error::StudyError;
use super::params::{Criterion, Design, RATING_MAX};
use crate::error::io_at;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// The file the server appends to.
pub const ANSWERS: &str = "answers.jsonl";
/// The file the simulated panel writes.
pub const SIMULATED: &str = "answers-simulated.jsonl";

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Answer {
    pub evaluator: String,
    pub trial: String,
    pub clip: String,
    pub criterion: Criterion,
    pub rating: u8,
    /// Given by the simulated panel, not by a person.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub simulated: bool,
    /// When the server received it (Unix seconds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub received_unix_s: Option<u64>,
}

/// An answer refused, where and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rejected {
    pub file: String,
    pub line: usize,
    pub reason: String,
}

impl std::fmt::Display for Rejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} line {}: {}", self.file, self.line, self.reason)
    }
}

/// Why `a` is not an answer of this study: an unknown evaluator, a clip not assigned to
/// them in that trial, a criterion the design does not ask or a rating out of 0–10.
pub fn refusal(a: &Answer, plan: &Assignment, design: Design) -> Option<String> {
    let Some(e) = plan.evaluator(&a.evaluator) else { return Some(format!("no evaluator {}", a.evaluator)) };
    let Some(t) = e.trials.iter().find(|t| t.trial == a.trial) else {
        return Some(format!("trial {} is not assigned to {}", a.trial, a.evaluator));
    };
    if !t.clips.iter().any(|c| c.clip == a.clip) {
        return Some(format!("clip {} is not rated in trial {}", a.clip, a.trial));
    }
    if !design.criteria().contains(&a.criterion) {
        return Some(format!("the {} design does not ask `{}`", design.as_str(), a.criterion.as_str()));
    }
    (a.rating > RATING_MAX).then(|| format!("rating {} is out of 0 to {RATING_MAX}", a.rating))
}

/// Appends `answers` to `path` as JSON lines and flushes them to the disk (the file, and the
/// folder when the file is new) before returning.
pub fn append(path: &Path, answers: &[Answer]) -> Result<(), StudyError> {
    let new = !path.exists();
    let mut bytes = Vec::new();
    for a in answers {
        serde_json::to_writer(&mut bytes, a).map_err(|e| StudyError::data(path, e.to_string()))?;
        bytes.push(b'\n');
    }
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(path).map_err(io_at(path))?;
    f.write_all(&bytes).map_err(io_at(path))?;
    f.sync_all().map_err(io_at(path))?;
    if new {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            // Makes the new file's name durable too; not every platform can open a folder.
            if let Ok(d) = std::fs::File::open(dir) {
                let _ = d.sync_all();
            }
        }
    }
    Ok(())
}

/// The answers of a JSON-lines or CSV file, in file order, and the lines refused.
pub fn read(path: &Path) -> Result<(Vec<Answer>, Vec<Rejected>), StudyError> {
    let text = std::fs::read_to_string(path).map_err(io_at(path))?;
    let file = path.display().to_string();
    let (mut ok, mut bad) = (Vec::new(), Vec::new());
    let mut reject = |line: usize, reason: String| bad.push(Rejected { file: file.clone(), line, reason });
    if path.extension().is_some_and(|e| e == "csv") {
        let mut rd = csv::ReaderBuilder::new().from_reader(text.as_bytes());
        let header: Vec<String> = rd.headers().map_err(|e| StudyError::data(path, e.to_string()))?.iter().map(String::from).collect();
        let want = ["evaluator", "trial", "clip", "criterion", "rating"];
        if header != want {
            return Err(StudyError::data(path, format!("header {header:?}, expected {}", want.join(","))));
        }
        for (k, rec) in rd.records().enumerate() {
            let line = k + 2;
            let rec = match rec {
                Ok(r) => r,
                Err(e) => {
                    reject(line, e.to_string());
                    continue;
                }
            };
            let Some(criterion) = Criterion::parse(&rec[3]) else {
                reject(line, format!("criterion `{}` is not one of alignment, instruction, efficiency, safety", &rec[3]));
                continue;
            };
            match rec[4].trim().parse::<u8>() {
                Ok(rating) => ok.push(Answer {
                    evaluator: rec[0].into(),
                    trial: rec[1].into(),
                    clip: rec[2].into(),
                    criterion,
                    rating,
                    simulated: false,
                    received_unix_s: None,
                }),
                Err(_) => reject(line, format!("rating `{}` is not a whole number from 0 to {RATING_MAX}", &rec[4])),
            }
        }
    } else {
        let complete = text.ends_with('\n');
        let lines: Vec<&str> = text.lines().collect();
        for (k, l) in lines.iter().enumerate() {
            if l.trim().is_empty() {
                continue;
            }
            match serde_json::from_str::<Answer>(l) {
                Ok(a) => ok.push(a),
                Err(_) if k + 1 == lines.len() && !complete => reject(k + 1, "the last line is cut short (the writer stopped mid-line)".into()),
                Err(e) => reject(k + 1, e.to_string()),
            }
        }
    }
    Ok((ok, bad))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn a(rating: u8) -> Answer {
        Answer {
            evaluator: "E01".into(),
            trial: "t".into(),
            clip: "c".into(),
            criterion: Criterion::Alignment,
            rating,
            simulated: false,
            received_unix_s: None,
        }
    }

    #[test]
    fn appended_answers_read_back_and_a_torn_line_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(ANSWERS);
        append(&p, &[a(3)]).unwrap();
        append(&p, &[a(4), a(5)]).unwrap();
        std::fs::OpenOptions::new().append(true).open(&p).unwrap().write_all(b"{\"evaluator\":\"E0").unwrap();
        let (ok, bad) = read(&p).unwrap();
        assert_eq!(ok.iter().map(|a| a.rating).collect::<Vec<_>>(), vec![3, 4, 5]);
        assert_eq!((bad.len(), bad[0].line), (1, 4));
        assert!(bad[0].reason.contains("cut short"), "{}", bad[0].reason);
    }

    #[test]
    fn csv_answers_read_and_bad_rows_are_refused_by_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("answers-E01.csv");
        std::fs::write(&p, "evaluator,trial,clip,criterion,rating\nE01,t,c,alignment,7\nE01,t,c,style,7\nE01,t,c,alignment,x\n").unwrap();
        let (ok, bad) = read(&p).unwrap();
        assert_eq!(ok, vec![a(7)]);
        assert_eq!(bad.iter().map(|r| r.line).collect::<Vec<_>>(), vec![3, 4]);
        std::fs::write(&p, "who,what\n").unwrap();
        assert!(read(&p).unwrap_err().to_string().contains("expected evaluator,trial,clip,criterion,rating"));
    }
}
