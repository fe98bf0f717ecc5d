//! `pdd export`.

use super::progress_bar;
use anyhow::Result;
use clap::Args;
use pdd::export::{self, ExportParams};

#[derive(Args, Debug)]
pub struct ExportArgs {
    #[command(flatten)]
    params: ExportParams,
    /// Print index.json.
    #[arg(long)]
    json: bool,
}

pub fn export_cmd(a: ExportArgs) -> Result<i32> {
    let bar = progress_bar(!a.json, "export");
    let index = export::run(&a.params, &bar)?;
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
            a.params.out.display()
        );
    }
    Ok(0)
}
