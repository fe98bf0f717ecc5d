//! `pdd align-score`: the paper's Alignment Score of roll-outs. Each roll-out (a log of a
//! policy conditioned on driver m's profile on a test route, tagged with m as driver_id)
//! gets the behaviour features of `pdd cluster` from the same code, goes through the saved
//! scaler and is assigned its nearest centroid ([`score`]). Every report also scores the
//! human replay (each driver's own test-route logs: the ceiling the features allow) and
//! gives the chance level. Writes align_score.json, .md and .html ([`report`]).

pub mod report;
pub mod score;

use crate::artifact::Splits;
use crate::cluster::features::{behaviour_features, normalize_by_route};
use crate::cluster::{ClusterError, Clusters};
use crate::convert::{self, ConvertParams, SourceKind};
use crate::staging::Staging;
use crate::stats::scan::Dataset;
use score::{Assigned, SourceScore};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AlignParams {
    /// `pdd cluster`'s output folder.
    pub clusters: PathBuf,
    /// Roll-outs: a converted dataset, or a raw folder converted first (`rollout_source`).
    /// Without it only the human replay is scored.
    pub rollouts: Option<PathBuf>,
    pub rollout_source: SourceKind,
    /// Name of the roll-outs in the report. Default `policy`.
    pub rollout_name: String,
    /// The dataset of the human replay. Default: the one the clusters were made from.
    pub dataset: Option<PathBuf>,
    /// EVAL_DIR of `pdd policy eval`: also score each variant's roll-outs without an
    /// instruction (its converted `rollouts/VARIANT/none/dataset`).
    pub policy_eval: Option<PathBuf>,
    pub out: PathBuf,
    pub force: bool,
}

impl Default for AlignParams {
    fn default() -> Self {
        AlignParams {
            clusters: PathBuf::from("pdd-clusters"),
            rollouts: None,
            rollout_source: SourceKind::PddRaw,
            rollout_name: "policy".into(),
            dataset: None,
            policy_eval: None,
            out: PathBuf::from("pdd-align"),
            force: false,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum AlignError {
    #[error(transparent)]
    Cluster(#[from] ClusterError),
    #[error(transparent)]
    Artifact(#[from] crate::artifact::ArtifactError),
    #[error(transparent)]
    Dataset(#[from] crate::stats::StatsError),
    #[error("converting the roll-outs: {0}")]
    Convert(#[from] convert::ConvertError),
    #[error(transparent)]
    Output(#[from] crate::staging::OutputError),
    #[error("{0}")]
    Json(#[from] serde_json::Error),
}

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
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> crate::staging::OutputError {
    crate::staging::io_at(path)
}

pub fn run(p: &AlignParams) -> Result<AlignReport, AlignError> {
    if p.out.exists() && !p.force {
        return Err(crate::staging::OutputError::Exists(p.out.clone()).into());
    }
    let clusters = Clusters::read(&p.clusters)?;
    let splits = Splits::read(Path::new(&clusters.splits))?;
    let staging = Staging::begin(&p.out).map_err(io(&p.out))?;

    let human_ds = Dataset::open(p.dataset.as_deref().unwrap_or(Path::new(&clusters.dataset)))?;
    let (human, rows) = score_dataset(&human_ds, "human replay", &clusters, &splits, Some(&splits.test_routes))?;
    let mut sources = vec![human];
    let mut all_rows = BTreeMap::from([("human replay".to_string(), rows)]);

    if let Some(r) = &p.rollouts {
        let root = if r.join("manifest.json").exists() {
            r.clone()
        } else {
            let out = staging.tmp.join("rollouts-dataset");
            let cp = ConvertParams { raw: r.clone(), out: out.clone(), source: p.rollout_source, ..ConvertParams::default() };
            convert::run(&cp, &indicatif::ProgressBar::hidden())?;
            out
        };
        let (scored, rows) = score_dataset(&Dataset::open(&root)?, &p.rollout_name, &clusters, &splits, None)?;
        sources.push(scored);
        all_rows.insert(p.rollout_name.clone(), rows);
    }

    if let Some(eval) = &p.policy_eval {
        let path = eval.join("eval.json");
        let r: crate::policy::eval::EvalReport = serde_json::from_slice(&std::fs::read(&path).map_err(io(&path))?)?;
        for s in r.sources.iter().filter(|s| s.style == "none" && s.variant.is_some()) {
            let ds = Dataset::open(&crate::policy::eval::source_dir(eval, &s.source).join("dataset"))?;
            let name = s.variant.map_or(s.source.clone(), |v| v.as_str().to_string());
            let (scored, rows) = score_dataset(&ds, &name, &clusters, &splits, None)?;
            sources.push(scored);
            all_rows.insert(name, rows);
        }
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
    };
    let write = |name: &str, bytes: &[u8]| std::fs::write(staging.tmp.join(name), bytes).map_err(io(&staging.tmp));
    write("align_score.json", &serde_json::to_vec_pretty(&report)?)?;
    write("align_score.md", report::markdown(&report).as_bytes())?;
    write("align_score.html", report::html(&report).as_bytes())?;
    staging.finish().map_err(io(&p.out))?;
    Ok(report)
}

/// The Alignment Score of the recordings of `ds` (restricted to `routes`) as source `name`,
/// and each scored recording.
pub fn score_dataset(
    ds: &Dataset,
    name: &str,
    clusters: &Clusters,
    splits: &Splits,
    routes: Option<&[String]>,
) -> Result<(SourceScore, Vec<Assigned>), AlignError> {
    let (rows, excluded) = assign(ds, clusters, splits, routes)?;
    let split_of = |d: &str| if splits.is_ood(d) { "ood".to_string() } else { "id".to_string() };
    Ok((score::score(name, &rows, &split_of, excluded), rows))
}

/// Features and nearest centroid of every (driver, route) of `ds` (restricted to `routes`);
/// roll-outs of drivers without a cluster, or on routes that are not test routes, are left
/// out with a note.
fn assign(ds: &Dataset, clusters: &Clusters, splits: &Splits, routes: Option<&[String]>) -> Result<(Vec<Assigned>, Vec<String>), AlignError> {
    let mut table = behaviour_features(ds, routes, &["driver_id", "route_id"], &clusters.features)?;
    if let Some(refs) = &clusters.route_reference {
        normalize_by_route(&mut table, refs);
    }
    let type_of: BTreeMap<&str, &str> =
        splits.test_routes_by_type.iter().flat_map(|(t, rs)| rs.iter().map(move |r| (r.as_str(), t.as_str()))).collect();
    let assigned = clusters.assign(&table.values);
    let (mut rows, mut excluded) = (Vec::new(), Vec::new());
    for (key, (cluster, distance)) in table.keys.iter().zip(assigned) {
        let (d, r) = (&key[0], &key[1]);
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
        });
    }
    Ok((rows, excluded))
}
