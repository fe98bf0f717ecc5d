//! `pdd export`: deterministic shards for a seed, bounded shard sizes, split grouping,
//! thumbnails, and index.json agreeing with the files.

use pdd::convert::{self, ConvertConfig, ConvertParams, ImageMode};
use pdd::export::{self, ExportConfig, ExportImages, ExportParams, ShardFormat};
use pdd::split::{self, SplitConfig, SplitParams};

mod common;
use common::{hidden, make_raw, tree_bytes};

#[test]
fn shards_are_deterministic_bounded_and_grouped_by_split() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 3);
    let ds = tmp.path().join("ds");
    let config = ConvertConfig { images: ImageMode::Thumbnails, ..ConvertConfig::default() };
    convert::run(&ConvertParams { raw, out: ds.clone(), config, ..ConvertParams::default() }, &hidden()).unwrap();
    let splits = tmp.path().join("splits.json");
    let config = SplitConfig { ood: 1, ..SplitConfig::default() };
    split::run(&SplitParams { dataset: ds.clone(), out: splits.clone(), config, ..SplitParams::default() }, &hidden()).unwrap();
    let config = ExportConfig { shard_size_bytes: 64 << 10, window: 3, stride: 2, images: ExportImages::Thumbnails, ..ExportConfig::default() };
    let base = ExportParams { dataset: ds.clone(), splits: splits.clone(), config, ..ExportParams::default() };
    let with = |c: ExportConfig| ExportParams { config: c, ..base.clone() };

    let a = tmp.path().join("a");
    let ia = export::run(&ExportParams { out: a.clone(), ..base.clone() }, &hidden()).unwrap().into_shards().unwrap();
    let b = tmp.path().join("b");
    export::run(&ExportParams { out: b.clone(), ..base.clone() }, &hidden()).unwrap();
    let (ta, tb) = (tree_bytes(&a), tree_bytes(&b));
    assert_eq!(ta.len(), tb.len());
    for ((na, ba), (nb, bb)) in ta.iter().zip(&tb) {
        assert_eq!(na, nb);
        assert_eq!(ba, bb, "{na} differs between runs with the same seed");
    }
    let c = tmp.path().join("c");
    export::run(&ExportParams { out: c.clone(), ..with(ExportConfig { seed: 8, ..base.config.clone() }) }, &hidden()).unwrap();
    assert_ne!(std::fs::read(a.join("train-000000.tar")).unwrap(), std::fs::read(c.join("train-000000.tar")).unwrap(), "another seed, another order");

    // Every shard is listed with its true size and checksum, and stays under the bound.
    for s in &ia.shards {
        let bytes = std::fs::read(a.join(&s.file)).unwrap();
        assert_eq!(bytes.len() as u64, s.bytes);
        assert_eq!(pdd::checksum::sha256_hex(&bytes), s.sha256);
        assert!(s.bytes <= 64 << 10, "{} is {} bytes", s.file, s.bytes);
        assert!(s.file.starts_with(&s.split));
    }
    assert!(ia.shards.len() > 3, "small shards: several per split");
    // Windows: 3 drivers x their routes, starts every 2 frames while 3 fit.
    let total: u64 = ia.samples.values().sum();
    assert_eq!(total, ia.shards.iter().map(|s| s.samples).sum::<u64>());
    let img = ia.features.iter().find(|f| f.name == "image").unwrap();
    assert_eq!((img.dtype.as_str(), img.shape.len()), ("uint8", 4));
    target_points_are_in_the_documented_frame(&ds, &ia);

    // Parquet shards: the same samples, named {split}-{i}-of-{n}, each closed once it passes
    // the bound (so at most one row group of 64 samples over it).
    let pq = tmp.path().join("pq");
    let ip = export::run(&ExportParams { out: pq.clone(), ..with(ExportConfig { format: ShardFormat::Parquet, ..base.config.clone() }) }, &hidden())
        .unwrap()
        .into_shards()
        .unwrap();
    assert_eq!(ip.samples, ia.samples);
    for split in ["train", "id_test", "ood_test"] {
        let mine: Vec<_> = ip.shards.iter().filter(|s| s.split == split).collect();
        for (i, s) in mine.iter().enumerate() {
            assert_eq!(s.file, format!("data/{split}-{i:05}-of-{:05}.parquet", mine.len()));
            assert_eq!(pdd::checksum::sha256_hex(&std::fs::read(pq.join(&s.file)).unwrap()), s.sha256);
            assert!(s.samples <= 64 || mine.len() == 1 || s.samples % 64 == 0);
        }
    }
    assert!(ip.shards.len() > 3);

    // Thumbnails need a dataset that has them; JPEGs are read from the source.
    let ref_ds = tmp.path().join("ref");
    convert::run(&ConvertParams { raw: tmp.path().join("raw"), out: ref_ds.clone(), ..ConvertParams::default() }, &hidden()).unwrap();
    let e = export::run(&ExportParams { dataset: ref_ds.clone(), out: tmp.path().join("x"), ..base.clone() }, &hidden()).unwrap_err();
    assert!(e.to_string().contains("--images thumbnails"), "{e}");
    assert!(!tmp.path().join("x").exists() && !tmp.path().join("x.partial").exists());
    let j = export::run(
        &ExportParams { dataset: ref_ds, out: tmp.path().join("j"), ..with(ExportConfig { images: ExportImages::Jpeg, ..base.config.clone() }) },
        &hidden(),
    )
    .unwrap()
    .into_shards()
    .unwrap();
    assert_eq!(j.samples, ia.samples, "same windows whatever the images");
    lerobot_thumbnails_are_pngs_of_the_stored_pixels(&ds, &with(ExportConfig { format: ShardFormat::Lerobot, ..base.config.clone() }), tmp.path());
    lerobot_tasks_carry_the_instruction_of_each_episodes_style(
        &ds,
        &with(ExportConfig { format: ShardFormat::Lerobot, ..base.config.clone() }),
        tmp.path(),
    );
}

