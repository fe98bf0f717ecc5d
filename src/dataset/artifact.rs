//! `artifact.json`, the metadata every trained artifact keeps beside itself: which split it
//! names and which drivers and routes it learned from, so that `pdd validate` can report
//! leakage into the test set.

use super::error::DatasetError;
use super::splits::Splits;
use crate::error::io_at;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::Path;

pub const ARTIFACT_FILE: &str = "artifact.json";

/// `artifact.json` of a trained artifact (clusters, encoders, policies).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArtifactMeta {
    /// What the artifact is (`clusters`, ...).
    pub kind: String,
    pub pdd_version: String,
    /// The split it was made with, and the sha256 of that file's bytes.
    pub splits: String,
    pub splits_sha256: String,
    /// Drivers and routes whose logs it learned from.
    pub trained_drivers: Vec<String>,
    pub trained_routes: Vec<String>,
    /// Whether learning from out-of-distribution drivers' training routes is part of the
    /// method (the clusters describe every driver's history; an encoder must not see them).
    pub ood_drivers_allowed: bool,
}

impl ArtifactMeta {
    pub fn read(dir: &Path) -> Result<Self, DatasetError> {
        Ok(crate::files::read_json(&dir.join(ARTIFACT_FILE))?)
    }
}

/// One finding of [`check_leakage`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Leak {
    pub what: String,
    pub items: Vec<String>,
}

/// Compares an artifact's training data with its split: test routes, and (unless allowed)
/// out-of-distribution drivers, must not be among them. The split file must be the one the
/// artifact names (same sha256).
pub fn check_leakage(meta: &ArtifactMeta, splits: &Splits, splits_bytes: &[u8]) -> Vec<Leak> {
    let mut leaks = Vec::new();
    let sha = crate::checksum::sha256_hex(splits_bytes);
    if sha != meta.splits_sha256 {
        leaks.push(Leak { what: "split file changed since the artifact was made (sha256 differs)".into(), items: vec![sha] });
    }
    let test: BTreeSet<&str> = splits.test_routes.iter().map(String::as_str).collect();
    let bad_routes: Vec<String> = meta.trained_routes.iter().filter(|r| test.contains(r.as_str())).cloned().collect();
    if !bad_routes.is_empty() {
        leaks.push(Leak { what: "trained on test routes".into(), items: bad_routes });
    }
    if !meta.ood_drivers_allowed {
        let bad: Vec<String> = meta.trained_drivers.iter().filter(|d| splits.is_ood(d)).cloned().collect();
        if !bad.is_empty() {
            leaks.push(Leak { what: "trained on out-of-distribution drivers".into(), items: bad });
        }
    }
    leaks
}

/// Checks the artifact in `dir` against the split file it names.
pub fn validate_artifact(dir: &Path) -> Result<(ArtifactMeta, Vec<Leak>), DatasetError> {
    let meta = ArtifactMeta::read(dir)?;
    let path = Path::new(&meta.splits);
    let bytes = std::fs::read(path).map_err(io_at(path))?;
    let splits = Splits::read(path)?;
    let leaks = check_leakage(&meta, &splits, &bytes);
    Ok((meta, leaks))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::splits::SPLITS_FORMAT;
    use std::collections::BTreeMap;

    fn splits() -> Splits {
        Splits {
            format: SPLITS_FORMAT.into(),
            seed: 1,
            dataset: "ds".into(),
            id_drivers: vec!["D01".into(), "D02".into()],
            ood_drivers: vec!["D03".into()],
            train_routes: vec!["R01".into()],
            test_routes: vec!["R02".into()],
            test_routes_by_type: BTreeMap::new(),
        }
    }

    #[test]
    fn leakage_names_test_routes_and_ood_drivers() {
        let bytes = serde_json::to_vec(&splits()).unwrap();
        let mut meta = ArtifactMeta {
            kind: "encoder".into(),
            pdd_version: "0".into(),
            splits: "splits.json".into(),
            splits_sha256: crate::checksum::sha256_hex(&bytes),
            trained_drivers: vec!["D01".into(), "D02".into()],
            trained_routes: vec!["R01".into()],
            ood_drivers_allowed: false,
        };
        assert!(check_leakage(&meta, &splits(), &bytes).is_empty());
        meta.trained_routes.push("R02".into());
        meta.trained_drivers.push("D03".into());
        let leaks = check_leakage(&meta, &splits(), &bytes);
        assert_eq!(leaks.len(), 2);
        assert_eq!(leaks[0].items, vec!["R02"]);
        assert_eq!(leaks[1].items, vec!["D03"]);
        meta.ood_drivers_allowed = true;
        assert_eq!(check_leakage(&meta, &splits(), &bytes).len(), 1);
        assert_eq!(check_leakage(&meta, &splits(), b"other").len(), 2, "a changed split file is reported");
    }
}
