//! What a method's Alignment Score is read against, made from the human logs of the test
//! routes (each (driver, route) log already assigned its cluster):
//! - the **best constant reference**: every driver's roll-outs replaced by one fixed driver's
//!   logged drives (a policy that ignores the profile and drives like that driver
//!   everywhere); every driver is tried and the one with the highest AS over all drivers is
//!   reported. Its cluster-balanced AS is 1/k whatever the driver.
//! - the **profile bound**: each driver given the logged drives of the most central driver
//!   (nearest its centroid, the driver itself excluded) of the cluster its questionnaire
//!   predicts, leave-one-driver-out ([`super::profile_bound`]): what a policy that reads
//!   only the profile can reach through the clusters.
//! Also the one-line summaries of a scored source ([`AsRow`]) the reports' tables show.

use super::profile_bound;
use super::score::{self, Assigned, SourceScore};
use crate::cluster::Clusters;
use crate::dataset::tables::Answers;
use crate::dataset::Splits;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Name of the best constant reference's source.
pub const CONSTANT: &str = "best constant";
/// Name of the profile bound's source.
pub const PROFILE_BOUND: &str = "profile bound";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct References {
    /// The driver whose drives make the best constant, and its score.
    pub constant_driver: Option<String>,
    pub constant: Option<SourceScore>,
    /// Leave-one-driver-out accuracy of the questionnaire's cluster prediction, the share of
    /// the largest cluster (what predicting it for everyone scores), and the number of
    /// encoded answer columns.
    pub profile_accuracy: Option<f64>,
    pub majority_share: Option<f64>,
    pub answer_columns: usize,
    /// Per driver: (predicted cluster, driver whose drives it was given).
    pub profile_reference: BTreeMap<String, (usize, String)>,
    pub profile_bound: Option<SourceScore>,
}

/// `target`'s roll-outs made of `by`'s logged drives.
fn given<'a>(target: &str, own: usize, by: &'a [&'a Assigned]) -> impl Iterator<Item = Assigned> + 'a {
    let target = target.to_string();
    by.iter().map(move |r| Assigned { driver_id: target.clone(), own_cluster: own, collided: false, ..(*r).clone() })
}

/// The references at `clusters`' k from the human logs' scored rows and the questionnaire
/// answers (none: no profile bound), for the drivers `only` names (default: every clustered
/// driver; the classifier always learns from all of them).
pub fn references(clusters: &Clusters, splits: &Splits, human: &[Assigned], answers: Option<&Answers>, only: Option<&[String]>) -> References {
    let split_of = |d: &str| splits.label(d).to_string();
    let mut by_driver: BTreeMap<&str, Vec<&Assigned>> = BTreeMap::new();
    for r in human {
        by_driver.entry(r.driver_id.as_str()).or_default().push(r);
    }
    let targets: Vec<(&str, usize)> = clusters.drivers.iter().map(|d| (d.driver_id.as_str(), d.cluster)).collect();
    let wanted = |m: &str| only.is_none_or(|o| o.iter().any(|d| d == m));

    let mut best: Option<(f64, String, SourceScore)> = None;
    for (c, rows) in &by_driver {
        let all: Vec<Assigned> = targets.iter().filter(|t| wanted(t.0)).flat_map(|&(m, own)| given(m, own, rows)).collect();
        let s = score::score(CONSTANT, &all, &split_of, Vec::new());
        let overall = s.drivers.iter().map(|d| d.score).sum::<f64>() / s.drivers.len().max(1) as f64;
        if best.as_ref().is_none_or(|b| overall > b.0) {
            best = Some((overall, c.to_string(), s));
        }
    }
    let (constant_driver, constant) = best.map_or((None, None), |(_, d, s)| (Some(d), Some(s)));

    let mut out = References {
        constant_driver,
        constant,
        profile_accuracy: None,
        majority_share: None,
        answer_columns: 0,
        profile_reference: BTreeMap::new(),
        profile_bound: None,
    };
    let Some(answers) = answers else { return out };
    let drivers: Vec<String> = targets.iter().map(|t| t.0.to_string()).collect();
    let labels: Vec<usize> = targets.iter().map(|t| t.1).collect();
    let (x, names) = profile_bound::encode(answers, &drivers);
    if names.is_empty() || drivers.len() < 3 {
        return out;
    }
    let predicted = profile_bound::leave_one_out(&x, &labels, clusters.k);
    let n = drivers.len() as f64;
    out.answer_columns = names.len();
    out.profile_accuracy = Some(predicted.iter().zip(&labels).filter(|(a, b)| a == b).count() as f64 / n);
    out.majority_share = clusters.cluster_sizes.iter().max().map(|&m| m as f64 / n);
    let (mut rows, mut excluded) = (Vec::new(), Vec::new());
    for (i, &(m, own)) in targets.iter().enumerate().filter(|(_, t)| wanted(t.0)) {
        let central = clusters
            .drivers
            .iter()
            .filter(|d| d.cluster == predicted[i] && d.driver_id != m && by_driver.contains_key(d.driver_id.as_str()))
            .min_by(|a, b| a.distance.total_cmp(&b.distance));
        let Some(central) = central else {
            excluded.push(format!("{m}: no other driver with logged test routes in predicted cluster {}", predicted[i]));
            continue;
        };
        out.profile_reference.insert(m.to_string(), (predicted[i], central.driver_id.clone()));
        rows.extend(given(m, own, &by_driver[central.driver_id.as_str()]));
    }
    out.profile_bound = Some(score::score(PROFILE_BOUND, &rows, &split_of, excluded));
    out
}

/// One scored source in a line: the paper's AS, the cluster-balanced AS and both without the
/// roll-outs that ended in a collision, in and out of distribution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AsRow {
    pub source: String,
    pub id: Option<f64>,
    pub ood: Option<f64>,
    pub balanced_id: Option<f64>,
    pub balanced_ood: Option<f64>,
    pub id_without_collisions: Option<f64>,
    pub ood_without_collisions: Option<f64>,
    pub balanced_id_without_collisions: Option<f64>,
    pub balanced_ood_without_collisions: Option<f64>,
    pub rollouts: usize,
    pub collided: usize,
}

