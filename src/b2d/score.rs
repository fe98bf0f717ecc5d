//! Bench2Drive leaderboard scores from a result file (`_checkpoint.records`), computed as
//! Bench2Drive's own tools do:
//! - Driving Score = Σ score_composed / number of benchmark routes (220 by default, so a
//!   missing route counts as 0);
//! - Success Rate = routes with status Completed or Perfect and no infraction other than
//!   `min_speed_infractions`, over the number of benchmark routes;
//! - Efficiency = per route, the mean of the "Average speed is X% of the surrounding
//!   traffic's one" percentages (values above 1000 dropped), then the mean over the routes
//!   that have any;
//! - per-ability success rates from the scenario of each record (`scenario_name` without its
//!   `_N` suffix). Traffic_Signs also needs the junction position on the CARLA map, which a
//!   result file does not hold: it is not computed.

use super::abilities::{abilities_of, Ability};
use super::B2dError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Routes of the Bench2Drive-220 benchmark.
pub const BENCH2DRIVE_ROUTES: usize = 220;
/// Efficiency percentages above this are dropped (as Bench2Drive does).
pub const MAX_EFFICIENCY_PCT: f64 = 1000.0;
const MIN_SPEED_KEY: &str = "min_speed_infractions";

#[derive(Debug, Clone, Deserialize)]
struct ResultFile {
    #[serde(rename = "_checkpoint")]
    checkpoint: Checkpoint,
}

#[derive(Debug, Clone, Deserialize)]
struct Checkpoint {
    records: Vec<RouteRecord>,
}

/// One route's leaderboard record (only the fields the scores use).
#[derive(Debug, Clone, Deserialize)]
pub struct RouteRecord {
    pub route_id: String,
    #[serde(default)]
    pub scenario_name: Option<String>,
    pub status: String,
    pub infractions: BTreeMap<String, Vec<String>>,
    pub scores: RouteScores,
}

#[derive(Debug, Clone, Deserialize)]
pub struct RouteScores {
    pub score_composed: f64,
    pub score_route: f64,
    pub score_penalty: f64,
}

/// Success rate of one ability.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AbilityScore {
    pub ability: String,
    pub routes: usize,
    pub successes: usize,
    /// `None` when no route of the ability is in the file, or (Traffic_Signs) when the
    /// score needs the CARLA map.
    pub success_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct B2dScores {
    pub source: String,
    pub benchmark_routes: usize,
    pub records: usize,
    pub driving_score: f64,
    pub success_rate: f64,
    pub successes: usize,
    /// `None` when no route has a min-speed record.
    pub efficiency_pct: Option<f64>,
    pub efficiency_routes: usize,
    pub abilities: Vec<AbilityScore>,
    /// Records whose scenario is in none of Bench2Drive's ability lists.
    pub unknown_scenarios: Vec<String>,
}

/// Whether a record counts as a success.
pub fn is_success(r: &RouteRecord) -> bool {
    matches!(r.status.as_str(), "Completed" | "Perfect") && r.infractions.iter().all(|(k, v)| k == MIN_SPEED_KEY || v.is_empty())
}

/// The mean of a record's efficiency percentages; `None` when it has none under the cap.
pub fn route_efficiency_pct(r: &RouteRecord) -> Result<Option<f64>, B2dError> {
    let Some(msgs) = r.infractions.get(MIN_SPEED_KEY) else { return Ok(None) };
    let mut vals = Vec::new();
    for m in msgs {
        let pct = parse_percentage(m).ok_or_else(|| B2dError::Field {
            route: r.route_id.clone(),
            field: MIN_SPEED_KEY.into(),
            reason: format!("no percentage in {m:?}"),
        })?;
        if pct <= MAX_EFFICIENCY_PCT {
            vals.push(pct);
        }
    }
    Ok((!vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64))
}

/// The first "<number>%" in a message, as Bench2Drive's regular expression finds it.
fn parse_percentage(msg: &str) -> Option<f64> {
    let pct = msg.find('%')?;
    let head = &msg[..pct];
    let start = head.rfind(|c: char| !(c.is_ascii_digit() || c == '.')).map_or(0, |i| i + 1);
    head[start..].parse().ok()
}

/// The scenario type of a record: `scenario_name` without its trailing `_<digits>`.
pub fn scenario_type(name: &str) -> &str {
    match name.rsplit_once('_') {
        Some((head, tail)) if !tail.is_empty() && tail.bytes().all(|b| b.is_ascii_digit()) => head,
        _ => name,
    }
}

