//! Checks of `pdd synth` on a small generated dataset: schema validity, round trips,
//! physical consistency, the style signal, and determinism.

use pdd::raw::{FrameAnno, ProfileFile, RouteMeta};
use pdd::synth::{self, SynthConfig, SynthParams, Truth};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

mod common;
use common::tree_bytes;

fn small(out: &Path, drivers: usize, seed: u64) -> SynthParams {
    let config = SynthConfig { drivers, seed, image_width: 48, image_height: 24, duration_scale: 0.5, ..SynthConfig::default() };
    SynthParams { out: out.to_path_buf(), config, ..SynthParams::default() }
}

/// One dataset shared by the tests of this file: 16 drivers, half-length routes.
fn dataset() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep().join("raw");
        synth::run(&small(&dir, 16, 11), &indicatif::ProgressBar::hidden()).expect("synth runs");
        dir
    })
}

fn read_json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn route_dirs(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for d in std::fs::read_dir(root.join("routes")).unwrap() {
        for r in std::fs::read_dir(d.unwrap().path()).unwrap() {
            out.push(r.unwrap().path());
        }
    }
    out.sort();
    out
}

fn frames(route: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(route.join("anno")).unwrap().map(|e| e.unwrap().path()).collect();
    v.sort();
    v
}

fn annos(route: &Path) -> Vec<FrameAnno> {
    frames(route).iter().map(|p| serde_json::from_value(read_json(p)).unwrap()).collect()
}

