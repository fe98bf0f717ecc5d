//! The driver questionnaire: its definition (`questionnaires/pdd-profile-v1.toml`),
//! validation of answers, the survey-tool CSV form, and the one renderer that turns
//! answers into the profile text P^m read by the text encoder.

use crate::raw::ProfileFile;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::path::Path;

/// The built-in questionnaire definition.
pub const PDD_PROFILE_V1: &str = include_str!("../questionnaires/pdd-profile-v1.toml");

#[derive(Debug, thiserror::Error)]
pub enum QuestionnaireError {
    #[error("{path}: cannot read questionnaire: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: invalid questionnaire definition: {reason}")]
    Definition { path: String, reason: String },
    #[error("{path}: line {line}: {reason}")]
    Csv { path: String, line: u64, reason: String },
}

/// The type of an answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AnswerType {
    Integer,
    Single,
    Multiple,
    Likert,
    Text,
}

fn yes() -> bool {
    true
}

/// One question.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Question {
    pub id: String,
    pub section: String,
    pub text: String,
    #[serde(rename = "type")]
    pub answer_type: AnswerType,
    #[serde(default)]
    pub options: Vec<String>,
    pub min: Option<i64>,
    pub max: Option<i64>,
    #[serde(default)]
    pub labels: Vec<String>,
    #[serde(default = "yes")]
    pub required: bool,
}

/// A questionnaire definition.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Questionnaire {
    pub id: String,
    pub title: String,
    pub questions: Vec<Question>,
}

/// A problem with one answer of one driver.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AnswerIssue {
    pub question: String,
    pub reason: String,
}

impl Questionnaire {
    /// The built-in `pdd-profile-v1` definition.
    pub fn builtin() -> Self {
        Self::parse(PDD_PROFILE_V1, "<builtin pdd-profile-v1>").expect("the built-in questionnaire is valid")
    }