impl AsRow {
    pub fn of(s: &SourceScore) -> AsRow {
        AsRow {
            source: s.source.clone(),
            id: s.id.score,
            ood: s.ood.score,
            balanced_id: s.id.balanced,
            balanced_ood: s.ood.balanced,
            id_without_collisions: s.id.without_collisions,
            ood_without_collisions: s.ood.without_collisions,
            balanced_id_without_collisions: s.id.balanced_without_collisions,
            balanced_ood_without_collisions: s.ood.balanced_without_collisions,
            rollouts: s.drivers.iter().map(|d| d.rollouts).sum(),
            collided: s.drivers.iter().map(|d| d.collided).sum(),
        }
    }
}

/// The Alignment Score at one k: chance, each source's summary, the references.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlignAtK {
    pub k: usize,
    /// How k was chosen (`silhouette` or `fixed`; the alternatives are `fixed`).
    pub k_method: String,
    pub chance_by_size: f64,
    pub chance_uniform: f64,
    pub rows: Vec<AsRow>,
    pub references: References,
}

impl AlignAtK {
    /// The sources' rows, then the best constant's and the profile bound's.
    pub fn new(clusters: &Clusters, sources: &[&SourceScore], references: References) -> AlignAtK {
        let mut rows: Vec<AsRow> = sources.iter().map(|s| AsRow::of(s)).collect();
        if let (Some(c), Some(d)) = (&references.constant, &references.constant_driver) {
            rows.push(AsRow { source: format!("{CONSTANT} ({d})"), ..AsRow::of(c) });
        }
        rows.extend(references.profile_bound.as_ref().map(AsRow::of));
        AlignAtK {
            k: clusters.k,
            k_method: clusters.k_selection.method.clone(),
            chance_by_size: score::chance_by_size(&clusters.cluster_sizes),
            chance_uniform: 1.0 / clusters.k as f64,
            rows,
            references,
        }
    }
}
