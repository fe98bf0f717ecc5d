//! `pdd export`: training shards for PyTorch. A sample is a window of K frames of one
//! route: camera images, ego state, human and expert actions, target points, and the
//! driver's id and profile text. Samples are grouped by split (train: in-distribution
//! drivers on training routes; id_test and ood_test: test routes), shuffled
//! deterministically for a seed within a bounded buffer of routes, and written as
//! WebDataset tar shards ([`webdataset`]) or Hugging Face style Parquet shards
//! ([`hf_parquet`]) of bounded size, with `index.json` listing every shard (samples, bytes,
//! sha256) and describing every feature ([`features`]). `--format lerobot` writes the
//! dataset in LeRobot's v3.0 layout instead, one row per frame ([`lerobot`]).

pub mod error;
pub mod features;
pub mod hf_parquet;
pub mod lerobot;
pub mod params;
pub mod sample;
pub mod source;
pub mod tar;
pub mod webdataset;

pub use error::ExportError;
pub use params::{ExportConfig, ExportImages, ExportParams, ShardFormat};

use crate::checksum::sha256_hex;
use crate::dataset::columns::str_col;
use crate::dataset::embeddings::UserEmbeddings;
use crate::dataset::{Dataset, PolarsContext, Splits};
use crate::error::io_at;
use crate::rng::Rng;
use crate::staging::{Resume, Staging};
use features::{FeatureDoc, GROUPS};
use serde::Serialize;
use source::{ImageSource, RouteData};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub const SHARDS_FORMAT: &str = "pdd-shards/1";
pub const SPLIT_NAMES: [&str; 3] = ["train", "id_test", "ood_test"];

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

/// What export needs of a route's row of the dataset (scenario names empty where unknown).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RouteInfo {
    pub scenario: String,
    pub scenario_type: String,
    pub fps: f64,
}

/// Route rows of the dataset by (driver, route).
type RouteMeta = BTreeMap<(String, String), RouteInfo>;

fn route_meta(ds: &Dataset) -> Result<RouteMeta, ExportError> {
    let df = ds.routes()?.collect().at(&ds.root.join("routes.parquet"))?;
    let (d, r, s, t) = (str_col(&df, "driver_id")?, str_col(&df, "route_id")?, str_col(&df, "scenario")?, str_col(&df, "scenario_type")?);
    let fps = crate::dataset::columns::f64_col(&df, "fps")?;
    Ok((0..df.height())
        .map(|i| {
            let info = RouteInfo { scenario: s[i].clone(), scenario_type: t[i].clone(), fps: fps[i].unwrap_or(f64::NAN) };
            ((d[i].clone(), r[i].clone()), info)
        })
        .collect())
}

/// What `pdd export` wrote: shards and their index, or a LeRobot dataset.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ExportReport {
    Shards(ShardIndex),
    Lerobot(lerobot::LerobotSummary),
}

impl ExportReport {
    /// The shard index, for shard formats.
    pub fn into_shards(self) -> Option<ShardIndex> {
        match self {
            ExportReport::Shards(i) => Some(i),
            ExportReport::Lerobot(_) => None,
        }
    }