    /// Loads a definition from a TOML file.
    pub fn load(path: &Path) -> Result<Self, QuestionnaireError> {
        let text = std::fs::read_to_string(path).map_err(|source| QuestionnaireError::Io { path: path.display().to_string(), source })?;
        Self::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> Result<Self, QuestionnaireError> {
        let def = |reason: String| QuestionnaireError::Definition { path: origin.to_string(), reason };
        let q: Questionnaire = toml::from_str(text).map_err(|e| def(e.to_string()))?;
        let mut seen = std::collections::BTreeSet::new();
        for question in &q.questions {
            if !seen.insert(question.id.as_str()) {
                return Err(def(format!("duplicate question id `{}`", question.id)));
            }
            let choice = matches!(question.answer_type, AnswerType::Single | AnswerType::Multiple);
            if choice && question.options.is_empty() {
                return Err(def(format!("question `{}` has no options", question.id)));
            }
            let ranged = matches!(question.answer_type, AnswerType::Integer | AnswerType::Likert);
            if ranged && !matches!((question.min, question.max), (Some(a), Some(b)) if a <= b) {
                return Err(def(format!("question `{}` needs min <= max", question.id)));
            }
        }
        Ok(q)
    }

    pub fn question(&self, id: &str) -> Option<&Question> {
        self.questions.iter().find(|q| q.id == id)
    }

    /// Checks every answer against its question; unknown question ids are reported too.
    pub fn validate(&self, answers: &BTreeMap<String, Value>) -> Vec<AnswerIssue> {
        let mut issues = Vec::new();
        let issue = |q: &str, r: String| AnswerIssue { question: q.to_string(), reason: r };
        for q in &self.questions {
            match answers.get(&q.id) {
                None | Some(Value::Null) => {
                    if q.required {
                        issues.push(issue(&q.id, "missing answer".into()));
                    }
                }
                Some(v) => {
                    if let Err(reason) = check_answer(q, v) {
                        issues.push(issue(&q.id, reason));
                    }
                }
            }
        }
        for id in answers.keys() {
            if self.question(id).is_none() {
                issues.push(issue(id, format!("not a question of {}", self.id)));
            }
        }
        issues
    }

    /// Parses a survey-tool CSV export: a header `driver_id,<question ids...>`, one row per
    /// driver, multiple choices joined with `;`, empty cells for unanswered questions.
    pub fn parse_csv(&self, text: &str, origin: &str) -> Result<Vec<ProfileFile>, QuestionnaireError> {
        let err = |line: u64, reason: String| QuestionnaireError::Csv { path: origin.to_string(), line, reason };
        let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(text.as_bytes());
        let header: Vec<String> = reader.headers().map_err(|e| err(1, e.to_string()))?.iter().map(str::to_string).collect();
        if header.first().map(String::as_str) != Some("driver_id") {
            return Err(err(1, "the first column must be `driver_id`".into()));
        }
        let mut out = Vec::new();
        for (i, record) in reader.records().enumerate() {
            let line = i as u64 + 2;
            let record = record.map_err(|e| err(line, e.to_string()))?;
            let mut answers = BTreeMap::new();
            for (col, cell) in header.iter().zip(record.iter()).skip(1) {
                if cell.is_empty() {
                    continue;
                }
                let value = match self.question(col).map(|q| q.answer_type) {
                    Some(AnswerType::Integer | AnswerType::Likert) => match cell.parse::<i64>() {
                        Ok(n) => Value::from(n),
                        Err(_) => return Err(err(line, format!("column `{col}`: `{cell}` is not an integer"))),
                    },
                    Some(AnswerType::Multiple) => Value::Array(cell.split(';').map(|s| Value::from(s.trim())).filter(|v| v != "").collect()),
                    _ => Value::from(cell),
                };
                answers.insert(col.clone(), value);
            }
            out.push(ProfileFile {
                driver_id: record.get(0).unwrap_or_default().to_string(),
                questionnaire: self.id.clone(),
                answers,
                extra: Map::new(),
            });
        }
        Ok(out)
    }

    /// Writes profiles in the CSV form that [`Questionnaire::parse_csv`] reads.
    pub fn to_csv(&self, profiles: &[ProfileFile]) -> String {
        let mut w = csv::Writer::from_writer(Vec::new());
        let mut header = vec!["driver_id".to_string()];
        header.extend(self.questions.iter().map(|q| q.id.clone()));
        w.write_record(&header).expect("in-memory write");
        for p in profiles {
            let mut row = vec![p.driver_id.clone()];
            for q in &self.questions {
                row.push(match p.answers.get(&q.id) {
                    None | Some(Value::Null) => String::new(),
                    Some(Value::String(s)) => s.clone(),
                    Some(Value::Array(items)) => items.iter().filter_map(Value::as_str).collect::<Vec<_>>().join(";"),
                    Some(v) => v.to_string(),
                });
            }
            w.write_record(&row).expect("in-memory write");
        }
        String::from_utf8(w.into_inner().expect("in-memory flush")).expect("csv is utf-8")
    }
}

fn check_answer(q: &Question, v: &Value) -> Result<(), String> {
    let in_range = |n: i64| {
        let (lo, hi) = (q.min.unwrap_or(i64::MIN), q.max.unwrap_or(i64::MAX));
        if n < lo || n > hi {
            Err(format!("{n} is outside [{lo}, {hi}]"))
        } else {
            Ok(())
        }
    };
    let option = |s: &str| {
        if q.options.iter().any(|o| o == s) {
            Ok(())
        } else {
            Err(format!("`{s}` is not one of {:?}", q.options))
        }
    };
    match q.answer_type {
        AnswerType::Integer | AnswerType::Likert => match v.as_i64() {
            Some(n) => in_range(n),
            None => Err(format!("expected an integer, got {v}")),
        },
        AnswerType::Single => match v.as_str() {
            Some(s) => option(s),
            None => Err(format!("expected one option, got {v}")),
        },
        AnswerType::Multiple => match v.as_array() {
            Some(items) => items.iter().try_for_each(|i| match i.as_str() {
                Some(s) => option(s),
                None => Err(format!("expected option ids, got {i}")),
            }),
            None => Err(format!("expected a list of options, got {v}")),
        },
        AnswerType::Text => match v {
            Value::String(_) => Ok(()),
            _ => Err(format!("expected text, got {v}")),
        },
    }
}

fn text<'a>(a: &'a BTreeMap<String, Value>, key: &str) -> Option<&'a str> {
    a.get(key).and_then(Value::as_str).map(str::trim).filter(|s| !s.is_empty())
}

fn int(a: &BTreeMap<String, Value>, key: &str) -> Option<i64> {
    a.get(key).and_then(Value::as_i64)
}

fn human(option: &str) -> String {
    option.replace('_', " ")
}

fn article(word: &str) -> &'static str {
    // "an 18-year-old", "an 80-year-old", "an 8-year-old", and before vowels.
    let lower = word.to_ascii_lowercase();
    let vowel = lower.starts_with(['a', 'e', 'i', 'o', 'u']);
    let eighty = lower.starts_with('8') || lower.starts_with("11-") || lower.starts_with("18-");
    if vowel || eighty {
        "an"
    } else {
        "a"
    }
}

/// Renders the profile text P^m, in the shape of the paper's release: an opening line with
/// age and occupation, then labelled lines for Driving Experience, Driving Style, Driving
/// Preference and Driving Purposes. Missing answers are left out, never invented.
pub fn render_profile_text(answers: &BTreeMap<String, Value>) -> String {
    let mut lines = vec![opening_line(answers)];
    lines.extend([experience_line(answers), style_line(answers), preference_line(answers), purposes_line(answers)].into_iter().flatten());
    lines.join("\n")
}

