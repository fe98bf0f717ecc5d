//! `pdd convert`: round trip of every column against the raw JSON, diagnostics for broken
//! inputs without losing valid frames, manifest checksums, strict mode, determinism.

use arrow::array::Array;
use arrow::record_batch::RecordBatch;
use pdd::convert::{self, Action, ConvertParams, Diagnostic, Manifest};
use serde_json::Value;
use std::path::{Path, PathBuf};

mod common;
use common::release::{self, Names};
use common::{bools, f64s, hidden, i64s, make_raw, read_parquet, strs, tree_bytes};

fn convert(raw: &Path, out: &Path) -> convert::ConvertReport {
    convert::run(&ConvertParams { raw: raw.into(), out: out.into(), ..ConvertParams::default() }, &hidden()).unwrap()
}

fn raw_frames(raw: &Path, d: &str, r: &str) -> Vec<Value> {
    let dir = raw.join("routes").join(d).join(r).join("anno");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    files.iter().map(|p| serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()).collect()
}

/// Raw numbers must come through bit for bit; derived ones are recomputed the same way.
fn close(a: f64, b: f64) -> bool {
    a == b
}

#[test]
fn every_column_round_trips_from_the_raw_json() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 2);
    let ds = tmp.path().join("ds");
    let report = convert(&raw, &ds);
    assert_eq!((report.counts.drivers, report.counts.routes, report.counts.diagnostics), (2, 40, 0));
    let mut total_frames = 0;
    for (d, r) in [("D01", "R01"), ("D02", "R12"), ("D01", "R16"), ("D02", "R03")] {
        let fr = read_parquet(&ds.join(convert::partition("frames", d, r)));
        let js = raw_frames(&raw, d, r);
        assert_eq!(fr.num_rows(), js.len());
        let col = |n: &str| f64s(&fr, n);
        let checks: [(&str, fn(&Value) -> Option<f64>); 24] = [
            ("timestamp_s", |j| j["timestamp"].as_f64()),
            ("x_m", |j| j["location"][0].as_f64()),
            ("y_m", |j| j["location"][1].as_f64()),
            ("z_m", |j| j["location"][2].as_f64()),
            ("yaw_deg", |j| j["rotation"][2].as_f64()),
            ("vx_mps", |j| j["velocity"][0].as_f64()),
            ("vy_mps", |j| j["velocity"][1].as_f64()),
            ("speed_mps", |j| j["speed"].as_f64()),
            ("ax_mps2", |j| j["acceleration"][0].as_f64()),
            ("ay_mps2", |j| j["acceleration"][1].as_f64()),
            ("yaw_rate_dps", |j| j["angular_velocity"][2].as_f64()),
            ("throttle", |j| j["control"]["throttle"].as_f64()),
            ("brake", |j| j["control"]["brake"].as_f64()),
            ("steer", |j| j["control"]["steer"].as_f64()),
            ("speed_limit_kmh", |j| j["speed_limit"].as_f64()),
            ("lane_width_m", |j| j["lane_info"]["lane_width"].as_f64()),
            ("expert_throttle", |j| j["expert"]["throttle"].as_f64()),
            ("expert_brake", |j| j["expert"]["brake"].as_f64()),
            ("expert_steer", |j| j["expert"]["steer"].as_f64()),
            ("expert_target_speed_mps", |j| j["expert"]["target_speed"].as_f64()),
            ("target_point_x_m", |j| j["target_point"][0].as_f64()),
            ("target_point_y_m", |j| j["target_point"][1].as_f64()),
            ("target_point_next_x_m", |j| j["target_point_next"][0].as_f64()),
            ("front_vehicle_distance_m", |j| j["distance_to_front_vehicle"].as_f64().filter(|d| *d >= 0.0)),
        ];
        for (name, get) in checks {
            let got = col(name);
            for (i, j) in js.iter().enumerate() {
                let want = get(j);
                assert!(
                    match (got[i], want) {
                        (Some(a), Some(b)) => close(a, b),
                        (None, None) => true,
                        _ => false,
                    },
                    "{d}/{r} frame {i} {name}: {:?} vs {want:?}",
                    got[i]
                );
            }
        }
        let frames = i64s(&fr, "frame");
        let lane = i64s(&fr, "lane_id");
        let lc = i64s(&fr, "lane_change_count");
        let fid = i64s(&fr, "front_vehicle_id");
        let junction = bools(&fr, "is_junction");
        let images = strs(&fr, "image_path");
        let extra = strs(&fr, "extra_json");
        let (lon, lat, head, ttc, fspeed, dexp) = (
            col("accel_lon_mps2"),
            col("accel_lat_mps2"),
            col("headway_s"),
            col("ttc_s"),
            col("front_vehicle_speed_mps"),
            col("speed_minus_expert_mps"),
        );
        for (i, j) in js.iter().enumerate() {
            assert_eq!(frames[i], j["frame"].as_i64());
            assert_eq!(lane[i], j["lane_info"]["lane_id"].as_i64());
            assert_eq!(lc[i], j["lane_change_count"].as_i64());
            assert_eq!(junction[i], j["lane_info"]["is_junction"].as_bool().unwrap());
            assert_eq!(images[i].as_deref(), Some(format!("routes/{d}/{r}/rgb/{i:04}.jpg").as_str()));
            assert!(raw.join(images[i].as_ref().unwrap()).is_file());
            let extra_v: Value = serde_json::from_str(extra[i].as_ref().unwrap()).unwrap();
            assert_eq!(extra_v["static_objects"], j["static_objects"]);
            // Derived columns, recomputed independently from the raw vectors.
            let (f, rt, a) = (&j["forward_vector"], &j["right_vector"], &j["acceleration"]);
            let dotp = |u: &Value| a[0].as_f64().unwrap() * u[0].as_f64().unwrap() + a[1].as_f64().unwrap() * u[1].as_f64().unwrap();
            assert!((lon[i].unwrap() - dotp(f)).abs() < 1e-4 && (lat[i].unwrap() - dotp(rt)).abs() < 1e-4);
            let speed = j["speed"].as_f64().unwrap();
            assert!(close(dexp[i].unwrap(), speed - j["expert"]["target_speed"].as_f64().unwrap()));
            match j["front_vehicle_info"].as_object() {
                None => assert!(fid[i].is_none() && head[i].is_none() && ttc[i].is_none()),
                Some(fv) => {
                    assert_eq!(fid[i], fv["id"].as_i64());
                    let v = &fv["velocity"];
                    let vf = (v[0].as_f64().unwrap().powi(2) + v[1].as_f64().unwrap().powi(2) + v[2].as_f64().unwrap().powi(2)).sqrt();
                    assert!(close(fspeed[i].unwrap(), vf));
                    let dist = j["distance_to_front_vehicle"].as_f64().unwrap();
                    assert_eq!(head[i].is_some(), speed > 0.5, "frame {i}");
                    if let Some(h) = head[i] {
                        assert!(close(h, dist / speed));
                    }
                    assert_eq!(ttc[i].is_some(), speed - vf > 0.1);
                    if let Some(t) = ttc[i] {
                        assert!(close(t, dist / (speed - vf)));
                    }
                }
            }
        }
        let actors = read_parquet(&ds.join(convert::partition("actors", d, r)));
        let n_actors: usize = js
            .iter()
            .map(|j| {
                j["other_vehicles"].as_array().unwrap().len() + j["walkers"].as_array().unwrap().len() + j["static_objects"].as_array().unwrap().len()
            })
            .sum();
        assert_eq!(actors.num_rows(), n_actors);
        let signals = read_parquet(&ds.join(convert::partition("signals", d, r)));
        let n_signals: usize = js.iter().map(|j| j["traffic_lights"].as_array().unwrap().len() + j["stop_signs"].as_array().unwrap().len()).sum();
        assert_eq!(signals.num_rows(), n_signals);
        // Actor speed comes from velocity; ego-frame position matches a rotation of the offset.
        if actors.num_rows() > 0 {
            let (sp, vx, vy, dist, rx, ry) = (
                f64s(&actors, "speed_mps"),
                f64s(&actors, "vx_mps"),
                f64s(&actors, "vy_mps"),
                f64s(&actors, "distance_m"),
                f64s(&actors, "rel_x_m"),
                f64s(&actors, "rel_y_m"),
            );
            for i in 0..actors.num_rows() {
                assert!((sp[i].unwrap() - vx[i].unwrap().hypot(vy[i].unwrap())).abs() < 1e-9);
                assert!((dist[i].unwrap() - rx[i].unwrap().hypot(ry[i].unwrap())).abs() < 1e-6);
            }
        }
        total_frames += js.len();
    }
    assert!(total_frames > 100);
    let routes = read_parquet(&ds.join("routes.parquet"));
    assert_eq!(routes.num_rows(), 40);
    let drivers = read_parquet(&ds.join("drivers.parquet"));
    assert_eq!(strs(&drivers, "driver_id"), vec![Some("D01".into()), Some("D02".into())]);
    let profile: Value = serde_json::from_slice(&std::fs::read(raw.join("profiles/D02.json")).unwrap()).unwrap();
    assert_eq!(i64s(&drivers, "age")[1], profile["answers"]["age"].as_i64());
    assert!(strs(&drivers, "profile_text")[1].as_ref().unwrap().contains("Driving Style:"));
}