/// `--instructions`: each episode's task is its scenario and the instruction of the style
/// its source gives, in the wording asked for, recomputed here from the dataset's own files
/// (mean speed ranked among a route's drivers; the self-rating; a CSV file); the frames'
/// `task_index` names that task, and an episode without a style keeps the scenario alone.
fn lerobot_tasks_carry_the_instruction_of_each_episodes_style(ds: &std::path::Path, p: &ExportParams, tmp: &std::path::Path) {
    use arrow::array::Array;
    use export::params::{StyleSource, Wording};
    use pdd::instructions::{Directness, InstructionSet, Style};
    use std::collections::BTreeMap;
    let dataset = pdd::dataset::Dataset::open(ds).unwrap();
    let set = InstructionSet::builtin();
    let routes = common::read_parquet(&ds.join("routes.parquet"));
    let (rd, rr, rs, rt) = (
        common::strs(&routes, "driver_id"),
        common::strs(&routes, "route_id"),
        common::strs(&routes, "scenario"),
        common::strs(&routes, "scenario_type"),
    );
    let scenario: BTreeMap<(String, String), (String, String)> = (0..routes.num_rows())
        .map(|i| ((rd[i].clone().unwrap(), rr[i].clone().unwrap()), (rs[i].clone().unwrap(), rt[i].clone().unwrap())))
        .collect();
    // Checks one export against the expected style of each (driver, route).
    let check = |name: &str, source: StyleSource, wording: Wording, want: &dyn Fn(&str, &str) -> Option<Style>| {
        let out = tmp.join(name);
        let config = ExportConfig { instructions: Some(source), directness: wording, ..p.config.clone() };
        let r = export::run(&ExportParams { out: out.clone(), config, ..p.clone() }, &hidden()).unwrap();
        let export::ExportReport::Lerobot(summary) = r else { panic!("a LeRobot summary") };
        let eps = common::read_parquet(&out.join("meta/episodes/chunk-000/file-000.parquet"));
        let (ed, er, es, edir) = (
            common::strs(&eps, "driver_id"),
            common::strs(&eps, "route_id"),
            common::strs(&eps, "style"),
            common::strs(&eps, "instruction_directness"),
        );
        let tasks_col = eps.column_by_name("tasks").unwrap().as_any().downcast_ref::<arrow::array::ListArray>().unwrap().clone();
        let tasks = common::read_parquet(&out.join("meta/tasks.parquet"));
        let task_text = common::strs(&tasks, "task");
        let mut by_style: BTreeMap<String, u64> = Style::ALL.iter().map(|s| (s.to_string(), 0)).collect();
        let mut without = 0;
        let mut task_of_episode = Vec::new();
        for e in 0..eps.num_rows() {
            let (d, r) = (ed[e].clone().unwrap(), er[e].clone().unwrap());
            let (sc, ty) = &scenario[&(d.clone(), r.clone())];
            let directness = match wording {
                Wording::Mixed => Directness::ALL[e % 3],
                Wording::Explicit => Directness::Explicit,
                Wording::Implicit => Directness::Implicit,
                Wording::VeryImplicit => Directness::VeryImplicit,
            };
            let expected = match want(&d, &r) {
                Some(style) => {
                    *by_style.get_mut(style.as_str()).unwrap() += 1;
                    assert_eq!((es[e].as_deref(), edir[e].as_deref()), (Some(style.as_str()), Some(directness.as_str())), "{name} {d}/{r}");
                    let text = &set.of(sc, style).into_iter().find(|i| i.directness == directness).unwrap().text;
                    format!("{sc} ({ty}): {text}")
                }
                None => {
                    without += 1;
                    assert_eq!((es[e].as_deref(), edir[e].as_deref()), (None, None), "{name} {d}/{r}");
                    format!("{sc} ({ty})")
                }
            };
            let listed = tasks_col.value(e);
            let listed = listed.as_any().downcast_ref::<arrow::array::StringArray>().unwrap();
            assert_eq!((listed.len(), listed.value(0)), (1, expected.as_str()), "{name} episode {e}");
            task_of_episode.push(expected);
        }
        for f in &summary.data_files {
            let b = common::read_parquet(&out.join(&f.file));
            let (ep, ti) = (common::i64s(&b, "episode_index"), common::i64s(&b, "task_index"));
            for i in 0..b.num_rows() {
                let task = task_text[ti[i].unwrap() as usize].as_deref().unwrap();
                assert_eq!(task, task_of_episode[ep[i].unwrap() as usize], "{name}: row {i} of {}", f.file);
            }
        }
        let counts = summary.instructions.expect("instruction counts");
        assert_eq!(counts.unmatched, if name == "lr-file-driver" { vec!["D99".to_string()] } else { Vec::new() }, "{name}");
        assert_eq!((counts.episodes, counts.episodes_without), (by_style, without), "{name}");
        assert_eq!(summary.total_tasks as usize, task_of_episode.iter().collect::<std::collections::BTreeSet<_>>().len());
        (without, summary.total_episodes)
    };

    // behaviour: mean speed_mps of each log, ranked among the route's drivers (ties by id).
    let mut speeds: BTreeMap<String, Vec<(f64, String)>> = BTreeMap::new();
    for (d, r) in scenario.keys() {
        let frames = common::read_parquet(&dataset.partition_path("frames", d, r));
        let v: Vec<f64> = common::f64s(&frames, "speed_mps").into_iter().flatten().collect();
        speeds.entry(r.clone()).or_default().push((v.iter().sum::<f64>() / v.len() as f64, d.clone()));
    }
    let mut ranked: BTreeMap<(String, String), Style> = BTreeMap::new();
    for (r, mut v) in speeds {
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let n = v.len();
        assert!(n >= 3, "every route has the 3 drivers");
        for (k, (_, d)) in v.into_iter().enumerate() {
            ranked.insert((d, r.clone()), [Style::Conservative, Style::Neutral, Style::Aggressive][3 * k / n]);
        }
    }
    let (without, _) = check("lr-behaviour", StyleSource::Behaviour, Wording::Mixed, &|d, r| ranked.get(&(d.to_string(), r.to_string())).copied());
    assert_eq!(without, 0);
    assert!(ranked.values().any(|s| *s == Style::Conservative) && ranked.values().any(|s| *s == Style::Aggressive));

    // questionnaire: the self-rating in three bands.
    let drivers = common::read_parquet(&ds.join("drivers.parquet"));
    let rating: BTreeMap<String, i64> = common::strs(&drivers, "driver_id")
        .into_iter()
        .zip(common::i64s(&drivers, "self_rated_style"))
        .map(|(d, r)| (d.unwrap(), r.unwrap()))
        .collect();
    let band = |r: i64| match r {
        1..=3 => Style::Conservative,
        4 => Style::Neutral,
        _ => Style::Aggressive,
    };
    check("lr-questionnaire", StyleSource::Questionnaire, Wording::Implicit, &|d, _| Some(band(rating[d])));

    // A file: one exported episode's (driver, route) by route, another driver by driver; the
    // rest absent.
    let eps = common::read_parquet(&tmp.join("lr-behaviour/meta/episodes/chunk-000/file-000.parquet"));
    let (first, route) = (common::strs(&eps, "driver_id")[0].clone().unwrap(), common::strs(&eps, "route_id")[0].clone().unwrap());
    let other = rating.keys().find(|d| **d != first).unwrap().clone();
    let csv = tmp.join("styles.csv");
    std::fs::write(&csv, format!("driver_id,route_id,style\n{first},{route},aggressive\n")).unwrap();
    let by_route = |d: &str, r: &str| (d == first && r == route).then_some(Style::Aggressive);
    let (without, total) = check("lr-file", StyleSource::File(csv.clone()), Wording::Explicit, &by_route);
    assert_eq!(without + 1, total);
    std::fs::write(&csv, format!("driver_id,style\n{other},conservative\nD99,aggressive\n")).unwrap();
    check("lr-file-driver", StyleSource::File(csv.clone()), Wording::VeryImplicit, &|d, _| (d == other).then_some(Style::Conservative));

    // Shard formats have no tasks.
    let shards = ExportConfig { format: ShardFormat::Webdataset, instructions: Some(StyleSource::Behaviour), ..p.config.clone() };
    let e = export::run(&ExportParams { out: tmp.join("lr-x"), config: shards, ..p.clone() }, &hidden()).unwrap_err();
    assert!(e.to_string().contains("instructions") && e.to_string().contains("lerobot"), "{e}");
}

