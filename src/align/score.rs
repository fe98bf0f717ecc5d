//! The Alignment Score: a roll-out conditioned on driver m is aligned when its behaviour
//! features land in m's own cluster; AS(m) = share of m's test-route roll-outs that do.
//! Reported per driver, per scenario type, and as means over in- and out-of-distribution
//! drivers (each driver weighted equally).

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
}

/// Means over the drivers of one split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupScore {
    pub drivers: usize,
    pub score: Option<f64>,
    pub by_type: BTreeMap<String, f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceScore {
    /// `human replay` or the roll-outs' name.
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
            }
        })
        .collect();
    let group = |split: &str| {
        let ds: Vec<&DriverScore> = drivers.iter().filter(|d| d.split == split).collect();
        let mean = |xs: Vec<f64>| (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64);
        let mut types: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        for d in &ds {
            for (t, v) in &d.by_type {
                types.entry(t.clone()).or_default().push(*v);
            }
        }
        GroupScore {
            drivers: ds.len(),
            score: mean(ds.iter().map(|d| d.score).collect()),
            by_type: types.into_iter().filter_map(|(t, v)| mean(v).map(|m| (t, m))).collect(),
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
        Assigned { driver_id: d.into(), route_id: r.into(), scenario_type: t.into(), own_cluster: own, assigned_cluster: got, distance: 0.0 }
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
}