#[test]
fn manifest_checksums_and_counts_verify_and_conversion_is_deterministic() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 1);
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    convert(&raw, &a);
    convert::run(&ConvertParams { raw: raw.clone(), out: b.clone(), jobs: 1, ..ConvertParams::default() }, &hidden()).unwrap();
    let manifest: Manifest = serde_json::from_slice(&std::fs::read(a.join("manifest.json")).unwrap()).unwrap();
    let mut frames = 0;
    for f in &manifest.files {
        let bytes = std::fs::read(a.join(&f.path)).unwrap();
        assert_eq!(pdd::convert::write::sha256_hex(&bytes), f.sha256, "{}", f.path);
        assert_eq!(bytes.len() as u64, f.bytes);
        assert_eq!(bytes, std::fs::read(b.join(&f.path)).unwrap(), "{} differs between runs", f.path);
        if f.path.starts_with("frames/") {
            frames += f.rows;
            assert_eq!(read_parquet(&a.join(&f.path)).num_rows() as u64, f.rows);
        }
    }
    assert_eq!(frames, manifest.counts.frames);
    assert_eq!(std::fs::read(a.join("manifest.json")).unwrap(), std::fs::read(b.join("manifest.json")).unwrap());
    assert!(!tmp.path().join("a.partial").exists());
}

fn write_json(p: &Path, v: &Value) {
    std::fs::write(p, serde_json::to_vec(v).unwrap()).unwrap();
}

fn diag<'a>(diags: &'a [Diagnostic], path_end: &str, frame: Option<i64>) -> &'a Diagnostic {
    diags
        .iter()
        .find(|d| d.path.ends_with(path_end) && d.frame == frame)
        .unwrap_or_else(|| panic!("no diagnostic for {path_end} {frame:?} in {diags:#?}"))
}

#[test]
fn broken_inputs_become_diagnostics_and_valid_frames_survive() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 3);
    let route = raw.join("routes/D01/R02");
    let anno = |n: usize| route.join(format!("anno/{n:04}.json"));
    let n_frames = std::fs::read_dir(route.join("anno")).unwrap().count();
    assert!(n_frames > 20);
    let read = |n: usize| -> Value { serde_json::from_slice(&std::fs::read(anno(n)).unwrap()).unwrap() };
    // 3: truncated JSON. 5: throttle out of range. 7: duplicate as .json.gz. 9: image missing.
    // 11: timestamp goes backwards. 13: removed (a gap). 15: `NaN` in speed. 17: not a JPEG.
    // 19: frame number disagrees with the file name.
    let text = std::fs::read(anno(3)).unwrap();
    std::fs::write(anno(3), &text[..text.len() / 2]).unwrap();
    let mut f5 = read(5);
    f5["control"]["throttle"] = 1.7.into();
    write_json(&anno(5), &f5);
    let gz = route.join("anno/0007.json.gz");
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut enc, &std::fs::read(anno(7)).unwrap()).unwrap();
    std::fs::write(&gz, enc.finish().unwrap()).unwrap();
    std::fs::remove_file(route.join("rgb/0009.jpg")).unwrap();
    let mut f11 = read(11);
    f11["timestamp"] = 0.5.into();
    write_json(&anno(11), &f11);
    std::fs::remove_file(anno(13)).unwrap();
    let t15 = String::from_utf8(std::fs::read(anno(15)).unwrap()).unwrap();
    let speed = format!("\"speed\":{}", read(15)["speed"]);
    std::fs::write(anno(15), t15.replace(&speed, "\"speed\":NaN")).unwrap();
    std::fs::write(route.join("rgb/0017.jpg"), b"not a jpeg").unwrap();
    let mut f19 = read(19);
    f19["frame"] = 91.into();
    write_json(&anno(19), &f19);
    // Another route whose route.json names the wrong driver; one with no route.json at all.
    let other = raw.join("routes/D02/R05/route.json");
    let mut meta: Value = serde_json::from_slice(&std::fs::read(&other).unwrap()).unwrap();
    meta["driver_id"] = "D07".into();
    write_json(&other, &meta);
    std::fs::remove_file(raw.join("routes/D02/R06/route.json")).unwrap();
    // Questionnaires: an unknown option, one without logs, one driver without a questionnaire.
    let p1 = raw.join("profiles/D01.json");
    let mut prof: Value = serde_json::from_slice(&std::fs::read(&p1).unwrap()).unwrap();
    prof["answers"]["style_word"] = "furious".into();
    write_json(&p1, &prof);
    prof["driver_id"] = "D09".into();
    write_json(&raw.join("profiles/D09.json"), &prof);
    std::fs::remove_file(raw.join("profiles/D03.json")).unwrap();

    let ds = tmp.path().join("ds");
    let report = convert(&raw, &ds);
    let text = std::fs::read_to_string(ds.join("diagnostics.jsonl")).unwrap();
    let diags: Vec<Diagnostic> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(diags.len() as u64, report.counts.diagnostics);
    let r = "routes/D01/R02";
    assert_eq!(diag(&diags, &format!("{r}/anno/0003.json"), Some(3)).action, Action::FrameRejected);
    let d5 = diag(&diags, &format!("{r}/anno/0005.json"), Some(5));
    assert_eq!((d5.field.as_deref(), d5.action), (Some("control.throttle"), Action::ValueSetToNull));
    assert_eq!(diag(&diags, &format!("{r}/anno/0007.json.gz"), Some(7)).action, Action::FrameRejected);
    assert_eq!(diag(&diags, &format!("{r}/rgb/0009.jpg"), Some(9)).action, Action::ValueSetToNull);
    let d11 = diag(&diags, &format!("{r}/anno/0011.json"), Some(11));
    assert_eq!((d11.field.as_deref(), d11.action), (Some("timestamp"), Action::FrameRejected));
    let d14 = diag(&diags, &format!("{r}/anno/0014.json"), Some(14));
    assert_eq!(d14.action, Action::Kept);
    assert!(d14.reason.contains("gap"), "{}", d14.reason);
    assert_eq!(diag(&diags, &format!("{r}/anno/0015.json"), Some(15)).action, Action::FrameRejected);
    assert_eq!(diag(&diags, &format!("{r}/rgb/0017.jpg"), Some(17)).action, Action::ValueSetToNull);
    assert_eq!(diag(&diags, &format!("{r}/anno/0019.json"), Some(19)).field.as_deref(), Some("frame"));
    let meta_d = diag(&diags, "routes/D02/R05/route.json", None);
    assert_eq!((meta_d.field.as_deref(), meta_d.action), (Some("driver_id"), Action::RouteRejected));
    assert_eq!(diag(&diags, "routes/D02/R06/route.json", None).action, Action::RouteRejected);
    assert_eq!(diag(&diags, "profiles/D01.json", None).field.as_deref(), Some("answers.style_word"));
    assert_eq!(diag(&diags, "profiles/D09.json", None).action, Action::DriverIncomplete);
    assert_eq!(diag(&diags, "profiles/D03.json", None).action, Action::DriverIncomplete);

    // The valid frames of the damaged route are all there, nulls where values were bad.
    let fr = read_parquet(&ds.join(convert::partition("frames", "D01", "R02")));
    let frames: Vec<i64> = i64s(&fr, "frame").into_iter().map(Option::unwrap).collect();
    let rejected = [3, 11, 13, 15, 19];
    let expected: Vec<i64> = (0..n_frames as i64).filter(|n| !rejected.contains(n)).collect();
    assert_eq!(frames, expected);
    let pos = |n: i64| frames.iter().position(|&f| f == n).unwrap();
    assert_eq!(f64s(&fr, "throttle")[pos(5)], None);
    assert!(f64s(&fr, "brake")[pos(5)].is_some());
    assert_eq!(strs(&fr, "image_path")[pos(9)], None);
    assert_eq!(strs(&fr, "image_path")[pos(17)], None);
    assert!(strs(&fr, "image_path")[pos(7)].is_some());
    assert_eq!(report.counts.routes, 58);
    assert_eq!(report.counts.rejected_routes, 2);
    let drivers = read_parquet(&ds.join("drivers.parquet"));
    assert_eq!(strs(&drivers, "driver_id").len(), 4, "D01-D03 with logs and D09 with a questionnaire");
    assert_eq!(strs(&drivers, "style_word")[0], None, "the unknown option is nulled");
    assert_eq!(strs(&drivers, "questionnaire")[2], None, "D03 has no questionnaire");

    // `pdd validate` on the raw root makes the same checks, writing nothing.
    let checked = convert::validate::run(&raw, None).unwrap();
    assert_eq!(checked.kind, "raw");
    assert_eq!(checked.diagnostics, diags);

    // --strict fails on the same input and leaves nothing that looks complete.
    let strict = ConvertParams { raw: raw.clone(), out: tmp.path().join("strict"), strict: true, ..ConvertParams::default() };
    assert!(matches!(convert::run(&strict, &hidden()), Err(convert::ConvertError::Strict(n, _)) if n == diags.len()));
    assert!(!tmp.path().join("strict").exists() && !tmp.path().join("strict.partial").exists());
}

