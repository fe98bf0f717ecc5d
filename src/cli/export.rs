//! `pdd export`.

use super::progress_bar;
use anyhow::{Context, Result};
use clap::Args;
use pdd::export::{self, ExportImages, ExportParams, ShardFormat};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// A converted dataset.
    dataset: PathBuf,
    /// splits.json of `pdd split`.
    #[arg(long, default_value = "splits.json")]
    splits: PathBuf,
    /// Output folder (tar shards and index.json).
    #[arg(long, default_value = "pdd-shards")]
    out: PathBuf,
    /// Shard format: WebDataset tar shards, or Hugging Face style Parquet shards.
    #[arg(long, value_enum, default_value = "webdataset")]
    format: ShardFormat,
    /// Frames per sample.
    #[arg(long, default_value_t = 4)]
    window: usize,
    /// Frames between window starts.
    #[arg(long, default_value_t = 4)]
    stride: usize,
    /// Largest shard size, e.g. 256MB, 1GB, 500kB.
    #[arg(long, default_value = "256MB")]
    shard_size: String,
    /// Images: the original JPEGs, or the dataset's thumbnails.
    #[arg(long, value_enum, default_value = "jpeg")]
    images: ExportImages,
    /// Seed of the shuffle.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Routes held in memory and shuffled together.
    #[arg(long, default_value_t = 16)]
    buffer_routes: usize,
    /// A folder with user_embeddings.parquet: samples get their driver's z_p.
    #[arg(long)]
    embeddings: Option<PathBuf>,
    /// `pdd augment`'s output folder: samples get their frames' augmented actions.
    #[arg(long)]
    augment: Option<PathBuf>,
    /// Replace the output folder if it exists.
    #[arg(long)]
    force: bool,
    /// Print index.json.
    #[arg(long)]
    json: bool,
}

fn parse_bytes(s: &str) -> Result<u64> {
    let t = s.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let n: f64 = num.parse().with_context(|| format!("--shard-size `{s}`: bad number"))?;
    let mult = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "kb" | "k" | "kib" => 1024.0,
        "mb" | "m" | "mib" => 1024.0 * 1024.0,
        "gb" | "g" | "gib" => 1024.0 * 1024.0 * 1024.0,
        u => anyhow::bail!("--shard-size `{s}`: unknown unit `{u}`"),
    };
    Ok((n * mult) as u64)
}

pub fn export_cmd(a: ExportArgs) -> Result<i32> {
    let p = ExportParams {
        dataset: a.dataset,
        splits: a.splits,
        out: a.out.clone(),
        format: a.format,
        window: a.window,
        stride: a.stride,
        shard_size_bytes: parse_bytes(&a.shard_size)?,
        images: a.images,
        seed: a.seed,
        buffer_routes: a.buffer_routes,
        embeddings: a.embeddings,
        augment: a.augment,
        force: a.force,
    };
    let bar = progress_bar(!a.json, "export");
    let index = export::run(&p, &bar)?;
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&index)?);
    } else {
        let per: Vec<String> = index.samples.iter().map(|(s, n)| format!("{s} {n}")).collect();
        let bytes: u64 = index.shards.iter().map(|s| s.bytes).sum();
        println!(
            "{} samples ({}) in {} shards, {:.1} MB, written to {}",
            index.samples.values().sum::<u64>(),
            per.join(", "),
            index.shards.len(),
            bytes as f64 / 1e6,
            a.out.display()
        );
    }
    Ok(0)
}
