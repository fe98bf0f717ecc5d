//! `pdd policy folds`: the evaluations of a driver-level cross-validation merged. Each fold is
//! a full run on the split of `pdd split --fold i` (encoders, clusters, policy, evaluation);
//! every driver is out of distribution in one fold, so the out-of-distribution Alignment
//! Score rests on all of them instead of the 5 of one split. Per source (a variant under a
//! style, or a reference row): the out-of-distribution AS as the mean over every driver of
//! its score in the fold that held it out, the mean over folds of each fold's
//! cluster-balanced out-of-distribution AS (cluster labels differ between folds, so balance
//! is taken within a fold), and the means over folds of the in-distribution AS and of the
//! Driving Score. Writes `folds.json` and `folds.md`.

use super::{EvalError, EvalReport};
use crate::error::{io_at, ParamError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FoldsParams {
    /// EVAL_DIR of `pdd policy eval`, one per fold.
    pub evals: Vec<PathBuf>,
    /// Output folder.
    pub out: PathBuf,
    pub force: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fold {
    pub eval: String,
    pub ood_drivers: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FoldSource {
    pub source: String,
    /// Folds that evaluated the source.
    pub folds: usize,
    /// Drivers scored out of distribution, and the mean of their scores.
    pub ood_drivers: usize,
    pub ood: Option<f64>,
    /// Mean over folds of the fold's cluster-balanced out-of-distribution AS.
    pub ood_balanced: Option<f64>,
    /// Means over folds of the in-distribution AS (plain and balanced) and of the DS.
    pub id: Option<f64>,
    pub id_balanced: Option<f64>,
    pub driving_score: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FoldsReport {
    pub folds: Vec<Fold>,
    /// Drivers no fold held out (their out-of-distribution score is missing).
    pub never_ood: Vec<String>,
    pub sources: Vec<FoldSource>,
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

pub fn run(p: &FoldsParams) -> Result<FoldsReport, EvalError> {
    if p.evals.len() < 2 {
        return Err(ParamError::new("evals", format!("name the evaluations of at least two folds, got {}", p.evals.len())).into());
    }
    crate::staging::refuse_existing(&p.out, p.force)?;
    let reports: Vec<EvalReport> = p.evals.iter().map(|e| crate::files::read_json(&e.join("eval.json"))).collect::<Result<_, _>>()?;
    let mut held_by: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, r) in reports.iter().enumerate() {
        if r.test_routes != reports[0].test_routes {
            return Err(ParamError::new("evals", format!("{} tests other routes than {}", p.evals[i].display(), p.evals[0].display())).into());
        }
        for d in &r.ood_drivers {
            if let Some(j) = held_by.insert(d, i) {
                return Err(ParamError::new(
                    "evals",
                    format!("driver {d} is out of distribution in both {} and {}", p.evals[j].display(), p.evals[i].display()),
                )
                .into());
            }
        }
    }
    let mut all: Vec<&str> = reports.iter().flat_map(|r| r.drivers.iter().map(String::as_str)).collect();
    all.sort_unstable();
    all.dedup();
    let mut names: Vec<&str> = Vec::new();
    for r in &reports {
        for s in &r.sources {
            if !names.contains(&s.source.as_str()) {
                names.push(&s.source);
            }
        }
    }
    let sources = names
        .into_iter()
        .map(|name| {
            let runs: Vec<(&EvalReport, &super::SourceRun)> =
                reports.iter().filter_map(|r| r.sources.iter().find(|s| s.source == name).map(|s| (r, s))).collect();
            let scores: Vec<&crate::align::score::SourceScore> = runs.iter().filter_map(|(_, s)| s.alignment.as_ref()).collect();
            let ood: Vec<f64> = scores.iter().flat_map(|a| a.drivers.iter().filter(|d| d.split == "ood").map(|d| d.score)).collect();
            let ds: Vec<f64> =
                runs.iter().filter_map(|(r, _)| r.tables.table2.iter().find(|t| t.source == name).and_then(|t| t.summary.driving_score)).collect();
            FoldSource {
                source: name.to_string(),
                folds: runs.len(),
                ood_drivers: ood.len(),
                ood: mean(&ood),
                ood_balanced: mean(&scores.iter().filter_map(|a| a.ood.balanced).collect::<Vec<_>>()),
                id: mean(&scores.iter().filter_map(|a| a.id.score).collect::<Vec<_>>()),
                id_balanced: mean(&scores.iter().filter_map(|a| a.id.balanced).collect::<Vec<_>>()),
                driving_score: mean(&ds),
            }
        })
        .collect();
    let report = FoldsReport {
        folds: reports.iter().zip(&p.evals).map(|(r, e)| Fold { eval: e.display().to_string(), ood_drivers: r.ood_drivers.clone() }).collect(),
        never_ood: all.into_iter().filter(|d| !held_by.contains_key(d)).map(String::from).collect(),
        sources,
    };
    let staging = crate::staging::Staging::start(&p.out, p.force, crate::staging::Resume::No)?;
    crate::files::write_json(&staging.tmp.join("folds.json"), &report)?;
    let md = staging.tmp.join("folds.md");
    std::fs::write(&md, markdown(&report)).map_err(io_at(&md))?;
    staging.finish()?;
    Ok(report)
}

pub fn markdown(r: &FoldsReport) -> String {
    let f = |v: Option<f64>, d: usize| v.map_or_else(|| "–".into(), |v| format!("{v:.d$}"));
    let mut out = format!(
        "# Cross-validated evaluation\n\n{} folds; every driver's out-of-distribution score comes from the fold that held it out.{}\n\n",
        r.folds.len(),
        if r.never_ood.is_empty() { String::new() } else { format!(" Never held out: {}.", r.never_ood.join(", ")) }
    );
    out.push_str("| Source | Folds | OOD drivers | AS OOD | balanced OOD (mean over folds) | AS ID (mean) | balanced ID (mean) | DS (mean) |\n|---|---|---|---|---|---|---|---|\n");
    for s in &r.sources {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            s.source,
            s.folds,
            s.ood_drivers,
            f(s.ood, 2),
            f(s.ood_balanced, 2),
            f(s.id, 2),
            f(s.id_balanced, 2),
            f(s.driving_score, 1)
        );
    }
    out
}
