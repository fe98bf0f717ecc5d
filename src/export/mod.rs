//! `pdd export`: training shards for PyTorch. A sample is a window of K frames of one
//! route: camera images, ego state, human and expert actions, target points, and the
//! driver's id and profile text. Samples are grouped by split (train: in-distribution
//! drivers on training routes; id_test and ood_test: test routes), shuffled
//! deterministically for a seed within a bounded buffer of routes, and written as
//! WebDataset tar shards ([`webdataset`]) or Hugging Face style Parquet shards
//! ([`hf_parquet`]) of bounded size, with `index.json` listing every shard (samples, bytes,
//! sha256) and describing every feature ([`features`]).

pub mod features;
pub mod hf_parquet;
pub mod sample;
pub mod source;
pub mod tar;
pub mod webdataset;

use crate::artifact::Splits;
use crate::checksum::sha256_hex;
use crate::rng::Rng;
use crate::staging::Staging;
use crate::stats::cells::{f64_col, str_col};
use crate::stats::error::PolarsContext;
use crate::stats::scan::Dataset;
use features::{FeatureDoc, GROUPS};
use polars::prelude::*;
use serde::{Deserialize, Serialize};
use source::{ImageSource, RouteData};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub const SHARDS_FORMAT: &str = "pdd-shards/1";
pub const SPLIT_NAMES: [&str; 3] = ["train", "id_test", "ood_test"];

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ExportImages {
    /// The original JPEG bytes, one `.jpg` per frame.
    #[default]
    Jpeg,
    /// The dataset's thumbnails (convert --images thumbnails), as a uint8 (K, H, W, 3) array.
    Thumbnails,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ShardFormat {
    /// `{split}-{000000..}.tar`, the files of a sample sharing a key.
    #[default]
    Webdataset,
    /// `data/{split}-00000-of-000NN.parquet`, one row per sample.
    Parquet,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExportParams {
    pub dataset: PathBuf,
    pub splits: PathBuf,
    pub out: PathBuf,
    /// Default webdataset.
    pub format: ShardFormat,
    /// Frames per sample. Default 4.
    pub window: usize,
    /// Frames between the starts of consecutive windows of a route. Default 4.
    pub stride: usize,
    /// Upper bound of a shard's size in bytes (a single larger sample gets a shard of its
    /// own). Default 256 MiB.
    pub shard_size_bytes: u64,
    pub images: ExportImages,
    /// Default 7.
    pub seed: u64,
    /// Routes held in memory and shuffled together. Default 16.
    pub buffer_routes: usize,
    /// A folder with user_embeddings.parquet: each sample gets its driver's z_p.
    pub embeddings: Option<PathBuf>,
    /// `pdd augment`'s output: each sample gets the augmented actions of its frames.
    pub augment: Option<PathBuf>,
    pub force: bool,
}

impl Default for ExportParams {
    fn default() -> Self {
        ExportParams {
            dataset: PathBuf::from("pdd-dataset"),
            splits: PathBuf::from("splits.json"),
            out: PathBuf::from("pdd-shards"),
            format: ShardFormat::Webdataset,
            window: 4,
            stride: 4,
            shard_size_bytes: 256 << 20,
            images: ExportImages::Jpeg,
            seed: 7,
            buffer_routes: 16,
            embeddings: None,
            augment: None,
            force: false,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    Dataset(#[from] crate::stats::StatsError),
    #[error(transparent)]
    Artifact(#[from] crate::artifact::ArtifactError),
    #[error("invalid parameter `{field}`: {reason}")]
    Params { field: &'static str, reason: String },
    #[error("{path}: {reason}")]
    Data { path: PathBuf, reason: String },
    #[error(transparent)]
    Output(#[from] crate::staging::OutputError),
    #[error("{0}")]
    Json(#[from] serde_json::Error),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> crate::staging::OutputError {
    crate::staging::io_at(path)
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShardEntry {
    pub file: String,
    pub split: String,
    pub samples: u64,
    pub bytes: u64,
    pub sha256: String,
}

/// `index.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShardIndex {
    pub format: String,
    pub shard_format: ShardFormat,
    pub dataset: String,
    pub splits_file: String,
    pub splits_sha256: String,
    pub window: usize,
    pub stride: usize,
    pub seed: u64,
    pub images: ExportImages,
    pub samples: BTreeMap<String, u64>,
    pub features: Vec<FeatureDoc>,
    pub shards: Vec<ShardEntry>,
}

enum Sink {
    Tar(webdataset::TarSink),
    Parquet(hf_parquet::ParquetSink),
}

impl Sink {
    fn add(&mut self, s: &sample::Sample) -> std::io::Result<()> {
        match self {
            Sink::Tar(t) => t.add(s),
            Sink::Parquet(p) => p.add(s),
        }
    }

    fn finish(self) -> std::io::Result<Vec<ShardEntry>> {
        match self {
            Sink::Tar(t) => t.finish(),
            Sink::Parquet(p) => p.finish(),
        }
    }
}

/// Route rows of the dataset: (driver, route) -> (scenario, scenario type).
type RouteMeta = BTreeMap<(String, String), (String, String)>;

fn route_meta(ds: &Dataset) -> Result<RouteMeta, ExportError> {
    let df = ds.routes()?.collect().at(&ds.root)?;
    let (d, r, s, t) = (str_col(&df, "driver_id")?, str_col(&df, "route_id")?, str_col(&df, "scenario")?, str_col(&df, "scenario_type")?);
    Ok((0..df.height()).map(|i| ((d[i].clone(), r[i].clone()), (s[i].clone(), t[i].clone()))).collect())
}

/// The (driver, route) pairs of each split group.
pub fn groups(splits: &Splits, routes: &RouteMeta) -> BTreeMap<&'static str, Vec<(String, String)>> {
    let mut out: BTreeMap<&'static str, Vec<(String, String)>> = SPLIT_NAMES.iter().map(|s| (*s, Vec::new())).collect();
    for (d, r) in routes.keys() {
        let group = match (splits.is_ood(d), splits.is_test_route(r)) {
            (false, false) if splits.id_drivers.contains(d) => "train",
            (false, true) if splits.id_drivers.contains(d) => "id_test",
            (true, true) => "ood_test",
            _ => continue,
        };
        out.get_mut(group).expect("known group").push((d.clone(), r.clone()));
    }
    out
}

fn sample_key(d: &str, r: &str, start: i64) -> String {
    format!("{d}_{r}_{start:06}").replace('.', "-")
}

pub fn run(p: &ExportParams, progress: &indicatif::ProgressBar) -> Result<ShardIndex, ExportError> {
    if p.window == 0 || p.stride == 0 || p.buffer_routes == 0 {
        return Err(ExportError::Params { field: "window", reason: "window, stride and buffer must be positive".into() });
    }
    if p.shard_size_bytes < 4096 {
        return Err(ExportError::Params { field: "shard_size_bytes", reason: "at least 4096 bytes".into() });
    }
    if p.out.exists() && !p.force {
        return Err(crate::staging::OutputError::Exists(p.out.clone()).into());
    }
    let ds = Dataset::open(&p.dataset)?;
    let splits_bytes = std::fs::read(&p.splits).map_err(io(&p.splits))?;
    let splits = Splits::read(&p.splits)?;
    let image_source = match (p.images, ds.manifest.image_mode) {
        (ExportImages::Thumbnails, crate::convert::ImageMode::Thumbnails) => ImageSource::Thumbnails,
        (ExportImages::Thumbnails, m) => {
            return Err(ExportError::Params {
                field: "images",
                reason: format!("thumbnails need a dataset converted with --images thumbnails (this one: {})", m.as_str()),
            })
        }
        (ExportImages::Jpeg, crate::convert::ImageMode::Embed) => ImageSource::EmbeddedJpeg,
        (ExportImages::Jpeg, _) => ImageSource::SourceJpeg,
    };
    let source_root = PathBuf::from(&ds.manifest.source_root);
    let routes = route_meta(&ds)?;
    let texts = ds.profile_texts()?;
    let groups = groups(&splits, &routes);
    let extras = Extras {
        z: p.embeddings
            .as_deref()
            .map(crate::augment::read_embeddings)
            .transpose()
            .map_err(|e| ExportError::Data { path: p.embeddings.clone().unwrap_or_default(), reason: e.to_string() })?,
        aug: p.augment.as_deref().map(read_augmented).transpose()?,
    };
    let z_dim = extras.z.as_ref().and_then(|z| z.values().next().map(Vec::len));
    progress.set_length(groups.values().map(|v| v.len() as u64).sum());

    let staging = Staging::begin(&p.out).map_err(io(&p.out))?;
    let mut shards = Vec::new();
    let mut samples = BTreeMap::new();
    let mut thumb_size = None;
    for (split, mut pairs) in groups {
        Rng::stream(p.seed, &[Rng::label("export"), Rng::label(split)]).shuffle(&mut pairs);
        let mut sink = match p.format {
            ShardFormat::Webdataset => Sink::Tar(webdataset::TarSink::new(staging.tmp.clone(), split, p.shard_size_bytes, p.window)),
            ShardFormat::Parquet => {
                std::fs::create_dir_all(staging.tmp.join("data")).map_err(io(&staging.tmp))?;
                Sink::Parquet(hf_parquet::ParquetSink::new(staging.tmp.clone(), split, p.shard_size_bytes, p.images == ExportImages::Jpeg))
            }
        };
        let mut n_samples = 0u64;
        for (chunk_no, chunk) in pairs.chunks(p.buffer_routes).enumerate() {
            let loaded: Vec<RouteData> =
                chunk.iter().map(|(d, r)| source::load(&ds.root, &source_root, d, r, image_source)).collect::<Result<_, _>>()?;
            let mut windows: Vec<(usize, usize)> = Vec::new();
            for (i, rd) in loaded.iter().enumerate() {
                let n = rd.frames.len();
                let mut s = 0;
                while s + p.window <= n {
                    windows.push((i, s));
                    s += p.stride;
                }
            }
            Rng::stream(p.seed, &[Rng::label("export"), Rng::label(split), chunk_no as u64]).shuffle(&mut windows);
            for (i, s) in windows {
                let (d, r) = &chunk[i];
                let rd = &loaded[i];
                thumb_size = thumb_size.or(rd.thumb_size);
                let sample = make_sample(p, split, d, r, rd, s, &routes, &texts, &extras)?;
                sink.add(&sample).map_err(io(&staging.tmp))?;
                n_samples += 1;
            }
            progress.inc(chunk.len() as u64);
        }
        shards.extend(sink.finish().map_err(io(&staging.tmp))?);
        samples.insert(split.to_string(), n_samples);
    }

    let (image_file, image_dtype, image_shape, image_doc) = match p.images {
        ExportImages::Jpeg => (
            if p.format == ShardFormat::Webdataset { "{i}.jpg" } else { "images" },
            "jpeg",
            vec![p.window.to_string()],
            "the original front-camera JPEG of each frame of the window",
        ),
        ExportImages::Thumbnails => {
            let (w, h) = thumb_size.unwrap_or((0, 0));
            (
                if p.format == ShardFormat::Webdataset { "thumbs.npy" } else { "thumbs" },
                "uint8",
                vec![p.window.to_string(), h.to_string(), w.to_string(), "3".into()],
                "RGB thumbnails of the window's frames",
            )
        }
    };
    let index = ShardIndex {
        format: SHARDS_FORMAT.into(),
        shard_format: p.format,
        dataset: ds.root.display().to_string(),
        splits_file: crate::checksum::absolute_display(&p.splits),
        splits_sha256: sha256_hex(&splits_bytes),
        window: p.window,
        stride: p.stride,
        seed: p.seed,
        images: p.images,
        samples,
        features: {
            let mut f = features::docs(p.window, image_file, image_dtype, image_shape, image_doc);
            f.extend(features::extra_docs(p.window, z_dim, extras.aug.is_some()));
            f
        },
        shards,
    };
    let path = staging.tmp.join("index.json");
    std::fs::write(&path, serde_json::to_vec_pretty(&index)?).map_err(io(&path))?;
    staging.finish().map_err(io(&p.out))?;
    Ok(index)
}

/// (driver, route) -> frame -> augmented (throttle, brake, steer).
pub type AugmentedActions = BTreeMap<(String, String), BTreeMap<i64, [f32; 3]>>;

/// Optional per-sample inputs from other stages.
pub struct Extras {
    pub z: Option<BTreeMap<String, Vec<f64>>>,
    pub aug: Option<AugmentedActions>,
}

/// Reads `augmented.parquet` of `pdd augment`.
fn read_augmented(dir: &Path) -> Result<AugmentedActions, ExportError> {
    let path = dir.join("augmented.parquet");
    let df = LazyFrame::scan_parquet(PlRefPath::from(path.to_string_lossy().as_ref()), ScanArgsParquet::default()).at(&path)?.collect().at(&path)?;
    let (d, r) = (str_col(&df, "driver_id")?, str_col(&df, "route_id")?);
    let frames: Vec<i64> = df.column("frame").at(&path)?.i64().at(&path)?.iter().map(|v| v.unwrap_or(-1)).collect();
    let cols = [f64_col(&df, "aug_throttle")?, f64_col(&df, "aug_brake")?, f64_col(&df, "aug_steer")?];
    let mut out = AugmentedActions::new();
    for i in 0..df.height() {
        let v = [0, 1, 2].map(|c| cols[c][i].map_or(f32::NAN, |x| x as f32));
        out.entry((d[i].clone(), r[i].clone())).or_default().insert(frames[i], v);
    }
    Ok(out)
}

/// The sample of the window starting at index `s` of a route.
#[allow(clippy::too_many_arguments)]
fn make_sample(
    p: &ExportParams,
    split: &str,
    d: &str,
    r: &str,
    rd: &RouteData,
    s: usize,
    routes: &RouteMeta,
    texts: &BTreeMap<String, Option<String>>,
    extras: &Extras,
) -> Result<sample::Sample, ExportError> {
    let k = p.window;
    let (scenario, scenario_type) = routes.get(&(d.to_string(), r.to_string())).cloned().unwrap_or_default();
    let meta = sample::Meta {
        driver_id: d.into(),
        route_id: r.into(),
        split: split.into(),
        scenario,
        scenario_type,
        frames: rd.frames[s..s + k].to_vec(),
        timestamps_s: rd.timestamps[s..s + k].to_vec(),
        profile_text: texts.get(d).cloned().flatten(),
    };
    let groups = GROUPS.iter().zip(&rd.groups).map(|(g, vals)| vals[s * g.columns.len()..(s + k) * g.columns.len()].to_vec()).collect();
    let images = match p.images {
        ExportImages::Jpeg => sample::Images::Jpeg(rd.images[s..s + k].to_vec()),
        ExportImages::Thumbnails => {
            let (width, height) = rd.thumb_size.unwrap_or((0, 0));
            let data: Vec<u8> = rd.images[s..s + k].concat();
            if data.len() != k * width * height * 3 {
                return Err(ExportError::Data { path: PathBuf::from(format!("{d}/{r}")), reason: "thumbnails of unequal size".into() });
            }
            sample::Images::Thumbs { width, height, data }
        }
    };
    let z_p = match &extras.z {
        None => None,
        Some(z) => Some(
            z.get(d)
                .ok_or_else(|| ExportError::Data { path: PathBuf::from(d), reason: format!("no user embedding for driver {d}") })?
                .iter()
                .map(|v| *v as f32)
                .collect(),
        ),
    };
    let aug_action = extras.aug.as_ref().map(|a| {
        let route = a.get(&(d.to_string(), r.to_string()));
        rd.frames[s..s + k].iter().flat_map(|f| route.and_then(|m| m.get(f)).copied().unwrap_or([f32::NAN; 3])).collect()
    });
    Ok(sample::Sample { key: sample_key(d, r, rd.frames[s]), meta, groups, images, z_p, aug_action })
}
