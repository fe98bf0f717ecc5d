//! `pdd stats`: route, scenario and driver statistics recomputed with plain loops over the
//! converted frames, the weighting of the aggregates, stats.json against the pooled frames,
//! and byte-identical reruns.

use arrow::record_batch::RecordBatch;
use pdd::b2d::comfort::{comfort, ComfortMode, ComfortSignals};
use pdd::convert::{self, ConvertParams};
use pdd::stats::{self, StatsParams};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

mod common;
use common::{f64s, hidden, i64s, make_raw, read_parquet, strs, tree_bytes};

struct Fixture {
    _dir: tempfile::TempDir,
    dataset: PathBuf,
    stats: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let raw = make_raw(dir.path(), 2);
        let dataset = dir.path().join("ds");
        convert::run(&ConvertParams { raw, out: dataset.clone(), ..ConvertParams::default() }, &hidden()).unwrap();
        let out = dir.path().join("stats");
        stats::run(&StatsParams { dataset: dataset.clone(), out: out.clone(), ..StatsParams::default() }, &hidden()).unwrap();
        Fixture { _dir: dir, dataset, stats: out }
    })
}

/// One route's frames, in frame order, from its partition file.
fn route_frames(ds: &Path, d: &str, r: &str) -> RecordBatch {
    read_parquet(&ds.join(format!("frames/driver_id={d}/route_id={r}/part-0.parquet")))
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{what}: {a} vs {b}");
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

fn sample_std(xs: &[f64]) -> f64 {
    let m = mean(xs);
    (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() as f64 - 1.0)).sqrt()
}

/// Linear-interpolation quantile (NumPy's default).
fn quantile(xs: &[f64], q: f64) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

fn some(v: Vec<Option<f64>>) -> Vec<f64> {
    v.into_iter().flatten().collect()
}

/// Rows of a stats table keyed by the given string columns.
fn rows(b: &RecordBatch, keys: &[&str]) -> BTreeMap<Vec<String>, usize> {
    let cols: Vec<Vec<Option<String>>> = keys.iter().map(|k| strs(b, k)).collect();
    (0..b.num_rows()).map(|i| (cols.iter().map(|c| c[i].clone().unwrap()).collect(), i)).collect()
}

