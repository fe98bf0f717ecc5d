//! `pdd align-score`: the paper's Alignment Score of roll-outs. Each roll-out (a log of a
//! policy conditioned on driver m's profile on a test route, tagged with m as driver_id)
//! gets the behaviour features of `pdd cluster` from the same code, goes through the saved
//! scaler and is assigned its nearest centroid ([`score`]). Every report also scores the
//! human logs (each driver's own test-route logs as recorded: the ceiling the features
//! allow; not `pdd policy eval`'s human replay, which drives the logged controls again in the
//! simulator) and
//! gives the chance level, the cluster-balanced AS and the references a method is read
//! against (the best constant, the profile bound: [`references`]), at the chosen k and at
//! each alternative k of the clusters. It scores the datasets it is given: a roll-out folder
//! (`rollouts`, converted first when raw) and any converted roll-out datasets (`scored`,
//! which the pipeline and `pdd align-score --policy-eval` fill with `pdd policy eval`'s).
//! Writes align_score.json, .md and .html ([`report`]).

pub mod error;
pub mod params;
pub mod profile_bound;
pub mod references;
pub mod report;
pub mod score;

pub use error::AlignError;
pub use params::{AlignConfig, AlignParams, NamedDataset};

/// The source name of the dataset's own test-route logs, scored as recorded.
pub const HUMAN_LOGS: &str = "human logs";

use crate::cluster::features::{behaviour_features, normalize_by_route};
use crate::cluster::Clusters;
use crate::convert::{self, ConvertParams};
use crate::dataset::{Dataset, Splits};
use crate::error::io_at;
use crate::staging::{Resume, Staging};
use references::AlignAtK;
use score::{Assigned, SourceScore};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlignReport {
    pub clusters: String,
    pub splits: String,
    pub k: usize,
    pub features: Vec<String>,
    /// Expected score when a roll-out's cluster is drawn with the cluster sizes' frequencies.
    pub chance_by_size: f64,
    /// Expected score when it is drawn uniformly from the k clusters.
    pub chance_uniform: f64,
    pub sources: Vec<SourceScore>,
    pub rollouts: BTreeMap<String, Vec<Assigned>>,
    /// Summaries at the chosen k (first) and at each alternative k, with the references.
    pub at_k: Vec<AlignAtK>,
}

pub fn run(p: &AlignParams, progress: &indicatif::ProgressBar) -> Result<AlignReport, AlignError> {
    crate::staging::refuse_existing(&p.out, p.force)?;
    let clusters = Clusters::read(&p.clusters)?;
    let splits = Splits::read(Path::new(&clusters.splits))?;
    let staging = Staging::start(&p.out, p.force, Resume::No)?;

    progress.set_message("scoring the human logs");
    let views = clusters.views();
    let human_ds = Dataset::open(p.dataset.as_deref().unwrap_or(Path::new(&clusters.dataset)))?;
    let no_flags = |_: &str, _: &str| false;
    let human = score_dataset(&human_ds, HUMAN_LOGS, &views, &splits, Some(&splits.test_routes), &no_flags)?;
    let mut named: Vec<NamedDataset> = Vec::new();
    if let Some(r) = &p.config.rollouts {
        let root = if r.join("manifest.json").exists() {
            r.clone()
        } else {
            let out = staging.tmp.join("rollouts-dataset");
            let config = convert::ConvertConfig { source: p.config.rollout_source, ..convert::ConvertConfig::default() };
            let relocation = Some((staging.tmp.clone(), p.out.clone()));
            let cp = ConvertParams { raw: r.clone(), out: out.clone(), config, relocation, ..ConvertParams::default() };
            convert::run(&cp, &indicatif::ProgressBar::hidden())?;
            out
        };
        named.push(NamedDataset { name: p.config.rollout_name.clone(), dataset: root });
    }
    named.extend(p.scored.iter().cloned());
    // Per source, its score at every view.
    let mut scored = vec![human];
    for n in &named {
        progress.set_message(format!("scoring {}", n.name));
        scored.push(score_dataset(&Dataset::open(&n.dataset)?, &n.name, &views, &splits, None, &no_flags)?);
    }
    let answers = human_ds.answers()?;
    let at_k = views
        .iter()
        .enumerate()
        .map(|(v, view)| {
            let refs = references::references(view, &splits, &scored[0][v].1, Some(&answers), None);
            AlignAtK::new(view, &scored.iter().map(|s| &s[v].0).collect::<Vec<_>>(), refs)
        })
        .collect();
    let names: Vec<String> = std::iter::once(HUMAN_LOGS.to_string()).chain(named.iter().map(|n| n.name.clone())).collect();
    let mut all_rows = BTreeMap::new();
    let mut sources = Vec::new();
    for (name, mut s) in names.into_iter().zip(scored) {
        let (score, rows) = s.swap_remove(0);
        sources.push(score);
        all_rows.insert(name, rows);
    }

    let report = AlignReport {
        clusters: p.clusters.display().to_string(),
        splits: clusters.splits.clone(),
        k: clusters.k,
        features: clusters.features.clone(),
        chance_by_size: score::chance_by_size(&clusters.cluster_sizes),
        chance_uniform: 1.0 / clusters.k as f64,
        sources,
        rollouts: all_rows,
        at_k,
    };
    let write = |name: &str, bytes: &[u8]| std::fs::write(staging.tmp.join(name), bytes).map_err(io_at(&staging.tmp));
    crate::files::write_json(&staging.tmp.join("align_score.json"), &report)?;
    write("align_score.md", report::markdown(&report).as_bytes())?;
    write("align_score.html", report::html(&report).as_bytes())?;
    staging.finish()?;
    Ok(report)
}