#[test]
fn validate_finds_tampered_files_and_missing_images() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 1);
    let ds = tmp.path().join("ds");
    convert(&raw, &ds);
    let clean = convert::validate::run(&ds, None).unwrap();
    assert_eq!((clean.kind, clean.diagnostics.len(), clean.routes), ("dataset", 0, 20));
    assert_eq!(clean.frames, convert::validate::run(&raw, None).unwrap().frames);
    let part = ds.join(convert::partition("actors", "D01", "R04"));
    let mut bytes = std::fs::read(&part).unwrap();
    bytes.push(0);
    std::fs::write(&part, bytes).unwrap();
    std::fs::remove_file(raw.join("routes/D01/R07/rgb/0002.jpg")).unwrap();
    let found = convert::validate::run(&ds, None).unwrap().diagnostics;
    assert!(found.iter().any(|d| d.path.ends_with("route_id=R04/part-0.parquet") && d.reason.contains("sha256")), "{found:#?}");
    assert!(found.iter().any(|d| d.frame == Some(2) && d.field.as_deref() == Some("image_path") && d.path.contains("route_id=R07")), "{found:#?}");
    assert!(found.iter().any(|d| d.path.ends_with("route_id=R04/part-0.parquet") && d.reason.contains("Corrupt footer")), "{found:#?}");
    assert_eq!(found.len(), 3, "{found:#?}");

    // A file of the wrong table under frames/, with a manifest entry that matches it: only the schema check can tell.
    let ds2 = tmp.path().join("ds2");
    convert(&raw, &ds2);
    let (frames_rel, signals_rel) = (convert::partition("frames", "D01", "R16"), convert::partition("signals", "D01", "R16"));
    let bytes = std::fs::read(ds2.join(&signals_rel)).unwrap();
    std::fs::write(ds2.join(&frames_rel), &bytes).unwrap();
    let mut manifest: Manifest = serde_json::from_slice(&std::fs::read(ds2.join("manifest.json")).unwrap()).unwrap();
    let signal_rows = manifest.files.iter().find(|f| f.path == signals_rel).unwrap().rows;
    let entry = manifest.files.iter_mut().find(|f| f.path == frames_rel).unwrap();
    let old_rows = entry.rows;
    (entry.sha256, entry.bytes, entry.rows) = (pdd::convert::write::sha256_hex(&bytes), bytes.len() as u64, signal_rows);
    manifest.counts.frames = manifest.counts.frames - old_rows + signal_rows;
    std::fs::write(ds2.join("manifest.json"), serde_json::to_vec_pretty(&manifest).unwrap()).unwrap();
    let found = convert::validate::run(&ds2, None).unwrap().diagnostics;
    assert!(found.iter().any(|d| d.path == frames_rel && d.reason.contains("columns differ from the frames schema")), "{found:#?}");
}

#[test]
fn an_interrupted_run_resumes_to_identical_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 2);
    let whole = tmp.path().join("whole");
    convert(&raw, &whole);

    let out = tmp.path().join("resumed");
    let crash = ConvertParams { raw: raw.clone(), out: out.clone(), interrupt_after_routes: Some(13), ..ConvertParams::default() };
    assert!(matches!(convert::run(&crash, &hidden()), Err(convert::ConvertError::Interrupted(_))));
    assert!(!out.exists(), "an interrupted run must not look complete");
    let partial = tmp.path().join("resumed.partial");
    assert!(!partial.join("manifest.json").exists());
    let markers = std::fs::read_dir(partial.join(".progress")).unwrap().flat_map(|d| std::fs::read_dir(d.unwrap().path()).unwrap()).count();
    assert!((13..40).contains(&markers), "{markers} routes were done before the interruption");

    // What a kill between writing and renaming leaves behind must not survive the resume.
    std::fs::write(partial.join("routes.tmp"), b"half a file").unwrap();
    std::fs::write(partial.join("frames/driver_id=D01/route_id=R01/part-0.tmp"), b"half").ok();
    // Change one route's source while interrupted: it must be converted again, the rest reused.
    let f = raw.join("routes/D02/R20/anno/0001.json");
    let mut v: Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
    v["control"]["steer"] = 0.25.into();
    std::fs::write(&f, serde_json::to_vec(&v).unwrap()).unwrap();
    let again = tmp.path().join("whole2");
    convert(&raw, &again);

    let report = convert::run(&ConvertParams { raw: raw.clone(), out: out.clone(), ..ConvertParams::default() }, &hidden()).unwrap();
    assert_eq!(report.counts.routes, 40);
    assert!(!partial.exists() && !out.join(".progress").exists());
    let (a, b) = (tree_bytes(&again), tree_bytes(&out));
    assert_eq!(a.iter().map(|x| &x.0).collect::<Vec<_>>(), b.iter().map(|x| &x.0).collect::<Vec<_>>());
    for (x, y) in a.iter().zip(&b) {
        assert!(x.1 == y.1 || x.0 == "manifest.json", "{} differs from an uninterrupted run", x.0);
    }
    // The manifests differ only in the output-independent source root they both name.
    let (ma, mb): (Manifest, Manifest) = (
        serde_json::from_slice(&std::fs::read(again.join("manifest.json")).unwrap()).unwrap(),
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap(),
    );
    assert_eq!(ma, mb);
    let changed = read_parquet(&out.join(convert::partition("frames", "D02", "R20")));
    assert_eq!(f64s(&changed, "steer")[1], Some(0.25));
    assert_ne!(
        tree_bytes(&whole).iter().find(|x| x.0.contains("route_id=R20") && x.0.starts_with("frames") && x.0.contains("D02")).unwrap().1,
        b.iter().find(|x| x.0.contains("route_id=R20") && x.0.starts_with("frames") && x.0.contains("D02")).unwrap().1
    );
}

fn bins(b: &RecordBatch, name: &str) -> Vec<Vec<u8>> {
    let a = b.column_by_name(name).unwrap_or_else(|| panic!("no column {name}")).as_any().downcast_ref::<arrow::array::BinaryArray>().unwrap();
    (0..a.len()).map(|i| a.value(i).to_vec()).collect()
}

#[test]
fn image_modes_store_sizes_thumbnails_and_jpeg_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 1);
    let (d, r) = ("D01", "R09");
    let jpegs: Vec<Vec<u8>> = {
        let mut files: Vec<PathBuf> = std::fs::read_dir(raw.join("routes/D01/R09/rgb")).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort();
        files.iter().map(|p| std::fs::read(p).unwrap()).collect()
    };
    // ref: width, height and byte size in frames, no images table.
    let ds = tmp.path().join("ref");
    convert(&raw, &ds);
    let fr = read_parquet(&ds.join(convert::partition("frames", d, r)));
    assert!(i64s(&fr, "image_width").iter().all(|w| *w == Some(32)));
    assert!(i64s(&fr, "image_height").iter().all(|h| *h == Some(16)));
    assert_eq!(i64s(&fr, "image_bytes"), jpegs.iter().map(|j| Some(j.len() as i64)).collect::<Vec<_>>());
    assert!(!ds.join("images").exists());

    // thumbnails: DCT-scaled decode, close to a full decode plus the same resize.
    let ds = tmp.path().join("thumbs");
    let p = ConvertParams {
        raw: raw.clone(),
        out: ds.clone(),
        config: convert::ConvertConfig { images: convert::ImageMode::Thumbnails, thumb_width: 16, thumb_height: 8, ..Default::default() },
        ..ConvertParams::default()
    };
    convert::run(&p, &hidden()).unwrap();
    let im = read_parquet(&ds.join(convert::partition("images", d, r)));
    assert_eq!(im.num_rows(), jpegs.len());
    let thumbs = bins(&im, "thumbnail_rgb");
    for (t, j) in thumbs.iter().zip(&jpegs) {
        assert_eq!(t.len(), 16 * 8 * 3);
        let reference = convert::images::thumbnail_full_decode(j, 16, 8).unwrap();
        let mad = t.iter().zip(&reference).map(|(a, b)| (i32::from(*a) - i32::from(*b)).abs()).sum::<i32>() as f64 / t.len() as f64;
        assert!(mad < 8.0, "thumbnail differs from the full decode by {mad} on average");
    }
    let manifest: Manifest = serde_json::from_slice(&std::fs::read(ds.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest.image_mode, convert::ImageMode::Thumbnails);
    assert_eq!(convert::validate::run(&ds, None).unwrap().diagnostics, vec![]);

    // embed: the original bytes.
    let ds = tmp.path().join("embed");
    let config = convert::ConvertConfig { images: convert::ImageMode::Embed, ..Default::default() };
    convert::run(&ConvertParams { raw: raw.clone(), out: ds.clone(), config, ..ConvertParams::default() }, &hidden()).unwrap();
    let im = read_parquet(&ds.join(convert::partition("images", d, r)));
    assert_eq!(bins(&im, "jpeg"), jpegs);
}