#[test]
fn route_stats_match_a_plain_recomputation() {
    let f = fixture();
    let rs = read_parquet(&f.stats.join("route_stats.parquet"));
    let index = rows(&rs, &["driver_id", "route_id"]);
    assert_eq!(index.len(), 40, "2 drivers x 20 routes");
    let get = |name: &str, i: usize| f64s(&rs, name)[i];
    for (key, &i) in &index {
        let fr = route_frames(&f.dataset, &key[0], &key[1]);
        let t = some(f64s(&fr, "timestamp_s"));
        let speed = some(f64s(&fr, "speed_mps"));
        let n = speed.len();
        assert_eq!(i64s(&rs, "n_frames")[i], Some(n as i64));
        close(get("travel_time_s", i).unwrap(), t[n - 1] - t[0], "travel time");
        close(get("speed_mean_mps", i).unwrap(), mean(&speed), "speed mean");
        close(get("speed_std_mps", i).unwrap(), sample_std(&speed), "speed std");
        close(get("speed_p95_mps", i).unwrap(), quantile(&speed, 0.95), "speed p95");
        let steer = some(f64s(&fr, "steer"));
        let abs_steer: Vec<f64> = steer.iter().map(|s| s.abs()).collect();
        close(get("abs_steer_mean", i).unwrap(), mean(&abs_steer), "|steer| mean");
        close(get("steer_p5", i).unwrap(), quantile(&steer, 0.05), "steer p5");
        close(get("brake_mean", i).unwrap(), mean(&some(f64s(&fr, "brake"))), "brake mean");
        let acc = some(f64s(&fr, "accel_lon_mps2"));
        let jerk: Vec<f64> = (1..n).map(|k| (acc[k] - acc[k - 1]) / (t[k] - t[k - 1])).collect();
        close(get("jerk_lon_mean_mps3", i).unwrap(), mean(&jerk), "jerk mean");
        close(get("jerk_lon_p50_mps3", i).unwrap(), quantile(&jerk, 0.5), "jerk p50");

        let headway = some(f64s(&fr, "front_vehicle_distance_m"));
        match get("headway_mean_m", i) {
            Some(h) => close(h, mean(&headway), "headway"),
            None => assert!(headway.is_empty()),
        }
        let ttc = f64s(&fr, "ttc_s");
        let under3 = ttc.iter().filter(|v| v.is_some_and(|v| v < 3.0)).count() as f64 / n as f64;
        close(get("ttc_under_3s_frac", i).unwrap(), under3, "ttc < 3 s share");
        let ttc_min = some(ttc).into_iter().fold(f64::INFINITY, f64::min);
        if ttc_min.is_finite() {
            close(get("ttc_min_s", i).unwrap(), ttc_min, "ttc min");
        }
        let target = f64s(&fr, "expert_target_speed_mps");
        let (mut sv, mut st) = (0.0, 0.0);
        for (v, tg) in speed.iter().zip(&target) {
            if let Some(tg) = tg.filter(|&tg| tg >= 0.5) {
                sv += v;
                st += tg;
            }
        }
        close(get("speed_over_expert_ratio", i).unwrap(), sv / st, "speed / expert");
        let limit = f64s(&fr, "speed_limit_kmh");
        let known: Vec<(f64, f64)> = speed.iter().zip(&limit).filter_map(|(v, l)| l.map(|l| (*v, l))).collect();
        let above = known.iter().filter(|(v, l)| v * 3.6 > *l).count() as f64 / known.len() as f64;
        close(get("above_speed_limit_frac", i).unwrap(), above, "above limit");
        let stops = (1..n).filter(|&k| speed[k] < 0.3 && speed[k - 1] >= 0.3).count() as i64;
        assert_eq!(i64s(&rs, "n_stops")[i], Some(stops), "stops of {key:?}");
        let lcc = some(i64s(&fr, "lane_change_count").into_iter().map(|v| v.map(|v| v as f64)).collect());
        let lc = lcc.iter().copied().fold(f64::NEG_INFINITY, f64::max) - lcc.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!(i64s(&rs, "lane_changes")[i], Some(lc as i64));

        // Comfort is the Bench2Drive module on this route's frames, in both modes.
        let (ax, ay, lat, yaw) =
            (some(f64s(&fr, "ax_mps2")), some(f64s(&fr, "ay_mps2")), some(f64s(&fr, "accel_lat_mps2")), some(f64s(&fr, "yaw_rate_dps")));
        let sig = ComfortSignals { ax_mps2: &ax, ay_mps2: &ay, accel_lon_mps2: &acc, accel_lat_mps2: &lat, yaw_rate_dps: &yaw, dt_s: 0.2 };
        close(get("comfort_corrected", i).unwrap(), comfort(&sig, ComfortMode::Corrected).unwrap().score, "comfort");
        close(get("comfort_b2d", i).unwrap(), comfort(&sig, ComfortMode::B2dCompatible).unwrap().score, "comfort b2d");
    }
}

#[test]
fn efficiency_is_ego_speed_over_moving_traffic() {
    let f = fixture();
    let rs = read_parquet(&f.stats.join("route_stats.parquet"));
    let index = rows(&rs, &["driver_id", "route_id"]);
    let eff = f64s(&rs, "efficiency_pct");
    let mut checked = 0;
    for (key, &i) in &index {
        let fr = route_frames(&f.dataset, &key[0], &key[1]);
        let ac = read_parquet(&f.dataset.join(format!("actors/driver_id={}/route_id={}/part-0.parquet", key[0], key[1])));
        let (frame, speed) = (i64s(&fr, "frame"), some(f64s(&fr, "speed_mps")));
        let (af, kind, asp, dist) = (i64s(&ac, "frame"), strs(&ac, "kind"), some(f64s(&ac, "speed_mps")), some(f64s(&ac, "distance_m")));
        let mut per_frame: BTreeMap<i64, Vec<f64>> = BTreeMap::new();
        for k in 0..ac.num_rows() {
            if kind[k].as_deref() == Some("vehicle") && dist[k] <= 50.0 && asp[k] >= 0.1 {
                per_frame.entry(af[k].unwrap()).or_default().push(asp[k]);
            }
        }
        let (mut ego, mut traffic) = (Vec::new(), Vec::new());
        for (k, fno) in frame.iter().enumerate() {
            if let Some(v) = per_frame.get(&fno.unwrap()) {
                ego.push(speed[k]);
                traffic.push(mean(v));
            }
        }
        if traffic.is_empty() || mean(&traffic) < 0.5 {
            assert_eq!(eff[i], None, "{key:?}");
        } else {
            close(eff[i].unwrap(), 100.0 * mean(&ego) / mean(&traffic), "efficiency");
            checked += 1;
        }
    }
    assert!(checked >= 20, "only {checked} routes with traffic");
}

