//! `splits.json`, the evaluation split of `pdd split`: in-distribution and
//! out-of-distribution drivers, train and test routes (the same routes for every driver).

use super::error::DatasetError;
use crate::error::json_at;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

pub const SPLITS_FORMAT: &str = "pdd-splits/1";

/// What a splits file is, for errors about an input that is not one.
pub const SPLITS_EXPECTED: &str = "the splits.json of `pdd split`";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Splits {
    pub format: String,
    pub seed: u64,
    pub dataset: String,
    pub id_drivers: Vec<String>,
    pub ood_drivers: Vec<String>,
    pub train_routes: Vec<String>,
    pub test_routes: Vec<String>,
    /// Test routes of each scenario type.
    pub test_routes_by_type: BTreeMap<String, Vec<String>>,
}

impl Splits {
    pub fn read(path: &Path) -> Result<Self, DatasetError> {
        let not_splits = |e| match e {
            crate::error::CommonError::Json { path, reason } => {
                crate::error::CommonError::Json { path, reason: format!("not {SPLITS_EXPECTED} ({reason})") }
            }
            other => other,
        };
        let s: Splits = crate::files::read_json(path).map_err(not_splits)?;
        if s.format != SPLITS_FORMAT {
            return Err(json_at(path, format!("format `{}`, expected `{SPLITS_FORMAT}`", s.format)).into());
        }
        Ok(s)
    }

    /// The splits file the user gave as `--splits`: a parameter error naming the option where
    /// it is missing or a folder, else [`Splits::read`].
    pub fn read_given(path: &Path) -> Result<Self, DatasetError> {
        crate::error::input_file("splits", path, SPLITS_EXPECTED)?;
        Self::read(path)
    }

    /// The bytes of `splits.json`.
    pub fn to_bytes(&self) -> Vec<u8> {
        serde_json::to_vec_pretty(self).expect("splits serialize")
    }

    pub fn is_test_route(&self, route: &str) -> bool {
        self.test_routes.iter().any(|r| r == route)
    }

    pub fn is_ood(&self, driver: &str) -> bool {
        self.ood_drivers.iter().any(|d| d == driver)
    }

    pub fn is_id(&self, driver: &str) -> bool {
        self.id_drivers.iter().any(|d| d == driver)
    }

    /// `ood` for an out-of-distribution driver, else `id` (the label of a scored roll-out).
    pub fn label(&self, driver: &str) -> &'static str {
        if self.is_ood(driver) {
            "ood"
        } else {
            "id"
        }
    }

    /// `id`, `ood`, or `none` for a driver in neither set.
    pub fn split_of(&self, driver: &str) -> &'static str {
        if self.is_id(driver) {
            "id"
        } else if self.is_ood(driver) {
            "ood"
        } else {
            "none"
        }
    }

    /// The in- and out-of-distribution drivers, sorted.
    pub fn all_drivers(&self) -> Vec<String> {
        let mut d: Vec<String> = self.id_drivers.iter().chain(&self.ood_drivers).cloned().collect();
        d.sort();
        d
    }

    /// Each test route's scenario type.
    pub fn test_route_types(&self) -> BTreeMap<&str, &str> {
        self.test_routes_by_type.iter().flat_map(|(t, rs)| rs.iter().map(move |r| (r.as_str(), t.as_str()))).collect()
    }
}