/// `--format lerobot` of a thumbnails dataset: one row per frame of the exported routes,
/// thumbnails as PNGs that decode to the stored pixels, data files closed at an episode's end
/// once past the bound (so every file but the last passes it, by less than one episode).
fn lerobot_thumbnails_are_pngs_of_the_stored_pixels(ds: &std::path::Path, p: &ExportParams, tmp: &std::path::Path) {
    use arrow::array::{Array, BinaryArray, StructArray};
    let out = tmp.join("lr");
    let r = export::run(&ExportParams { out: out.clone(), ..p.clone() }, &hidden()).unwrap();
    let export::ExportReport::Lerobot(s) = r else { panic!("a LeRobot summary") };
    let info: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("meta/info.json")).unwrap()).unwrap();
    assert_eq!(info["total_frames"], s.total_frames);
    assert!(s.data_files.len() > 2, "small files: {}", s.data_files.len());
    let limit = p.config.shard_size_bytes;
    for (i, f) in s.data_files.iter().enumerate() {
        assert_eq!(std::fs::metadata(out.join(&f.file)).unwrap().len(), f.bytes);
        assert_eq!(f.file, format!("data/chunk-000/file-{i:03}.parquet"));
        assert!(i + 1 == s.data_files.len() || f.bytes >= limit, "{} closed early", f.file);
    }
    let dataset = pdd::dataset::Dataset::open(ds).unwrap();
    let eps = common::read_parquet(&out.join("meta/episodes/chunk-000/file-000.parquet"));
    let (ed, er) = (common::strs(&eps, "driver_id"), common::strs(&eps, "route_id"));
    let b = common::read_parquet(&out.join(&s.data_files[1].file));
    let (ep, fr) = (common::i64s(&b, "episode_index"), common::i64s(&b, "pdd.frame"));
    let img = b.column_by_name("observation.images.front").unwrap().as_any().downcast_ref::<StructArray>().unwrap().clone();
    let bytes = img.column_by_name("bytes").unwrap().as_any().downcast_ref::<BinaryArray>().unwrap().clone();
    let shape = info["features"]["observation.images.front"]["shape"].as_array().unwrap().clone();
    for i in [0, b.num_rows() / 2, b.num_rows() - 1] {
        let e = ep[i].unwrap() as usize;
        let (d, r) = (ed[e].clone().unwrap(), er[e].clone().unwrap());
        let thumbs = common::read_parquet(&dataset.partition_path("images", &d, &r));
        let k = common::i64s(&thumbs, "frame").iter().position(|f| *f == fr[i]).unwrap();
        let stored = thumbs.column_by_name("thumbnail_rgb").unwrap().as_any().downcast_ref::<BinaryArray>().unwrap().value(k).to_vec();
        let png = image::load_from_memory(bytes.value(i)).unwrap().to_rgb8();
        assert_eq!((png.height() as u64, png.width() as u64), (shape[0].as_u64().unwrap(), shape[1].as_u64().unwrap()));
        assert_eq!(png.into_raw(), stored, "{d}/{r} frame {:?}", fr[i]);
    }
}