fn validator(name: &str) -> jsonschema::Validator {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("schema").join(name);
    jsonschema::validator_for(&read_json(&path)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn assert_valid(v: &jsonschema::Validator, doc: &Value, path: &Path) {
    let errors: Vec<String> = v.iter_errors(doc).map(|e| format!("{} at {}", e, e.instance_path)).collect();
    assert!(errors.is_empty(), "{}: {errors:?}", path.display());
}

#[test]
fn every_file_validates_against_the_json_schemas() {
    let root = dataset();
    let (route_v, frame_v, profile_v) = (validator("route.schema.json"), validator("frame.schema.json"), validator("profile.schema.json"));
    let routes = route_dirs(root);
    assert_eq!(routes.len(), 16 * 20);
    let mut n_frames = 0;
    for r in &routes {
        let meta_path = r.join("route.json");
        assert_valid(&route_v, &read_json(&meta_path), &meta_path);
        let fr = frames(r);
        assert!(fr.len() > 20, "{} has {} frames", r.display(), fr.len());
        for (i, f) in fr.iter().enumerate() {
            assert_eq!(f.file_name().unwrap().to_string_lossy(), format!("{i:04}.json"));
            assert!(r.join("rgb").join(format!("{i:04}.jpg")).is_file());
            assert_valid(&frame_v, &read_json(f), f);
            n_frames += 1;
        }
    }
    assert!(n_frames > 10_000, "{n_frames}");
    let q = pdd::questionnaire::Questionnaire::builtin();
    for e in std::fs::read_dir(root.join("profiles")).unwrap() {
        let p = e.unwrap().path();
        let doc = read_json(&p);
        assert_valid(&profile_v, &doc, &p);
        let profile: ProfileFile = serde_json::from_value(doc).unwrap();
        assert_eq!(q.validate(&profile.answers), vec![], "{}", p.display());
    }
}

#[test]
fn the_schemas_reject_broken_frames() {
    let v = validator("frame.schema.json");
    let route = &route_dirs(dataset())[0];
    let good = read_json(&frames(route)[5]);
    assert!(v.is_valid(&good));
    let mut throttle = good.clone();
    throttle["control"]["throttle"] = 1.5.into();
    let mut missing = good.clone();
    missing.as_object_mut().unwrap().remove("expert");
    let mut light = good.clone();
    light["traffic_lights"] =
        serde_json::json!([{"id": 1, "state": "Blue", "location": {"x": 0, "y": 0, "z": 0}, "distance": 1.0, "affects_ego": true}]);
    let mut short = good.clone();
    short["location"] = serde_json::json!([1.0, 2.0]);
    for bad in [throttle, missing, light, short] {
        assert!(!v.is_valid(&bad));
    }
}

#[test]
fn route_metadata_matches_the_scenario_table_and_layout() {
    for r in route_dirs(dataset()) {
        let meta: RouteMeta = serde_json::from_value(read_json(&r.join("route.json"))).unwrap();
        assert_eq!(r.file_name().unwrap().to_string_lossy(), meta.route_id);
        assert_eq!(r.parent().unwrap().file_name().unwrap().to_string_lossy(), meta.driver_id);
        let spec = pdd::scenarios::route_by_id(&meta.route_id).unwrap();
        assert_eq!(meta.scenario, spec.scenario);
        assert_eq!(meta.scenario_type, spec.scenario_type.as_str());
        assert_eq!((meta.fps, meta.camera.width, meta.camera.height, meta.camera.fov_deg), (5.0, 48, 24, 110.0));
        let img = image::open(r.join("rgb/0000.jpg")).unwrap();
        assert_eq!((img.width(), img.height()), (48, 24));
    }
}

#[test]
fn typed_frames_round_trip_and_keep_unknown_keys() {
    let route = &route_dirs(dataset())[3];
    for f in frames(route).iter().take(30) {
        let raw = read_json(f);
        let typed: FrameAnno = serde_json::from_value(raw.clone()).unwrap();
        assert!(typed.extra.contains_key("static_objects"));
        assert_eq!(serde_json::to_value(&typed).unwrap(), raw, "{}", f.display());
    }
    let mut extended = read_json(&frames(route)[0]);
    extended["future_sensor"] = serde_json::json!({"rpm": 900});
    let typed: FrameAnno = serde_json::from_value(extended.clone()).unwrap();
    assert_eq!(serde_json::to_value(&typed).unwrap(), extended);
}

#[test]
fn motion_is_physically_consistent() {
    let mut acc_err = Vec::new();
    let mut pos_err: f64 = 0.0;
    for r in route_dirs(dataset()).iter().step_by(7) {
        let fs = annos(r);
        for w in fs.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            let dt = b.timestamp - a.timestamp;
            assert!((dt - 0.2).abs() < 1e-6, "{}: frames {} and {} are {dt} s apart", r.display(), a.frame, b.frame);
            // Location advances by the mean velocity times dt.
            for i in 0..2 {
                pos_err = pos_err.max(((b.location[i] - a.location[i]) - 0.5 * (a.velocity[i] + b.velocity[i]) * dt).abs());
            }
            // Logged acceleration matches the finite difference of the logged velocity while moving.
            if a.speed > 0.5 && b.speed > 0.5 {
                let e = ((b.velocity[0] - a.velocity[0]) / dt - a.acceleration[0]).hypot((b.velocity[1] - a.velocity[1]) / dt - a.acceleration[1]);
                acc_err.push(e);
            }
            // Speed is the norm of velocity; forward vector follows yaw.
            let v = a.velocity[0].hypot(a.velocity[1]);
            assert!((v - a.speed).abs() < 1e-3, "speed {} vs |velocity| {v}", a.speed);
            let yaw = a.rotation[2].to_radians();
            assert!((a.forward_vector[0] - yaw.cos()).abs() < 1e-4 && (a.forward_vector[1] - yaw.sin()).abs() < 1e-4);
            assert!((a.right_vector[0] + yaw.sin()).abs() < 1e-4 && (a.right_vector[1] - yaw.cos()).abs() < 1e-4);
            // Controls in range, throttle and brake never both pressed.
            let c = &a.control;
            assert!((0.0..=1.0).contains(&c.throttle) && (0.0..=1.0).contains(&c.brake) && (-1.0..=1.0).contains(&c.steer));
            assert!(c.throttle == 0.0 || c.brake == 0.0);
        }
        // Yaw follows the logged yaw rate (while moving steadily: the rate scales with speed).
        for w in fs.windows(2).filter(|w| w[0].speed > 2.0 && (w[1].speed / w[0].speed - 1.0).abs() < 0.1) {
            let dyaw = pdd::geometry::wrap_pi((w[1].rotation[2] - w[0].rotation[2]).to_radians()).to_degrees();
            assert!(
                (dyaw / 0.2 - w[0].angular_velocity[2]).abs() < 0.5 + 0.1 * w[0].angular_velocity[2].abs(),
                "{}: yaw rate {} vs {}",
                r.display(),
                dyaw / 0.2,
                w[0].angular_velocity[2]
            );
        }
    }
    acc_err.sort_by(f64::total_cmp);
    let p99 = acc_err[acc_err.len() * 99 / 100];
    assert!(acc_err.len() > 1000);
    assert!(p99 < 0.4 && *acc_err.last().unwrap() < 1.5, "acceleration error p99 {p99}, max {:?}", acc_err.last());
    assert!(pos_err < 0.05, "position error {pos_err}");
}

fn ranks(x: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut r = vec![0.0; x.len()];
    for (k, &i) in idx.iter().enumerate() {
        r[i] = k as f64;
    }
    r
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

fn spearman(a: &[f64], b: &[f64]) -> f64 {
    pearson(&ranks(a), &ranks(b))
}

#[test]
fn behaviour_follows_the_latent_style() {
    let root = dataset();
    let truth: Truth = serde_json::from_value(read_json(&root.join(synth::TRUTH_FILE))).unwrap();
    let (mut agg, mut speed_ratio, mut headway) = (Vec::new(), Vec::new(), Vec::new());
    for d in &truth.drivers {
        let mut ratios = Vec::new();
        let mut gaps = Vec::new();
        for r in pdd::scenarios::ROUTES {
            let fs = annos(&root.join("routes").join(&d.driver_id).join(r.route_id));
            ratios.push(fs.iter().map(|f| f.speed / (f.speed_limit / 3.6)).sum::<f64>() / fs.len() as f64);
            // Time headway while following: distance to the front vehicle over own speed.
            let th: Vec<f64> =
                fs.iter().filter(|f| f.distance_to_front_vehicle > 0.0 && f.speed > 2.0).map(|f| f.distance_to_front_vehicle / f.speed).collect();
            if !th.is_empty() {
                gaps.push(th.iter().sum::<f64>() / th.len() as f64);
            }
        }
        agg.push(d.style.aggressiveness);
        speed_ratio.push(ratios.iter().sum::<f64>() / ratios.len() as f64);
        headway.push(gaps.iter().sum::<f64>() / gaps.len() as f64);
    }
    let rs = spearman(&agg, &speed_ratio);
    let rh = spearman(&agg, &headway);
    assert!(rs > 0.7, "rank correlation aggressiveness vs speed/limit = {rs}");
    assert!(rh < -0.7, "rank correlation aggressiveness vs time headway = {rh}");
}

#[test]
fn self_ratings_carry_real_but_imperfect_information() {
    let (mut agg, mut rating) = (Vec::new(), Vec::new());
    for i in 0..300 {
        let (style, answers) = synth::driver(5, i);
        agg.push(style.aggressiveness);
        rating.push(answers["self_rated_style"].as_i64().unwrap() as f64);
    }
    let r = spearman(&agg, &rating);
    assert!(r > 0.35 && r < 0.9, "self-rating rank correlation {r}");
}

#[test]
fn same_seed_gives_identical_bytes_and_another_seed_does_not() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str, seed: u64, jobs: usize| {
        let dir = tmp.path().join(name);
        let mut p = small(&dir, 2, seed);
        p.config.duration_scale = 0.3;
        p.jobs = jobs;
        synth::run(&p, &indicatif::ProgressBar::hidden()).unwrap();
        tree_bytes(&dir)
    };
    let a = run("a", 3, 2);
    let b = run("b", 3, 1);
    assert!(a.len() > 100);
    let names = |t: &[(String, Vec<u8>)]| t.iter().map(|x| x.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b));
    for (x, y) in a.iter().zip(&b) {
        assert!(x.1 == y.1, "{} differs between runs (different output folders and thread counts)", x.0);
    }
    let c = run("c", 4, 2);
    let other: std::collections::BTreeMap<&String, &Vec<u8>> = c.iter().map(|(k, v)| (k, v)).collect();
    let annos = a.iter().filter(|x| x.0.contains("anno")).count();
    let differing = a.iter().filter(|x| x.0.contains("anno") && other.get(&x.0) != Some(&&x.1)).count();
    assert!(differing * 10 > annos * 9, "{differing} of {annos} annotations differ");
}