#[test]
fn shards_plus_merge_equal_a_single_run() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 2);
    // A rejected route and a profile problem, so diagnostics take part in the merge too.
    std::fs::remove_file(raw.join("routes/D02/R04/route.json")).unwrap();
    std::fs::remove_file(raw.join("profiles/D02.json")).unwrap();
    let single = tmp.path().join("single");
    convert(&raw, &single);
    let mut shard_dirs = Vec::new();
    for k in [3, 1, 2] {
        let dir = tmp.path().join(format!("shard{k}"));
        let p = ConvertParams { raw: raw.clone(), out: dir.clone(), shard: Some((k, 3)), ..ConvertParams::default() };
        let r = convert::run(&p, &hidden()).unwrap();
        assert!(r.counts.routes < 20, "a shard holds a part of the routes");
        shard_dirs.push(dir);
    }
    let merged = tmp.path().join("merged");
    let report = convert::merge::run(&shard_dirs, &merged, false).unwrap();
    assert_eq!(report.counts.routes, 39);
    let (a, b) = (tree_bytes(&single), tree_bytes(&merged));
    assert_eq!(a.iter().map(|x| &x.0).collect::<Vec<_>>(), b.iter().map(|x| &x.0).collect::<Vec<_>>());
    for (x, y) in a.iter().zip(&b) {
        assert!(x.1 == y.1, "{} differs between the single run and the merge", x.0);
    }
    // Incomplete shard sets are refused.
    let err = convert::merge::run(&shard_dirs[..2], &tmp.path().join("m2"), false).unwrap_err();
    assert!(err.to_string().contains("need shards 1..3"), "{err}");
    assert!(convert::merge::run(&[single], &tmp.path().join("m3"), false).is_err());
    // A shard from another build of pdd, whose routes lack a column, is refused by name.
    let routes = shard_dirs[2].join("routes.parquet");
    let batch = read_parquet(&routes);
    let keep: Vec<usize> = (0..batch.num_columns()).filter(|&i| batch.schema().field(i).name() != "action_source").collect();
    let older = batch.project(&keep).unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(std::fs::File::create(&routes).unwrap(), older.schema(), None).unwrap();
    w.write(&older).unwrap();
    w.close().unwrap();
    let err = convert::merge::run(&shard_dirs, &tmp.path().join("m4"), false).unwrap_err().to_string();
    assert!(err.contains("only in shard 1: [action_source]") && err.contains("another build of pdd"), "{err}");
    assert!(!tmp.path().join("m4").exists() && !tmp.path().join("m4.partial").exists());
}

#[test]
fn dmw_metric_roll_outs_convert_with_nulls_for_what_they_lack() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 1);
    let (steps, js) = common::metric_steps(&raw, "D01", "R12");
    let runs = tmp.path().join("runs");
    let run = runs.join("policyA/RouteScenario_17752_rep0_Town12_DynamicObjectCrossing_1_0");
    std::fs::create_dir_all(run.join("metric")).unwrap();
    std::fs::write(run.join("metric/metric_info.json"), serde_json::to_vec(&Value::Object(steps.clone())).unwrap()).unwrap();
    // A second run with its own route.json (driver, route and frame rate from there).
    let run2 = runs.join("other/run7");
    std::fs::create_dir_all(run2.join("metric")).unwrap();
    std::fs::write(run2.join("metric/metric_info.json"), serde_json::to_vec(&Value::Object(steps)).unwrap()).unwrap();
    let mut meta: Value = serde_json::from_slice(&std::fs::read(raw.join("routes/D01/R12/route.json")).unwrap()).unwrap();
    meta["driver_id"] = "D05".into();
    meta["route_id"] = "R12".into();
    meta["fps"] = 10.0.into();
    write_json(&run2.join("route.json"), &meta);

    let ds = tmp.path().join("ds");
    let config = convert::ConvertConfig { source: convert::SourceKind::DmwMetric, ..Default::default() };
    let p = ConvertParams { raw: runs.clone(), out: ds.clone(), config, ..ConvertParams::default() };
    let report = convert::run(&p, &hidden()).unwrap();
    assert_eq!(report.counts.routes, 2);
    let manifest: Manifest = serde_json::from_slice(&std::fs::read(ds.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest.source_kind, "dmw-metric");
    let route_id = "RouteScenario_17752_rep0_Town12_DynamicObjectCrossing_1_0";
    let fr = read_parquet(&ds.join(convert::partition("frames", "policyA", route_id)));
    assert_eq!(fr.num_rows(), js.len());
    for (name, raw_key, idx) in [("x_m", "location", 0), ("y_m", "location", 1), ("yaw_deg", "rotation", 2), ("vx_mps", "velocity", 0)] {
        let got = f64s(&fr, name);
        for (i, j) in js.iter().enumerate() {
            assert_eq!(got[i], j[raw_key][idx].as_f64(), "{name} step {i}");
        }
    }
    assert!(f64s(&fr, "throttle").iter().all(Option::is_none));
    assert!(f64s(&fr, "expert_target_speed_mps").iter().all(Option::is_none));
    assert!(f64s(&fr, "speed_limit_kmh").iter().all(Option::is_none));
    assert!(f64s(&fr, "target_point_x_m").iter().all(Option::is_none));
    assert_eq!(i64s(&fr, "lane_id"), js.iter().map(|j| j["lane_info"]["lane_id"].as_i64()).collect::<Vec<_>>());
    let ts = f64s(&fr, "timestamp_s");
    assert_eq!(ts[5], Some(1.0), "without route.json, 5 Hz: the rate the log moves at");
    let heads = f64s(&fr, "headway_s");
    for (i, j) in js.iter().enumerate() {
        let speed = j["speed"].as_f64().unwrap();
        let want = j["front_vehicle_info"].as_object().filter(|_| speed > 0.5).map(|_| j["distance_to_front_vehicle"].as_f64().unwrap() / speed);
        assert_eq!(heads[i], want, "headway step {i}");
    }
    let actors = read_parquet(&ds.join(convert::partition("actors", "policyA", route_id)));
    assert_eq!(actors.num_rows(), js.iter().map(|j| j["other_vehicles"].as_array().unwrap().len()).sum::<usize>());
    let routes = read_parquet(&ds.join("routes.parquet"));
    assert_eq!(strs(&routes, "scenario_type"), vec![Some("emergency_brake".into()), Some("emergency_brake".into())]);
    assert_eq!(strs(&routes, "driver_id"), vec![Some("D05".into()), Some("policyA".into())]);
    let fr2 = read_parquet(&ds.join(convert::partition("frames", "D05", "R12")));
    assert_eq!(f64s(&fr2, "timestamp_s")[5], Some(0.5), "10 Hz from route.json");
    let diags: Vec<Diagnostic> =
        std::fs::read_to_string(ds.join("diagnostics.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let fps = diags.iter().find(|d| d.field.as_deref() == Some("fps") && d.action == Action::Info && d.path.contains(route_id)).unwrap();
    assert!(fps.reason.starts_with("no route.json: frame rate 5 Hz, from the log"), "{fps:?}");
    assert!(diags.iter().any(|d| d.field.as_deref() == Some("control")
        && d.action == Action::ValueSetToNull
        && d.reason.contains(&format!("absent in {} steps", js.len()))));
    assert!(!diags.iter().any(|d| d.action == Action::DriverIncomplete), "roll-outs have no questionnaires to miss");

    // `pdd stats` reads the roll-outs like any log: what they lack is null, Comfort is there.
    let st = tmp.path().join("st");
    pdd::stats::run(&pdd::stats::StatsParams { dataset: ds.clone(), out: st.clone(), ..Default::default() }, &hidden()).unwrap();
    let rs = read_parquet(&st.join("route_stats.parquet"));
    assert_eq!(rs.num_rows(), 2);
    assert!(f64s(&rs, "throttle_mean").iter().all(Option::is_none));
    assert!(f64s(&rs, "speed_over_expert_ratio").iter().all(Option::is_none));
    assert!(f64s(&rs, "comfort_corrected").iter().all(Option::is_some));
    assert_eq!(f64s(&rs, "speed_mean_mps")[0], f64s(&rs, "speed_mean_mps")[1], "the same steps at 5 and 10 Hz");
    assert_eq!(i64s(&rs, "lane_changes")[0], i64s(&rs, "lane_changes")[1]);
}

#[test]
fn pdd_release_layout_converts_with_boxes_and_images_by_step() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("release");
    let run = root.join("driver_07/data/ParkingCutIn");
    for sub in ["metric", "boxes", "images"] {
        std::fs::create_dir_all(run.join(sub)).unwrap();
    }
    let mut steps = serde_json::Map::new();
    for n in 0..3 {
        steps.insert(
            n.to_string(),
            serde_json::json!({
                "location": [100.0 + n as f64, 50.0, 0.5], "rotation": [0.0, 0.0, 90.0], "velocity": [0.0, 5.0, 0.0],
                "acceleration": [0.0, 0.5, 0.0], "angular_velocity": [0.0, 0.0, 0.0], "speed": 5.0,
                "lane_info": {"lane_id": -1, "lane_type": "Driving", "lane_width": 3.5, "is_junction": false},
                "lane_change_count": 0, "distance_to_front_vehicle": -1.0, "front_vehicle_info": null, "other_vehicles": [],
                "future_key": n
            }),
        );
    }
    std::fs::write(run.join("metric/metric_info.json"), serde_json::to_vec(&Value::Object(steps)).unwrap()).unwrap();
    // Boxes as 6-digit json and gzipped json; a car 10 m ahead and 2 m right, a red light.
    let boxes = serde_json::json!([
        {"class": "ego_car", "position": [0.0, 0.0, 0.0], "extent": [2.4, 1.0, 0.8], "yaw": 0.0, "speed": 5.0, "id": 0},
        {"class": "car", "position": [10.0, 2.0, 0.0], "extent": [2.0, 0.9, 0.7], "yaw": 0.5, "speed": 3.0, "id": 42},
        {"class": "traffic_light", "position": [30.0, 4.0, 3.0], "extent": [0.3, 0.3, 1.0], "yaw": 0.0, "state": 0, "affects_ego": true, "id": 7}
    ]);
    std::fs::write(run.join("boxes/000000.json"), serde_json::to_vec(&boxes).unwrap()).unwrap();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut gz, &serde_json::to_vec(&boxes).unwrap()).unwrap();
    std::fs::write(run.join("boxes/000001.json.gz"), gz.finish().unwrap()).unwrap();
    let mut png = Vec::new();
    image::ImageEncoder::write_image(image::codecs::png::PngEncoder::new(&mut png), &[90u8; 8 * 4 * 3], 8, 4, image::ExtendedColorType::Rgb8)
        .unwrap();
    std::fs::write(run.join("images/0000.png"), &png).unwrap();
    std::fs::write(run.join("images/2.png"), &png).unwrap();

    let ds = tmp.path().join("ds");
    let config = convert::ConvertConfig { source: convert::SourceKind::PddRelease, ..Default::default() };
    let p = ConvertParams { raw: root.clone(), out: ds.clone(), config, ..ConvertParams::default() };
    let report = convert::run(&p, &hidden()).unwrap();
    assert_eq!(report.counts.routes, 1);
    let fr = read_parquet(&ds.join(convert::partition("frames", "driver_07", "ParkingCutIn")));
    assert_eq!(i64s(&fr, "frame"), vec![Some(0), Some(1), Some(2)]);
    assert_eq!(strs(&fr, "image_path")[0].as_deref(), Some("driver_07/data/ParkingCutIn/images/0000.png"));
    assert_eq!(strs(&fr, "image_path")[1], None);
    assert_eq!(i64s(&fr, "image_width")[2], Some(8));
    assert!(f64s(&fr, "throttle").iter().all(Option::is_none), "no human controls in the log");
    assert!(strs(&fr, "extra_json")[1].as_ref().unwrap().contains("future_key"));
    let actors = read_parquet(&ds.join(convert::partition("actors", "driver_07", "ParkingCutIn")));
    assert_eq!(actors.num_rows(), 2, "the car at steps 0 and 1; ego boxes are not actors");
    // Ego at (100, 50) heading +y (yaw 90): 10 m ahead, 2 m right is (98, 60).
    let (x, y) = (f64s(&actors, "x_m"), f64s(&actors, "y_m"));
    assert!((x[0].unwrap() - 98.0).abs() < 1e-9 && (y[0].unwrap() - 60.0).abs() < 1e-9, "{x:?} {y:?}");
    assert!((f64s(&actors, "speed_mps")[0].unwrap() - 3.0).abs() < 1e-12);
    let signals = read_parquet(&ds.join(convert::partition("signals", "driver_07", "ParkingCutIn")));
    assert_eq!(strs(&signals, "state"), vec![Some("Red".into()), Some("Red".into())]);
    let routes = read_parquet(&ds.join("routes.parquet"));
    assert_eq!(strs(&routes, "scenario_type"), vec![Some("emergency_brake".into())]);
    let diags: Vec<Diagnostic> =
        std::fs::read_to_string(ds.join("diagnostics.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert!(diags.iter().any(|d| d.field.as_deref() == Some("control") && d.action == Action::ValueSetToNull), "{diags:#?}");
    assert!(diags.iter().any(|d| d.field.as_deref() == Some("image_path") && d.reason.contains("1 steps without an image")), "{diags:#?}");
}

#[test]
fn validate_uses_each_routes_frame_rate() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 1);
    // Re-time one route to 10 Hz consistently: route.json and every timestamp.
    let route = raw.join("routes/D01/R08");
    let mut meta: Value = serde_json::from_slice(&std::fs::read(route.join("route.json")).unwrap()).unwrap();
    meta["fps"] = 10.0.into();
    write_json(&route.join("route.json"), &meta);
    for e in std::fs::read_dir(route.join("anno")).unwrap() {
        let p = e.unwrap().path();
        let mut v: Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
        v["timestamp"] = (v["frame"].as_f64().unwrap() / 10.0).into();
        write_json(&p, &v);
    }
    let ds = tmp.path().join("ds");
    let report = convert(&raw, &ds);
    assert_eq!(report.counts.diagnostics, 0);
    assert_eq!(convert::validate::run(&ds, None).unwrap().diagnostics, vec![]);
    // A frame off its 10 Hz grid is found.
    let mut v: Value = serde_json::from_slice(&std::fs::read(route.join("anno/0004.json")).unwrap()).unwrap();
    v["timestamp"] = 0.47.into();
    write_json(&route.join("anno/0004.json"), &v);
    let ds2 = tmp.path().join("ds2");
    convert(&raw, &ds2);
    let found = convert::validate::run(&ds2, None).unwrap().diagnostics;
    assert!(found.iter().any(|d| d.frame == Some(4) && d.field.as_deref() == Some("timestamp_s") && d.reason.contains("10 Hz")), "{found:#?}");
}

#[test]
fn the_fingerprint_taken_while_reading_equals_the_one_from_stat_ing_the_folder() {
    use convert::progress::{fingerprint, fingerprint_of};
    use convert::read::{read_route, ImageOptions};
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 1);
    let route = raw.join("routes/D01/R03");
    // Files the reader skips, rejects or cannot open must still count, as when stat-ed.
    std::fs::write(route.join("anno/notes.txt"), b"x").unwrap();
    std::fs::write(route.join("anno/0004.json.gz"), b"a duplicate frame, never opened").unwrap();
    std::fs::write(route.join("rgb/9999.jpg"), b"an image without a frame").unwrap();
    std::fs::write(route.join("rgb/0005.jpg"), b"not a jpeg").unwrap();
    std::fs::remove_file(route.join("rgb/0006.jpg")).unwrap();
    for mode in [convert::ImageMode::Ref, convert::ImageMode::Thumbnails] {
        let data = read_route(&raw, "D01", "R03", ImageOptions { mode, thumb_width: 8, thumb_height: 4 });
        let seen = data.source_files.as_ref().expect("pdd-raw routes report their files");
        let opened = seen.anno_stamps.iter().flatten().count();
        assert_eq!(opened, data.frames.len(), "every converted frame's file was stamped when read");
        assert_eq!(seen.rgb_stamps.iter().flatten().count(), data.frames.len() - 1, "all images but the missing one");
        for settings in ["images=ref", "images=thumbnails"] {
            assert_eq!(fingerprint_of(&route, settings, seen), fingerprint(&route, settings));
        }
    }
    // A changed file changes it.
    let before = fingerprint(&route, "s");
    std::fs::write(route.join("anno/notes.txt"), b"longer now").unwrap();
    assert_ne!(fingerprint(&route, "s"), before);
}

