//! The Alignment Score: a roll-out conditioned on driver m is aligned when its behaviour
//! features land in m's own cluster; AS(m) = share of m's test-route roll-outs that do.
//! Reported per driver, per scenario type, and as means over in- and out-of-distribution
//! drivers (each driver weighted equally). Beside the paper's AS: the cluster-balanced AS
//! (the mean over clusters of their drivers' mean AS, which no constant roll-out can raise
//! above 1/k, see the test) and the AS of the roll-outs that did not end in a collision.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One scored roll-out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assigned {
    pub driver_id: String,
    pub route_id: String,
    pub scenario_type: String,
    pub own_cluster: usize,
    pub assigned_cluster: usize,
    pub distance: f64,
    /// Whether the roll-out ended in a collision (known for `pdd policy eval`'s roll-outs).
    #[serde(default)]
    pub collided: bool,
}

impl Assigned {
    pub fn hit(&self) -> bool {
        self.own_cluster == self.assigned_cluster
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverScore {
    pub driver_id: String,
    /// `id` or `ood`.
    pub split: String,
    pub cluster: usize,
    pub rollouts: usize,
    pub aligned: usize,
    pub score: f64,
    /// Per scenario type (3 routes each in the paper's split: multiples of 1/3).
    pub by_type: BTreeMap<String, f64>,
    /// Roll-outs that ended in a collision, and the AS of the others (None when every one did).
    #[serde(default)]
    pub collided: usize,
    #[serde(default)]
    pub score_without_collisions: Option<f64>,
}

/// Means over the drivers of one split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupScore {
    pub drivers: usize,
    pub score: Option<f64>,
    pub by_type: BTreeMap<String, f64>,
    /// The cluster-balanced AS: the mean over the clusters of the split's drivers of each
    /// cluster's mean driver AS.
    #[serde(default)]
    pub balanced: Option<f64>,
    /// The same two means over the roll-outs that did not end in a collision.
    #[serde(default)]
    pub without_collisions: Option<f64>,
    #[serde(default)]
    pub balanced_without_collisions: Option<f64>,
}

fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// The mean over clusters of the mean of each cluster's values.
fn balanced(values: &[(usize, f64)]) -> Option<f64> {
    let mut by: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    for &(c, v) in values {
        by.entry(c).or_default().push(v);
    }
    mean(&by.values().filter_map(|v| mean(v)).collect::<Vec<f64>>())
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceScore {
    /// `human logs` ([`super::HUMAN_LOGS`]) or the roll-outs' name.
    pub source: String,
    pub drivers: Vec<DriverScore>,
    pub id: GroupScore,
    pub ood: GroupScore,
    /// Roll-outs left out, with why.
    pub excluded: Vec<String>,
}

/// Scores assigned roll-outs; `split_of` gives each driver's split (`id` / `ood`).
pub fn score(source: &str, rows: &[Assigned], split_of: &dyn Fn(&str) -> String, excluded: Vec<String>) -> SourceScore {
    let mut per: BTreeMap<&str, Vec<&Assigned>> = BTreeMap::new();
    for r in rows {
        per.entry(&r.driver_id).or_default().push(r);
    }
    let drivers: Vec<DriverScore> = per
        .into_iter()
        .map(|(d, rs)| {
            let aligned = rs.iter().filter(|r| r.hit()).count();
            let clean: Vec<&&Assigned> = rs.iter().filter(|r| !r.collided).collect();
            let mut types: BTreeMap<String, (usize, usize)> = BTreeMap::new();
            for r in &rs {
                let e = types.entry(r.scenario_type.clone()).or_default();
                e.0 += 1;
                e.1 += usize::from(r.hit());
            }
            DriverScore {
                driver_id: d.to_string(),
                split: split_of(d),
                cluster: rs[0].own_cluster,
                rollouts: rs.len(),
                aligned,
                score: aligned as f64 / rs.len() as f64,
                by_type: types.into_iter().map(|(t, (n, h))| (t, h as f64 / n as f64)).collect(),
                collided: rs.len() - clean.len(),
                score_without_collisions: (!clean.is_empty()).then(|| clean.iter().filter(|r| r.hit()).count() as f64 / clean.len() as f64),
            }
        })
        .collect();
    let group = |split: &str| {
        let ds: Vec<&DriverScore> = drivers.iter().filter(|d| d.split == split).collect();
        let mut types: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        for d in &ds {
            for (t, v) in &d.by_type {
                types.entry(t.clone()).or_default().push(*v);
            }
        }
        let clean: Vec<(usize, f64)> = ds.iter().filter_map(|d| d.score_without_collisions.map(|s| (d.cluster, s))).collect();
        GroupScore {
            drivers: ds.len(),
            score: mean(&ds.iter().map(|d| d.score).collect::<Vec<f64>>()),
            by_type: types.into_iter().filter_map(|(t, v)| mean(&v).map(|m| (t, m))).collect(),
            balanced: balanced(&ds.iter().map(|d| (d.cluster, d.score)).collect::<Vec<_>>()),
            without_collisions: mean(&clean.iter().map(|c| c.1).collect::<Vec<f64>>()),
            balanced_without_collisions: balanced(&clean),
        }
    };
    SourceScore { source: source.into(), id: group("id"), ood: group("ood"), drivers, excluded }
}

/// The expected score of roll-outs whose cluster is drawn with the clusters' frequencies:
/// Σ_c (n_c / N)², averaged over drivers.
pub fn chance_by_size(sizes: &[usize]) -> f64 {
    let n: usize = sizes.iter().sum();
    if n == 0 {
        return 0.0;
    }
    sizes.iter().map(|&s| (s as f64 / n as f64).powi(2)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(d: &str, r: &str, t: &str, own: usize, got: usize) -> Assigned {
        Assigned {
            driver_id: d.into(),
            route_id: r.into(),
            scenario_type: t.into(),
            own_cluster: own,
            assigned_cluster: got,
            distance: 0.0,
            collided: false,
        }
    }

    #[test]
    fn two_of_three_routes_give_two_thirds() {
        let rows = vec![
            row("D01", "R01", "merging", 0, 0),
            row("D01", "R02", "merging", 0, 1),
            row("D01", "R03", "merging", 0, 0),
            row("D01", "R06", "overtaking", 0, 0),
            row("D02", "R01", "merging", 1, 0),
            row("D02", "R02", "merging", 1, 0),
            row("D02", "R03", "merging", 1, 0),
            row("D02", "R06", "overtaking", 1, 1),
            row("D03", "R01", "merging", 1, 1),
        ];
        let split = |d: &str| if d == "D03" { "ood".to_string() } else { "id".to_string() };
        let s = score("test", &rows, &split, vec![]);
        let d1 = &s.drivers[0];
        assert_eq!((d1.rollouts, d1.aligned), (4, 3));
        assert!((d1.by_type["merging"] - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(d1.by_type["overtaking"], 1.0);
        assert_eq!(s.drivers[1].by_type["merging"], 0.0);
        assert_eq!(s.drivers[1].score, 0.25);
        // Means over drivers, each weighted equally.
        assert!((s.id.score.unwrap() - (0.75 + 0.25) / 2.0).abs() < 1e-12);
        assert!((s.id.by_type["merging"] - (2.0 / 3.0 + 0.0) / 2.0).abs() < 1e-12);
        assert_eq!((s.ood.drivers, s.ood.score), (1, Some(1.0)));
        assert!((chance_by_size(&[2, 1, 1]) - (0.25 + 0.0625 + 0.0625)).abs() < 1e-12);
    }

    #[test]
    fn balanced_weighs_clusters_alike_and_collisions_are_flagged() {
        // Cluster 0 has three drivers, cluster 1 one: D01-D03 fully aligned, D04 never.
        let mut rows = Vec::new();
        for d in ["D01", "D02", "D03"] {
            rows.push(row(d, "R01", "merging", 0, 0));
            rows.push(row(d, "R02", "merging", 0, 0));
        }
        rows.push(row("D04", "R01", "merging", 1, 0));
        rows.push(row("D04", "R02", "merging", 1, 1));
        rows[7].collided = true; // D04's only hit ended in a collision
        let s = score("test", &rows, &|_: &str| "id".to_string(), vec![]);
        let g = &s.id;
        assert!((g.score.unwrap() - (3.0 + 0.5) / 4.0).abs() < 1e-12);
        assert!((g.balanced.unwrap() - (1.0 + 0.5) / 2.0).abs() < 1e-12);
        assert_eq!(s.drivers[3].collided, 1);
        assert_eq!(s.drivers[3].score_without_collisions, Some(0.0));
        assert!((g.without_collisions.unwrap() - 3.0 / 4.0).abs() < 1e-12);
        assert!((g.balanced_without_collisions.unwrap() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_constant_cannot_beat_one_over_k_balanced() {
        // Every driver's roll-outs are the same four, whatever its cluster (k = 3): the
        // balanced AS is the mean over clusters of the share landing in each, 1/3.
        let landed = [0, 0, 1, 2];
        let own = [0, 0, 0, 0, 1, 2, 2];
        let mut rows = Vec::new();
        for (i, &c) in own.iter().enumerate() {
            for (j, &l) in landed.iter().enumerate() {
                rows.push(row(&format!("D{i:02}"), &format!("R{j:02}"), "merging", c, l));
            }
        }
        let s = score("constant", &rows, &|_: &str| "id".to_string(), vec![]);
        assert!((s.id.balanced.unwrap() - 1.0 / 3.0).abs() < 1e-12);
        // The plain AS rewards the majority cluster's landing spot: (4·0.5 + 0.25 + 2·0.25)/7.
        assert!((s.id.score.unwrap() - 2.75 / 7.0).abs() < 1e-12);
    }
}