#[test]
fn gzip_annotations_hold_the_same_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let mut p = small(&tmp.path().join("plain"), 1, 9);
    p.config.duration_scale = 0.3;
    synth::run(&p, &indicatif::ProgressBar::hidden()).unwrap();
    let mut g = p.clone();
    g.out = tmp.path().join("gz");
    g.config.gzip = true;
    synth::run(&g, &indicatif::ProgressBar::hidden()).unwrap();
    let plain = tmp.path().join("plain/routes/D01/R07/anno/0003.json");
    let gz = tmp.path().join("gz/routes/D01/R07/anno/0003.json.gz");
    let mut text = String::new();
    std::io::Read::read_to_string(&mut flate2::read::GzDecoder::new(std::fs::File::open(gz).unwrap()), &mut text).unwrap();
    assert_eq!(text.as_bytes(), std::fs::read(plain).unwrap().as_slice());
}

#[test]
fn existing_output_is_refused_unless_forced_and_no_partial_is_left() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("raw");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), b"mine").unwrap();
    let mut p = small(&out, 1, 1);
    p.config.duration_scale = 0.2;
    let err = synth::run(&p, &indicatif::ProgressBar::hidden()).unwrap_err();
    assert!(matches!(err, synth::SynthError::Common(pdd::error::CommonError::Exists(_))), "{err}");
    assert!(out.join("keep.txt").exists());
    p.force = true;
    let report = synth::run(&p, &indicatif::ProgressBar::hidden()).unwrap();
    assert_eq!((report.drivers, report.episodes), (1, 20));
    assert!(!out.join("keep.txt").exists() && out.join("profiles/D01.json").is_file());
    assert!(!tmp.path().join("raw.partial").exists());
    let bad = SynthParams { config: SynthConfig { drivers: 0, ..p.config.clone() }, ..p };
    assert!(matches!(synth::run(&bad, &indicatif::ProgressBar::hidden()), Err(synth::SynthError::Params(e)) if e.field == "drivers"));
}

