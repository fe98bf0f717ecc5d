//! The evaluation commands: `pdd split`, `pdd cluster`, `pdd align-score`, `pdd augment`,
//! and the leakage check of `pdd validate` on artifacts.

use super::progress_bar;
use anyhow::{Context, Result};
use clap::Args;
use pdd::align::{self, AlignParams};
use pdd::augment::{self, AugmentParams};
use pdd::cluster::{self, ClusterParams};
use pdd::split::{self, SplitParams};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct SplitArgs {
    #[command(flatten)]
    params: SplitParams,
    /// Print the split as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
pub struct ClusterArgs {
    #[command(flatten)]
    params: ClusterParams,
    /// Shorthand for --k-min and --k-max, as MIN..MAX.
    #[arg(long, conflicts_with = "k")]
    k_range: Option<String>,
    /// Print clusters.json.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
pub struct AlignArgs {
    #[command(flatten)]
    params: AlignParams,
    /// EVAL_DIR of `pdd policy eval`: also score every variant's roll-outs (no instruction).
    #[arg(long)]
    policy_eval: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

pub fn align_cmd(a: AlignArgs) -> Result<i32> {
    let mut p = a.params;
    if let Some(eval) = &a.policy_eval {
        p.scored.extend(pdd::policy::eval::rollout_datasets(eval).context("--policy-eval")?);
    }
    let r = align::run(&p, &progress_bar(!a.json, "align-score"))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        for s in &r.sources {
            let f = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.2}"));
            println!("{:<14} AS: ID {} ({} drivers), OOD {} ({} drivers)", s.source, f(s.id.score), s.id.drivers, f(s.ood.score), s.ood.drivers);
        }
        println!(
            "chance {:.2} (by cluster size), {:.2} (uniform); report in {}",
            r.chance_by_size,
            r.chance_uniform,
            p.out.join("align_score.html").display()
        );
    }
    Ok(0)
}

#[derive(Args, Debug)]
pub struct AugmentArgs {
    #[command(flatten)]
    params: AugmentParams,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn augment_cmd(a: AugmentArgs) -> Result<i32> {
    let r = augment::run(&a.params, &progress_bar(!a.json, "augment"))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "{} frames of {} routes augmented ({} drivers with counter-drivers; {} guarded scales, {} clipped values, {} skipped) written to {}",
            r.frames,
            r.routes,
            r.counter_drivers.len(),
            r.guarded_scales,
            r.clipped_values,
            r.skipped.len(),
            a.params.out.display()
        );
    }
    Ok(0)
}

pub fn split_cmd(a: SplitArgs) -> Result<i32> {
    let p = a.params;
    let s = split::run(&p, &progress_bar(!a.json, "split"))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        println!(
            "{} in-distribution and {} out-of-distribution drivers ({}); {} training and {} test routes ({}) written to {}",
            s.id_drivers.len(),
            s.ood_drivers.len(),
            s.ood_drivers.join(","),
            s.train_routes.len(),
            s.test_routes.len(),
            s.test_routes.join(","),
            p.out.display()
        );
    }
    Ok(0)
}

fn parse_range(s: &str) -> Result<(usize, usize)> {
    let (lo, hi) = s.split_once("..").with_context(|| format!("--k-range `{s}`: expected MIN..MAX"))?;
    Ok((lo.trim().parse().context("--k-range: bad MIN")?, hi.trim().trim_start_matches('=').parse().context("--k-range: bad MAX")?))
}

pub fn cluster_cmd(a: ClusterArgs) -> Result<i32> {
    let mut p = a.params;
    if let Some(range) = &a.k_range {
        (p.config.k_min, p.config.k_max) = parse_range(range)?;
    }
    let c = cluster::run(&p, &progress_bar(!a.json, "cluster"))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        let sil = c.silhouette.map(|s| format!(", silhouette {s:.3}")).unwrap_or_default();
        println!(
            "{} drivers in {} clusters of sizes {:?} ({}{sil}) written to {}",
            c.drivers.len(),
            c.k,
            c.cluster_sizes,
            c.k_selection.method,
            p.out.display()
        );
        for line in c.fit_notes() {
            println!("{line}");
        }
    }
    Ok(0)
}

pub fn validate_artifact_cmd(dir: &Path, json: bool) -> Result<i32> {
    let (meta, leaks) = pdd::dataset::artifact::validate_artifact(dir)?;
    if json {
        println!("{}", serde_json::json!({"kind": meta.kind, "splits": meta.splits, "leaks": leaks}));
    } else {
        for l in &leaks {
            println!("{}: {}: {}", dir.display(), l.what, l.items.join(", "));
        }
        println!("{} artifact {}: split {}, {} leakage problems", meta.kind, dir.display(), meta.splits, leaks.len());
    }
    Ok(if leaks.is_empty() { 0 } else { 1 })
}
