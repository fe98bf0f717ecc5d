//! What the encoders write: the per-epoch metrics (JSON, CSV and a loss / accuracy plot
//! in SVG) and the embeddings (`user_embeddings.parquet`: driver_id, split, z_p as
//! list<float32>; `window_embeddings.parquet`: driver_id, route_id, frame_end, split, z_b).

use super::batch::{Corpus, Profiles};
use super::errors::EncodersError;
use super::{files, EmbedReport, EpochMetrics, Loaded};
use crate::artifact::Splits;
use crate::staging::io_at;
use crate::stats::plots::{color, esc, header};
use crate::stats::scan::Dataset;
use arrow::array::{ArrayRef, Float32Builder, Int64Array, ListBuilder, StringArray};
use arrow::record_batch::RecordBatch;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

pub fn write_metrics(dir: &Path, history: &[EpochMetrics]) -> Result<(), EncodersError> {
    let path = dir.join(files::METRICS);
    std::fs::write(&path, serde_json::to_vec_pretty(history)?).map_err(io_at(&path))?;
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
    let n = history.len().max(2) as f64;
    let panel = |s: &mut String, x0: f64, title: &str, series: &[(&str, Vec<Option<f64>>)], chance: &[(&str, Option<f64>)]| {
        let (pw, ph, top) = (320.0, 250.0, 50.0);
        let all: Vec<f64> = series.iter().flat_map(|(_, v)| v.iter().flatten().copied()).chain(chance.iter().filter_map(|c| c.1)).filter(|v| v.is_finite()).collect();
        let lo = all.iter().cloned().fold(f64::INFINITY, f64::min).min(0.0);
        let hi = all.iter().cloned().fold(f64::NEG_INFINITY, f64::max).max(lo + 1e-9);
        let px = |i: usize| x0 + pw * i as f64 / (n - 1.0);
        let py = |v: f64| top + ph - ph * (v - lo) / (hi - lo);
        let _ = writeln!(s, "<text x=\"{}\" y=\"40\" text-anchor=\"middle\">{}</text>", x0 + pw / 2.0, esc(title));
        let _ = writeln!(s, "<rect x=\"{x0}\" y=\"{top}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"#999\"/>");
        for k in 0..=4 {
            let v = lo + (hi - lo) * k as f64 / 4.0;
            let _ = writeln!(s, "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{v:.2}</text>", x0 - 4.0, py(v) + 4.0);
        }
        let _ = writeln!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">epoch (1..{})</text>", x0 + pw / 2.0, top + ph + 20.0, history.len());
        for (ci, (name, vals)) in series.iter().enumerate() {
            let pts: Vec<String> = vals.iter().enumerate().filter_map(|(i, v)| v.filter(|x| x.is_finite()).map(|v| format!("{:.1},{:.1}", px(i), py(v)))).collect();
            let c = color(ci, series.len() + 1);
            let _ = writeln!(s, "<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"2\" points=\"{}\"/>", pts.join(" "));
            let _ = writeln!(s, "<text x=\"{}\" y=\"{}\" fill=\"{c}\">— {}</text>", x0 + 6.0, top + ph + 36.0 + 13.0 * ci as f64, esc(name));
        }
        for (ci, (name, v)) in chance.iter().enumerate() {
            if let Some(v) = v {
                let _ = writeln!(s, "<line x1=\"{x0}\" x2=\"{}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#777\" stroke-dasharray=\"4 3\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\" fill=\"#777\">{}</text>", x0 + pw, py(*v), py(*v), x0 + pw - 4.0, py(*v) - 3.0 - 12.0 * ci as f64, esc(name));
            }
        }
    };
    let get = |f: &dyn Fn(&EpochMetrics) -> Option<f64>| history.iter().map(f).collect::<Vec<_>>();
    panel(
        &mut s,
        60.0,
        "InfoNCE",
        &[("train", get(&|m| Some(m.train_info_nce))), ("held-out routes", get(&|m| m.heldout.as_ref().map(|r| r.info_nce)))],
        &[],
    );
    let last = history.last();
    panel(
        &mut s,
        420.0,
        "top-1 retrieval",
        &[("held-out routes", get(&|m| m.heldout.as_ref().map(|r| r.top1))), ("zero-shot OOD", get(&|m| m.ood.as_ref().map(|r| r.top1)))],
        &[
            ("chance (held-out)", last.and_then(|m| m.heldout.as_ref().map(|r| r.chance_top1))),
            ("chance (OOD)", last.and_then(|m| m.ood.as_ref().map(|r| r.chance_top1))),
        ],
    );
    s.push_str("</svg>\n");
    s
}

fn split_of(splits: &Splits, d: &str) -> &'static str {
    if splits.id_drivers.iter().any(|x| x == d) {
        "id"
    } else if splits.is_ood(d) {
        "ood"
    } else {
        "none"
    }
}

fn list_column(rows: &[Vec<f32>]) -> ArrayRef {
    let mut b = ListBuilder::new(Float32Builder::new());
    for r in rows {
        b.append_value(r.iter().map(|x| Some(*x)));
    }
    Arc::new(b.finish())
}

fn write_batch(path: &Path, cols: Vec<(&str, ArrayRef)>) -> Result<(), EncodersError> {
    let bad = |e: String| EncodersError::Data { path: path.into(), reason: e };
    let batch = RecordBatch::try_from_iter(cols).map_err(|e| bad(e.to_string()))?;
    let f = std::fs::File::create(path).map_err(io_at(path))?;
    let props = parquet::file::properties::WriterProperties::builder().set_created_by(format!("pdd {}", env!("CARGO_PKG_VERSION"))).build();
    let mut w = parquet::arrow::ArrowWriter::try_new(f, batch.schema(), Some(props)).map_err(|e| bad(e.to_string()))?;
    w.write(&batch).map_err(|e| bad(e.to_string()))?;
    w.close().map_err(|e| bad(e.to_string()))?;
    Ok(())
}

/// Writes the embeddings into `dir`.
pub fn embed(l: &Loaded, ds: &Dataset, dir: &Path, windows: bool) -> Result<EmbedReport, EncodersError> {
    let profiles = Profiles::read(ds)?;
    let drivers = profiles.drivers();
    let batch = super::tokenizer::encode(&l.tokenizer, &profiles.texts(&drivers)?, l.config.text.max_tokens)?;
    let z: Vec<Vec<f32>> = l.model.profiles(&batch)?.to_vec2()?;
    let splits: Vec<&str> = drivers.iter().map(|d| split_of(&l.splits, d)).collect();
    write_batch(
        &dir.join(crate::augment::EMBEDDINGS_FILE),
        vec![
            ("driver_id", Arc::new(StringArray::from_iter_values(&drivers)) as ArrayRef),
            ("split", Arc::new(StringArray::from_iter_values(&splits)) as ArrayRef),
            ("z_p", list_column(&z)),
        ],
    )?;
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
        let sp: Vec<&str> = d.iter().map(|d| split_of(&l.splits, d)).collect();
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