/// The Alignment Score of the recordings of `ds` (restricted to `routes`) as source `name`
/// at each of `views` (one clustering's fits, [`Clusters::views`]: the same features), and
/// each scored recording; `collided` flags the roll-outs that ended in a collision.
pub fn score_dataset(
    ds: &Dataset,
    name: &str,
    views: &[Clusters],
    splits: &Splits,
    routes: Option<&[String]>,
    collided: &dyn Fn(&str, &str) -> bool,
) -> Result<Vec<(SourceScore, Vec<Assigned>)>, AlignError> {
    let Some(first) = views.first() else { return Ok(Vec::new()) };
    let mut table = behaviour_features(ds, routes, &["driver_id", "route_id"], &first.features)?;
    if let Some(refs) = &first.route_reference {
        normalize_by_route(&mut table, refs);
    }
    let split_of = |d: &str| splits.label(d).to_string();
    let unknown = ds.unknown_scenarios()?;
    Ok(views
        .iter()
        .map(|v| {
            let (mut rows, excluded) = assign(&table, v, splits, &unknown);
            for r in &mut rows {
                r.collided = collided(&r.driver_id, &r.route_id);
            }
            (score::score(name, &rows, &split_of, excluded), rows)
        })
        .collect())
}

/// The nearest centroid of every (driver, route) row of the (route-normalized) feature table;
/// roll-outs of drivers without a cluster, of an unknown scenario (`unknown`), or on routes
/// that are not test routes, are left out with a note.
fn assign(
    table: &crate::cluster::features::FeatureTable,
    clusters: &Clusters,
    splits: &Splits,
    unknown: &std::collections::BTreeSet<(String, String)>,
) -> (Vec<Assigned>, Vec<String>) {
    let type_of = splits.test_route_types();
    let assigned = clusters.assign(&table.values);
    let (mut rows, mut excluded) = (Vec::new(), Vec::new());
    for (key, (cluster, distance)) in table.keys.iter().zip(assigned) {
        let (d, r) = (&key[0], &key[1]);
        if unknown.contains(&(d.clone(), r.clone())) {
            excluded.push(format!(
                "{d}/{r}: its scenario is unknown (a run without route.json whose name names none): convert it with --scenario NAME or --routes FILE.xml"
            ));
            continue;
        }
        let Some(own) = clusters.cluster_of(d) else {
            excluded.push(format!("{d}/{r}: driver {d} has no cluster"));
            continue;
        };
        if clusters.route_reference.as_ref().is_some_and(|refs| !refs.contains_key(r)) {
            excluded.push(format!("{d}/{r}: no human reference for route {r}"));
            continue;
        }
        let Some(t) = type_of.get(r.as_str()) else {
            excluded.push(format!("{d}/{r}: {r} is not a test route of the split"));
            continue;
        };
        rows.push(Assigned {
            driver_id: d.clone(),
            route_id: r.clone(),
            scenario_type: t.to_string(),
            own_cluster: own,
            assigned_cluster: cluster,
            distance,
            collided: false,
        });
    }
    (rows, excluded)
}
