//! `pdd study`: clips drawn from a dataset's logs, a blind and balanced design, the
//! simulated panel, and the ratings scored (hand-computed means and alpha), through the
//! library and the binary.

use pdd::convert::{self, ConvertParams};
use pdd::study::design::{Assignment, Key, Role};
use pdd::study::{self, ClipConfig, ClipsParams, ScoreParams, SimulateParams, StudyConfig};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

mod common;
use common::{hidden, make_raw, tree_bytes};

struct Fixture {
    dir: tempfile::TempDir,
    dataset: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let raw = make_raw(dir.path(), 4);
        let dataset = dir.path().join("ds");
        convert::run(&ConvertParams { raw, out: dataset.clone(), ..ConvertParams::default() }, &hidden()).unwrap();
        Fixture { dir, dataset }
    })
}

fn small_clips() -> ClipConfig {
    ClipConfig { fps: 2, max_seconds: 6.0, width_px: 96, view_height_px: 80, strip_height_px: 40, px_per_m: 2.0, ..ClipConfig::default() }
}

fn config() -> StudyConfig {
    StudyConfig { routes: vec!["R01".into(), "R12".into()], evaluators: 3, secret: "test".into(), clip: small_clips(), ..StudyConfig::default() }
}

fn build(out: &Path, c: StudyConfig) -> study::ClipsReport {
    let p = ClipsParams { input: fixture().dataset.clone(), out: out.to_path_buf(), config: c, base_dir: PathBuf::from("."), force: true };
    study::run_clips(&p, &hidden()).unwrap()
}

