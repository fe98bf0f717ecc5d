//! `pdd split`: the paper's evaluation split. Drivers: in-distribution and
//! out-of-distribution (5 of 30 by default, seeded, or named). Routes: a fixed number of
//! test routes per scenario type (3, so 12 of 20), the rest training routes, the same for
//! every driver. Deterministic for a dataset and seed; written as `splits.json`.

pub mod error;
pub mod params;

pub use error::SplitError;
pub use params::{SplitConfig, SplitParams};

use crate::dataset::columns::str_col;
use crate::dataset::splits::{Splits, SPLITS_FORMAT};
use crate::dataset::{Dataset, PolarsContext};
use crate::rng::Rng;
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// Stream part of the split's random draws.
const STREAM: &str = "split";

pub fn run(p: &SplitParams, progress: &indicatif::ProgressBar) -> Result<Splits, SplitError> {
    p.config.check()?;
    crate::staging::refuse_existing(&p.out, p.force)?;
    progress.set_message("reading the routes");
    let splits = compute(&Dataset::open(&p.dataset)?, &p.config)?;
    crate::files::write_atomic(&p.out, &splits.to_bytes())?;
    Ok(splits)
}

/// The split of `ds`, without writing it.
pub fn compute(ds: &Dataset, p: &SplitConfig) -> Result<Splits, SplitError> {
    let routes = ds
        .routes()?
        .select([col("driver_id"), col("route_id"), col("scenario_type")])
        .sort(["driver_id", "route_id"], SortMultipleOptions::default())
        .collect()
        .at(&ds.root)?;
    let (drivers_col, routes_col, types_col) = (str_col(&routes, "driver_id")?, str_col(&routes, "route_id")?, str_col(&routes, "scenario_type")?);
    make_splits(p, &drivers_col, &routes_col, &types_col, &ds.root.display().to_string())
}

/// The split of the given (driver, route, scenario type) rows.
pub fn make_splits(p: &SplitConfig, drivers: &[String], routes: &[String], types: &[String], dataset: &str) -> Result<Splits, SplitError> {
    let mut all_drivers: Vec<String> = drivers.to_vec();
    all_drivers.sort();
    all_drivers.dedup();
    let mut type_of: BTreeMap<&str, &str> = BTreeMap::new();
    for (r, t) in routes.iter().zip(types) {
        if let Some(prev) = type_of.insert(r, t) {
            if prev != t {
                return Err(SplitError::Invalid(format!("route {r} has scenario type {prev} for one driver and {t} for another")));
            }
        }
    }

    let ood: Vec<String> = match &p.ood_drivers {
        Some(named) => {
            for d in named {
                if !all_drivers.contains(d) {
                    return Err(SplitError::Invalid(format!(
                        "--ood-drivers: no driver {d} in the dataset{}",
                        crate::error::nearest_names(d, &all_drivers)
                    )));
                }
            }
            named.clone()
        }
        None => {
            let mut shuffled = all_drivers.clone();
            Rng::stream(p.seed, &[Rng::label(STREAM), Rng::label("drivers")]).shuffle(&mut shuffled);
            let folds = all_drivers.len().div_ceil(p.ood.max(1));
            if p.fold >= folds {
                return Err(SplitError::Invalid(format!(
                    "--fold {}: {} drivers in blocks of {} make folds 0 to {}",
                    p.fold,
                    all_drivers.len(),
                    p.ood,
                    folds.saturating_sub(1)
                )));
            }
            shuffled.into_iter().skip(p.fold * p.ood).take(p.ood).collect()
        }
    };
    if ood.len() >= all_drivers.len() {
        let asked = if p.ood_drivers.is_none() { format!("--ood {}", p.ood) } else { format!("--ood-drivers ({} named)", ood.len()) };
        return Err(SplitError::Invalid(format!(
            "{asked}: the dataset has {} drivers, so at most {} can be out of distribution",
            all_drivers.len(),
            all_drivers.len().saturating_sub(1)
        )));
    }
    let mut ood_sorted = ood;
    ood_sorted.sort();
    ood_sorted.dedup();
    let id: Vec<String> = all_drivers.iter().filter(|d| !ood_sorted.contains(d)).cloned().collect();

    let mut by_type: BTreeMap<&str, Vec<String>> = BTreeMap::new();
    for (r, t) in &type_of {
        by_type.entry(t).or_default().push(r.to_string());
    }
    let mut test_by_type = BTreeMap::new();
    let (mut train, mut test) = (Vec::new(), Vec::new());
    for (t, mut rs) in by_type {
        if rs.len() <= p.test_routes_per_type {
            return Err(SplitError::Invalid(format!(
                "scenario type {t} has {} routes: {} test routes would leave none to train on (--test-routes-per-type)",
                rs.len(),
                p.test_routes_per_type
            )));
        }
        Rng::stream(p.seed, &[Rng::label(STREAM), Rng::label(t)]).shuffle(&mut rs);
        let mut t_routes: Vec<String> = rs[..p.test_routes_per_type].to_vec();
        t_routes.sort();
        train.extend(rs[p.test_routes_per_type..].iter().cloned());
        test.extend(t_routes.iter().cloned());
        test_by_type.insert(t.to_string(), t_routes);
    }
    train.sort();
    test.sort();
    Ok(Splits {
        format: SPLITS_FORMAT.into(),
        seed: p.seed,
        dataset: dataset.into(),
        id_drivers: id,
        ood_drivers: ood_sorted,
        train_routes: train,
        test_routes: test,
        test_routes_by_type: test_by_type,
    })
}