/// Reads and scores a result file.
pub fn score_file(path: &Path, benchmark_routes: usize) -> Result<B2dScores, B2dError> {
    if !path.is_file() {
        let what = if path.exists() { "is a folder" } else { "does not exist" };
        return Err(B2dError::NotAResultFile { path: path.to_path_buf(), what });
    }
    let bytes = std::fs::read(path).map_err(|e| B2dError::Io { path: path.to_path_buf(), source: e })?;
    let mut de = serde_json::Deserializer::from_slice(&bytes);
    let file: ResultFile = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let reason = e.inner().to_string();
        let reason = if reason.contains("missing field `_checkpoint`") {
            "not a Bench2Drive / CARLA leaderboard result file (it has no `_checkpoint` with the route records)".to_string()
        } else {
            reason
        };
        B2dError::Parse { path: path.to_path_buf(), field: e.path().to_string(), reason }
    })?;
    score_records(&file.checkpoint.records, benchmark_routes, &path.display().to_string())
}

pub fn score_records(records: &[RouteRecord], benchmark_routes: usize, source: &str) -> Result<B2dScores, B2dError> {
    if benchmark_routes == 0 {
        return Err(B2dError::Params("the number of benchmark routes must be positive".into()));
    }
    if records.len() > benchmark_routes {
        return Err(B2dError::Params(format!("{} records but only {benchmark_routes} benchmark routes (--routes)", records.len())));
    }
    let mut seen = std::collections::BTreeSet::new();
    for r in records {
        if !seen.insert(r.route_id.as_str()) {
            return Err(B2dError::Field {
                route: r.route_id.clone(),
                field: "route_id".into(),
                reason: "route recorded twice; merge the checkpoints first".into(),
            });
        }
    }
    let successes = records.iter().filter(|r| is_success(r)).count();
    let driving_score = records.iter().map(|r| r.scores.score_composed).sum::<f64>() / benchmark_routes as f64;
    let mut effs = Vec::new();
    for r in records {
        if let Some(e) = route_efficiency_pct(r)? {
            effs.push(e);
        }
    }
    let efficiency_pct = (!effs.is_empty()).then(|| effs.iter().sum::<f64>() / effs.len() as f64);

    let mut per: BTreeMap<Ability, (usize, usize)> = Ability::ALL.iter().map(|&a| (a, (0, 0))).collect();
    let mut unknown = Vec::new();
    for r in records {
        let name = r.scenario_name.as_deref().map(scenario_type).unwrap_or("");
        let abilities = abilities_of(name);
        if abilities.is_empty() {
            unknown.push(r.route_id.clone());
        }
        for a in abilities {
            let e = per.get_mut(&a).expect("every ability is in the table");
            e.0 += 1;
            e.1 += usize::from(is_success(r));
        }
    }
    let abilities = per
        .into_iter()
        .map(|(a, (n, ok))| {
            if a == Ability::TrafficSigns {
                AbilityScore {
                    ability: a.as_str().into(),
                    routes: n,
                    successes: ok,
                    success_rate: None,
                    note: Some("needs the junction position on the CARLA map; not computed from a result file".into()),
                }
            } else {
                AbilityScore { ability: a.as_str().into(), routes: n, successes: ok, success_rate: (n > 0).then(|| ok as f64 / n as f64), note: None }
            }
        })
        .collect();
    Ok(B2dScores {
        source: source.into(),
        benchmark_routes,
        records: records.len(),
        driving_score,
        success_rate: successes as f64 / benchmark_routes as f64,
        successes,
        efficiency_pct,
        efficiency_routes: effs.len(),
        abilities,
        unknown_scenarios: unknown,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentages_and_scenario_types_parse() {
        assert_eq!(parse_percentage("Average speed is 346.09% of the surrounding traffic's one"), Some(346.09));
        assert_eq!(parse_percentage("Average speed is 7% of it"), Some(7.0));
        assert_eq!(parse_percentage("no number"), None);
        assert_eq!(scenario_type("SignalizedJunctionRightTurn_1"), "SignalizedJunctionRightTurn");
        assert_eq!(scenario_type("T_Junction_12"), "T_Junction");
        assert_eq!(scenario_type("T_Junction"), "T_Junction");
    }
}
