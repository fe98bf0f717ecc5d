//! The stages, in order, as a table: name, the stages whose outputs it reads, the part of
//! the config it depends on, whether it is enabled, and how it runs. A new stage is one
//! more row here.

use super::config::PipelineConfig;
use super::{report, PipelineError};
use crate::error::io_at;
use crate::{align, augment, cluster, convert, encoders, export, policy, split, stats, synth};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

pub struct StageDef {
    pub name: &'static str,
    pub deps: &'static [&'static str],
    /// The config this stage's output depends on.
    pub params: fn(&PipelineConfig) -> Value,
    pub enabled: fn(&PipelineConfig) -> bool,
    /// Output folder (or file) under the run directory.
    pub output: &'static str,
    pub run: fn(&Ctx<'_>) -> Result<String, PipelineError>,
}

/// What a stage sees: the config and the run directory's stage paths.
pub struct Ctx<'a> {
    pub cfg: &'a PipelineConfig,
    pub run_dir: PathBuf,
}

impl Ctx<'_> {
    pub fn path(&self, output: &str) -> PathBuf {
        self.run_dir.join(output)
    }

    /// The split stage's `splits.json`, which every later stage reads.
    pub fn splits(&self) -> PathBuf {
        self.path("split").join("splits.json")
    }

    /// The raw PDD: synth's output, or the configured download.
    pub fn raw(&self) -> Result<PathBuf, PipelineError> {
        if self.cfg.synth.enabled {
            Ok(self.path("raw"))
        } else {
            self.cfg.convert.raw.clone().ok_or_else(|| PipelineError::Config("synth is off: set convert.raw to the raw PDD".into()))
        }
    }
}

fn always(_: &PipelineConfig) -> bool {
    true
}

fn hidden() -> indicatif::ProgressBar {
    indicatif::ProgressBar::hidden()
}