fn read<T: serde::de::DeserializeOwned>(p: &Path) -> T {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

#[test]
fn clips_are_blind_deterministic_and_show_the_drive() {
    let f = fixture();
    let (a, b) = (f.dir.path().join("study-a"), f.dir.path().join("study-b"));
    let r = build(&a, config());
    build(&b, config());
    assert_eq!(tree_bytes(&a), tree_bytes(&b), "same design, seed and secret: the same bytes");
    // 4 drivers x 2 routes, each with the driver's own log and another's, 2 references each.
    assert_eq!((r.trials, r.methods.clone()), (8, vec!["logs".to_string(), "other-driver".into()]));
    let key: Key = read(&a.join("key.json"));
    let plan: Assignment = read(&a.join("assignment.json"));
    assert!(key.trials.iter().all(|t| t.references.len() == 2 && t.clips.len() == 2));
    assert!(key
        .trials
        .iter()
        .all(|t| t.references.iter().all(|id| key.clip(id).is_some_and(|c| c.role == Role::Reference && c.route != t.route && c.drove == t.driver))));
    for t in &key.trials {
        let other = key.clip(&t.clips[1]).unwrap();
        assert!(other.method.as_deref() == Some("other-driver") && other.drove != t.driver && other.route == t.route, "{other:?}");
    }
    // Every evaluator rates every trial (raters default to all), in their own order.
    assert!(plan.evaluators.iter().all(|e| e.trials.len() == 8));
    assert_ne!(plan.evaluators[0].trials, plan.evaluators[1].trials);

    // Blind: what an evaluator is shown (file names, trial names, tokens) names no method or
    // driver, and the animations and posters carry no text.
    let secrets: Vec<String> = ["logs", "other-driver", "D01", "D02", "D03", "D04", "R01", "R12"].map(String::from).to_vec();
    for (name, bytes) in tree_bytes(&a.join("clips")) {
        assert!(secrets.iter().all(|s| !name.contains(s.as_str())), "{name}");
        assert!(secrets.iter().all(|s| !bytes.windows(s.len()).any(|w| w == s.as_bytes())), "{name} holds a name");
    }
    let shown = serde_json::to_string(&plan.evaluators[0].trials).unwrap();
    assert!(secrets.iter().all(|s| !shown.contains(s.as_str())), "{shown}");
    let other = build(&f.dir.path().join("study-c"), StudyConfig { secret: "another".into(), ..config() });
    assert_eq!(other.trials, 8);
    let key_c: Key = read(&f.dir.path().join("study-c/key.json"));
    assert!(key_c.clips.iter().all(|c| key.clip(&c.clip).is_none()), "names derive from the secret");

    // One speed-up for the whole study: the smallest whole factor that fits the longest drive.
    let longest = key.clips.iter().map(|c| c.features.duration_s).fold(0.0, f64::max);
    assert!(key.clips.iter().all(|c| c.speedup == r.speedup));
    assert_eq!(r.speedup, ((longest / 6.0).ceil() as u32).max(1));
    // The animation: as many frames as the key says, the configured size, the ego drawn in
    // blue at its place in every frame, the drive at most max_seconds long.
    let c = &key.clips[0];
    let mut dec = gif::DecodeOptions::new();
    dec.set_color_output(gif::ColorOutput::Indexed);
    let mut d = dec.read_info(std::fs::File::open(a.join(format!("clips/{}.gif", c.clip))).unwrap()).unwrap();
    // The front camera (re-rendered: a synthetic PDD) beside the top-down view.
    assert!(key.clips.iter().all(|c| c.camera) && r.with_camera == key.clips.len());
    let (w, h) = (2 * 96usize, 120usize);
    assert_eq!((d.width() as usize, d.height() as usize), (w, h));
    let ego_ink = pdd::study::raster::Ink::Ego as u8;
    let mut frames = 0;
    while let Some(fr) = d.read_next_frame().unwrap() {
        assert_eq!(fr.buffer.len(), w * h);
        let camera_px = (0..48).flat_map(|y| (96..192).map(move |x| y * w + x)).filter(|&i| fr.buffer[i] >= pdd::study::raster::CUBE).count();
        assert_eq!(camera_px, 48 * 96, "frame {frames}: the camera image fills its place");
        let (cx, cy) = (96 / 2, (80.0 * 0.68) as usize);
        let near_ego = (cy - 3..cy + 3).flat_map(|y| (cx - 2..cx + 2).map(move |x| y * w + x)).filter(|&i| fr.buffer[i] == ego_ink).count();
        assert!(near_ego > 0, "frame {frames}: no ego at the view's anchor");
        frames += 1;
    }
    assert_eq!(frames, c.frames);
    let played_s = frames as f64 / 2.0;
    assert!(played_s <= 6.0 + 0.5, "{played_s} s at {}x", c.speedup);
    assert_eq!(frames, (c.features.duration_s / (f64::from(r.speedup) / 2.0)).floor() as usize + 1);
    let png = image::open(a.join(format!("clips/{}.png", c.clip))).unwrap();
    assert_eq!((png.width(), png.height()), (192, 120));
    // Without the camera: the top-down view alone.
    let plain = build(&f.dir.path().join("study-plain"), StudyConfig { clip: ClipConfig { camera: false, ..small_clips() }, ..config() });
    assert_eq!(plain.with_camera, 0);
    let key_p: Key = read(&f.dir.path().join("study-plain/key.json"));
    let png = image::open(f.dir.path().join(format!("study-plain/clips/{}.png", key_p.clips[0].clip))).unwrap();
    assert_eq!((png.width(), png.height()), (96, 120));
}

#[test]
fn the_simulated_panel_prefers_a_drivers_own_log_to_another_drivers() {
    let f = fixture();
    let dir = f.dir.path().join("study-sim");
    build(&dir, StudyConfig { evaluators: 5, raters_per_trial: 3, ..config() });
    let r = study::simulate::run(&SimulateParams::new(dir.clone())).unwrap();
    assert_eq!(r.answers, 8 * 3 * 2, "8 trials, 3 raters each, 2 clips");
    let again = study::simulate::run(&SimulateParams::new(dir.clone()));
    assert!(again.unwrap_err().to_string().contains("exists"), "simulated answers are not overwritten without force");
    let ratings = study::score::run(&ScoreParams { study: dir.clone(), answers: vec![] }).unwrap();
    assert_eq!((ratings.simulated, ratings.ratings), (48, 48));
    let (own, other) = (ratings.of("alignment", "logs").unwrap(), ratings.of("alignment", "other-driver").unwrap());
    assert!(own.mean > other.mean + 1.0, "own {} vs other {}", own.mean, other.mean);
    for file in ["ratings.md", "ratings.html"] {
        let text = std::fs::read_to_string(dir.join(file)).unwrap();
        assert!(text.contains("SIMULATED"), "{file} says the ratings are simulated");
    }
}

#[test]
fn score_gives_hand_computed_means_and_alpha_and_refuses_what_was_not_asked() {
    let f = fixture();
    let dir = f.dir.path().join("study-score");
    build(&dir, StudyConfig { evaluators: 2, routes: vec!["R01".into()], drivers: vec!["D01".into()], ..config() });
    let key: Key = read(&dir.join("key.json"));
    let plan: Assignment = read(&dir.join("assignment.json"));
    let t = &key.trials[0];
    let (own, other) = (&t.clips[0], &t.clips[1]);
    // E01: own 8, other 3; E02: own 6, other 3, then changes own to 7 (the later answer counts).
    let line = |e: &str, clip: &str, rating: u8| {
        format!("{{\"evaluator\":\"{e}\",\"trial\":\"{}\",\"clip\":\"{clip}\",\"criterion\":\"alignment\",\"rating\":{rating}}}\n", t.trial)
    };
    let mut text = line("E01", own, 8) + &line("E01", other, 3) + &line("E02", own, 6) + &line("E02", other, 3) + &line("E02", own, 7);
    text += &line("E02", "not-a-clip", 5);
    text += &format!("{{\"evaluator\":\"E01\",\"trial\":\"{}\",\"clip\":\"{own}\",\"criterion\":\"safety\",\"rating\":5}}\n", t.trial);
    std::fs::write(dir.join("answers.jsonl"), text).unwrap();
    std::fs::write(dir.join("answers-E09.csv"), format!("evaluator,trial,clip,criterion,rating\nE09,{},{own},alignment,1\n", t.trial)).unwrap();
    let r = study::score::run(&ScoreParams { study: dir.clone(), answers: vec![] }).unwrap();
    let (a, b) = (r.of("alignment", "logs").unwrap(), r.of("alignment", "other-driver").unwrap());
    assert_eq!((a.mean, a.n), (7.5, 2));
    assert!((a.std.unwrap() - 0.5f64.sqrt()).abs() < 1e-12);
    assert_eq!((b.mean, b.n, b.std), (3.0, 2, Some(0.0)));
    // Units (8, 7) and (3, 3): D_o = (2·1 + 0)/4 = 0.5; values 8 7 3 3, Σ_{i<j} d² = 1 + 25 + 25
    // + 16 + 16 + 0 = 83, D_e = 2·83/12; α = 1 − 0.5·12/166.
    let alpha = r.criteria[0].alpha.unwrap();
    assert!((alpha - (1.0 - 6.0 / 166.0)).abs() < 1e-12, "{alpha}");
    assert_eq!(r.rejected.len(), 3, "{:?}", r.rejected);
    assert!(r.rejected.iter().any(|x| x.contains("not-a-clip") && x.contains("not rated in trial")));
    assert!(r.rejected.iter().any(|x| x.contains("does not ask `safety`")));
    assert!(r.rejected.iter().any(|x| x.contains("no evaluator E09")));
    assert_eq!(r.simulated, 0);
    assert!(!std::fs::read_to_string(dir.join("ratings.md")).unwrap().contains("SIMULATED"));
    let _ = plan;
}

#[test]
fn the_binary_builds_simulates_and_scores_a_study() {
    let f = fixture();
    let dir = f.dir.path().join("study-cli");
    let design = f.dir.path().join("design.toml");
    std::fs::write(&design, "routes = [\"R12\"]\nevaluators = 2\nsecret = \"x\"\n[clip]\nfps = 2\nmax_seconds = 4\nwidth_px = 64\nview_height_px = 64\nstrip_height_px = 40\n").unwrap();
    let pdd = || std::process::Command::new(env!("CARGO_BIN_EXE_pdd"));
    let out = pdd().args(["study", "clips"]).arg(&f.dataset).arg("--out").arg(&dir).arg("--design").arg(&design).arg("--json").output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((report["trials"].as_u64(), report["evaluators"].as_u64()), (Some(4), Some(2)));
    let out = pdd().args(["study", "simulate"]).arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let out = pdd().args(["study", "score"]).arg(&dir).arg("--json").output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let ratings: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(ratings["ratings"], 16);
    // A bad design names its field; an unknown method names the options.
    std::fs::write(&design, "evaluators = 0\n").unwrap();
    let out = pdd().args(["study", "clips"]).arg(&f.dataset).arg("--out").arg(f.dir.path().join("x")).arg("--design").arg(&design).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("invalid parameter `evaluators`"));
    std::fs::write(&design, "methods = [\"logz\"]\n").unwrap();
    let out = pdd().args(["study", "clips"]).arg(&f.dataset).arg("--out").arg(f.dir.path().join("x")).arg("--design").arg(&design).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.code() == Some(2) && err.contains("did you mean logs?"), "{err}");
    assert!(!f.dir.path().join("x").exists(), "nothing written on a bad design");
}