/// "A 34-year-old teacher (woman)."
fn opening_line(answers: &BTreeMap<String, Value>) -> String {
    let occupation = text(answers, "occupation");
    let gender = match text(answers, "gender") {
        Some("female") => Some("woman"),
        Some("male") => Some("man"),
        Some("non_binary") => Some("non-binary person"),
        _ => None,
    };
    let opening = match (int(answers, "age"), occupation) {
        (Some(age), Some(occ)) => format!("{} {age}-year-old {occ}", article(&format!("{age}-"))),
        (Some(age), None) => format!("{} {age}-year-old {}", article(&format!("{age}-")), gender.unwrap_or("driver")),
        (None, Some(occ)) => format!("{} {occ}", article(occ)),
        (None, None) => "A driver".to_string(),
    };
    let mut opening = capitalize(&opening);
    if let (Some(g), Some(_)) = (gender, occupation) {
        opening.push_str(&format!(" ({g})"));
    }
    format!("{opening}.")
}

fn experience_line(answers: &BTreeMap<String, Value>) -> Option<String> {
    let mut exp = Vec::new();
    if let Some(y) = int(answers, "years_driving") {
        exp.push(format!("{y} {} of driving", if y == 1 { "year" } else { "years" }));
    }
    if let Some(h) = int(answers, "hours_per_week") {
        exp.push(format!("about {h} {} per week", if h == 1 { "hour" } else { "hours" }));
    }
    if let Some(f) = text(answers, "driving_frequency") {
        exp.push(format!("drives {}", human(f)));
    }
    if let (Some(a), Some(v)) = (int(answers, "accidents_5y"), int(answers, "violations_5y")) {
        exp.push(format!("{a} accidents and {v} violations in the last 5 years"));
    }
    (!exp.is_empty()).then(|| format!("Driving Experience: {}.", exp.join(", ")))
}

fn style_line(answers: &BTreeMap<String, Value>) -> Option<String> {
    let w = text(answers, "style_word")?;
    Some(match int(answers, "self_rated_style") {
        Some(r) => format!("Driving Style: {w} (self-rated {r} of 7, 1 very cautious, 7 very assertive)."),
        None => format!("Driving Style: {w}."),
    })
}

fn preference_line(answers: &BTreeMap<String, Value>) -> Option<String> {
    let mut pref = Vec::new();
    if let Some(s) = text(answers, "pref_speed_vs_limit") {
        pref.push(format!("drives {} the speed limit", human(s).replace("at the limit", "at")));
    }
    if let Some(s) = text(answers, "pref_following_distance") {
        pref.push(format!("keeps a {} following distance", human(s)));
    }
    let agree = |n: i64| match n {
        1 => "strongly disagrees",
        2 => "disagrees",
        3 => "is neutral",
        4 => "agrees",
        _ => "strongly agrees",
    };
    if let Some(n) = int(answers, "pref_lane_keeping") {
        pref.push(format!("{} about staying in lane rather than changing lanes", agree(n)));
    }
    if let Some(n) = int(answers, "pref_overtaking") {
        pref.push(format!("{} about overtaking whenever possible", agree(n)));
    }
    if let Some(n) = int(answers, "comfort_lane_change") {
        pref.push(format!("lane-change comfort in dense traffic {n} of 5"));
    }
    let mut pref_line = String::new();
    if !pref.is_empty() {
        pref_line = capitalize(&pref.join(", ")) + ".";
    }
    if let Some(d) = text(answers, "describe_driving") {
        if !pref_line.is_empty() {
            pref_line.push(' ');
        }
        pref_line.push_str(d);
    }
    (!pref_line.is_empty()).then(|| format!("Driving Preference: {pref_line}"))
}

fn purposes_line(answers: &BTreeMap<String, Value>) -> Option<String> {
    let mut purposes: Vec<String> = answers
        .get("driving_purposes")
        .and_then(Value::as_array)
        .map(|v| v.iter().filter_map(Value::as_str).map(human).collect())
        .unwrap_or_default();
    if let Some(other) = text(answers, "driving_purposes_other") {
        purposes.push(other.to_string());
    }
    let roads: Vec<String> =
        answers.get("road_types").and_then(Value::as_array).map(|v| v.iter().filter_map(Value::as_str).map(human).collect()).unwrap_or_default();
    if purposes.is_empty() && roads.is_empty() {
        return None;
    }
    let mut line = format!("Driving Purposes: {}", purposes.join(", "));
    if !roads.is_empty() {
        line.push_str(&format!("{}mostly on {}", if purposes.is_empty() { "" } else { "; " }, roads.join(", ")));
    }
    Some(line + ".")
}