pub const STAGES: [StageDef; 15] = [
    StageDef {
        name: "synth",
        deps: &[],
        params: |c| json!(c.synth),
        enabled: |c| c.synth.enabled,
        output: "raw",
        run: |x| {
            let p = synth::SynthParams { out: x.path("raw"), force: true, config: x.cfg.synth.config.clone(), ..synth::SynthParams::default() };
            let r = synth::run(&p, &hidden())?;
            Ok(format!("{} drivers, {} episodes, {} frames", r.drivers, r.episodes, r.frames))
        },
    },
    StageDef {
        name: "convert",
        deps: &["synth"],
        params: |c| json!({"convert": c.convert}),
        enabled: always,
        output: "dataset",
        run: |x| {
            let c = &x.cfg.convert;
            let p = convert::ConvertParams {
                raw: x.raw()?,
                out: x.path("dataset"),
                jobs: c.jobs,
                force: true,
                config: c.config.clone(),
                ..convert::ConvertParams::default()
            };
            let r = convert::run(&p, &hidden())?;
            Ok(format!("{} routes, {} frames, {} diagnostics", r.counts.routes, r.counts.frames, r.counts.diagnostics))
        },
    },
    StageDef {
        name: "validate",
        deps: &["convert"],
        params: |_| json!({}),
        enabled: always,
        output: "validate",
        run: |x| {
            let r = convert::validate::run(&x.path("dataset"), None)?;
            let dir = x.path("validate");
            std::fs::create_dir_all(&dir).map_err(io_at(&dir))?;
            crate::files::write_json(&dir.join("report.json"), &r)?;
            Ok(format!("{} files checked, {} problems", r.files_checked, r.diagnostics.len()))
        },
    },
    StageDef {
        name: "stats",
        deps: &["convert"],
        params: |c| json!(c.stats),
        enabled: always,
        output: "stats",
        run: |x| {
            let p = stats::StatsParams {
                dataset: x.path("dataset"),
                out: x.path("stats"),
                force: true,
                config: x.cfg.stats.clone(),
                ..stats::StatsParams::default()
            };
            let r = stats::run(&p, &hidden())?;
            Ok(format!("{} drivers, {} routes", r.drivers, r.routes))
        },
    },
    StageDef {
        name: "split",
        deps: &["convert"],
        params: |c| json!(c.split),
        enabled: always,
        output: "split",
        run: |x| {
            let dir = x.path("split");
            std::fs::create_dir_all(&dir).map_err(io_at(&dir))?;
            let p = split::SplitParams { dataset: x.path("dataset"), out: x.splits(), force: true, config: x.cfg.split.clone() };
            let r = split::run(&p, &hidden())?;
            Ok(format!("{} ID / {} OOD drivers, {} test routes", r.id_drivers.len(), r.ood_drivers.len(), r.test_routes.len()))
        },
    },
    StageDef {
        name: "cluster",
        deps: &["convert", "split"],
        params: |c| json!(c.cluster),
        enabled: always,
        output: "clusters",
        run: |x| {
            let p = cluster::ClusterParams {
                dataset: x.path("dataset"),
                splits: x.splits(),
                out: x.path("clusters"),
                force: true,
                config: x.cfg.cluster.clone(),
            };
            let r = cluster::run(&p, &hidden())?;
            Ok(format!("k = {}, sizes {:?}", r.k, r.cluster_sizes))
        },
    },
    StageDef {
        name: "encoders",
        deps: &["convert", "split"],
        params: |c| json!(c.encoders.model),
        enabled: |c| c.encoders.enabled,
        output: "encoders",
        run: |x| {
            let p = encoders::TrainParams {
                dataset: x.path("dataset"),
                out: x.path("encoders"),
                config: x.cfg.encoders.model.clone(),
                splits: Some(x.splits()),
                resume: false,
                stop_after: None,
                force: true,
                source_root: None,
                composed_kernels: false,
            };
            let r = encoders::run_train(&p, &hidden(), &mut |_| {})?;
            let last = r.history.last();
            let show = |v: Option<&encoders::Retrieval>| v.map_or("-".to_string(), |h| format!("{:.2} (chance {:.2})", h.top1, h.chance_top1));
            Ok(format!(
                "{} epochs; held-out top-1 {}, zero-shot OOD top-1 {}",
                r.history.len(),
                show(last.and_then(|m| m.heldout.as_ref())),
                show(last.and_then(|m| m.ood.as_ref()))
            ))
        },
    },
    StageDef {
        name: "embed",
        deps: &["convert", "encoders"],
        params: |c| json!({"windows": c.encoders.embed_windows}),
        enabled: |c| c.encoders.enabled,
        output: "embeddings",
        run: |x| {
            let p = encoders::EmbedParams {
                model: x.path("encoders"),
                dataset: x.path("dataset"),
                out: x.path("embeddings"),
                windows: x.cfg.encoders.embed_windows,
                force: true,
                source_root: None,
            };
            let r = encoders::run_embed(&p, &hidden())?;
            Ok(format!("z_p of {} drivers ({} ID, {} OOD)", r.drivers, r.id_drivers, r.ood_drivers))
        },
    },
    StageDef {
        name: "augment",
        deps: &["convert", "stats", "split", "embed"],
        params: |c| json!(c.augment),
        enabled: |c| c.augment.enabled && c.encoders.enabled,
        output: "augment",
        run: |x| {
            let p = augment::AugmentParams {
                dataset: x.path("dataset"),
                embeddings: x.path("embeddings"),
                stats: x.path("stats"),
                out: x.path("augment"),
                splits: Some(x.splits()),
                force: true,
                config: x.cfg.augment.config.clone(),
            };
            let r = augment::run(&p, &hidden())?;
            Ok(format!("{} frames of {} routes augmented, {} counter-driver pairs", r.frames, r.routes, r.counter_drivers.len()))
        },
    },
    StageDef {
        name: "policy-train",
        deps: &["convert", "split", "embed", "augment"],
        params: |c| json!(c.policy.model),
        enabled: |c| c.policy.enabled && c.encoders.enabled && c.augment.enabled,
        output: "policy",
        run: |x| {
            let p = policy::TrainParams {
                dataset: x.path("dataset"),
                embeddings: x.path("embeddings"),
                augment: x.path("augment"),
                out: x.path("policy"),
                config: x.cfg.policy.model.clone(),
                splits: Some(x.splits()),
                resume: false,
                stop_after: None,
                force: true,
                source_root: None,
            };
            let r = policy::run_train(&p, &hidden())?;
            let dmw = r.variants.iter().find(|v| v.variant == policy::Variant::Dmw).and_then(|v| v.last.as_ref());
            let scales = dmw.map_or(String::new(), |h| {
                let s = |st: policy::Style| h.style.get(&st).map_or(f64::NAN, |e| e.speed_scale);
                format!("; dmw speed scale conservative x{:.2}, aggressive x{:.2}", s(policy::Style::Conservative), s(policy::Style::Aggressive))
            });
            Ok(format!("{} variants trained on {} frames{scales}", r.variants.len(), r.train_frames))
        },
    },
    StageDef {
        name: "policy-eval",
        deps: &["convert", "stats", "split", "embed", "cluster", "policy-train"],
        params: |c| json!(c.policy_eval),
        enabled: |c| c.policy_eval.enabled && c.policy.enabled && c.encoders.enabled && c.augment.enabled,
        output: "policy-eval",
        run: |x| {
            let p = policy::eval::EvalParams {
                policy: x.path("policy"),
                dataset: x.path("dataset"),
                splits: Some(x.splits()),
                embeddings: Some(x.path("embeddings")),
                clusters: Some(x.path("clusters")),
                out: x.path("policy-eval"),
                force: true,
                stats: x.cfg.stats.clone(),
                source_root: None,
                ratings: Vec::new(),
                config: x.cfg.policy_eval.config.clone(),
            };
            let r = policy::eval::run(&p, &hidden())?;
            let dmw = r
                .tables
                .table3
                .as_ref()
                .and_then(|t| t.id_mean.get("dmw/none").copied().flatten().zip(t.ood_mean.get("dmw/none").copied().flatten()));
            let ds_of = |src: &str| r.tables.table2.iter().find(|t| t.source == src).and_then(|t| t.summary.driving_score);
            let own = r.tables.table3.as_ref().and_then(|t| {
                t.id_mean.get(policy::eval::OWN_MODEL).copied().flatten().zip(t.ood_mean.get(policy::eval::OWN_MODEL).copied().flatten())
            });
            Ok(format!(
                "{} episodes in the {} world, {:.0}x real time{}{}{}",
                r.sources.iter().map(|s| s.episodes).sum::<usize>(),
                r.world.as_str(),
                r.timing.real_time_factor,
                ds_of("dmw/none").map_or(String::new(), |d| format!("; dmw DS {d:.1}")),
                dmw.map_or(String::new(), |(i, o)| format!(", AS {i:.2} ID / {o:.2} OOD")),
                own.map_or(String::new(), |(i, o)| format!(
                    "; own models DS {:.1}, AS {i:.2} / {o:.2}",
                    ds_of(policy::eval::OWN_MODEL).unwrap_or(f64::NAN)
                ))
            ))
        },
    },
    StageDef {
        name: "align-score",
        deps: &["convert", "cluster", "policy-eval"],
        params: |c| json!(c.align),
        enabled: always,
        output: "align",
        run: |x| {
            let eval = x.path("policy-eval");
            let scored =
                if x.cfg.policy_eval.enabled && eval.join("eval.json").is_file() { policy::eval::rollout_datasets(&eval)? } else { Vec::new() };
            let p = align::AlignParams {
                clusters: x.path("clusters"),
                dataset: Some(x.path("dataset")),
                scored,
                out: x.path("align"),
                force: true,
                config: x.cfg.align.clone(),
            };
            let r = align::run(&p, &hidden())?;
            let h = &r.sources[0];
            Ok(format!(
                "human logs AS {:.2} ID / {:.2} OOD, chance {:.2}",
                h.id.score.unwrap_or(f64::NAN),
                h.ood.score.unwrap_or(f64::NAN),
                r.chance_by_size
            ))
        },
    },
    StageDef {
        name: "study",
        deps: &["policy-eval"],
        params: |c| json!(c.study),
        enabled: |c| c.study.enabled && c.policy_eval.enabled && c.policy.enabled && c.encoders.enabled && c.augment.enabled,
        output: "study",
        run: |x| {
            let r = crate::study::panel::run(&x.path("policy-eval"), &x.path("study"), &x.cfg.study.config)?;
            let said: Vec<String> = r
                .studies
                .iter()
                .map(|(design, ratings)| {
                    let means: Vec<String> =
                        ratings.criteria.first().map_or_else(Vec::new, |c| c.methods.iter().map(|g| format!("{} {:.1}", g.method, g.mean)).collect());
                    format!("{design}: {} simulated ratings ({})", ratings.ratings, means.join(", "))
                })
                .collect();
            Ok(said.join("; "))
        },
    },
    StageDef {
        name: "export",
        deps: &["convert", "split", "embed", "augment"],
        params: |c| json!(c.export),
        enabled: |c| c.export.enabled,
        output: "export",
        run: |x| {
            let p = export::ExportParams {
                dataset: x.path("dataset"),
                splits: x.splits(),
                out: x.path("export"),
                embeddings: x.cfg.encoders.enabled.then(|| x.path("embeddings")),
                augment: (x.cfg.encoders.enabled && x.cfg.augment.enabled).then(|| x.path("augment")),
                force: true,
                source_root: None,
                config: x.cfg.export.config.clone(),
            };
            Ok(export::run(&p, &hidden())?.summary())
        },
    },
    StageDef {
        name: "report",
        deps: &[
            "validate",
            "stats",
            "split",
            "cluster",
            "encoders",
            "embed",
            "augment",
            "policy-train",
            "policy-eval",
            "align-score",
            "study",
            "export",
        ],
        params: |_| json!({}),
        enabled: always,
        output: "report",
        run: |x| {
            let path = report::write(&x.run_dir)?;
            Ok(path.display().to_string())
        },
    },
];

pub fn find(name: &str) -> Option<usize> {
    STAGES.iter().position(|s| s.name == name)
}

/// Whether a stage's output is there.
pub fn output_exists(run_dir: &Path, s: &StageDef) -> bool {
    run_dir.join(s.output).exists()
}