#[test]
fn aggregates_pool_frames_and_average_routes() {
    let f = fixture();
    let rs = read_parquet(&f.stats.join("route_stats.parquet"));
    let ds = read_parquet(&f.stats.join("driver_stats.parquet"));
    let ss = read_parquet(&f.stats.join("scenario_stats.parquet"));
    let (drivers, types) = (strs(&rs, "driver_id"), strs(&rs, "scenario_type"));
    let (n, mean_v, tt, lc) = (i64s(&rs, "n_frames"), f64s(&rs, "speed_mean_mps"), f64s(&rs, "travel_time_s"), i64s(&rs, "lane_changes"));
    let route_ids = strs(&rs, "route_id");
    for (key, &i) in &rows(&ds, &["driver_id"]) {
        let mine: Vec<usize> = (0..rs.num_rows()).filter(|&k| drivers[k].as_deref() == Some(&key[0])).collect();
        let frames: i64 = mine.iter().map(|&k| n[k].unwrap()).sum();
        assert_eq!(i64s(&ds, "n_frames")[i], Some(frames));
        // Frame-weighted mean: Σ n·mean / Σ n, not the mean of route means.
        let weighted = mine.iter().map(|&k| n[k].unwrap() as f64 * mean_v[k].unwrap()).sum::<f64>() / frames as f64;
        close(f64s(&ds, "speed_mean_mps")[i].unwrap(), weighted, "driver speed");
        // The median of the pooled frames.
        let pooled: Vec<f64> =
            mine.iter().flat_map(|&k| some(f64s(&route_frames(&f.dataset, &key[0], route_ids[k].as_deref().unwrap()), "speed_mps"))).collect();
        close(f64s(&ds, "speed_p50_mps")[i].unwrap(), quantile(&pooled, 0.5), "driver speed p50");
        // Route-weighted per-route quantities.
        close(f64s(&ds, "travel_time_mean_s")[i].unwrap(), mean(&mine.iter().map(|&k| tt[k].unwrap()).collect::<Vec<_>>()), "travel time");
        close(
            f64s(&ds, "lane_changes_per_route")[i].unwrap(),
            mean(&mine.iter().map(|&k| lc[k].unwrap() as f64).collect::<Vec<_>>()),
            "lane changes",
        );
        assert_eq!(i64s(&ds, "n_routes")[i], Some(20));
    }
    for (key, &i) in &rows(&ss, &["driver_id", "scenario_type"]) {
        let mine: Vec<usize> =
            (0..rs.num_rows()).filter(|&k| drivers[k].as_deref() == Some(&key[0]) && types[k].as_deref() == Some(&key[1])).collect();
        assert_eq!(i64s(&ss, "n_routes")[i], Some(mine.len() as i64));
        let frames: i64 = mine.iter().map(|&k| n[k].unwrap()).sum();
        let weighted = mine.iter().map(|&k| n[k].unwrap() as f64 * mean_v[k].unwrap()).sum::<f64>() / frames as f64;
        close(f64s(&ss, "speed_mean_mps")[i].unwrap(), weighted, "scenario speed");
    }
    assert_eq!(ss.num_rows(), 2 * 4);
    // driving_metrics repeats them under the paper's names, with one `all` row per driver.
    let dm = read_parquet(&f.stats.join("driving_metrics.parquet"));
    let dm_rows = rows(&dm, &["driver_id", "scenario_type"]);
    assert_eq!(dm_rows.len(), 2 * 5);
    for (key, &i) in &rows(&ds, &["driver_id"]) {
        let j = dm_rows[&vec![key[0].clone(), "all".to_string()]];
        assert_eq!(f64s(&dm, "speed_mps")[j], f64s(&ds, "speed_mean_mps")[i]);
        assert_eq!(f64s(&dm, "comfort")[j], f64s(&ds, "comfort_corrected_mean")[i]);
        assert_eq!(f64s(&dm, "acceleration_mps2")[j], f64s(&ds, "abs_accel_lon_mean_mps2")[i]);
    }
}

