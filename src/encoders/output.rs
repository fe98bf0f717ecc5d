//! What the encoders write: the per-epoch metrics (JSON, CSV and a loss / accuracy plot
//! in SVG) and the embeddings (`user_embeddings.parquet`: driver_id, split, z_p as
//! list<float32>; `window_embeddings.parquet`: driver_id, route_id, frame_end, split, z_b).

use super::batch::{Corpus, Profiles};
use super::error::EncodersError;
use super::{files, EmbedReport, EpochMetrics, Loaded};
use crate::dataset::embeddings::{list_column, write_batch};
use crate::dataset::Dataset;
use crate::error::io_at;
use crate::stats::plots::{header, line_panel as panel};
use arrow::array::{ArrayRef, Int64Array, StringArray};
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

pub fn write_metrics(dir: &Path, history: &[EpochMetrics]) -> Result<(), EncodersError> {
    let path = dir.join(files::METRICS);
    crate::files::write_json(&path, history)?;
    let mut csv = String::from("epoch,step,lr,temperature,train_info_nce,heldout_info_nce,heldout_top1,heldout_top5,heldout_chance_top1,heldout_chance_top5,heldout_route_top1,ood_info_nce,ood_top1,ood_top5,ood_chance_top1,ood_chance_top5,ood_route_top1,steps_per_s,windows_per_s\n");
    // The retrieval columns of one evaluation set, empty where it had no windows.
    let cells = |r: Option<&super::Retrieval>| -> String {
        match r {
            Some(r) => format!("{},{},{},{},{},{}", r.info_nce, r.top1, r.top5, r.chance_top1, r.chance_top5, r.route_top1),
            None => ",,,,,".into(),
        }
    };
    for m in history {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{}",
            m.epoch,
            m.step,
            m.lr,
            m.temperature,
            m.train_info_nce,
            cells(m.heldout.as_ref()),
            cells(m.ood.as_ref()),
            m.steps_per_s,
            m.windows_per_s
        );
    }
    let path = dir.join(files::METRICS_CSV);
    std::fs::write(&path, csv).map_err(io_at(&path))?;
    let path = dir.join(files::LOSS_PLOT);
    std::fs::write(&path, plot(history)).map_err(io_at(&path))?;
    Ok(())
}

/// Two panels: InfoNCE (train, held-out) and top-1 accuracy (held-out, zero-shot) per
/// epoch, chance levels dashed.
pub fn plot(history: &[EpochMetrics]) -> String {
    let (w, h) = (760.0, 360.0);
    let mut s = header("Encoders: InfoNCE and top-1 retrieval per epoch", w, h);
    let get = |f: &dyn Fn(&EpochMetrics) -> Option<f64>| history.iter().map(f).collect::<Vec<_>>();
    panel(
        &mut s,
        60.0,
        "InfoNCE",
        "epoch",
        &[("train", get(&|m| Some(m.train_info_nce))), ("held-out routes", get(&|m| m.heldout.as_ref().map(|r| r.info_nce)))],
        &[],
    );
    let last = history.last();
    panel(
        &mut s,
        420.0,
        "top-1 retrieval",
        "epoch",
        &[("held-out routes", get(&|m| m.heldout.as_ref().map(|r| r.top1))), ("zero-shot OOD", get(&|m| m.ood.as_ref().map(|r| r.top1)))],
        &[
            ("chance (held-out)", last.and_then(|m| m.heldout.as_ref().map(|r| r.chance_top1))),
            ("chance (OOD)", last.and_then(|m| m.ood.as_ref().map(|r| r.chance_top1))),
        ],
    );
    s.push_str("</svg>\n");
    s
}

/// Writes the embeddings into `dir`.
pub fn embed(l: &Loaded, ds: &Dataset, dir: &Path, windows: bool) -> Result<EmbedReport, EncodersError> {
    let profiles = Profiles::read(ds)?;
    let drivers = profiles.drivers();
    let batch = super::tokenizer::encode(&l.tokenizer, &profiles.texts(&drivers)?, l.config.text.max_tokens)?;
    let z: Vec<Vec<f32>> = l.model.profiles(&batch)?.to_vec2()?;
    let splits: Vec<&str> = drivers.iter().map(|d| l.splits.split_of(d)).collect();
    crate::dataset::embeddings::write(dir, &drivers, &splits, &z)?;
    let mut n_windows = 0;
    if windows {
        // Every driver with a profile is a candidate here; labels are not used.
        let mut s = l.splits.clone();
        s.id_drivers = drivers.clone();
        s.ood_drivers.clear();
        s.test_routes.clear();
        let corpus = Corpus::load(ds, &profiles, &s, &l.config, &l.tokenizer, Some(l.norm.clone()))?;
        let all: Vec<usize> = (0..corpus.routes.len()).collect();
        let ws = super::data::windows(&corpus.routes, &all, l.config.route.window, l.config.route.eval_stride);
        let zb: Vec<Vec<f32>> = super::evaluate::window_embeddings(&l.model, &corpus, &ws, &l.config)?.to_vec2()?;
        let d: Vec<&str> = ws.iter().map(|w| corpus.routes[w.route].driver.as_str()).collect();
        let r: Vec<&str> = ws.iter().map(|w| corpus.routes[w.route].route.as_str()).collect();
        let f: Vec<i64> = ws.iter().map(|w| corpus.routes[w.route].frames[w.end]).collect();
        let sp: Vec<&str> = d.iter().map(|d| l.splits.split_of(d)).collect();
        write_batch(
            &dir.join(files::WINDOW_EMBEDDINGS),
            vec![
                ("driver_id", Arc::new(StringArray::from_iter_values(&d)) as ArrayRef),
                ("route_id", Arc::new(StringArray::from_iter_values(&r)) as ArrayRef),
                ("frame_end", Arc::new(Int64Array::from(f)) as ArrayRef),
                ("split", Arc::new(StringArray::from_iter_values(&sp)) as ArrayRef),
                ("z_b", list_column(&zb)),
            ],
        )?;
        n_windows = ws.len();
    }
    Ok(EmbedReport {
        out: dir.into(),
        drivers: drivers.len(),
        id_drivers: splits.iter().filter(|s| **s == "id").count(),
        ood_drivers: splits.iter().filter(|s| **s == "ood").count(),
        windows: n_windows,
        embedding_dim: l.config.embedding_dim,
    })
}