    /// One line for summaries.
    pub fn summary(&self) -> String {
        match self {
            ExportReport::Shards(index) => {
                let per: Vec<String> = index.samples.iter().map(|(s, n)| format!("{s} {n}")).collect();
                let bytes: u64 = index.shards.iter().map(|s| s.bytes).sum();
                let n: u64 = index.samples.values().sum();
                format!("{n} samples ({}) in {} shards, {:.1} MB", per.join(", "), index.shards.len(), bytes as f64 / 1e6)
            }
            ExportReport::Lerobot(l) => {
                let per: Vec<String> = l.episodes.iter().map(|(s, n)| format!("{s} {n}")).collect();
                let bytes: u64 = l.data_files.iter().map(|f| f.bytes).sum();
                let styles = l.instructions.as_ref().map_or(String::new(), |k| {
                    let per: Vec<String> = k.episodes.iter().map(|(s, n)| format!("{s} {n}")).collect();
                    let unmatched = match k.unmatched.len() {
                        0 => String::new(),
                        n => format!(
                            " ({n} of the file's keys match no exported episode: {})",
                            k.unmatched.iter().take(5).cloned().collect::<Vec<_>>().join(", ")
                        ),
                    };
                    format!("; instructions from {}: {}, none {}{unmatched}", k.source, per.join(", "), k.episodes_without)
                });
                format!(
                    "LeRobot {}: {} episodes ({}), {} frames at {} fps, {} tasks, {} data files, {:.1} MB{styles}",
                    lerobot::CODEBASE_VERSION,
                    l.total_episodes,
                    per.join(", "),
                    l.total_frames,
                    l.fps,
                    l.total_tasks,
                    l.data_files.len(),
                    bytes as f64 / 1e6
                )
            }
        }
    }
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

pub fn run(p: &ExportParams, progress: &indicatif::ProgressBar) -> Result<ExportReport, ExportError> {
    let c = &p.config;
    c.check()?;
    crate::error::input_file("splits", &p.splits, crate::dataset::splits::SPLITS_EXPECTED)?;
    crate::staging::refuse_existing(&p.out, p.force)?;
    let ds = Dataset::open(&p.dataset)?.for_stage("pdd export", p.source_root.clone());
    let splits_bytes = std::fs::read(&p.splits).map_err(io_at(&p.splits))?;
    let splits = Splits::read(&p.splits)?;
    let image_source = image_source(c.images, ds.manifest.image_mode)?;
    let routes = route_meta(&ds)?;
    let texts = ds.profile_texts()?;
    let groups = groups(&splits, &routes);
    let extras = Extras {
        z: p.embeddings.as_deref().map(crate::dataset::embeddings::read).transpose()?,
        aug: p.augment.as_deref().map(read_augmented).transpose()?,
    };
    let z_dim = extras.embedding_dim();
    let source_root = match image_source {
        ImageSource::SourceJpeg => Some(ds.source_root("`--images jpeg` copies the original JPEGs of an `--images ref` dataset")?),
        _ => None,
    };
    progress.set_length(groups.values().map(|v| v.len() as u64).sum());

    let ffmpeg = match c.images {
        ExportImages::Video => Some(lerobot::video::find_ffmpeg().map_err(|e| crate::error::ParamError::new("images", e))?),
        _ => None,
    };
    let staging = Staging::start(&p.out, p.force, Resume::No)?;
    let ctx = Ctx { p, ds: &ds, image_source, source_root, routes: &routes, texts: &texts, extras: &extras, dir: &staging.tmp };
    if c.format == ShardFormat::Lerobot {
        let summary = lerobot::write(&ctx, &groups, ffmpeg, progress)?;
        staging.finish()?;
        return Ok(ExportReport::Lerobot(summary));
    }
    let mut shards = Vec::new();
    let mut samples = BTreeMap::new();
    let mut thumb_size = None;
    for (split, pairs) in groups {
        let (n, entries, size) = write_split(&ctx, split, pairs, progress)?;
        thumb_size = thumb_size.or(size);
        shards.extend(entries);
        samples.insert(split.to_string(), n);
    }
    let index = ShardIndex {
        format: SHARDS_FORMAT.into(),
        shard_format: c.format,
        dataset: ds.root.display().to_string(),
        splits_file: crate::checksum::absolute_display(&p.splits),
        splits_sha256: sha256_hex(&splits_bytes),
        window: c.window,
        stride: c.stride,
        seed: c.seed,
        images: c.images,
        samples,
        features: feature_docs(c, thumb_size, z_dim, extras.aug.is_some()),
        shards,
    };
    crate::files::write_json(&staging.tmp.join("index.json"), &index)?;
    staging.finish()?;
    Ok(ExportReport::Shards(index))
}

/// An Arrow or Parquet error as an I/O error of the writer that met it.
fn io_err(e: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::other(e.to_string())
}

/// Where the images of the samples come from.
fn image_source(wanted: ExportImages, stored: crate::convert::ImageMode) -> Result<ImageSource, ExportError> {
    use crate::convert::ImageMode;
    Ok(match (wanted, stored) {
        (ExportImages::Thumbnails, ImageMode::Thumbnails) => ImageSource::Thumbnails,
        (ExportImages::Thumbnails, m) => {
            return Err(crate::error::ParamError::new(
                "images",
                format!("thumbnails need a dataset converted with --images thumbnails (this one: {})", m.as_str()),
            )
            .into())
        }
        (ExportImages::Jpeg | ExportImages::Video, ImageMode::Embed) => ImageSource::EmbeddedJpeg,
        (ExportImages::Jpeg | ExportImages::Video, _) => ImageSource::SourceJpeg,
    })
}

/// What writing a split's samples reads.
struct Ctx<'a> {
    p: &'a ExportParams,
    ds: &'a Dataset,
    image_source: ImageSource,
    /// Where source JPEGs are read from ([`ImageSource::SourceJpeg`]).
    source_root: Option<PathBuf>,
    routes: &'a RouteMeta,
    texts: &'a BTreeMap<String, Option<String>>,
    extras: &'a Extras,
    dir: &'a Path,
}