/// A running `pdd study serve` and the evaluators' links.
struct Server {
    child: std::process::Child,
    addr: String,
    links: serde_json::Map<String, serde_json::Value>,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn serve(dir: &Path) -> Server {
    use std::io::BufRead;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_pdd"))
        .args(["study", "serve", "--port", "0", "--json"])
        .arg(dir)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let v: serde_json::Value = serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line:?}"));
    Server { child, addr: v["listening"].as_str().unwrap().to_string(), links: v["links"].as_object().unwrap().clone() }
}

/// One HTTP/1.1 request; the status and the body.
fn http(addr: &str, method: &str, path: &str, body: &str) -> (u16, String) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Type: application/x-www-form-urlencoded\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    s.write_all(req.as_bytes()).unwrap();
    let mut out = Vec::new();
    s.read_to_end(&mut out).unwrap();
    let text = String::from_utf8_lossy(&out).into_owned();
    let status = text.split(' ').nth(1).unwrap().parse().unwrap();
    let body = text.split_once("\r\n\r\n").map(|x| x.1.to_string()).unwrap_or_default();
    (status, body)
}

#[test]
fn the_server_saves_answers_refuses_strangers_and_resumes_after_a_restart() {
    let f = fixture();
    let dir = f.dir.path().join("study-serve");
    // 4 trials (4 drivers on R01), one evaluator each: E01 and E02 get two trials each.
    build(&dir, StudyConfig { evaluators: 2, raters_per_trial: 1, routes: vec!["R01".into()], ..config() });
    let plan: Assignment = read(&dir.join("assignment.json"));
    let (e1, e2) = (&plan.evaluators[0], &plan.evaluators[1]);
    assert_eq!((e1.trials.len(), e2.trials.len()), (2, 2));
    let server = serve(&dir);
    let path = |link: &str| link.splitn(4, '/').nth(3).map(|p| format!("/{p}")).unwrap();
    let me = path(server.links["E01"].as_str().unwrap());
    assert_eq!(me, format!("/e/{}", e1.token));

    // Strangers get 404 and no data.
    for p in ["/", "/key.json", "/assignment.json", "/e/0123456789abcdef0123456789abcdef", "/e/", &format!("{me}/../key.json"), "/clips/x.gif"] {
        let (status, body) = http(&server.addr, "GET", p, "");
        assert_eq!(status, 404, "{p}");
        assert!(e1.trials.iter().chain(&e2.trials).all(|t| !body.contains(&t.trial)), "{p} leaks a trial");
    }
    // The page: the first trial, its clips, no method or driver name.
    let (status, page) = http(&server.addr, "GET", &me, "");
    assert_eq!(status, 200);
    let t1 = &e1.trials[0];
    assert!(page.contains("Trial 1 of 2") && t1.clips.iter().chain(&t1.references).all(|c| page.contains(&c.clip)), "{page}");
    for secret in ["logs", "other-driver", "D01", "D02", "D03", "D04", "R01"] {
        assert!(!page.contains(secret), "the page names {secret}");
    }
    // Clips: the evaluator's own, not another's.
    let (status, gif) = http(&server.addr, "GET", &format!("{me}/clip/{}.gif", t1.clips[0].clip), "");
    assert!(status == 200 && gif.starts_with("GIF89a"), "{status}");
    let theirs = &e2.trials[0].clips[0].clip;
    assert_eq!(http(&server.addr, "GET", &format!("{me}/clip/{theirs}.gif"), "").0, 404);

    // Refused: another evaluator's trial, an incomplete trial, a rating out of range.
    let form = |t: &pdd::study::design::ShownTrial, ratings: &[u8]| {
        let mut b = format!("trial={}", t.trial);
        for (c, r) in t.clips.iter().zip(ratings) {
            b += &format!("&r.{}.alignment={r}", c.clip);
        }
        b
    };
    let t2 = &e2.trials[0];
    assert_eq!(http(&server.addr, "POST", &format!("{me}/answer"), &form(t2, &[5, 5])).0, 400);
    assert_eq!(http(&server.addr, "POST", &format!("{me}/answer"), &form(t1, &[5])).0, 400);
    assert_eq!(http(&server.addr, "POST", &format!("{me}/answer"), &form(t1, &[5, 11])).0, 400);
    assert!(!dir.join("answers.jsonl").exists(), "nothing refused is written");
    // Saved: the first trial; the page moves on; saving it again is refused.
    assert_eq!(http(&server.addr, "POST", &format!("{me}/answer"), &form(t1, &[7, 2])).0, 303);
    assert!(http(&server.addr, "GET", &me, "").1.contains("Trial 2 of 2"));
    assert_eq!(http(&server.addr, "POST", &format!("{me}/answer"), &form(t1, &[1, 1])).0, 409);

    // Killed between two answers and started again: nothing lost, E01 continues at trial 2.
    drop(server);
    let server = serve(&dir);
    assert!(http(&server.addr, "GET", &me, "").1.contains("Trial 2 of 2"));
    let (saved, bad) = pdd::study::answers::read(&dir.join("answers.jsonl")).unwrap();
    assert!(bad.is_empty());
    let got: Vec<(String, u8)> = saved.iter().map(|a| (a.clip.clone(), a.rating)).collect();
    assert_eq!(got, vec![(t1.clips[0].clip.clone(), 7), (t1.clips[1].clip.clone(), 2)]);
    assert!(saved.iter().all(|a| a.evaluator == "E01" && a.trial == t1.trial && !a.simulated && a.received_unix_s.is_some()));
    assert_eq!(http(&server.addr, "POST", &format!("{me}/answer"), &form(&e1.trials[1], &[4, 6])).0, 303);
    assert!(http(&server.addr, "GET", &me, "").1.contains("all 2 trials are saved"));
    let r = pdd::study::score::run(&ScoreParams { study: dir.clone(), answers: vec![] }).unwrap();
    assert_eq!((r.ratings, r.evaluators, r.simulated), (4, 1, 0));

    // The static version: a page per evaluator holding its trials, and the clips it shows.
    for e in &plan.evaluators {
        let page = std::fs::read_to_string(dir.join(format!("static/{}/index.html", e.token))).unwrap();
        assert!(e.trials.iter().all(|t| page.contains(&t.trial) && t.clips.iter().all(|c| page.contains(&format!("../clips/{}.gif", c.clip)))));
        assert!(e.trials.iter().flat_map(|t| &t.clips).all(|c| dir.join(format!("static/clips/{}.gif", c.clip)).is_file()));
        assert!(!page.contains("other-driver") && !page.contains("D01"));
    }
}