/// The split a training run uses: the given file (and its bytes), or the documented default
/// split of `ds`.
pub fn for_training(ds: &Dataset, given: Option<&Path>) -> Result<(Splits, Vec<u8>), SplitError> {
    match given {
        Some(p) => {
            let splits = Splits::read_given(p)?;
            Ok((splits, std::fs::read(p).map_err(crate::error::io_at(p))?))
        }
        None => {
            let s = compute(ds, &SplitConfig::default())?;
            let bytes = s.to_bytes();
            Ok((s, bytes))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(n_drivers: usize) -> (Vec<String>, Vec<String>, Vec<String>) {
        let (mut d, mut r, mut t) = (Vec::new(), Vec::new(), Vec::new());
        for i in 1..=n_drivers {
            for route in crate::scenarios::ROUTES.iter() {
                d.push(format!("D{i:02}"));
                r.push(route.route_id.to_string());
                t.push(route.scenario_type.as_str().to_string());
            }
        }
        (d, r, t)
    }

    #[test]
    fn paper_split_has_25_5_drivers_and_3_test_routes_per_type() {
        let (d, r, t) = table(30);
        let s = make_splits(&SplitConfig::default(), &d, &r, &t, "x").unwrap();
        assert_eq!((s.id_drivers.len(), s.ood_drivers.len()), (25, 5));
        assert_eq!((s.train_routes.len(), s.test_routes.len()), (8, 12));
        assert!(s.test_routes_by_type.values().all(|v| v.len() == 3));
        assert!(s.train_routes.iter().all(|r| !s.test_routes.contains(r)));
        assert_eq!(s, make_splits(&SplitConfig::default(), &d, &r, &t, "x").unwrap(), "deterministic");
        let other = make_splits(&SplitConfig { seed: 8, ..SplitConfig::default() }, &d, &r, &t, "x").unwrap();
        assert_ne!((s.ood_drivers.clone(), s.test_routes.clone()), (other.ood_drivers, other.test_routes));
    }

    #[test]
    fn named_drivers_and_impossible_splits() {
        let (d, r, t) = table(6);
        let named = SplitConfig { ood_drivers: Some(vec!["D06".into(), "D02".into()]), ..SplitConfig::default() };
        let s = make_splits(&named, &d, &r, &t, "x").unwrap();
        assert_eq!(s.ood_drivers, vec!["D02", "D06"]);
        assert_eq!(s.id_drivers, vec!["D01", "D03", "D04", "D05"]);
        let missing = SplitConfig { ood_drivers: Some(vec!["D99".into()]), ..SplitConfig::default() };
        assert!(make_splits(&missing, &d, &r, &t, "x").unwrap_err().to_string().contains("D99"));
        assert!(make_splits(&SplitConfig { ood: 6, ..SplitConfig::default() }, &d, &r, &t, "x").is_err());
        let too_many = SplitConfig { test_routes_per_type: 5, ..SplitConfig::default() };
        assert!(make_splits(&too_many, &d, &r, &t, "x").unwrap_err().to_string().contains("none to train on"));
    }

    #[test]
    fn folds_put_every_driver_out_of_distribution_once() {
        let (d, r, t) = table(30);
        let default = make_splits(&SplitConfig::default(), &d, &r, &t, "x").unwrap();
        let mut seen = std::collections::BTreeMap::new();
        for fold in 0..6 {
            let s = make_splits(&SplitConfig { fold, ..SplitConfig::default() }, &d, &r, &t, "x").unwrap();
            assert_eq!((s.id_drivers.len(), s.ood_drivers.len()), (25, 5));
            assert_eq!(s.test_routes, default.test_routes, "the routes do not depend on the fold");
            if fold == 0 {
                assert_eq!(s, default);
            }
            for o in &s.ood_drivers {
                assert!(seen.insert(o.clone(), fold).is_none(), "{o} out twice");
            }
        }
        assert_eq!(seen.len(), 30);
        let e = make_splits(&SplitConfig { fold: 6, ..SplitConfig::default() }, &d, &r, &t, "x").unwrap_err();
        assert!(e.to_string().contains("folds 0 to 5"), "{e}");
        // 7 drivers in blocks of 3: the last fold holds the one left.
        let (d, r, t) = table(7);
        let last = make_splits(&SplitConfig { ood: 3, fold: 2, ..SplitConfig::default() }, &d, &r, &t, "x").unwrap();
        assert_eq!(last.ood_drivers.len(), 1);
        assert!(SplitConfig { fold: 1, ood_drivers: Some(vec!["D01".into()]), ..SplitConfig::default() }.check().is_err());
    }
}