/// Writes the samples of one split's (driver, route) pairs, shuffled within buffers of
/// routes: (samples, shards, thumbnail size).
fn write_split(
    x: &Ctx<'_>,
    split: &'static str,
    mut pairs: Vec<(String, String)>,
    progress: &indicatif::ProgressBar,
) -> Result<(u64, Vec<ShardEntry>, Option<(usize, usize)>), ExportError> {
    let c = &x.p.config;
    Rng::stream(c.seed, &[Rng::label("export"), Rng::label(split)]).shuffle(&mut pairs);
    let mut sink = match c.format {
        ShardFormat::Webdataset => Sink::Tar(webdataset::TarSink::new(x.dir.to_path_buf(), split, c.shard_size_bytes, c.window)),
        ShardFormat::Lerobot => unreachable!("LeRobot exports are written by lerobot::write"),
        ShardFormat::Parquet => {
            std::fs::create_dir_all(x.dir.join("data")).map_err(io_at(x.dir))?;
            Sink::Parquet(hf_parquet::ParquetSink::new(x.dir.to_path_buf(), split, c.shard_size_bytes, c.images == ExportImages::Jpeg))
        }
    };
    let (mut n_samples, mut thumb_size) = (0u64, None);
    for (chunk_no, chunk) in pairs.chunks(c.buffer_routes).enumerate() {
        let loaded: Vec<RouteData> =
            chunk.iter().map(|(d, r)| source::load(x.ds, x.source_root.as_deref(), d, r, x.image_source)).collect::<Result<_, _>>()?;
        let mut windows: Vec<(usize, usize)> = Vec::new();
        for (i, rd) in loaded.iter().enumerate() {
            let mut s = 0;
            while s + c.window <= rd.frames.len() {
                windows.push((i, s));
                s += c.stride;
            }
        }
        Rng::stream(c.seed, &[Rng::label("export"), Rng::label(split), chunk_no as u64]).shuffle(&mut windows);
        for (i, s) in windows {
            let (d, r) = &chunk[i];
            thumb_size = thumb_size.or(loaded[i].thumb_size);
            let sample = make_sample(x.p, split, d, r, &loaded[i], s, x.routes, x.texts, x.extras)?;
            sink.add(&sample).map_err(io_at(x.dir))?;
            n_samples += 1;
        }
        progress.inc(chunk.len() as u64);
    }
    Ok((n_samples, sink.finish().map_err(io_at(x.dir))?, thumb_size))
}

