//! `pdd pipeline`: every stage from one config ([`config`]), each writing its own folder
//! under the run directory, skipped when its inputs and parameters are unchanged
//! ([`stages`]: a stage's fingerprint hashes its config section and its dependencies'
//! fingerprints, so a change reruns exactly the stages downstream of it), ending with the
//! report ([`report`]).

pub mod config;
pub mod error;
pub mod report;
pub mod stages;
pub mod template;

pub use config::PipelineConfig;
pub use error::PipelineError;

use crate::checksum::sha256_hex;
use crate::error::io_at;
use serde::Serialize;
use stages::{Ctx, STAGES};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `pdd pipeline run`'s arguments (the CLI's and the Python package's `pipeline_run`).
#[derive(Debug, Clone, PartialEq, Eq, clap::Args)]
pub struct RunArgs {
    /// The config file.
    #[arg(long, default_value = "pdd.toml")]
    pub config: PathBuf,
    /// Rerun this stage and every later one.
    #[arg(long, conflicts_with = "only")]
    pub from: Option<String>,
    /// Run only this stage.
    #[arg(long)]
    pub only: Option<String>,
}

impl RunArgs {
    /// The config file read and checked, and the stages selected.
    pub fn load(&self) -> Result<(PipelineConfig, Selection), PipelineError> {
        crate::error::input_file("config", &self.config, "a pipeline config in TOML (`pdd pipeline init` writes one)")?;
        let text = std::fs::read_to_string(&self.config).map_err(io_at(&self.config))?;
        let cfg: PipelineConfig =
            crate::files::parse_toml(&text).map_err(|reason| PipelineError::ConfigFile { path: self.config.clone(), reason })?;
        Ok((cfg, Selection { from: self.from.clone(), only: self.only.clone() }))
    }
}

/// Which stages to run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Selection {
    /// Rerun this stage and every later one, changed or not.
    pub from: Option<String>,
    /// Run only this stage (its inputs must exist).
    pub only: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageOutcome {
    pub stage: String,
    /// `ran`, `skipped` (unchanged), `disabled` or `not selected`.
    pub status: String,
    pub summary: String,
    pub seconds: f64,
    pub fingerprint: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PipelineReport {
    pub run_dir: String,
    pub stages: Vec<StageOutcome>,
    pub report: String,
}

fn fingerprint_path(run_dir: &Path, stage: &str) -> PathBuf {
    run_dir.join(crate::files::RUN_DIR_MARKER).join(format!("{stage}.sha256"))
}

pub fn run(cfg: &PipelineConfig, sel: &Selection, progress: &indicatif::ProgressBar) -> Result<PipelineReport, PipelineError> {
    for name in [&sel.from, &sel.only].into_iter().flatten() {
        if stages::find(name).is_none() {
            let names: Vec<&str> = STAGES.iter().map(|s| s.name).collect();
            return Err(PipelineError::Config(format!("no stage `{name}`; stages: {}", names.join(", "))));
        }
    }
    let run_dir = cfg.run_dir.clone();
    std::fs::create_dir_all(run_dir.join(crate::files::RUN_DIR_MARKER)).map_err(io_at(&run_dir))?;
    let ctx = Ctx { cfg, run_dir: run_dir.clone() };
    let from = sel.from.as_deref().and_then(stages::find);
    let mut fps: BTreeMap<&str, String> = BTreeMap::new();
    let mut outcomes = Vec::new();
    progress.set_length(STAGES.len() as u64);
    for (i, s) in STAGES.iter().enumerate() {
        progress.set_message(s.name);
        let enabled = (s.enabled)(cfg);
        let deps: Vec<String> = s.deps.iter().map(|d| fps.get(d).cloned().unwrap_or_default()).collect();
        let fp = sha256_hex(serde_json::to_string(&(s.name, (s.params)(cfg), enabled, &deps)).expect("parameters serialize").as_bytes());
        fps.insert(s.name, fp.clone());
        let mut outcome = StageOutcome { stage: s.name.into(), status: String::new(), summary: String::new(), seconds: 0.0, fingerprint: fp.clone() };
        let stored = std::fs::read_to_string(fingerprint_path(&run_dir, s.name)).ok();
        let selected = sel.only.as_deref().is_none_or(|o| o == s.name);
        let forced = from.is_some_and(|f| i >= f) || sel.only.as_deref() == Some(s.name);
        if !enabled {
            outcome.status = "disabled".into();
        } else if !selected {
            outcome.status = "not selected".into();
        } else if !forced && stored.as_deref() == Some(fp.as_str()) && stages::output_exists(&run_dir, s) {
            outcome.status = "skipped".into();
            outcome.summary = "unchanged".into();
        } else {
            for d in s.deps {
                let dep = &STAGES[stages::find(d).expect("known dependency")];
                if (dep.enabled)(cfg) && !stages::output_exists(&run_dir, dep) {
                    return Err(PipelineError::MissingInput { stage: s.name.into(), dep: dep.name.into() });
                }
            }
            // Invalidate first: an interrupted stage must not look done on the next run.
            let _ = std::fs::remove_file(fingerprint_path(&run_dir, s.name));
            let t = std::time::Instant::now();
            outcome.summary = (s.run)(&ctx)?;
            outcome.seconds = t.elapsed().as_secs_f64();
            outcome.status = "ran".into();
            let path = fingerprint_path(&run_dir, s.name);
            std::fs::write(&path, &fp).map_err(io_at(&path))?;
        }
        progress.inc(1);
        outcomes.push(outcome);
    }
    Ok(PipelineReport {
        run_dir: run_dir.display().to_string(),
        stages: outcomes,
        report: run_dir.join("report").join("report.html").display().to_string(),
    })
}