#[test]
fn ref_mode_reads_jpeg_headers_that_run_past_the_first_64_kib() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 1);
    let img = raw.join("routes/D01/R01/rgb/0002.jpg");
    let jpeg = std::fs::read(&img).unwrap();
    // Two 40 kB APP15 segments between SOI and the frame header, as a large ICC profile would sit.
    let mut big = jpeg[..2].to_vec();
    for _ in 0..2 {
        let len: u16 = 40_000;
        big.extend_from_slice(&[0xFF, 0xEF]);
        big.extend_from_slice(&len.to_be_bytes());
        big.extend(std::iter::repeat_n(0u8, usize::from(len) - 2));
    }
    big.extend_from_slice(&jpeg[2..]);
    std::fs::write(&img, &big).unwrap();
    let out = tmp.path().join("ds");
    let report = convert(&raw, &out);
    assert!(report.first_diagnostics.iter().all(|d| !d.path.ends_with("0002.jpg")), "{:?}", report.first_diagnostics);
    let fr = read_parquet(&out.join(convert::partition("frames", "D01", "R01")));
    assert_eq!((i64s(&fr, "image_width")[2], i64s(&fr, "image_height")[2]), (Some(32), Some(16)));
    assert_eq!(i64s(&fr, "image_bytes")[2], Some(big.len() as i64));
    assert_eq!(i64s(&fr, "image_bytes")[1], Some(std::fs::metadata(raw.join("routes/D01/R01/rgb/0001.jpg")).unwrap().len() as i64));
}

