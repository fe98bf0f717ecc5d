//! The driver / route split (`splits.json`) and the metadata every trained artifact keeps
//! beside itself (`artifact.json`): which split it names and which drivers and routes it
//! learned from, so that `pdd validate` can report leakage into the test set.

use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

pub const SPLITS_FORMAT: &str = "pdd-splits/1";
pub const ARTIFACT_FILE: &str = "artifact.json";

/// `splits.json`: in-distribution / out-of-distribution drivers and train / test routes
/// (the same routes for every driver).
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

#[derive(Debug, thiserror::Error)]
pub enum ArtifactError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
}

/// A configuration file: TOML when it ends in `.toml`, else JSON (a JSON error names the
/// field). The error is the reason, for the caller to attach to the path.
pub fn read_config_file<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    if path.extension().is_some_and(|e| e == "toml") {
        toml::from_str(&text).map_err(|e| e.to_string())
    } else {
        let mut de = serde_json::Deserializer::from_str(&text);
        serde_path_to_error::deserialize(&mut de).map_err(|e| format!("field `{}`: {}", e.path(), e.inner()))
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ArtifactError> {
    let bytes = std::fs::read(path).map_err(|e| ArtifactError::Io { path: path.to_path_buf(), source: e })?;
    let mut de = serde_json::Deserializer::from_slice(&bytes);
    serde_path_to_error::deserialize(&mut de)
        .map_err(|e| ArtifactError::Invalid { path: path.to_path_buf(), reason: format!("field `{}`: {}", e.path(), e.inner()) })
}

impl Splits {
    pub fn read(path: &Path) -> Result<Self, ArtifactError> {
        let s: Splits = read_json(path)?;
        if s.format != SPLITS_FORMAT {
            return Err(ArtifactError::Invalid { path: path.to_path_buf(), reason: format!("format `{}`, expected `{SPLITS_FORMAT}`", s.format) });
        }
        Ok(s)
    }

    pub fn is_test_route(&self, route: &str) -> bool {
        self.test_routes.iter().any(|r| r == route)
    }

    pub fn is_ood(&self, driver: &str) -> bool {
        self.ood_drivers.iter().any(|d| d == driver)
    }
}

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
    pub fn read(dir: &Path) -> Result<Self, ArtifactError> {
        read_json(&dir.join(ARTIFACT_FILE))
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
pub fn validate_artifact(dir: &Path) -> Result<(ArtifactMeta, Vec<Leak>), ArtifactError> {
    let meta = ArtifactMeta::read(dir)?;
    let path = Path::new(&meta.splits);
    let bytes = std::fs::read(path).map_err(|e| ArtifactError::Io { path: path.to_path_buf(), source: e })?;
    let splits = Splits::read(path)?;
    let leaks = check_leakage(&meta, &splits, &bytes);
    Ok((meta, leaks))
}

#[cfg(test)]
mod tests {
    use super::*;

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