#[test]
fn stats_json_matches_the_pooled_frames() {
    let f = fixture();
    let file: serde_json::Value = serde_json::from_slice(&std::fs::read(f.stats.join("stats.json")).unwrap()).unwrap();
    let beside: serde_json::Value = serde_json::from_slice(&std::fs::read(f.dataset.join("stats.json")).unwrap()).unwrap();
    assert_eq!(file, beside, "stats.json beside the manifest");
    let rs = read_parquet(&f.stats.join("route_stats.parquet"));
    let (drivers, routes) = (strs(&rs, "driver_id"), strs(&rs, "route_id"));
    let mut speed = Vec::new();
    let mut lane = Vec::new();
    for k in 0..rs.num_rows() {
        let fr = route_frames(&f.dataset, drivers[k].as_deref().unwrap(), routes[k].as_deref().unwrap());
        speed.extend(some(f64s(&fr, "speed_mps")));
        lane.extend(i64s(&fr, "lane_id").into_iter().flatten().map(|v| v as f64));
    }
    for (name, xs) in [("speed_mps", &speed), ("lane_id", &lane)] {
        let s = &file["columns"][name];
        let m = mean(xs);
        let pop_std = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
        assert_eq!(s["count"].as_u64(), Some(xs.len() as u64), "{name}");
        close(s["mean"].as_f64().unwrap(), m, name);
        close(s["std"].as_f64().unwrap(), pop_std, name);
        close(s["min"].as_f64().unwrap(), xs.iter().copied().fold(f64::INFINITY, f64::min), name);
        close(s["max"].as_f64().unwrap(), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max), name);
        close(s["q10"].as_f64().unwrap(), quantile(xs, 0.10), name);
        close(s["q99"].as_f64().unwrap(), quantile(xs, 0.99), name);
    }
    assert!(file["columns"].get("driver_id").is_none() && file["columns"].get("extra_json").is_none());
}

#[test]
fn reruns_give_identical_bytes_and_outputs_are_guarded() {
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let again = dir.path().join("again");
    let p = StatsParams { dataset: f.dataset.clone(), out: again.clone(), write_dataset_stats: false, ..StatsParams::default() };
    stats::run(&p, &hidden()).unwrap();
    assert_eq!(tree_bytes(&again), tree_bytes(&f.stats));
    // An existing output is kept unless forced; bad parameters and non-datasets are refused.
    assert!(matches!(stats::run(&p, &hidden()), Err(stats::StatsError::Common(pdd::error::CommonError::Exists(_)))));
    stats::run(&StatsParams { force: true, ..p.clone() }, &hidden()).unwrap();
    let bad = StatsParams { config: stats::StatsConfig { ttc_thresholds_s: vec![-1.0], ..Default::default() }, force: true, ..p.clone() };
    assert!(matches!(stats::run(&bad, &hidden()), Err(stats::StatsError::Params(e)) if e.field == "ttc_thresholds_s"));
    let not_ds = StatsParams { dataset: dir.path().to_path_buf(), out: dir.path().join("x"), ..StatsParams::default() };
    let e = stats::run(&not_ds, &hidden()).unwrap_err().to_string();
    assert!(e.contains("manifest.json"), "{e}");
    assert!(!dir.path().join("x").exists() && !dir.path().join("x.partial").exists());
}