/// index.json says the target points are in the ego frame (x forward, y right): placed back in
/// the world from the ego's pose, each stays put while the ego drives towards it (a route
/// waypoint), though its ego-frame value changes every frame.
fn target_points_are_in_the_documented_frame(ds: &std::path::Path, index: &export::ShardIndex) {
    let doc = &index.features.iter().find(|f| f.name == "target").unwrap().doc;
    assert!(doc.contains("ego frame") && !doc.contains("world"), "{doc}");
    let part = std::fs::read_dir(ds.join("frames")).unwrap().next().unwrap().unwrap().path();
    let file = std::fs::read_dir(&part).unwrap().next().unwrap().unwrap().path().join("part-0.parquet");
    let b = common::read_parquet(&file);
    let col = |n: &str| common::f64s(&b, n);
    let (x, y, yaw, tx, ty) = (col("x_m"), col("y_m"), col("yaw_deg"), col("target_point_x_m"), col("target_point_y_m"));
    let (mut still, mut moved, mut ahead, mut n) = (0, 0, 0, 0);
    let mut prev: Option<([f64; 2], [f64; 2])> = None;
    for i in 0..b.num_rows() {
        let (Some(px), Some(py), Some(yw), Some(ex), Some(ey)) = (x[i], y[i], yaw[i], tx[i], ty[i]) else { continue };
        let (s, c) = yw.to_radians().sin_cos();
        let world = [px + ex * c - ey * s, py + ex * s + ey * c];
        if let Some((w0, e0)) = prev {
            n += 1;
            still += usize::from(((world[0] - w0[0]).powi(2) + (world[1] - w0[1]).powi(2)).sqrt() < 0.5);
            moved += usize::from(((ex - e0[0]).powi(2) + (ey - e0[1]).powi(2)).sqrt() > 0.05);
        }
        ahead += usize::from(ex > 0.0);
        prev = Some((world, [ex, ey]));
    }
    assert!(n > 20 && still * 10 >= n * 8, "{still} of {n} frames keep the waypoint in place");
    assert!(moved * 2 >= n, "the ego-frame values follow the ego: {moved} of {n} changed");
    assert!(ahead * 10 >= (n + 1) * 9, "{ahead} of {} targets ahead of the ego", n + 1);
}
