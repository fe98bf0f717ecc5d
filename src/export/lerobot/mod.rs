//! `pdd export --format lerobot`: the dataset as a LeRobot v3.0 dataset, loadable with
//! `LeRobotDataset(repo_id, root=DIR)`. One episode is one (driver, route) log of a split
//! group; episodes are ordered train, id_test, ood_test (each by driver, then route), so
//! info.json's `splits` are episode ranges. One row per frame: the ego state, the human and
//! expert actions, the target points, the front image and the optional user embedding and
//! augmented actions ([`features`]); `timestamp` is `frame_index / fps`, and the dataset's
//! own frame number and time are kept beside it. Written one episode at a time: memory holds
//! one route and the float32 values that the quantiles of `meta/stats.json` need.
//!
//! Layout: `meta/info.json`, `meta/stats.json`, `meta/tasks.parquet`,
//! `meta/episodes/chunk-000/file-000.parquet`, `data/chunk-CCC/file-FFF.parquet` ([`data`]).

pub mod data;
pub mod features;
pub mod meta;
pub mod stats;
pub mod styles;
pub mod video;

use super::source::{self, ImageSource, RouteData};
use super::{Ctx, ExportError, SPLIT_NAMES};
use crate::error::io_at;
use features::{Feature, Optional, AUGMENTED_KEY, EMBEDDING_KEY, GROUP_KEYS, SOURCE_FRAME_KEY, SOURCE_TIME_KEY};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};

pub const CODEBASE_VERSION: &str = "v3.0";
pub const CHUNKS_SIZE: usize = 1000;
pub const ROBOT_TYPE: &str = "carla-vehicle";
/// info.json's `video_files_size_in_mb` (LeRobot's default), the bound of a video file.
const VIDEO_FILES_SIZE_IN_MB: u64 = 200;

/// What a LeRobot export wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LerobotSummary {
    pub format: String,
    pub out: String,
    pub fps: u32,
    pub total_episodes: u64,
    pub total_frames: u64,
    pub total_tasks: u64,
    /// Episodes per split.
    pub episodes: BTreeMap<String, u64>,
    /// Frames per split.
    pub frames: BTreeMap<String, u64>,
    /// Episodes whose frames are not evenly spaced at 1 / fps (dropped frames): LeRobot's
    /// `timestamp` counts frames, `pdd.timestamp_s` keeps the logged time.
    pub episodes_with_gaps: u64,
    pub data_files: Vec<data::DataFile>,
    /// The MP4 files of `--images video`.
    pub video_files: Vec<String>,
    /// What `--instructions` gave the episodes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub instructions: Option<styles::InstructionCounts>,
}

/// The route's task string: its scenario and scenario type.
fn task_of(scenario: &str, scenario_type: &str) -> String {
    match (scenario.is_empty(), scenario_type.is_empty()) {
        (true, _) => "drive the route".into(),
        (false, true) => scenario.into(),
        (false, false) => format!("{scenario} ({scenario_type})"),
    }
}

/// The dataset's frame rate as LeRobot needs it: one integer rate for every exported route.
fn integer_fps(x: &Ctx<'_>, pairs: &[(String, String)]) -> Result<u32, ExportError> {
    let rates: std::collections::BTreeSet<String> = pairs.iter().filter_map(|k| x.routes.get(k)).map(|m| m.fps.to_string()).collect();
    let fps = pairs.first().and_then(|k| x.routes.get(k)).map_or(0.0, |m| m.fps);
    let data_err = |reason: String| ExportError::Data { path: x.ds.root.join("routes.parquet"), reason };
    if rates.len() > 1 {
        return Err(data_err(format!("LeRobot needs one frame rate, the exported routes have {}", rates.into_iter().collect::<Vec<_>>().join(", "))));
    }
    if !(fps >= 1.0 && (fps - fps.round()).abs() < 1e-6) {
        return Err(data_err(format!("LeRobot needs an integer frame rate, got fps {fps}")));
    }
    Ok(fps.round() as u32)
}

