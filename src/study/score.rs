//! `pdd study score`: the answers unblinded through the key and aggregated per method (and
//! per driver, scenario type and instruction style) and criterion: mean, standard deviation
//! and count; and how far the evaluators agree, Krippendorff's alpha with the interval
//! metric over the clips (units) rated by two or more evaluators:
//! α = 1 − D_o / D_e, D_o = (1/n) Σ_u 1/(m_u − 1) Σ_{i≠j∈u} (v_i − v_j)²,
//! D_e = 1/(n(n − 1)) Σ_{i≠j} (v_i − v_j)², n the number of such values.
//! An evaluator's later answer for the same clip and criterion replaces the earlier one.
//! Writes `ratings.json`, `ratings.md` and `ratings.html`; ratings of the simulated panel are
//! counted and said so, always.

use super::answers::{self, refusal, Answer};
use super::design::{Assignment, Key};
use super::error::StudyError;
use super::params::ScoreParams;
use super::{ASSIGNMENT, KEY};
use crate::dataset::ratings::{CriterionRatings, RatingGroup, Ratings, RATINGS_FILE};
use crate::error::io_at;
use crate::policy::eval::report::Grid;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Krippendorff's alpha, interval metric, of `units` (each the values different raters gave
/// one unit); units with fewer than two values do not count. None when fewer than two values
/// are pairable or they never differ.
pub fn krippendorff_alpha(units: &[Vec<f64>]) -> Option<f64> {
    let pairable: Vec<&Vec<f64>> = units.iter().filter(|u| u.len() >= 2).collect();
    let all: Vec<f64> = pairable.iter().flat_map(|u| u.iter().copied()).collect();
    let n = all.len() as f64;
    if all.len() < 2 {
        return None;
    }
    let pair_sum = |v: &[f64]| -> f64 {
        let mut s = 0.0;
        for (i, a) in v.iter().enumerate() {
            for b in &v[i + 1..] {
                s += 2.0 * (a - b) * (a - b);
            }
        }
        s
    };
    let d_o: f64 = pairable.iter().map(|u| pair_sum(u) / (u.len() as f64 - 1.0)).sum::<f64>() / n;
    let d_e = pair_sum(&all) / (n * (n - 1.0));
    (d_e > 0.0).then(|| 1.0 - d_o / d_e)
}