/// The profile text of a profile file in a shape pdd does not know (not a questionnaire of
/// answers): every field as a line `Field name: value.`, nested fields as `Outer, inner:`,
/// lists joined by commas, in key order (serde_json's maps are sorted), empty values left
/// out. A bare string is the text itself.
pub fn render_free_text(profile: &Value) -> String {
    fn value(v: &Value) -> Option<String> {
        match v {
            Value::Null => None,
            Value::String(s) => Some(s.trim().to_string()).filter(|s| !s.is_empty()),
            Value::Array(items) => Some(items.iter().filter_map(value).collect::<Vec<_>>().join(", ")).filter(|s| !s.is_empty()),
            Value::Object(_) => None,
            other => Some(other.to_string()),
        }
    }
    fn walk(prefix: &str, v: &Value, out: &mut Vec<String>) {
        match v {
            Value::Object(m) => {
                for (k, x) in m {
                    let name = human(k.trim());
                    let key = if prefix.is_empty() { capitalize(&name) } else { format!("{prefix}, {name}") };
                    walk(&key, x, out);
                }
            }
            other => {
                if let Some(text) = value(other) {
                    let end = if text.ends_with(['.', '!', '?']) { "" } else { "." };
                    out.push(if prefix.is_empty() { format!("{text}{end}") } else { format!("{prefix}: {text}{end}") });
                }
            }
        }
    }
    let mut lines = Vec::new();
    walk("", profile, &mut lines);
    lines.join("\n")
}

fn capitalize(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn answers() -> BTreeMap<String, Value> {
        serde_json::from_value(json!({
            "age": 34, "gender": "female", "occupation": "nurse", "years_driving": 12, "hours_per_week": 6,
            "driving_frequency": "daily", "annual_distance_km": "10000_to_20000", "accidents_5y": 0,
            "violations_5y": 1, "driving_purposes": ["commuting", "leisure"], "road_types": ["urban_streets"],
            "style_word": "cautious", "self_rated_style": 2, "pref_lane_keeping": 5, "pref_overtaking": 1,
            "pref_following_distance": "long", "pref_speed_vs_limit": "slightly_below", "comfort_lane_change": 2,
            "simulator_experience": "never", "describe_driving": "I leave early so I never have to rush."
        }))
        .unwrap()
    }

    #[test]
    fn a_profile_of_unknown_shape_is_rendered_field_by_field() {
        let v = json!({"age": 41, "driving_years": "20", "habits": {"likes_speed": true, "roads": ["city", "highway"]}, "note": "", "x": null});
        assert_eq!(render_free_text(&v), "Age: 41.\nDriving years: 20.\nHabits, likes speed: true.\nHabits, roads: city, highway.");
        assert_eq!(render_free_text(&json!("I drive calmly.")), "I drive calmly.");
        assert_eq!(render_free_text(&json!({})), "");
    }

    #[test]
    fn builtin_validates_good_answers_and_flags_bad_ones() {
        let q = Questionnaire::builtin();
        assert!(q.validate(&answers()).is_empty(), "{:?}", q.validate(&answers()));
        let mut bad = answers();
        bad.insert("age".into(), json!(7));
        bad.insert("style_word".into(), json!("furious"));
        bad.insert("road_types".into(), json!("highways"));
        bad.remove("gender");
        bad.insert("shoe_size".into(), json!(42));
        let got: Vec<String> = q.validate(&bad).into_iter().map(|i| i.question).collect();
        assert_eq!(got, ["age", "gender", "road_types", "style_word", "shoe_size"]);
    }

    #[test]
    fn profile_text_has_the_release_shape() {
        let t = render_profile_text(&answers());
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines[0], "A 34-year-old nurse (woman).");
        assert!(lines[1].starts_with("Driving Experience: 12 years of driving, about 6 hours per week"));
        assert!(lines[2].starts_with("Driving Style: cautious"));
        assert!(lines[3].starts_with("Driving Preference: Drives slightly below the speed limit, keeps a long following distance"));
        assert!(lines[3].ends_with("I leave early so I never have to rush."));
        assert_eq!(lines[4], "Driving Purposes: commuting, leisure; mostly on urban streets.");
        let mut a = answers();
        a.insert("age".into(), json!(81));
        assert!(render_profile_text(&a).starts_with("An 81-year-old nurse"));
    }

    #[test]
    fn csv_round_trips() {
        let q = Questionnaire::builtin();
        let p = ProfileFile { driver_id: "D01".into(), questionnaire: q.id.clone(), answers: answers(), extra: Map::new() };
        let csv = q.to_csv(std::slice::from_ref(&p));
        let back = q.parse_csv(&csv, "mem.csv").unwrap();
        assert_eq!(back, vec![p]);
        let err = q.parse_csv("driver_id,age\nD02,old\n", "x.csv").unwrap_err().to_string();
        assert!(err.contains("x.csv: line 2") && err.contains("age"), "{err}");
    }
}