#[test]
fn generated_profiles_survive_the_csv_form() {
    let root = dataset();
    let q = pdd::questionnaire::Questionnaire::builtin();
    let mut profiles: Vec<ProfileFile> =
        std::fs::read_dir(root.join("profiles")).unwrap().map(|e| serde_json::from_value(read_json(&e.unwrap().path())).unwrap()).collect();
    profiles.sort_by(|a, b| a.driver_id.cmp(&b.driver_id));
    let back = q.parse_csv(&q.to_csv(&profiles), "mem.csv").unwrap();
    assert_eq!(back, profiles);
    let texts: std::collections::BTreeSet<String> = profiles.iter().map(|p| pdd::questionnaire::render_profile_text(&p.answers)).collect();
    assert_eq!(texts.len(), profiles.len(), "every driver has a distinct profile text");
}

fn corners(c: [f64; 2], yaw_deg: f64, ex: f64, ey: f64) -> [[f64; 2]; 4] {
    let (s, co) = yaw_deg.to_radians().sin_cos();
    [(ex, ey), (ex, -ey), (-ex, -ey), (-ex, ey)].map(|(dx, dy)| [c[0] + co * dx - s * dy, c[1] + s * dx + co * dy])
}

/// Separating-axis test of two oriented rectangles.
fn boxes_overlap(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> bool {
    for poly in [a, b] {
        for i in 0..4 {
            let (p, q) = (poly[i], poly[(i + 1) % 4]);
            let axis = [p[1] - q[1], q[0] - p[0]];
            let proj = |r: &[[f64; 2]; 4]| {
                r.iter().map(|v| v[0] * axis[0] + v[1] * axis[1]).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)))
            };
            let ((a0, a1), (b0, b1)) = (proj(a), proj(b));
            if a1 < b0 || b1 < a0 {
                return false;
            }
        }
    }
    true
}

#[test]
fn drivers_avoid_collisions() {
    let vp = pdd::kinematics::VehicleParams::default();
    let routes = route_dirs(dataset());
    let mut with_contact = Vec::new();
    for r in &routes {
        let hit = annos(r).iter().any(|f| {
            let ego = corners([f.location[0], f.location[1]], f.rotation[2], vp.half_length_m, vp.half_width_m);
            f.other_vehicles.iter().chain(&f.walkers).any(|a| {
                let l = a.transform.location;
                let other = corners([l.x, l.y], a.transform.rotation.yaw, a.bounding_box_extent.x, a.bounding_box_extent.y);
                boxes_overlap(&ego, &other)
            })
        });
        if hit {
            with_contact.push(r.display().to_string());
        }
    }
    // Humans have the odd near miss, but contact must stay rare.
    assert!(with_contact.len() * 50 <= routes.len(), "{} of {} episodes with contact: {with_contact:?}", with_contact.len(), routes.len());
    let a = corners([0.0, 0.0], 0.0, 2.0, 1.0);
    assert!(boxes_overlap(&a, &corners([3.5, 0.5], 30.0, 2.0, 1.0)));
    assert!(!boxes_overlap(&a, &corners([0.0, 2.6], 0.0, 2.0, 1.0)));
}
