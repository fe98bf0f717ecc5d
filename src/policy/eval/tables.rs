//! The evaluation's tables, from each roll-out's driving score and its `pdd stats` route
//! statistics (the same definitions as the dataset's): Table 2 (per variant and style),
//! Table 1 (per conditioning driver and scenario type, without and with instructions) and
//! Table 3 (the Alignment Score per driver, in- and out-of-distribution).

use super::episodes::Replayed;
use super::params::{style_name, EvalStyle};
use super::{EvalError, SourceRun, HUMAN};
use crate::align::score::Assigned;
use crate::b2d::comfort::ComfortMode;
use crate::dataset::{stats_tables, Splits};
use crate::policy::Variant;
use crate::sim::{End, Episode};
use crate::stats::metrics::METRICS;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// One roll-out's outcome and statistics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RouteResult {
    pub source: String,
    pub style: String,
    pub driver_id: String,
    pub split: String,
    pub route_id: String,
    pub scenario_type: String,
    pub end: End,
    pub route_completion: f64,
    pub driving_score: f64,
    pub success: bool,
    pub metrics: BTreeMap<String, Option<f64>>,
    /// Whether the roll-out landed in its driver's cluster (with clusters).
    pub aligned: Option<bool>,
}

/// The results of one source from its episodes, its stats folder (the paper's metrics per
/// roll-out, Comfort as `mode` says) and its scored roll-outs.
#[allow(clippy::too_many_arguments)]
pub fn route_results(
    source: &str,
    style: EvalStyle,
    stats: &Path,
    mode: ComfortMode,
    eps: &[(Episode, Vec<usize>)],
    routes: &[Replayed],
    splits: &Splits,
    assigned: &[Assigned],
) -> Result<Vec<RouteResult>, EvalError> {
    let columns: Vec<&str> = METRICS.iter().map(|m| m.route_column(mode)).collect();
    let by_key: BTreeMap<(String, String), BTreeMap<String, Option<f64>>> = stats_tables::route_values(stats, &columns)?
        .into_iter()
        .map(|(k, v)| (k, METRICS.iter().zip(v).map(|(m, x)| (m.key.to_string(), x.filter(|x| x.is_finite()))).collect()))
        .collect();
    let hits: BTreeMap<(&str, &str), bool> = assigned.iter().map(|a| ((a.driver_id.as_str(), a.route_id.as_str()), a.hit())).collect();
    Ok(eps
        .iter()
        .zip(routes)
        .map(|((e, _), rp)| RouteResult {
            source: source.into(),
            style: style_name(style).into(),
            driver_id: e.driver.clone(),
            split: splits.label(&e.driver).into(),
            route_id: e.route.clone(),
            scenario_type: rp.scenario_type.clone(),
            end: e.end,
            route_completion: e.route_completion,
            driving_score: e.driving_score,
            success: e.success,
            metrics: by_key.get(&(e.driver.clone(), e.route.clone())).cloned().unwrap_or_default(),
            aligned: hits.get(&(e.driver.as_str(), e.route.as_str())).copied(),
        })
        .collect())
}

/// Mean of the finite values (None when there are none).
fn mean(v: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v.flatten().filter(|x| x.is_finite()) {
        s += x;
        n += 1;
    }
    (n > 0).then(|| s / n as f64)
}

/// Means of a group of roll-outs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub episodes: usize,
    /// Mean Driving Score, 0–100.
    pub driving_score: Option<f64>,
    /// Share of successful routes, %.
    pub success_rate_pct: Option<f64>,
    pub route_completion_pct: Option<f64>,
    pub collisions: usize,
    pub metrics: BTreeMap<String, Option<f64>>,
    /// Share of roll-outs in their driver's cluster (a mean over roll-outs; Table 3 weighs
    /// drivers equally).
    pub aligned_share: Option<f64>,
}