/// The frames' images, taken out of the route, as encoded files (JPEG as stored, thumbnails
/// as PNG) and their (height, width).
fn encoded_images(rd: &mut RouteData, source: ImageSource, what: &std::path::Path) -> Result<(Vec<Vec<u8>>, (usize, usize)), ExportError> {
    let bad = |reason: String| ExportError::Data { path: what.to_path_buf(), reason };
    let mut size = None;
    let images = std::mem::take(&mut rd.images);
    let mut out = Vec::with_capacity(images.len());
    for (img, frame) in images.into_iter().zip(&rd.frames) {
        let (bytes, hw) = match source {
            ImageSource::Thumbnails => {
                let (w, h) = rd.thumb_size.unwrap_or((0, 0));
                let mut png = Vec::new();
                image::ImageEncoder::write_image(
                    image::codecs::png::PngEncoder::new(&mut png),
                    &img,
                    w as u32,
                    h as u32,
                    image::ExtendedColorType::Rgb8,
                )
                .map_err(|e| bad(format!("frame {frame}: thumbnail: {e}")))?;
                (png, (h, w))
            }
            ImageSource::EmbeddedJpeg | ImageSource::SourceJpeg => {
                let (w, h) = image::ImageReader::new(std::io::Cursor::new(&img))
                    .with_guessed_format()
                    .map_err(|e| bad(format!("frame {frame}: image: {e}")))?
                    .into_dimensions()
                    .map_err(|e| bad(format!("frame {frame}: image: {e}")))?;
                (img, (h as usize, w as usize))
            }
        };
        match size {
            None => size = Some(hw),
            Some(s) if s != hw => return Err(bad(format!("frame {frame}: image of {}x{}, the route's first is {}x{}", hw.1, hw.0, s.1, s.0))),
            _ => {}
        }
        out.push(bytes);
    }
    Ok((out, size.unwrap_or((0, 0))))
}