fn group(method: &str, values: &[f64]) -> RatingGroup {
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n.max(1) as f64;
    let std = (n >= 2).then(|| (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
    RatingGroup { method: method.into(), driver: None, scenario_type: None, style: None, mean, std, n }
}

/// The answer files scored: those given, else every `answers*.jsonl` and `answers*.csv` of
/// the study folder, by name.
pub fn answer_files(p: &ScoreParams) -> Result<Vec<PathBuf>, StudyError> {
    if !p.answers.is_empty() {
        return Ok(p.answers.clone());
    }
    let mut out: Vec<PathBuf> = std::fs::read_dir(&p.study)
        .map_err(io_at(&p.study))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|f| {
            let name = f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            name.starts_with("answers") && (name.ends_with(".jsonl") || name.ends_with(".csv"))
        })
        .collect();
    out.sort();
    Ok(out)
}

pub fn run(p: &ScoreParams) -> Result<Ratings, StudyError> {
    let key: Key = crate::files::read_json_in(&p.study, KEY, "a study folder made by `pdd study clips`")?;
    let plan: Assignment = crate::files::read_json_in(&p.study, ASSIGNMENT, "a study folder made by `pdd study clips`")?;
    let files = answer_files(p)?;
    if files.is_empty() {
        return Err(StudyError::data(
            &p.study,
            "holds no answers (answers*.jsonl or answers*.csv); collect some with `pdd study serve` or `pdd study simulate`",
        ));
    }
    let (mut latest, mut rejected): (BTreeMap<(String, String, String), Answer>, Vec<String>) = (BTreeMap::new(), Vec::new());
    for f in &files {
        let (ok, bad) = answers::read(f)?;
        rejected.extend(bad.iter().map(ToString::to_string));
        for (k, a) in ok.into_iter().enumerate() {
            match refusal(&a, &plan, key.design) {
                Some(why) => rejected.push(format!("{} answer {}: {why}", f.display(), k + 1)),
                None => {
                    latest.insert((a.evaluator.clone(), a.clip.clone(), a.criterion.as_str().to_string()), a);
                }
            }
        }
    }
    let answers: Vec<&Answer> = latest.values().collect();
    let mut criteria = Vec::new();
    for &c in &key.criteria {
        let mine: Vec<&&Answer> = answers.iter().filter(|a| a.criterion == c).collect();
        let mut units: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
        let mut groups: [BTreeMap<(String, String), Vec<f64>>; 4] = Default::default();
        for a in &mine {
            let Some(k) = key.clip(&a.clip) else { continue };
            let v = f64::from(a.rating);
            units.entry(&a.clip).or_default().push(v);
            let m = k.method.clone().unwrap_or_default();
            groups[0].entry((m.clone(), String::new())).or_default().push(v);
            groups[1].entry((m.clone(), k.driver.clone())).or_default().push(v);
            groups[2].entry((m.clone(), k.scenario_type.clone())).or_default().push(v);
            if let Some(s) = &k.style {
                groups[3].entry((m, s.clone())).or_default().push(v);
            }
        }
        // Methods in the design's order.
        let rank = |m: &str| key.methods.iter().position(|x| x == m).unwrap_or(usize::MAX);
        let list = |g: &BTreeMap<(String, String), Vec<f64>>, set: &dyn Fn(&mut RatingGroup, String)| {
            let mut out: Vec<RatingGroup> = g
                .iter()
                .map(|((m, by), v)| {
                    let mut r = group(m, v);
                    set(&mut r, by.clone());
                    r
                })
                .collect();
            out.sort_by_key(|r| rank(&r.method));
            out
        };
        let units: Vec<Vec<f64>> = units.into_values().collect();
        criteria.push(CriterionRatings {
            criterion: c.as_str().into(),
            alpha: krippendorff_alpha(&units),
            methods: list(&groups[0], &|_, _| {}),
            by_driver: list(&groups[1], &|r, b| r.driver = Some(b)),
            by_scenario_type: list(&groups[2], &|r, b| r.scenario_type = Some(b)),
            by_style: list(&groups[3], &|r, b| r.style = Some(b)),
        });
    }
    let evaluators = answers.iter().map(|a| a.evaluator.as_str()).collect::<std::collections::BTreeSet<_>>().len();
    let r = Ratings {
        design: key.design.as_str().into(),
        ratings: answers.len(),
        simulated: answers.iter().filter(|a| a.simulated).count(),
        evaluators,
        rejected,
        criteria,
    };
    write(&p.study, &r)?;
    Ok(r)
}

fn f(v: Option<f64>) -> String {
    v.map_or_else(|| "–".into(), |v| format!("{v:.2}"))
}

/// The sentence every rendering of the ratings carries about who gave them.
pub fn provenance(r: &Ratings) -> String {
    let people = r.ratings - r.simulated;
    match (people, r.simulated) {
        (_, 0) => format!("{} ratings by {} evaluators.", r.ratings, r.evaluators),
        (0, s) => format!("SIMULATED: all {s} ratings come from `pdd study simulate` (a panel that judges by the driving metrics), not from people."),
        (p, s) => format!(
            "{p} ratings by people and {s} SIMULATED by `pdd study simulate` (a panel that judges by the driving metrics), {} evaluators.",
            r.evaluators
        ),
    }
}

pub fn grids(r: &Ratings) -> Vec<Grid> {
    let mut out = Vec::new();
    for c in &r.criteria {
        let row = |g: &RatingGroup, by: Option<&String>| {
            let mut cells = vec![g.method.clone()];
            cells.extend(by.cloned());
            cells.extend([format!("{:.2}", g.mean), f(g.std), g.n.to_string()]);
            (false, cells)
        };
        out.push(Grid {
            title: format!("Ratings: {}", c.criterion),
            note: format!("{} Krippendorff's alpha (interval): {}.", provenance(r), f(c.alpha)),
            header: ["method", "mean", "std", "n"].map(String::from).to_vec(),
            rows: c.methods.iter().map(|g| row(g, None)).collect(),
        });
        for (title, list, by) in [
            ("by instruction style", &c.by_style, "style"),
            ("by scenario type", &c.by_scenario_type, "scenario type"),
            ("by driver", &c.by_driver, "driver"),
        ] {
            if list.is_empty() {
                continue;
            }
            let pick = |g: &RatingGroup| match by {
                "style" => g.style.clone(),
                "driver" => g.driver.clone(),
                _ => g.scenario_type.clone(),
            };
            out.push(Grid {
                title: format!("Ratings: {} {title}", c.criterion),
                note: String::new(),
                header: ["method", by, "mean", "std", "n"].map(String::from).to_vec(),
                rows: list.iter().map(|g| row(g, pick(g).as_ref())).collect(),
            });
        }
    }
    out
}

fn write(dir: &Path, r: &Ratings) -> Result<(), StudyError> {
    crate::files::write_json(&dir.join(RATINGS_FILE), r)?;
    let (mut md, mut html) = (format!("# Study ratings ({} design)\n\n{}\n\n", r.design, provenance(r)), String::new());
    for g in grids(r) {
        g.markdown(&mut md);
        g.html(&mut html);
    }
    if !r.rejected.is_empty() {
        md.push_str(&format!("{} answers refused:\n\n", r.rejected.len()));
        for x in &r.rejected {
            md.push_str(&format!("- {x}\n"));
        }
    }
    let page = format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>Study ratings</title>\n<style>{}</style></head><body>\n<h1>Study ratings ({} design)</h1>\n<p>{}</p>\n{html}</body></html>\n",
        crate::align::report::CSS,
        r.design,
        crate::stats::plots::esc(&provenance(r))
    );
    for (name, bytes) in [("ratings.md", md.as_bytes()), ("ratings.html", page.as_bytes())] {
        let path = dir.join(name);
        std::fs::write(&path, bytes).map_err(io_at(&path))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alpha_matches_a_hand_computation() {
        // Two raters, three units: (1, 2), (3, 3), (5, 4). Values 1 2 3 3 5 4, n = 6.
        // D_o = (1/6)·[2·1 + 0 + 2·1] = 4/6. D_e: Σ_{i≠j} (v_i − v_j)² over the six values
        // = 2·Σ_{i<j} = 2·(1+4+4+16+9 + 1+1+9+4 + 0+4+1 + 4+1 + 1) = 2·60 = 120, / (6·5) = 4.
        // α = 1 − (2/3)/4 = 5/6.
        let a = krippendorff_alpha(&[vec![1.0, 2.0], vec![3.0, 3.0], vec![5.0, 4.0]]).unwrap();
        assert!((a - 5.0 / 6.0).abs() < 1e-12, "{a}");
        // Perfect agreement is 1; a unit with one value does not count.
        assert_eq!(krippendorff_alpha(&[vec![1.0, 1.0], vec![4.0, 4.0], vec![9.0]]), Some(1.0));
        assert_eq!(krippendorff_alpha(&[vec![2.0, 2.0]]), None);
        assert_eq!(krippendorff_alpha(&[vec![2.0]]), None);
        // Raters who disagree systematically more than chance: below 0.
        assert!(krippendorff_alpha(&[vec![0.0, 10.0], vec![10.0, 0.0]]).unwrap() < 0.0);
    }

    #[test]
    fn groups_have_sample_std() {
        let g = group("m", &[2.0, 4.0, 6.0]);
        assert_eq!((g.mean, g.std, g.n), (4.0, Some(2.0), 3));
        assert_eq!(group("m", &[5.0]).std, None);
    }
}