#[test]
fn dmw_metric_runs_of_any_name_take_their_scenario_from_the_user_or_stay_null() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 1);
    let (steps, _) = common::metric_steps(&raw, "D01", "R12");
    let write_run = |dir: &std::path::Path| {
        std::fs::create_dir_all(dir.join("metric")).unwrap();
        std::fs::write(dir.join("metric/metric_info.json"), serde_json::to_vec(&Value::Object(steps.clone())).unwrap()).unwrap();
    };
    let convert_with = |root: &std::path::Path, name: &str, scenario: Option<&str>, routes: Option<std::path::PathBuf>| {
        let config = convert::ConvertConfig {
            source: convert::SourceKind::DmwMetric,
            scenario: scenario.map(String::from),
            routes_file: routes,
            ..Default::default()
        };
        let out = tmp.path().join(name);
        let report =
            convert::run(&ConvertParams { raw: root.to_path_buf(), out: out.clone(), config, ..ConvertParams::default() }, &hidden()).unwrap();
        assert_eq!((report.counts.routes, report.counts.rejected_routes), (1, 0), "{name}: converted, not rejected");
        let routes = read_parquet(&out.join("routes.parquet"));
        let diags: Vec<Diagnostic> =
            std::fs::read_to_string(out.join("diagnostics.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        for d in &diags {
            assert!(root.join(&d.path).exists(), "{name}: diagnostic path {:?} is not a file or folder under {}", d.path, root.display());
        }
        (strs(&routes, "scenario")[0].clone(), strs(&routes, "scenario_type")[0].clone(), strs(&routes, "town")[0].clone(), diags)
    };
    // The root itself is the run, and its name names no scenario: kept, null, warned.
    let run = tmp.path().join("my-policy-run");
    write_run(&run);
    let (scenario, kind, _, diags) = convert_with(&run, "plain", None, None);
    assert_eq!((scenario, kind), (None, None));
    let warn = diags.iter().find(|d| d.field.as_deref() == Some("scenario")).expect("a warning on the unknown scenario");
    assert!(warn.action == Action::ValueSetToNull && warn.reason.contains("--scenario") && warn.path == ".", "{warn:?}");
    assert!(diags.iter().any(|d| d.path == "metric/metric_info.json"), "{diags:?}");
    // --scenario names it.
    let (scenario, kind, _, _) = convert_with(&run, "named", Some("ParkedObstacle"), None);
    assert_eq!((scenario.as_deref(), kind.as_deref()), (Some("ParkedObstacle"), Some("overtaking")));
    // A Bench2Drive route file maps the route id in the run's folder name to its scenario.
    let runs = tmp.path().join("runs");
    write_run(&runs.join("agent").join("eval_1773_rep0"));
    let xml = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bench2drive/routes/bench2drive_01_ParkedObstacle.xml");
    let (scenario, kind, town, _) = convert_with(&runs, "routes", None, Some(xml));
    assert_eq!((scenario.as_deref(), kind.as_deref(), town.as_deref()), (Some("ParkedObstacle"), Some("overtaking"), Some("Town12")));
    // A route file that is not one is refused, naming it.
    let bad = tmp.path().join("bad.xml");
    std::fs::write(&bad, "<routes></routes>").unwrap();
    let config = convert::ConvertConfig { source: convert::SourceKind::DmwMetric, routes_file: Some(bad), ..Default::default() };
    let err = convert::run(&ConvertParams { raw: runs, out: tmp.path().join("x"), config, ..ConvertParams::default() }, &hidden()).unwrap_err();
    assert!(err.to_string().contains("bad.xml") && err.to_string().contains("no <route>"), "{err}");
}

/// A release run of 60 steps with box files every 5th step named as given; `ego_speed` sets
/// the ego box's speed from its step.
fn release_run(run: &Path, steps: i64, by_step: bool, ego_speed: fn(i64) -> f64) {
    let boxes = if by_step { Names::Step } else { Names::Saved };
    release::Run { steps, boxes, ego_speed, ..release::Run::default() }.write(run)
}