fn summary(rs: &[&RouteResult]) -> Summary {
    Summary {
        episodes: rs.len(),
        driving_score: mean(rs.iter().map(|r| Some(100.0 * r.driving_score))),
        success_rate_pct: mean(rs.iter().map(|r| Some(if r.success { 100.0 } else { 0.0 }))),
        route_completion_pct: mean(rs.iter().map(|r| Some(100.0 * r.route_completion))),
        collisions: rs.iter().filter(|r| r.end == End::Collision).count(),
        // Travel time only means something for a route driven to its end.
        metrics: METRICS
            .iter()
            .map(|m| m.key)
            .map(|k| {
                (
                    k.to_string(),
                    mean(rs.iter().filter(|r| k != "travel_time_s" || r.end == End::Completed).map(|r| r.metrics.get(k).copied().flatten())),
                )
            })
            .collect(),
        aligned_share: mean(rs.iter().map(|r| r.aligned.map(|a| if a { 1.0 } else { 0.0 }))),
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table2Row {
    pub source: String,
    /// The paper's name of the method.
    pub method: String,
    pub style: String,
    pub summary: Summary,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table1Row {
    pub driver_id: String,
    pub split: String,
    pub scenario_type: String,
    /// Per style (`none` first): the means over the driver's test routes of this type.
    pub by_style: BTreeMap<String, Summary>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table3Row {
    pub driver_id: String,
    pub split: String,
    /// AS per source (style none).
    pub scores: BTreeMap<String, Option<f64>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table3 {
    /// Sources, in column order.
    pub columns: Vec<String>,
    pub rows: Vec<Table3Row>,
    /// Means over drivers (each weighted equally), per source.
    pub id_mean: BTreeMap<String, Option<f64>>,
    pub ood_mean: BTreeMap<String, Option<f64>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tables {
    /// The source of Table 1 (`dmw` when evaluated).
    pub table1_variant: Option<String>,
    pub table1: Vec<Table1Row>,
    pub table2: Vec<Table2Row>,
    pub table3: Option<Table3>,
    /// The Alignment Score summaries at the chosen k and each alternative k: every scored
    /// source, the best constant and the profile bound (filled by the evaluation).
    #[serde(default)]
    pub alignment: Vec<crate::align::references::AlignAtK>,
}

/// The paper's name of a source's method.
pub fn method_name(source: &str) -> String {
    let v = source.split('/').next().unwrap_or(source);
    match v {
        HUMAN => "Human (logged controls)".into(),
        super::EXPERT => "Expert (PDM-Lite-like)".into(),
        super::OWN_MODEL => "Own style model".into(),
        super::BASE => "Base alone (identity residual)".into(),
        "dmw" => "DMW".into(),
        "vanilla" => "DMW-Vanilla".into(),
        "no-profile" => "No profile (SimLingo-like)".into(),
        "style-label" => "StyleDrive-like".into(),
        "pref-vector" => "MORL-PD-like".into(),
        other => other.into(),
    }
}

pub fn build(results: &[RouteResult], sources: &[SourceRun]) -> Tables {
    let of = |src: &str| -> Vec<&RouteResult> { results.iter().filter(|r| r.source == src).collect() };
    let table2 = sources
        .iter()
        .map(|s| Table2Row { source: s.source.clone(), method: method_name(&s.source), style: s.style.clone(), summary: summary(&of(&s.source)) })
        .collect();

    let primary = [Variant::Dmw, Variant::Vanilla, Variant::StyleLabel]
        .into_iter()
        .find(|v| sources.iter().any(|s| s.variant == Some(*v)))
        .or_else(|| sources.iter().find_map(|s| s.variant));
    let mut table1 = Vec::new();
    if let Some(v) = primary {
        let mut groups: BTreeMap<(String, String), (String, BTreeMap<String, Vec<&RouteResult>>)> = BTreeMap::new();
        for r in results.iter().filter(|r| r.source.split('/').next() == Some(v.as_str())) {
            let g = groups.entry((r.driver_id.clone(), r.scenario_type.clone())).or_insert_with(|| (r.split.clone(), BTreeMap::new()));
            g.1.entry(r.style.clone()).or_default().push(r);
        }
        table1 = groups
            .into_iter()
            .map(|((d, t), (split, by))| Table1Row {
                driver_id: d,
                split,
                scenario_type: t,
                by_style: by.into_iter().map(|(s, rs)| (s, summary(&rs))).collect(),
            })
            .collect();
    }

    let scored: Vec<&SourceRun> = sources.iter().filter(|s| s.style == "none").filter(|s| s.alignment.is_some()).collect();
    let table3 = (!scored.is_empty()).then(|| {
        let columns: Vec<String> = scored.iter().map(|s| s.source.clone()).collect();
        let mut rows: BTreeMap<String, Table3Row> = BTreeMap::new();
        for s in &scored {
            for d in &s.alignment.as_ref().map_or(&Vec::new(), |a| &a.drivers).clone() {
                let row = rows.entry(d.driver_id.clone()).or_insert_with(|| Table3Row {
                    driver_id: d.driver_id.clone(),
                    split: d.split.clone(),
                    scores: columns.iter().map(|c| (c.clone(), None)).collect(),
                });
                row.scores.insert(s.source.clone(), Some(d.score));
            }
        }
        let group = |split: &str| {
            scored
                .iter()
                .map(|s| (s.source.clone(), s.alignment.as_ref().and_then(|a| if split == "id" { a.id.score } else { a.ood.score })))
                .collect()
        };
        Table3 { id_mean: group("id"), ood_mean: group("ood"), columns, rows: rows.into_values().collect() }
    });
    Tables { table1_variant: primary.map(|v| v.as_str().to_string()), table1, table2, table3, alignment: Vec::new() }
}
