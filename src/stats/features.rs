//! Dataset feature statistics in the manner of LeRobot's `meta/stats.json`: for every
//! numeric column of `frames`, min, max, mean, std (population), count of non-null values,
//! and the quantiles q01, q10, q50, q90, q99. Min, max, mean, std and count are computed per
//! route and merged (count-weighted mean, pooled variance), so a dataset can be updated
//! route by route; the quantiles are exact over the pooled frames (linear interpolation).

use super::error::StatsError;
use crate::dataset::{keys, Dataset, PolarsContext, KEYS};
use polars::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

pub const STATS_FORMAT: &str = "pdd-stats/1";
pub const FEATURE_QUANTILES: [(f64, &str); 5] = [(0.01, "q01"), (0.10, "q10"), (0.50, "q50"), (0.90, "q90"), (0.99, "q99")];

/// Moments of one column over one group.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Moments {
    pub count: u64,
    pub min: f64,
    pub max: f64,
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
}

impl Moments {
    /// Merges groups: count-weighted mean, pooled (population) variance.
    pub fn merge(parts: &[Moments]) -> Option<Moments> {
        let parts: Vec<&Moments> = parts.iter().filter(|m| m.count > 0).collect();
        let count: u64 = parts.iter().map(|m| m.count).sum();
        if count == 0 {
            return None;
        }
        let n = count as f64;
        let mean = parts.iter().map(|m| m.count as f64 * m.mean).sum::<f64>() / n;
        let var = parts.iter().map(|m| m.count as f64 * (m.std * m.std + (m.mean - mean).powi(2))).sum::<f64>() / n;
        Some(Moments {
            count,
            min: parts.iter().map(|m| m.min).fold(f64::INFINITY, f64::min),
            max: parts.iter().map(|m| m.max).fold(f64::NEG_INFINITY, f64::max),
            mean,
            std: var.max(0.0).sqrt(),
        })
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureStats {
    #[serde(flatten)]
    pub moments: Moments,
    #[serde(flatten)]
    pub quantiles: BTreeMap<String, f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatsFile {
    pub format: String,
    pub table: String,
    pub routes: u64,
    pub columns: BTreeMap<String, FeatureStats>,
}

/// The numeric columns of the frames table (partition keys excluded).
fn numeric_columns(lf: &mut LazyFrame, ds: &Dataset) -> Result<Vec<String>, StatsError> {
    let schema = lf.collect_schema().at(&ds.root)?;
    Ok(schema.iter().filter(|(name, dt)| !KEYS.contains(&name.as_str()) && dt.is_primitive_numeric()).map(|(name, _)| name.to_string()).collect())
}

/// The feature statistics of every numeric frame column, and the numeric columns left out for
/// having no value.
pub fn dataset_stats(ds: &Dataset) -> Result<(StatsFile, Vec<String>), StatsError> {
    let mut frames = ds.table("frames")?;
    let cols = numeric_columns(&mut frames, ds)?;
    let mut aggs = Vec::new();
    for c in &cols {
        let x = col(c.as_str()).cast(DataType::Float64);
        aggs.push(x.clone().count().cast(DataType::Float64).alias(format!("{c}/count")));
        aggs.push(x.clone().min().alias(format!("{c}/min")));
        aggs.push(x.clone().max().alias(format!("{c}/max")));
        aggs.push(x.clone().mean().alias(format!("{c}/mean")));
        aggs.push(x.std(0).alias(format!("{c}/std")));
    }
    let per_route = frames.clone().group_by(keys()).agg(aggs).sort(KEYS, SortMultipleOptions::default()).collect().at(&ds.root)?;
    let quantiles = frames
        .select(
            cols.iter()
                .flat_map(|c| {
                    FEATURE_QUANTILES.iter().map(move |(q, tag)| {
                        col(c.as_str()).cast(DataType::Float64).quantile(lit(*q), QuantileMethod::Linear).alias(format!("{c}/{tag}"))
                    })
                })
                .collect::<Vec<_>>(),
        )
        .collect()
        .at(&ds.root)?;

    let column_f64 = |df: &DataFrame, name: &str| -> Result<Vec<Option<f64>>, StatsError> {
        Ok(df.column(name).at(&ds.root)?.f64().at(&ds.root)?.iter().collect())
    };
    let mut columns = BTreeMap::new();
    for c in &cols {
        let get = |s: &str| column_f64(&per_route, &format!("{c}/{s}"));
        let (n, mn, mx, mean, std) = (get("count")?, get("min")?, get("max")?, get("mean")?, get("std")?);
        let parts: Vec<Moments> = (0..per_route.height())
            .filter_map(|i| {
                let count = n[i].unwrap_or(0.0) as u64;
                (count > 0).then(|| Moments {
                    count,
                    min: mn[i].unwrap_or(f64::NAN),
                    max: mx[i].unwrap_or(f64::NAN),
                    mean: mean[i].unwrap_or(f64::NAN),
                    // A one-value group has no spread.
                    std: std[i].unwrap_or(0.0),
                })
            })
            .collect();
        let Some(moments) = Moments::merge(&parts) else { continue };
        let mut qs = BTreeMap::new();
        for (_, tag) in FEATURE_QUANTILES {
            if let Some(v) = column_f64(&quantiles, &format!("{c}/{tag}"))?.first().copied().flatten() {
                qs.insert(tag.to_string(), v);
            }
        }
        columns.insert(c.clone(), FeatureStats { moments, quantiles: qs });
    }
    let without_values = cols.into_iter().filter(|c| !columns.contains_key(c)).collect();
    Ok((StatsFile { format: STATS_FORMAT.into(), table: "frames".into(), routes: per_route.height() as u64, columns }, without_values))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moments(xs: &[f64]) -> Moments {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        Moments {
            count: xs.len() as u64,
            min: xs.iter().copied().fold(f64::INFINITY, f64::min),
            max: xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            mean,
            std: var.sqrt(),
        }
    }

    #[test]
    fn merged_moments_equal_the_pooled_ones() {
        let a = [1.0, 2.0, 9.0];
        let b = [4.0, -3.0, 0.5, 7.0, 2.0];
        let all: Vec<f64> = a.iter().chain(&b).copied().collect();
        let m = Moments::merge(&[moments(&a), moments(&b), Moments { count: 0, min: 0.0, max: 0.0, mean: 0.0, std: 0.0 }]).unwrap();
        let p = moments(&all);
        assert_eq!(m.count, p.count);
        assert_eq!((m.min, m.max), (p.min, p.max));
        assert!((m.mean - p.mean).abs() < 1e-12 && (m.std - p.std).abs() < 1e-12);
        assert!(Moments::merge(&[]).is_none());
    }
}