#[test]
fn release_boxes_land_on_the_step_their_ego_speed_matches_whatever_their_names() {
    let tmp = tempfile::tempdir().unwrap();
    let convert_at = |root: &Path, out: &str| {
        let ds = tmp.path().join(out);
        let config = convert::ConvertConfig { source: convert::SourceKind::PddRelease, ..Default::default() };
        convert::run(&ConvertParams { raw: root.to_path_buf(), out: ds.clone(), config, ..ConvertParams::default() }, &hidden()).unwrap();
        ds
    };
    let actors_of = |ds: &Path, d: &str, r: &str| {
        let a = read_parquet(&ds.join(convert::partition("actors", d, r)));
        (i64s(&a, "frame"), f64s(&a, "x_m"))
    };
    let diagnostics = |ds: &Path| -> Vec<Diagnostic> {
        std::fs::read_to_string(ds.join("diagnostics.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
    };
    // Named step / 5, as carla_garage writes them; the same boxes named by step.
    let (named, by_step) = (tmp.path().join("named"), tmp.path().join("by-step"));
    release_run(&named.join("driver_01/data/Accident"), 60, false, |s| 0.2 * s as f64);
    release_run(&by_step.join("driver_01/data/Accident"), 60, true, |s| 0.2 * s as f64);
    // A run whose ego speeds fit no stride.
    release_run(&named.join("driver_01/data/HardBreakRoute"), 60, false, |s| 12.0 - 0.1 * s as f64);
    // The other accepted box files: plain 6-digit `.json` objects `{"boxes": [...]}`.
    let plain = tmp.path().join("plain");
    release::Run { plain_box_objects: true, ..release::Run::default() }.write(&plain.join("driver_01/data/Accident"));
    let (a, b) = (convert_at(&named, "ds-named"), convert_at(&by_step, "ds-by-step"));
    let (frames, x) = actors_of(&a, "driver_01", "Accident");
    assert_eq!(frames, (5..=60).step_by(5).map(Some).collect::<Vec<_>>(), "box n at step 5n (box 0's step 0 is not logged)");
    let fr = read_parquet(&a.join(convert::partition("frames", "driver_01", "Accident")));
    let ego_x: std::collections::BTreeMap<i64, f64> =
        i64s(&fr, "frame").into_iter().zip(f64s(&fr, "x_m")).map(|(f, x)| (f.unwrap(), x.unwrap())).collect();
    for (f, x) in frames.iter().zip(&x) {
        assert!((x.unwrap() - ego_x[&f.unwrap()] - 10.0).abs() < 0.01, "the car 10 m ahead of the ego at its own step");
    }
    assert_eq!(actors_of(&b, "driver_01", "Accident"), (frames.clone(), x.clone()), "the same actors whatever the names");
    assert_eq!(actors_of(&convert_at(&plain, "ds-plain"), "driver_01", "Accident"), (frames, x), "and whatever the file form");
    let da = diagnostics(&a);
    assert!(da.iter().any(|d| d.action == Action::Info && d.reason.starts_with("box file n holds step n x 5")), "{da:#?}");
    assert!(diagnostics(&b).iter().any(|d| d.reason.starts_with("box file n holds step n x 1")));
    // The box file of step 0, written before the metric log's first step 1: an info record,
    // not a skipped file (a release conversion must not end with exit code 1 for it).
    let early = da.iter().find(|d| d.path.ends_with("Accident/boxes") && d.reason.contains("before the metric log's first step 1"));
    assert!(early.is_some_and(|d| d.action == Action::Info && d.reason.starts_with("box file 0000.json.gz")), "{da:#?}");
    assert!(!da.iter().any(|d| d.action == Action::FileSkipped), "{da:#?}");
    let rejected = da.iter().find(|d| d.action == Action::RouteRejected).expect("the route whose boxes fit nothing");
    assert!(rejected.path.ends_with("HardBreakRoute/boxes") && rejected.reason.contains("no stride places the box files"), "{rejected:?}");
    let routes = read_parquet(&a.join("routes.parquet"));
    assert_eq!(strs(&routes, "route_id"), vec![Some("Accident".into())], "the other route converts");
    assert_eq!(f64s(&routes, "fps"), vec![Some(20.0)], "the log moves at 20 Hz");
}

/// Profiles wherever they are: the release's `personal_info/`, DMW's
/// `user_profile_data/personal_info/`, or `--profiles DIR`; a file in pdd's questionnaire shape
/// keeps its answers, one in another shape becomes its driver's profile text field by field,
/// with a `kept` diagnostic naming the fields it saw.
#[test]
fn profiles_are_found_wherever_they_are_and_unknown_shapes_become_free_text() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("release");
    for d in ["driver_01", "driver_02"] {
        release_run(&root.join(d).join("data/Accident"), 20, true, |s| 0.2 * s as f64);
    }
    let unknown = serde_json::json!({"age": 41, "driving_style": "calm", "habits": {"roads": ["city", "highway"]}});
    let answers = serde_json::json!({"driver_id": "driver_02", "questionnaire": "pdd-profile-v1", "answers": {"age": 29, "self_rated_style": 6}});
    let convert_with = |name: &str, profiles: Option<PathBuf>| {
        let ds = tmp.path().join(name);
        let config = convert::ConvertConfig { source: convert::SourceKind::PddRelease, profiles, ..Default::default() };
        convert::run(&ConvertParams { raw: root.clone(), out: ds.clone(), config, ..ConvertParams::default() }, &hidden()).unwrap();
        let diagnostics: Vec<Value> =
            std::fs::read_to_string(ds.join("diagnostics.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        let d = read_parquet(&ds.join("drivers.parquet"));
        let rows: std::collections::BTreeMap<String, (Option<String>, Option<String>, Option<i64>)> = strs(&d, "driver_id")
            .into_iter()
            .zip(strs(&d, "questionnaire").into_iter().zip(strs(&d, "profile_text")).zip(i64s(&d, "age")))
            .map(|(id, ((q, t), age))| (id.unwrap(), (q, t, age)))
            .collect();
        (diagnostics, rows)
    };
    let free = "Age: 41.\nDriving style: calm.\nHabits, roads: city, highway.";
    for dir in ["personal_info", "user_profile_data/personal_info", "elsewhere"] {
        let folder = root.join(dir);
        std::fs::create_dir_all(&folder).unwrap();
        write_json(&folder.join("driver_01.json"), &unknown);
        write_json(&folder.join("driver_02.json"), &answers);
        let given = (dir == "elsewhere").then(|| folder.clone());
        let (r, rows) = convert_with(&dir.replace('/', "-"), given);
        assert_eq!(rows["driver_01"], (None, Some(free.to_string()), None), "{dir}");
        let (q, text, age) = &rows["driver_02"];
        assert_eq!((q.as_deref(), *age), (Some("pdd-profile-v1"), Some(29)), "{dir}");
        assert!(text.as_deref().unwrap().starts_with("A 29-year-old"), "{dir}: {text:?}");
        let d = r.iter().find(|d| d["path"].as_str().unwrap().ends_with("driver_01.json")).unwrap_or_else(|| panic!("{dir}: no diagnostic"));
        let reason = d["reason"].as_str().unwrap();
        assert!(reason.contains("age, driving_style, habits") && reason.contains("free text") && d["action"] == "info", "{d}");
        // Found folders are used in order: move this one aside for the next.
        std::fs::rename(&folder, tmp.path().join(format!("done-{}", dir.replace('/', "-")))).unwrap();
    }
}

/// Every box class has a home: `static_car` boxes become static actors where they stand, the
/// ego box gives the ego's extent and, the log having no control, its brake, weather and
/// landmark boxes stay in their frame's `extra_json`; images named by step or by step / 5
/// land on the same frames; the routes row records both strides and where the rate came from.
#[test]
fn release_boxes_of_every_class_and_images_of_either_naming_land_on_their_steps() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("release");
    for (route, images) in [("Accident", Names::Step), ("ParkedObstacle", Names::Saved)] {
        let run = release::Run { images: Some(images), statics: vec![[112.0, 50.0]], weather_and_landmark: true, ..release::Run::default() };
        run.write(&root.join("driver_01/data").join(route));
    }
    let ds = tmp.path().join("ds");
    let config = convert::ConvertConfig { source: convert::SourceKind::PddRelease, ..Default::default() };
    convert::run(&ConvertParams { raw: root.clone(), out: ds.clone(), config, ..ConvertParams::default() }, &hidden()).unwrap();
    let routes = read_parquet(&ds.join("routes.parquet"));
    assert_eq!(strs(&routes, "route_id"), vec![Some("Accident".into()), Some("ParkedObstacle".into())]);
    assert_eq!(i64s(&routes, "box_stride"), vec![Some(5), Some(5)]);
    assert_eq!(i64s(&routes, "image_stride"), vec![Some(1), Some(5)], "images named by step, then by step / 5");
    assert_eq!(strs(&routes, "fps_source"), vec![Some("inferred".into()); 2]);
    assert_eq!(f64s(&routes, "fps"), vec![Some(20.0); 2]);
    for (c, want) in [("ego_extent_x_m", 2.4), ("ego_extent_y_m", 1.0), ("ego_extent_z_m", 0.8)] {
        assert_eq!(f64s(&routes, c), vec![Some(want); 2], "{c}");
    }
    let box_steps: Vec<i64> = (5..=60).step_by(5).collect();
    for (route, image_of_10) in [("Accident", "10.png"), ("ParkedObstacle", "2.png")] {
        let fr = read_parquet(&ds.join(convert::partition("frames", "driver_01", route)));
        let frames: Vec<i64> = i64s(&fr, "frame").into_iter().map(Option::unwrap).collect();
        assert_eq!(frames, (1..=60).collect::<Vec<_>>(), "{route}: every metric step, at 20 Hz");
        let at = |f: i64| (f - 1) as usize;
        let images = strs(&fr, "image_path");
        let with_image: Vec<i64> = frames.iter().copied().filter(|f| images[at(*f)].is_some()).collect();
        assert_eq!(with_image, box_steps, "{route}: an image on every 5th step");
        assert!(images[at(10)].as_deref().unwrap().ends_with(&format!("images/{image_of_10}")), "{route}: {:?}", images[at(10)]);
        assert_eq!((i64s(&fr, "image_width")[at(10)], i64s(&fr, "image_height")[at(10)]), (Some(16), Some(8)));
        let brake = f64s(&fr, "brake");
        for f in &frames {
            assert_eq!(brake[at(*f)], box_steps.contains(f).then_some(0.25), "{route} frame {f}: the ego box's brake where a box is");
        }
        assert!(f64s(&fr, "throttle").iter().chain(&f64s(&fr, "steer")).all(Option::is_none), "no control key: throttle and steer null");
        let extra: Value = serde_json::from_str(strs(&fr, "extra_json")[at(10)].as_deref().unwrap()).unwrap();
        let kept: Vec<&str> = extra["boxes"].as_array().unwrap().iter().map(|b| b["class"].as_str().unwrap()).collect();
        assert_eq!(kept, ["weather", "landmark"], "{route}");
        assert!(extra["forward_vector"].is_array(), "the log's own extra keys stay beside them");
        let a = read_parquet(&ds.join(convert::partition("actors", "driver_01", route)));
        let kinds = strs(&a, "kind");
        let statics: Vec<usize> = (0..kinds.len()).filter(|&i| kinds[i].as_deref() == Some("static")).collect();
        let (af, ax, ay, av) = (i64s(&a, "frame"), f64s(&a, "x_m"), f64s(&a, "y_m"), f64s(&a, "speed_mps"));
        assert_eq!(statics.iter().map(|&i| af[i].unwrap()).collect::<Vec<_>>(), box_steps, "{route}: the static car at every box step");
        for &i in &statics {
            assert!((ax[i].unwrap() - 112.0).abs() < 0.01 && (ay[i].unwrap() - 50.0).abs() < 0.01, "{route}: it stays where it stands");
            assert_eq!((av[i], strs(&a, "type")[i].as_deref()), (Some(0.0), Some("static_car")));
        }
    }
    let diagnostics = std::fs::read_to_string(ds.join("diagnostics.jsonl")).unwrap();
    let d: Vec<Diagnostic> = diagnostics.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let find = |field: &str, text: &str| d.iter().filter(|x| x.field.as_deref() == Some(field) && x.reason.contains(text)).count();
    assert_eq!(find("brake", "brake from the ego box at 12 steps"), 2, "{d:#?}");
    assert_eq!(find("extra_json", "landmark (12), weather (12)"), 2, "{d:#?}");
    assert_eq!(find("control", "absent in 60 steps"), 2, "one diagnostic per route for the missing control key: {d:#?}");
    assert_eq!(find("image_path", "image file n holds step n x 5"), 1);

    // No human actions: stats writes what needs none and names what it left out; the stages
    // that need actions refuse, naming the columns; --derive-actions gives them actions.
    let routes = read_parquet(&ds.join("routes.parquet"));
    assert_eq!(strs(&routes, "action_source"), vec![Some("none".into()); 2]);
    let st = tmp.path().join("stats");
    let report = pdd::stats::run(&pdd::stats::StatsParams { dataset: ds.clone(), out: st.clone(), ..Default::default() }, &hidden()).unwrap();
    for c in ["throttle", "steer", "expert_throttle"] {
        assert!(report.columns_without_values.contains(&c.to_string()), "{c}: {:?}", report.columns_without_values);
    }
    assert!(!report.columns_without_values.iter().any(|c| c == "speed_mps" || c == "brake"), "{:?}", report.columns_without_values);
    let feature_stats: Value = serde_json::from_slice(&std::fs::read(st.join("stats.json")).unwrap()).unwrap();
    assert!(feature_stats["columns"]["speed_mps"]["count"].as_u64() == Some(120) && feature_stats["columns"].get("throttle").is_none());
    assert!(std::fs::read_to_string(st.join("summary.md")).unwrap().contains("Left out, having no value in this dataset: throttle,"));
    let aug = pdd::augment::AugmentParams { dataset: ds.clone(), out: tmp.path().join("aug"), ..Default::default() };
    let err = pdd::augment::run(&aug, &hidden()).unwrap_err().to_string();
    assert!(err.contains("pdd augment needs the actions (columns throttle, brake, steer)") && err.contains("driver_01/Accident"), "{err}");
    assert!(err.contains("--derive-actions") && !tmp.path().join("aug").exists(), "{err}");
    let derived = tmp.path().join("ds-derived");
    let config = convert::ConvertConfig { source: convert::SourceKind::PddRelease, derive_actions: true, ..Default::default() };
    convert::run(&ConvertParams { raw: root, out: derived.clone(), config, ..ConvertParams::default() }, &hidden()).unwrap();
    assert_eq!(strs(&read_parquet(&derived.join("routes.parquet")), "action_source"), vec![Some("derived".into()); 2]);
    pdd::dataset::Dataset::open(&derived).unwrap().require_actions("a stage").unwrap();
}

/// PDM-Lite / carla_garage training data (`--source pdm-lite`, or found by `--source auto`):
/// an expert dataset whose actions and expert columns are the expert's controls, posed by
/// `ego_matrix`, at the 4 Hz its positions move at, with the boxes and rgb images of each
/// measurement and the leaderboard's score of the route.
#[test]
fn pdm_lite_training_data_converts_as_an_expert_dataset() {
    use common::pdm_lite::{self, xy, YAW};
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("pdm");
    let route = "Town12_Rep0_1005_ParkedObstacle_route0_01_12";
    pdm_lite::write(&root.join("data/training_1_scenario").join(route), 16, 12);
    let r = convert::inspect::run(&root).unwrap();
    assert_eq!((r.layout, r.routes, r.steps.total), ("pdm-lite", 1, 16));
    assert!(r.files["measurements"].fields.contains_key("ego_matrix") && r.files["rgb"].files == 16, "{:?}", r.files);
    assert!(r.convert_command.contains("--source pdm-lite"), "{}", r.convert_command);
    let convert_with = |out: &str, driver: Option<&str>| {
        let ds = tmp.path().join(out);
        let config = convert::ConvertConfig { source: convert::SourceKind::Auto, driver: driver.map(String::from), ..Default::default() };
        convert::run(&ConvertParams { raw: root.clone(), out: ds.clone(), config, ..ConvertParams::default() }, &hidden()).unwrap();
        ds
    };
    let ds = convert_with("ds", None);
    let routes = read_parquet(&ds.join("routes.parquet"));
    assert_eq!((strs(&routes, "driver_id")[0].as_deref(), strs(&routes, "route_id")[0].as_deref()), (Some("pdm"), Some(route)));
    assert_eq!(strs(&routes, "scenario")[0].as_deref(), Some("ParkedObstacle"), "from the route folder's name");
    assert_eq!((f64s(&routes, "fps")[0], strs(&routes, "fps_source")[0].as_deref()), (Some(4.0), Some("inferred")));
    assert_eq!(strs(&routes, "action_source")[0].as_deref(), Some("logged"));
    assert_eq!((i64s(&routes, "box_stride")[0], i64s(&routes, "image_stride")[0]), (Some(1), Some(1)));
    assert_eq!(strs(&routes, "logged_status")[0].as_deref(), Some("Completed"));
    let score = ["logged_driving_score", "logged_route_completion_pct", "logged_infraction_penalty"].map(|c| f64s(&routes, c)[0]);
    assert_eq!(score, [Some(80.0), Some(100.0), Some(0.8)]);
    assert_eq!(f64s(&routes, "ego_extent_x_m")[0], Some(2.45), "from the ego box");
    let fr = read_parquet(&ds.join(convert::partition("frames", "pdm", route)));
    assert_eq!(i64s(&fr, "frame"), (0..16).map(Some).collect::<Vec<_>>());
    let (x, y, z, yaw) = (f64s(&fr, "x_m"), f64s(&fr, "y_m"), f64s(&fr, "z_m"), f64s(&fr, "yaw_deg"));
    let (throttle, brake, expert_brake) = (f64s(&fr, "throttle"), f64s(&fr, "brake"), f64s(&fr, "expert_brake"));
    let accel = f64s(&fr, "accel_lon_mps2");
    for n in 0..16usize {
        let [wx, wy] = xy(n as i64);
        assert!((x[n].unwrap() - wx).abs() < 1e-9 && (y[n].unwrap() - wy).abs() < 1e-9 && z[n] == Some(0.3), "frame {n}");
        assert!((yaw[n].unwrap() - YAW.to_degrees()).abs() < 1e-9);
        assert_eq!((throttle[n], brake[n]), if n >= 12 { (Some(0.0), Some(1.0)) } else { (Some(0.6), Some(0.0)) }, "frame {n}");
        assert_eq!(expert_brake[n], brake[n], "the expert drove: its controls are the actions");
        assert!((accel[n].unwrap() - 4.0).abs() < 1e-9, "frame {n}: the speeds' central difference, {:?}", accel[n]);
    }
    assert_eq!(f64s(&fr, "expert_target_speed_mps")[3], Some(8.0));
    assert_eq!((f64s(&fr, "target_point_x_m")[3], f64s(&fr, "target_point_next_y_m")[3]), (Some(30.0), Some(1.0)));
    assert!(strs(&fr, "image_path")[3].as_deref().unwrap().ends_with("/rgb/0003.jpg"));
    let extra: Value = serde_json::from_str(strs(&fr, "extra_json")[3].as_deref().unwrap()).unwrap();
    assert!(extra["command"] == 4 && extra["junction"] == false && extra.get("throttle").is_none(), "{extra}");
    let a = read_parquet(&ds.join(convert::partition("actors", "pdm", route)));
    let (af, ax) = (i64s(&a, "frame"), f64s(&a, "x_m"));
    assert_eq!(af.len(), 16);
    for (f, ax) in af.iter().zip(&ax) {
        assert!((ax.unwrap() - xy(f.unwrap())[0] - 10.0 * YAW.cos()).abs() < 1e-6, "the car 10 m ahead along the heading");
    }
    // --driver names the expert; the stats run on it.
    let named = convert_with("ds-named", Some("pdm_lite_expert"));
    assert_eq!(strs(&read_parquet(&named.join("routes.parquet")), "driver_id")[0].as_deref(), Some("pdm_lite_expert"));
    let st = tmp.path().join("stats");
    let report = pdd::stats::run(&pdd::stats::StatsParams { dataset: ds, out: st, ..Default::default() }, &hidden()).unwrap();
    assert_eq!((report.drivers, report.routes, report.frames), (1, 1, 16));
    assert!(!report.columns_without_values.contains(&"throttle".to_string()));
}

/// `--resample 5` on a 20 Hz release run gives the 5 Hz log of the same drive: every 4th step,
/// renumbered step / 4, with the same timestamps, actors, signals and images.
#[test]
fn resampling_a_20_hz_log_to_5_hz_gives_the_5_hz_log_of_the_same_drive() {
    let tmp = tempfile::tempdir().unwrap();
    let (fast, slow) = (tmp.path().join("20hz"), tmp.path().join("5hz"));
    let run20 = fast.join("driver_01/data/Accident");
    let run = release::Run {
        steps: 80,
        save_every: 4,
        images: Some(Names::Saved),
        statics: vec![[112.0, 50.0]],
        weather_and_landmark: true,
        ..release::Run::default()
    };
    run.write(&run20);
    // The 5 Hz log: every 4th step of the 20 Hz one keyed step / 4; its box and image files
    // (saved every 4th step, named step / 4) are the same files.
    let run5 = slow.join("driver_01/data/Accident");
    std::fs::create_dir_all(run5.join("metric")).unwrap();
    let log: serde_json::Map<String, Value> = serde_json::from_slice(&std::fs::read(run20.join("metric/metric_info.json")).unwrap()).unwrap();
    let every4: serde_json::Map<String, Value> = log
        .into_iter()
        .filter_map(|(k, v)| {
            let s: i64 = k.parse().unwrap();
            (s % 4 == 0).then(|| ((s / 4).to_string(), v))
        })
        .collect();
    std::fs::write(run5.join("metric/metric_info.json"), serde_json::to_vec(&Value::Object(every4)).unwrap()).unwrap();
    for sub in ["boxes", "images"] {
        std::fs::create_dir_all(run5.join(sub)).unwrap();
        for e in std::fs::read_dir(run20.join(sub)).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, run5.join(sub).join(p.file_name().unwrap())).unwrap();
        }
    }
    let convert_at = |root: &Path, out: &str, resample: Option<f64>| {
        let ds = tmp.path().join(out);
        let config = convert::ConvertConfig { source: convert::SourceKind::PddRelease, resample, ..Default::default() };
        let report = convert::run(&ConvertParams { raw: root.to_path_buf(), out: ds.clone(), config, ..ConvertParams::default() }, &hidden());
        (ds, report)
    };
    let (a, _) = convert_at(&fast, "resampled", Some(5.0));
    let (b, _) = convert_at(&slow, "logged-5hz", None);
    for table in ["frames", "actors", "signals"] {
        let (x, y) = (
            read_parquet(&a.join(convert::partition(table, "driver_01", "Accident"))),
            read_parquet(&b.join(convert::partition(table, "driver_01", "Accident"))),
        );
        assert!(x.num_rows() > 0 || table == "signals", "{table}");
        assert_eq!(x, y, "{table}: the resampled 20 Hz log and the 5 Hz log differ");
    }
    let fr = read_parquet(&a.join(convert::partition("frames", "driver_01", "Accident")));
    assert_eq!(i64s(&fr, "frame"), (1..=20).map(Some).collect::<Vec<_>>());
    let (ra, rb) = (read_parquet(&a.join("routes.parquet")), read_parquet(&b.join("routes.parquet")));
    assert_eq!((f64s(&ra, "fps"), f64s(&ra, "source_fps")), (vec![Some(5.0)], vec![Some(20.0)]));
    assert_eq!((f64s(&rb, "fps"), f64s(&rb, "source_fps")), (vec![Some(5.0)], vec![None]));
    assert_eq!((i64s(&ra, "box_stride"), i64s(&rb, "box_stride")), (vec![Some(4)], vec![Some(1)]), "strides of the source files");
    // A rate that is no multiple: the route is rejected, naming both.
    let (c, report) = convert_at(&fast, "thirds", Some(3.0));
    let report = report.unwrap();
    assert_eq!((report.counts.routes, report.counts.rejected_routes), (0, 1));
    let d = std::fs::read_to_string(c.join("diagnostics.jsonl")).unwrap();
    assert!(d.contains("--resample 3: the route is logged at 20 Hz, not a multiple of 3 Hz"), "{d}");
}