/// Writes the export into `x.dir`; the camera as videos when given an ffmpeg.
pub(super) fn write(
    x: &Ctx<'_>,
    groups: &BTreeMap<&'static str, Vec<(String, String)>>,
    ffmpeg: Option<std::path::PathBuf>,
    progress: &indicatif::ProgressBar,
) -> Result<LerobotSummary, ExportError> {
    let c = &x.p.config;
    let ordered: Vec<(&str, &(String, String))> = SPLIT_NAMES.iter().flat_map(|s| groups[s].iter().map(move |k| (*s, k))).collect();
    let all: Vec<(String, String)> = ordered.iter().map(|(_, k)| (*k).clone()).collect();
    let fps = integer_fps(x, &all)?;
    let opt = Optional { embedding_dim: x.extras.embedding_dim(), augmented: x.extras.aug.is_some(), video_fps: ffmpeg.is_some().then_some(fps) };
    let mut writer = data::DataWriter::new(x.dir, c.shard_size_bytes);
    let mut videos = ffmpeg.map(|f| video::VideoWriter::new(x.dir, features::IMAGE_KEY, f, fps, VIDEO_FILES_SIZE_IN_MB << 20));
    let (mut tasks, mut task_index): (Vec<String>, BTreeMap<String, i64>) = (Vec::new(), BTreeMap::new());
    let mut episodes: Vec<meta::EpisodeRow> = Vec::new();
    let mut pool = stats::StatsPool::default();
    let mut image_stats = stats::ImageStats::default();
    let styles = c.instructions.as_ref().map(|s| styles::Styles::read(x.ds, s)).transpose()?;
    let set = crate::instructions::InstructionSet::builtin();
    let mut counts = c.instructions.as_ref().zip(styles.as_ref()).map(|(src, s)| styles::InstructionCounts::new(src, c.directness, s, &all));
    let (mut per_split_eps, mut per_split_frames): (BTreeMap<String, u64>, BTreeMap<String, u64>) =
        SPLIT_NAMES.iter().map(|s| ((s.to_string(), 0), (s.to_string(), 0))).unzip();
    let (mut features, mut hf_meta, mut gaps, mut next_index): (Option<BTreeMap<String, Feature>>, HashMap<String, String>, u64, i64) =
        (None, HashMap::new(), 0, 0);
    for (split, (d, r)) in &ordered {
        let mut rd = source::load(x.ds, x.source_root.as_deref(), d, r, x.image_source)?;
        progress.inc(1);
        if rd.frames.is_empty() {
            continue; // LeRobot has no empty episodes
        }
        let ep = episodes.len();
        let where_ = x.ds.partition_path("frames", d, r);
        let (images, hw) = encoded_images(&mut rd, x.image_source, &where_)?;
        let feats = features.get_or_insert_with(|| features::features(hw, opt));
        if feats[features::IMAGE_KEY].shape[..2] != [hw.0, hw.1] {
            let want = &feats[features::IMAGE_KEY].shape;
            return Err(ExportError::Data {
                path: where_,
                reason: format!("images of {}x{}, the first episode's are {}x{}", hw.1, hw.0, want[1], want[0]),
            });
        }
        if hf_meta.is_empty() {
            hf_meta.insert("huggingface".into(), features::hf_features(feats).to_string());
        }
        let info = x.routes.get(&(d.clone(), r.clone())).cloned().unwrap_or_default();
        let directness = c.directness.directness(ep);
        let (task, style) = styles::instructed_task(
            task_of(&info.scenario, &info.scenario_type),
            &info.scenario,
            styles.as_ref().and_then(|s| s.of(d, r)),
            directness,
            &set,
        );
        if let Some(k) = counts.as_mut() {
            k.count(style);
        }
        let ti = *task_index.entry(task.clone()).or_insert_with(|| {
            tasks.push(task.clone());
            tasks.len() as i64 - 1
        });
        let z = x.extras.embedding(d)?;
        let aug = x.extras.augmented(d, r, &rd.frames);
        let n = rd.frames.len();
        let e = data::Episode {
            episode_index: ep as i64,
            first_index: next_index,
            task_index: ti,
            fps,
            frames: &rd.frames,
            timestamps_s: &rd.timestamps,
            groups: &rd.groups,
            images: &images,
            embedding: z.as_deref(),
            augmented: aug.as_deref(),
        };
        let video = match videos.as_mut() {
            None => None,
            Some(_) if hw.0 % 2 == 1 || hw.1 % 2 == 1 => {
                return Err(ExportError::Data { path: where_, reason: format!("images of {}x{}: yuv420p videos need even sizes", hw.1, hw.0) })
            }
            Some(v) => Some(v.write(&images).map_err(io_at(x.dir))?),
        };
        let (chunk, file) = writer.write(&e, feats, &hf_meta).map_err(io_at(x.dir))?;
        add_stats(&mut pool, &e, n);
        image_stats.add_episode(&images).map_err(|reason| ExportError::Data { path: where_.clone(), reason })?;
        let t0 = rd.timestamps.first().copied().unwrap_or(0.0);
        let off_grid = |(i, t): (usize, &f64)| ((t - t0) - i as f64 / fps as f64).abs() >= 0.5 / fps as f64 || !t.is_finite();
        if rd.timestamps.iter().enumerate().any(off_grid) {
            gaps += 1;
        }
        episodes.push(meta::EpisodeRow {
            episode_index: ep as i64,
            task,
            length: n as i64,
            data_chunk: chunk as i64,
            data_file: file as i64,
            from_index: next_index,
            driver_id: d.clone(),
            route_id: r.clone(),
            scenario: (!info.scenario.is_empty()).then(|| info.scenario.clone()),
            split: split.to_string(),
            style: style.map(|s| (s, directness)),
            video,
        });
        next_index += n as i64;
        *per_split_eps.get_mut(*split).expect("a split") += 1;
        *per_split_frames.get_mut(*split).expect("a split") += n as u64;
    }
    let data_files = writer.finish().map_err(io_at(x.dir))?;
    let video_files = videos.map(|v| v.finish()).transpose().map_err(io_at(x.dir))?.unwrap_or_default();
    let features = features.unwrap_or_else(|| features::features((0, 0), opt));
    let mut splits = BTreeMap::new();
    let mut start = 0;
    for s in SPLIT_NAMES {
        let n = per_split_eps[s];
        splits.insert(s.to_string(), format!("{start}:{}", start + n));
        start += n;
    }
    let info = meta::Info {
        codebase_version: CODEBASE_VERSION.into(),
        robot_type: ROBOT_TYPE.into(),
        fps,
        total_episodes: episodes.len() as u64,
        total_frames: next_index as u64,
        total_tasks: tasks.len() as u64,
        chunks_size: CHUNKS_SIZE,
        data_files_size_in_mb: c.shard_size_bytes.div_ceil(1 << 20),
        video_files_size_in_mb: VIDEO_FILES_SIZE_IN_MB,
        data_path: "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet".into(),
        video_path: (!video_files.is_empty()).then(|| "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4".into()),
        splits,
        features,
    };
    meta::write_tasks(x.dir, &tasks).map_err(io_at(x.dir))?;
    meta::write_episodes(x.dir, &episodes, counts.is_some()).map_err(io_at(x.dir))?;
    crate::files::write_json(&x.dir.join(meta::INFO_FILE), &info)?;
    let mut stats_json = pool.finish();
    if let (Some(image), Some(all)) = (image_stats.finish(), stats_json.as_object_mut()) {
        all.insert(features::IMAGE_KEY.into(), image);
    }
    crate::files::write_json(&x.dir.join(meta::STATS_FILE), &stats_json)?;
    Ok(LerobotSummary {
        format: format!("lerobot {CODEBASE_VERSION}"),
        out: x.p.out.display().to_string(),
        fps,
        total_episodes: info.total_episodes,
        total_frames: info.total_frames,
        total_tasks: info.total_tasks,
        episodes: per_split_eps,
        frames: per_split_frames,
        episodes_with_gaps: gaps,
        data_files,
        video_files,
        instructions: counts,
    })
}

