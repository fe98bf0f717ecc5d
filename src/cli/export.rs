//! `pdd export`.

use super::progress_bar;
use anyhow::Result;
use clap::Args;
use pdd::export::{self, ExportParams};

#[derive(Args, Debug)]
pub struct ExportArgs {
    #[command(flatten)]
    params: ExportParams,
    /// Print index.json (the LeRobot export's summary for --format lerobot).
    #[arg(long)]
    json: bool,
}

pub fn export_cmd(a: ExportArgs) -> Result<i32> {
    let bar = progress_bar(!a.json, "export");
    let report = export::run(&a.params, &bar)?;
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("{}, written to {}", report.summary(), a.params.out.display());
    }
    Ok(0)
}
