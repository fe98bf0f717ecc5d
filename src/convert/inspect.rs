//! `pdd inspect`: describes a folder of recordings without converting it — the layout it
//! matches (the sources `pdd convert` reads: pdd-raw, pdd-release, pdm-lite training data,
//! dmw-metric roll-outs) or
//! why none, its drivers, scenarios and routes, the steps per route, the logging rate where
//! the files state it, the files of each kind with the top-level fields they hold (how many
//! of the sampled files hold each), the image size, the box and image strides and the
//! frame rates convert would infer, the profiles, and the `pdd convert` command to run.
//! Reads a route's metric log, and the first and last of its step files (of a release run's
//! box files, [`STRIDE_SAMPLES`] spread over it), so it stays fast on a full download.

use super::params::SourceKind;
use super::read::{name, sorted_entries, RouteSource};
use super::{metric, release, ConvertError};
use crate::raw::metric::METRIC_FILE;
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Box files decoded per run for their ego speed when inferring the stride.
pub const STRIDE_SAMPLES: usize = 16;

/// What `pdd inspect` found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InspectReport {
    pub path: PathBuf,
    /// The `--source` of `pdd convert` that reads this folder.
    pub layout: &'static str,
    pub drivers: Vec<String>,
    pub routes: usize,
    /// Routes per scenario (the folder or `route.json` name; unknown ones as given).
    pub scenarios: BTreeMap<String, usize>,
    /// Scenario names that are not PDD's (convert gives them a null scenario type).
    pub unknown_scenarios: Vec<String>,
    /// Logged steps per route: min, median, max and the total.
    pub steps: StepCounts,
    /// Logging rates stated by the files (`route.json` `fps`), with the routes stating each;
    /// empty where no file states one (DMW's metric logger writes every 20 Hz CARLA tick).
    pub fps: BTreeMap<String, usize>,
    /// Rates the metric logs without a `route.json` move at ([`super::rate`], as convert
    /// infers them), with the routes at each; `unknown` where the log does not tell.
    pub inferred_fps: BTreeMap<String, usize>,
    /// Box and image file n hold step n x k ([`super::stride`], as convert infers it): k with
    /// its routes, `none` for routes whose files fit no stride.
    pub box_stride: BTreeMap<String, usize>,
    pub image_stride: BTreeMap<String, usize>,
    /// Routes whose box or image files fit no stride, with the reason (convert rejects such a
    /// route, or leaves its images unattached).
    pub unfit: Vec<String>,
    /// Per file kind (`anno`, `rgb`, `metric`, `boxes`, `images`, `route.json`): files and
    /// the top-level fields of the sampled files.
    pub files: BTreeMap<String, FileKind>,
    /// Width x height of the first image found.
    pub image_size: Option<[u32; 2]>,
    /// Steps per image where a route logs fewer images than steps (median over routes).
    pub steps_per_image: Option<f64>,
    pub profiles: Profiles,
    /// The command that converts this folder.
    pub convert_command: String,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StepCounts {
    pub min: usize,
    pub median: usize,
    pub max: usize,
    pub total: usize,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FileKind {
    pub files: usize,
    pub sampled: usize,
    /// Field -> sampled files holding it.
    pub fields: BTreeMap<String, usize>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Profiles {
    /// The folder holding them, relative to the inspected one (None: none found).
    pub dir: Option<String>,
    pub files: usize,
    /// Top-level keys of the profile files, with the files holding each.
    pub keys: BTreeMap<String, usize>,
    /// The files in pdd's questionnaire shape (`driver_id`, `questionnaire`, `answers`); convert
    /// reads the others as free text.
    pub questionnaires: usize,
}

/// Describes `dir`; an error when it is no folder of recordings (naming what it is instead,
/// or what each layout looks for).
pub fn run(dir: &Path) -> Result<InspectReport, ConvertError> {
    let (layout, routes) = detect(dir)?;
    let mut r = Survey::default();
    for src in &routes {
        r.route(dir, layout, src);
    }
    let mut drivers: Vec<String> = routes.iter().map(|s| s.driver_id.clone()).collect();
    drivers.sort();
    drivers.dedup();
    let mut steps = r.steps.clone();
    steps.sort_unstable();
    let mut ratios = r.steps_per_image.clone();
    ratios.sort_by(f64::total_cmp);
    let unknown_scenarios = r.scenarios.keys().filter(|s| crate::scenarios::scenario_type_of(s).is_none()).cloned().collect();
    let out = format!("{}-dataset", dir.display().to_string().trim_end_matches('/'));
    let source = if layout == SourceKind::PddRaw { String::new() } else { format!(" --source {}", layout.as_str()) };
    Ok(InspectReport {
        path: dir.to_path_buf(),
        layout: layout.as_str(),
        drivers,
        routes: routes.len(),
        scenarios: r.scenarios,
        unknown_scenarios,
        steps: StepCounts { min: steps[0], median: steps[steps.len() / 2], max: steps[steps.len() - 1], total: steps.iter().sum() },
        fps: r.fps,
        inferred_fps: r.inferred_fps,
        box_stride: r.box_stride,
        image_stride: r.image_stride,
        unfit: r.unfit,
        files: r.files,
        image_size: r.image_size,
        steps_per_image: ratios.get(ratios.len() / 2).copied(),
        profiles: profiles(dir),
        convert_command: format!("pdd convert {}{source} --out {out}", dir.display()),
    })
}

/// The layout `dir` holds and its route folders: a raw PDD root (`routes/`), the release
/// (`driver_XX/data/<Scenario>/`) or roll-outs (`metric/metric_info.json`), in that order;
/// an error naming what it is instead, or what each layout looks for.
pub fn detect(dir: &Path) -> Result<(SourceKind, Vec<RouteSource>), ConvertError> {
    if !dir.is_dir() || crate::files::folder_kind(dir).is_some_and(|k| k != crate::files::RAW_ROOT_KIND) {
        return Err(super::wrong_kind(
            dir,
            "recordings",
            "a folder of recordings (a raw PDD root, the PDD release, PDM-Lite training data or CARLA roll-outs)",
        ));
    }
    let io = |e| ConvertError::io(dir)(e);
    let (layout, routes) = if dir.join("routes").is_dir() {
        (SourceKind::PddRaw, super::read::discover(dir, &mut Vec::new()).map_err(io)?)
    } else {
        match release::discover(dir).map_err(io)? {
            r if !r.is_empty() => (SourceKind::PddRelease, r),
            _ => match super::pdm_lite::discover(dir, None).map_err(io)? {
                r if !r.is_empty() => (SourceKind::PdmLite, r),
                _ => (SourceKind::DmwMetric, metric::discover(dir).map_err(io)?),
            },
        }
    };
    if routes.is_empty() {
        let layouts = [SourceKind::PddRaw, SourceKind::PddRelease, SourceKind::PdmLite, SourceKind::DmwMetric]
            .map(|k| format!("{}: {}", k.as_str(), k.layout()))
            .join("; ");
        return Err(ConvertError::Unrecognized { path: dir.to_path_buf(), layouts });
    }
    Ok((layout, routes))
}

/// What the routes hold, summed.
#[derive(Default)]
struct Survey {
    scenarios: BTreeMap<String, usize>,
    steps: Vec<usize>,
    steps_per_image: Vec<f64>,
    fps: BTreeMap<String, usize>,
    inferred_fps: BTreeMap<String, usize>,
    box_stride: BTreeMap<String, usize>,
    image_stride: BTreeMap<String, usize>,
    unfit: Vec<String>,
    files: BTreeMap<String, FileKind>,
    image_size: Option<[u32; 2]>,
}

impl Survey {
    fn route(&mut self, root: &Path, layout: SourceKind, src: &RouteSource) {
        let dir = root.join(&src.rel_dir);
        let (steps, images, image_dir) = match layout {
            SourceKind::PddRaw => {
                let meta_path = crate::raw::RawLayout::route_json(&dir);
                self.count("route.json", usize::from(meta_path.is_file()));
                let meta = read_json(&meta_path);
                self.sample("route.json", meta.as_ref());
                let scenario = meta.as_ref().and_then(|m| m["scenario"].as_str()).unwrap_or("(no route.json)").to_string();
                *self.scenarios.entry(scenario).or_default() += 1;
                if let Some(fps) = meta.as_ref().and_then(|m| m["fps"].as_f64()) {
                    *self.fps.entry(fps.to_string()).or_default() += 1;
                }
                let anno = self.step_files("anno", &dir.join("anno"));
                let rgb = files(&dir.join("rgb")).len();
                self.count("rgb", rgb);
                (anno, rgb, dir.join("rgb"))
            }
            SourceKind::PdmLite => {
                *self.scenarios.entry(name(&dir)).or_default() += 1;
                let steps = self.step_files("measurements", &dir.join(super::pdm_lite::MEASUREMENTS));
                self.step_files("boxes", &dir.join("boxes"));
                let results = super::pdm_lite::results_file(&dir);
                self.count("results.json.gz", usize::from(results.is_some()));
                self.sample("results.json.gz", results.and_then(|(_, p)| read_json(&p)).as_ref());
                let rgb = files(&dir.join("rgb")).len();
                self.count("rgb", rgb);
                (steps, rgb, dir.join("rgb"))
            }
            SourceKind::PddRelease | SourceKind::DmwMetric | SourceKind::Auto => {
                *self.scenarios.entry(name(&dir)).or_default() += 1;
                let log = read_json(&dir.join(METRIC_FILE));
                let steps: BTreeMap<i64, Value> = log
                    .and_then(|v| if let Value::Object(o) = v { Some(o) } else { None })
                    .map(|o| o.into_iter().filter_map(|(k, v)| Some((k.trim().parse().ok()?, v))).collect())
                    .unwrap_or_default();
                self.count("metric", 1);
                for s in [steps.values().next(), steps.values().next_back()].into_iter().flatten() {
                    self.sample("metric step", Some(s));
                }
                if !dir.join("route.json").is_file() {
                    let rate = super::rate::infer(&steps).map_or("unknown".to_string(), |r| r.fps.to_string());
                    *self.inferred_fps.entry(rate).or_default() += 1;
                }
                let speed: BTreeMap<i64, f64> = steps.iter().filter_map(|(n, v)| Some((*n, v.get("speed")?.as_f64()?))).collect();
                self.step_files("boxes", &dir.join("boxes"));
                self.strides(src, &dir, &speed);
                let images = files(&dir.join("images")).len();
                self.count("images", images);
                (steps.len(), images, dir.join("images"))
            }
        };
        self.steps.push(steps);
        if images > 0 && images < steps {
            self.steps_per_image.push(steps as f64 / images as f64);
        }
        if self.image_size.is_none() {
            if let Some(first) = files(&image_dir).first() {
                self.image_size = image::image_dimensions(first).ok().map(|(w, h)| [w, h]);
            }
        }
    }

    /// The strides of a release run's box and image files, as convert infers them; box files
    /// are decoded for their ego speed at [`STRIDE_SAMPLES`] places spread over the run.
    fn strides(&mut self, src: &RouteSource, dir: &Path, speed: &BTreeMap<i64, f64>) {
        for kind in ["boxes", "images"] {
            let numbered: Vec<(i64, PathBuf)> = files(&dir.join(kind)).into_iter().filter_map(|p| Some((release::step_of(&name(&p))?, p))).collect();
            if numbered.is_empty() {
                continue;
            }
            let every = numbered.len().div_ceil(STRIDE_SAMPLES);
            let evidence: Vec<(i64, Option<f64>)> = numbered
                .iter()
                .enumerate()
                .map(|(i, (n, p))| {
                    let boxes = (kind == "boxes" && i % every == 0).then(|| read_json(p)).flatten().map(release::box_list);
                    (*n, boxes.and_then(|l| super::stride::ego_speed(&l)))
                })
                .collect();
            let noun = if kind == "boxes" { "box" } else { "image" };
            let tally = if kind == "boxes" { &mut self.box_stride } else { &mut self.image_stride };
            match super::stride::infer(noun, &evidence, numbered.len(), speed) {
                Ok(s) => *tally.entry(s.k.to_string()).or_default() += 1,
                Err(why) => {
                    *tally.entry("none".into()).or_default() += 1;
                    self.unfit.push(format!("{}/{kind}: {why}", src.rel_dir));
                }
            }
        }
    }

    /// Counts the step files in `dir` as kind `kind`, sampling the first and the last.
    fn step_files(&mut self, kind: &str, dir: &Path) -> usize {
        let all = files(dir);
        self.count(kind, all.len());
        for f in [all.first(), all.last()].into_iter().flatten().collect::<std::collections::BTreeSet<_>>() {
            self.sample(kind, read_json(f).as_ref());
        }
        all.len()
    }

    fn count(&mut self, kind: &str, n: usize) {
        self.files.entry(kind.into()).or_default().files += n;
    }

    /// Adds the top-level fields of one sampled file (a list: of its first element).
    fn sample(&mut self, kind: &str, v: Option<&Value>) {
        let e = self.files.entry(kind.into()).or_default();
        let Some(v) = v else { return };
        e.sampled += 1;
        let obj = match v {
            Value::Array(a) => a.first().and_then(Value::as_object),
            v => v.as_object(),
        };
        for k in obj.into_iter().flat_map(|o| o.keys()) {
            *e.fields.entry(k.clone()).or_default() += 1;
        }
    }
}

/// The files in `dir`, sorted (none when it is missing).
fn files(dir: &Path) -> Vec<PathBuf> {
    sorted_entries(dir).map(|v| v.into_iter().filter(|p| p.is_file()).collect()).unwrap_or_default()
}

/// A JSON file, gzipped where its name ends in `.gz`; None where it does not parse.
fn read_json(path: &Path) -> Option<Value> {
    release::read_json(path).ok()
}

fn profiles(root: &Path) -> Profiles {
    if let Some(d) = super::drivers::profile_dir(root) {
        let all: Vec<PathBuf> = files(&root.join(d)).into_iter().filter(|p| p.extension().is_some_and(|e| e == "json")).collect();
        let (mut keys, mut questionnaires) = (BTreeMap::new(), 0);
        for f in &all {
            let v = read_json(f);
            questionnaires += usize::from(v.clone().is_some_and(|v| serde_json::from_value::<crate::raw::ProfileFile>(v).is_ok()));
            for k in v.as_ref().and_then(Value::as_object).into_iter().flat_map(|o| o.keys()) {
                *keys.entry(k.clone()).or_default() += 1;
            }
        }
        return Profiles { dir: Some(d.into()), files: all.len(), keys, questionnaires };
    }
    Profiles::default()
}