/// An episode's values into the statistics: every numeric feature but the image.
fn add_stats(pool: &mut stats::StatsPool, e: &data::Episode<'_>, n: usize) {
    for (g, key) in GROUP_KEYS.iter().enumerate() {
        let dim = super::features::GROUPS[g].columns.len();
        pool.add(key, dim, &e.groups[g].iter().map(|v| *v as f64).collect::<Vec<_>>());
    }
    if let Some(z) = e.embedding {
        pool.add_constant(EMBEDDING_KEY, &z.iter().map(|v| *v as f64).collect::<Vec<_>>(), n as u64);
    }
    if let Some(a) = e.augmented {
        pool.add(AUGMENTED_KEY, 3, &a.iter().map(|v| *v as f64).collect::<Vec<_>>());
    }
    pool.add(SOURCE_FRAME_KEY, 1, &e.frames.iter().map(|v| *v as f64).collect::<Vec<_>>());
    pool.add(SOURCE_TIME_KEY, 1, e.timestamps_s);
    pool.add("timestamp", 1, &(0..n).map(|i| (i as f64 / e.fps as f64) as f32 as f64).collect::<Vec<_>>());
    pool.add("frame_index", 1, &(0..n).map(|i| i as f64).collect::<Vec<_>>());
    pool.add("index", 1, &(0..n).map(|i| (e.first_index + i as i64) as f64).collect::<Vec<_>>());
    pool.add_constant("episode_index", &[e.episode_index as f64], n as u64);
    pool.add_constant("task_index", &[e.task_index as f64], n as u64);
}