/// Every feature of a sample, documented for index.json.
fn feature_docs(c: &ExportConfig, thumb_size: Option<(usize, usize)>, z_dim: Option<usize>, augmented: bool) -> Vec<FeatureDoc> {
    let (image_file, image_dtype, image_shape, image_doc) = match c.images {
        ExportImages::Jpeg => (
            if c.format == ShardFormat::Webdataset { "{i}.jpg" } else { "images" },
            "jpeg",
            vec![c.window.to_string()],
            "the original front-camera JPEG of each frame of the window",
        ),
        ExportImages::Video => unreachable!("ExportConfig::check: videos are for --format lerobot"),
        ExportImages::Thumbnails => {
            let (w, h) = thumb_size.unwrap_or((0, 0));
            (
                if c.format == ShardFormat::Webdataset { "thumbs.npy" } else { "thumbs" },
                "uint8",
                vec![c.window.to_string(), h.to_string(), w.to_string(), "3".into()],
                "RGB thumbnails of the window's frames",
            )
        }
    };
    let mut f = features::docs(c.window, image_file, image_dtype, image_shape, image_doc);
    f.extend(features::extra_docs(c.window, z_dim, augmented));
    f
}

/// (driver, route) -> frame -> augmented (throttle, brake, steer).
pub type AugmentedActions = BTreeMap<(String, String), BTreeMap<i64, [f32; 3]>>;

/// Optional per-sample inputs from other stages.
pub struct Extras {
    pub z: Option<UserEmbeddings>,
    pub aug: Option<AugmentedActions>,
}

impl Extras {
    /// The user embeddings' dimension, when export was given embeddings.
    pub fn embedding_dim(&self) -> Option<usize> {
        self.z.as_ref().and_then(|z| z.values().next().map(Vec::len))
    }

    /// Driver `d`'s user embedding, when export was given embeddings.
    pub fn embedding(&self, d: &str) -> Result<Option<Vec<f32>>, ExportError> {
        let Some(z) = &self.z else { return Ok(None) };
        let v = z.get(d).ok_or_else(|| ExportError::Data { path: PathBuf::from(d), reason: format!("no user embedding for driver {d}") })?;
        Ok(Some(v.iter().map(|v| *v as f32).collect()))
    }

    /// The augmented (throttle, brake, steer) of `frames` of route `d`/`r`, row-major, NaN for
    /// frames without; when export was given augmented actions.
    pub fn augmented(&self, d: &str, r: &str, frames: &[i64]) -> Option<Vec<f32>> {
        self.aug.as_ref().map(|a| {
            let route = a.get(&(d.to_string(), r.to_string()));
            frames.iter().flat_map(|f| route.and_then(|m| m.get(f)).copied().unwrap_or([f32::NAN; 3])).collect()
        })
    }
}

/// The augmented actions of `pdd augment`'s output, by route and frame.
fn read_augmented(dir: &Path) -> Result<AugmentedActions, ExportError> {
    let mut out = AugmentedActions::new();
    for row in crate::dataset::augmented::read(dir)? {
        let v = row.augmented.map(|x| x.map_or(f32::NAN, |x| x as f32));
        out.entry((row.driver_id, row.route_id)).or_default().insert(row.frame, v);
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
    let k = p.config.window;
    let RouteInfo { scenario, scenario_type, .. } = routes.get(&(d.to_string(), r.to_string())).cloned().unwrap_or_default();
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
    let images = match p.config.images {
        ExportImages::Jpeg => sample::Images::Jpeg(rd.images[s..s + k].to_vec()),
        ExportImages::Video => unreachable!("ExportConfig::check: videos are for --format lerobot"),
        ExportImages::Thumbnails => {
            let (width, height) = rd.thumb_size.unwrap_or((0, 0));
            let data: Vec<u8> = rd.images[s..s + k].concat();
            if data.len() != k * width * height * 3 {
                return Err(ExportError::Data { path: PathBuf::from(format!("{d}/{r}")), reason: "thumbnails of unequal size".into() });
            }
            sample::Images::Thumbs { width, height, data }
        }
    };
    let z_p = extras.embedding(d)?;
    let aug_action = extras.augmented(d, r, &rd.frames[s..s + k]);
    Ok(sample::Sample { key: sample_key(d, r, rd.frames[s]), meta, groups, images, z_p, aug_action })
}
