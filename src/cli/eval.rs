//! The evaluation commands: `pdd split`, `pdd cluster`, and the leakage check of
//! `pdd validate` on artifacts.

use anyhow::{Context, Result};
use clap::Args;
use pdd::align::{self, AlignParams};
use pdd::augment::{self, AugmentParams, Ratio};
use pdd::cluster::{self, ClusterParams};
use pdd::convert::SourceKind;
use pdd::split::{self, SplitParams};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct SplitArgs {
    /// A converted dataset.
    dataset: PathBuf,
    /// Output file.
    #[arg(long, default_value = "splits.json")]
    out: PathBuf,
    /// Number of out-of-distribution drivers, drawn with the seed.
    #[arg(long, default_value_t = 5)]
    ood: usize,
    /// Name the out-of-distribution drivers instead (comma-separated, e.g. D26,D27).
    #[arg(long, value_delimiter = ',')]
    ood_drivers: Option<Vec<String>>,
    /// Test routes per scenario type (the rest are training routes).
    #[arg(long, default_value_t = 3)]
    test_routes_per_type: usize,
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Replace the output file if it exists.
    #[arg(long)]
    force: bool,
    /// Print the split as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
pub struct ClusterArgs {
    /// A converted dataset.
    dataset: PathBuf,
    /// splits.json of `pdd split` (features come from training routes only).
    #[arg(long, default_value = "splits.json")]
    splits: PathBuf,
    /// Output folder (clusters.json, pca.svg, artifact.json).
    #[arg(long, default_value = "pdd-clusters")]
    out: PathBuf,
    /// A fixed number of clusters (default: chosen by silhouette in --k-range).
    #[arg(long, conflicts_with = "k_range")]
    k: Option<usize>,
    /// Range of k for the silhouette choice, MIN..MAX.
    #[arg(long, default_value = "2..6")]
    k_range: String,
    /// k-means restarts (k-means++ seeding; the lowest inertia is kept).
    #[arg(long, default_value_t = 10)]
    restarts: usize,
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Behaviour features (comma-separated column names of the statistics tables).
    #[arg(long, value_delimiter = ',', default_values_t = cluster::hyperparams::DEFAULT_FEATURES.map(String::from))]
    features: Vec<String>,
    /// Compare raw route features instead of standardizing them against each route's
    /// in-distribution drivers.
    #[arg(long)]
    no_route_normalization: bool,
    /// Replace the output folder if it exists.
    #[arg(long)]
    force: bool,
    /// Print clusters.json.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
pub struct AlignArgs {
    /// `pdd cluster`'s output folder.
    #[arg(long, default_value = "pdd-clusters")]
    clusters: PathBuf,
    /// Roll-outs tagged with their conditioning driver (driver_id) and test route: a converted
    /// dataset, or raw folders converted first (--source). Without it, only the human replay.
    #[arg(long)]
    rollouts: Option<PathBuf>,
    /// Layout of raw roll-outs.
    #[arg(long, value_enum, default_value = "pdd-raw")]
    source: SourceKind,
    /// Name of the roll-outs in the report.
    #[arg(long, default_value = "policy")]
    name: String,
    /// Dataset of the human replay (default: the one the clusters were made from).
    #[arg(long)]
    dataset: Option<PathBuf>,
    /// EVAL_DIR of `pdd policy eval`: also score every variant's roll-outs (no instruction).
    #[arg(long)]
    policy_eval: Option<PathBuf>,
    /// Output folder (align_score.json, .md, .html).
    #[arg(long, default_value = "pdd-align")]
    out: PathBuf,
    /// Replace the output folder if it exists.
    #[arg(long)]
    force: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

pub fn align_cmd(a: AlignArgs) -> Result<i32> {
    let p = AlignParams {
        clusters: a.clusters,
        rollouts: a.rollouts,
        rollout_source: a.source,
        rollout_name: a.name,
        dataset: a.dataset,
        policy_eval: a.policy_eval,
        out: a.out.clone(),
        force: a.force,
    };
    let r = align::run(&p)?;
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
            a.out.join("align_score.html").display()
        );
    }
    Ok(0)
}

#[derive(Args, Debug)]
pub struct AugmentArgs {
    /// A converted dataset.
    dataset: PathBuf,
    /// Folder with user_embeddings.parquet (driver_id, z_p).
    #[arg(long)]
    embeddings: PathBuf,
    /// `pdd stats` output (route_stats.parquet).
    #[arg(long)]
    stats: PathBuf,
    /// Output folder (augmented.parquet, summary.json).
    #[arg(long, default_value = "pdd-augment")]
    out: PathBuf,
    /// Only in-distribution drivers and training routes of this split.
    #[arg(long)]
    splits: Option<PathBuf>,
    /// Scale: `target` = ā^u/ā^m (m's route means become u's), `paper` = ā^m/ā^u as printed.
    #[arg(long, value_enum, default_value = "target")]
    ratio: Ratio,
    /// Replace the output folder if it exists.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn augment_cmd(a: AugmentArgs) -> Result<i32> {
    let p = AugmentParams {
        dataset: a.dataset,
        embeddings: a.embeddings,
        stats: a.stats,
        out: a.out.clone(),
        splits: a.splits,
        ratio: a.ratio,
        force: a.force,
    };
    let r = augment::run(&p)?;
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
            a.out.display()
        );
    }
    Ok(0)
}

pub fn split_cmd(a: SplitArgs) -> Result<i32> {
    let p = SplitParams {
        dataset: a.dataset,
        out: a.out,
        ood: a.ood,
        ood_drivers: a.ood_drivers,
        test_routes_per_type: a.test_routes_per_type,
        seed: a.seed,
        force: a.force,
    };
    let s = split::run(&p)?;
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
    let (k_min, k_max) = parse_range(&a.k_range)?;
    let p = ClusterParams {
        dataset: a.dataset,
        splits: a.splits,
        out: a.out.clone(),
        k: a.k,
        k_min,
        k_max,
        restarts: a.restarts,
        seed: a.seed,
        features: a.features,
        route_normalization: !a.no_route_normalization,
        force: a.force,
        ..ClusterParams::default()
    };
    let c = cluster::run(p)?;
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
            a.out.display()
        );
    }
    Ok(0)
}

pub fn validate_artifact_cmd(dir: &Path, json: bool) -> Result<i32> {
    let (meta, leaks) = pdd::artifact::validate_artifact(dir)?;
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
