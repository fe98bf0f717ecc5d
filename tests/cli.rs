//! The `pdd` binary: help texts, `--json` reports, exit codes.

use std::path::Path;
use std::process::Command;

fn pdd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pdd"))
}

#[test]
fn help_documents_every_option_and_its_default() {
    let out = pdd().args(["synth", "--help"]).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for flag in [
        "--out",
        "--drivers",
        "--seed",
        "--image-size",
        "--image-width",
        "--image-height",
        "--duration-scale",
        "--fov",
        "--jpeg-quality",
        "--gzip",
        "--force",
        "--jobs",
        "--json",
    ] {
        assert!(text.contains(flag), "synth --help lacks {flag}");
    }
    // The defaults are the library's (SynthParams::default()).
    for default in ["[default: 30]", "[default: 256]", "[default: 128]", "[default: 1]", "[default: 110]", "[default: pdd-raw]"] {
        assert!(text.contains(default), "synth --help lacks {default}");
    }
    let top = String::from_utf8(pdd().arg("--help").output().unwrap().stdout).unwrap();
    assert!(top.contains("synth") && top.contains("profiles"));
}

#[test]
fn synth_json_report_counts_what_it_wrote() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("raw");
    let out = pdd()
        .args(["synth", "--drivers", "2", "--duration-scale", "0.2", "--image-size", "32x16", "--seed", "5", "--json", "--out"])
        .arg(&out_dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["drivers"], 2);
    assert_eq!(report["episodes"], 40);
    let frames: usize = std::fs::read_dir(out_dir.join("routes"))
        .unwrap()
        .flat_map(|d| std::fs::read_dir(d.unwrap().path()).unwrap())
        .map(|r| std::fs::read_dir(r.unwrap().path().join("anno")).unwrap().count())
        .sum();
    assert_eq!(report["frames"].as_u64().unwrap() as usize, frames);

    // A second run into the same directory fails with exit code 2 and names the directory.
    let again = pdd().args(["synth", "--drivers", "1", "--out"]).arg(&out_dir).output().unwrap();
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists; pass --force"));

    // Bad flags are rejected before any work.
    let bad = pdd().args(["synth", "--image-size", "big", "--out"]).arg(tmp.path().join("x")).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(!tmp.path().join("x").exists());

    profiles_exit_codes(&out_dir);
}

fn profiles_exit_codes(raw: &Path) {
    let ok = pdd().arg("profiles").arg(raw).arg("--json").output().unwrap();
    assert_eq!(ok.status.code(), Some(0), "{}", String::from_utf8_lossy(&ok.stderr));
    let list: serde_json::Value = serde_json::from_slice(&ok.stdout).unwrap();
    assert_eq!(list.as_array().unwrap().len(), 2);
    assert!(list[0]["profile_text"].as_str().unwrap().contains("Driving Style:"));

    // One driver with an impossible age: finishes, reports it, exit code 1.
    let p = raw.join("profiles/D02.json");
    let mut doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    doc["answers"]["age"] = 7.into();
    std::fs::write(&p, serde_json::to_vec(&doc).unwrap()).unwrap();
    let bad = pdd().arg("profiles").arg(raw).output().unwrap();
    assert_eq!(bad.status.code(), Some(1));
    let text = String::from_utf8(bad.stdout).unwrap();
    assert!(text.contains("D02") && text.contains("invalid answer `age`") && text.contains("1 with invalid answers"), "{text}");

    // The release's personal_info/ is found too, and a file of another shape is read as
    // free text, as convert reads it.
    let release = raw.parent().unwrap().join("release-profiles");
    std::fs::create_dir_all(release.join("personal_info")).unwrap();
    std::fs::copy(raw.join("profiles/D01.json"), release.join("personal_info/D01.json")).unwrap();
    std::fs::write(release.join("personal_info/driver_09.json"), br#"{"age": 41, "driving_style": "calm"}"#).unwrap();
    let out = pdd().arg("profiles").arg(&release).output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(
        text.contains("== driver_09")
            && text.contains("Age: 41.\nDriving style: calm.")
            && text.contains("2 profiles, 0 with invalid answers, 1 read as free text"),
        "{text}"
    );

    // The CSV export form is read too.
    let csv = raw.join("survey.csv");
    std::fs::write(&csv, "driver_id,age,style_word,driving_purposes\nP1,40,calm,commuting;leisure\n").unwrap();
    let out = pdd().arg("profiles").arg(&csv).arg("--json").output().unwrap();
    let list: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(list[0]["driver_id"], "P1");
    assert!(list[0]["profile_text"].as_str().unwrap().contains("Driving Purposes: commuting, leisure"));
    assert_eq!(out.status.code(), Some(1), "missing required answers are reported");
}

#[test]
fn convert_and_validate_exit_codes() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = tmp.path().join("raw");
    let ok = pdd().args(["synth", "--drivers", "1", "--duration-scale", "0.2", "--image-size", "32x16", "--out"]).arg(&raw).output().unwrap();
    assert_eq!(ok.status.code(), Some(0));
    let ds = tmp.path().join("ds");
    let clean = pdd().arg("convert").arg(&raw).arg("--out").arg(&ds).arg("--json").output().unwrap();
    assert_eq!(clean.status.code(), Some(0), "{}", String::from_utf8_lossy(&clean.stderr));
    let report: serde_json::Value = serde_json::from_slice(&clean.stdout).unwrap();
    assert_eq!(report["counts"]["routes"], 20);
    assert_eq!(pdd().arg("validate").arg(&ds).output().unwrap().status.code(), Some(0));
    assert_eq!(pdd().arg("validate").arg(&raw).output().unwrap().status.code(), Some(0));

    // Statistics of the dataset; the dataset (now with stats.json) still validates.
    let st = tmp.path().join("st");
    let stats = pdd().arg("stats").arg(&ds).arg("--out").arg(&st).arg("--json").output().unwrap();
    assert_eq!(stats.status.code(), Some(0), "{}", String::from_utf8_lossy(&stats.stderr));
    let report: serde_json::Value = serde_json::from_slice(&stats.stdout).unwrap();
    assert_eq!((report["drivers"].as_u64(), report["routes"].as_u64()), (Some(1), Some(20)));
    assert!(st.join("summary.md").exists() && ds.join("stats.json").exists());
    assert_eq!(pdd().arg("validate").arg(&ds).output().unwrap().status.code(), Some(0));
    assert_eq!(pdd().arg("stats").arg(&ds).arg("--out").arg(&st).output().unwrap().status.code(), Some(2), "exists without --force");
    assert_eq!(pdd().arg("stats").arg(&raw).arg("--out").arg(tmp.path().join("st2")).output().unwrap().status.code(), Some(2));

    // A broken frame: convert finishes with exit code 1 and names file, frame and field.
    std::fs::write(raw.join("routes/D01/R03/anno/0004.json"), b"{\"frame\": 4, \"timestamp\": ").unwrap();
    let dirty = pdd().arg("convert").arg(&raw).arg("--out").arg(&ds).arg("--force").output().unwrap();
    assert_eq!(dirty.status.code(), Some(1));
    let text = String::from_utf8(dirty.stdout).unwrap();
    assert!(text.contains("routes/D01/R03/anno/0004.json frame 4"), "{text}");
    assert_eq!(pdd().arg("validate").arg(&raw).output().unwrap().status.code(), Some(1));
    // --strict turns it into a failure.
    let strict = pdd().arg("convert").arg(&raw).arg("--out").arg(tmp.path().join("s")).arg("--strict").output().unwrap();
    assert_eq!(strict.status.code(), Some(2));
    assert!(!tmp.path().join("s").exists());
    // Not a raw root.
    assert_eq!(pdd().arg("convert").arg(tmp.path().join("nothing")).output().unwrap().status.code(), Some(2));
}

#[test]
fn sharded_convert_and_merge_from_the_command_line() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = tmp.path().join("raw");
    assert!(pdd()
        .args(["synth", "--drivers", "1", "--duration-scale", "0.2", "--image-size", "32x16", "--out"])
        .arg(&raw)
        .status()
        .unwrap()
        .success());
    for k in 1..=2 {
        let out =
            pdd().arg("convert").arg(&raw).arg("--shard").arg(format!("{k}/2")).arg("--out").arg(tmp.path().join(format!("s{k}"))).output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let merged = pdd()
        .arg("merge")
        .arg(tmp.path().join("s1"))
        .arg(tmp.path().join("s2"))
        .arg("--out")
        .arg(tmp.path().join("m"))
        .arg("--json")
        .output()
        .unwrap();
    assert_eq!(merged.status.code(), Some(0), "{}", String::from_utf8_lossy(&merged.stderr));
    let report: serde_json::Value = serde_json::from_slice(&merged.stdout).unwrap();
    assert_eq!(report["counts"]["routes"], 20);
    assert_eq!(pdd().arg("validate").arg(tmp.path().join("m")).status().unwrap().code(), Some(0));
    let bad = pdd().arg("convert").arg(&raw).arg("--shard").arg("3/2").arg("--out").arg(tmp.path().join("x")).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn b2d_score_prints_bench2drive_numbers() {
    let out = pdd().args(["b2d", "score", "tests/fixtures/bench2drive/pdm_lite/merged.json", "--json"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((s["driving_score"].as_f64().unwrap() - 97.0158).abs() < 5e-5);
    assert!((s["success_rate"].as_f64().unwrap() - 0.92273).abs() < 5e-6);
    assert!((s["efficiency_pct"].as_f64().unwrap() - 250.0392).abs() < 5e-5);
    let text = pdd().args(["b2d", "score", "tests/fixtures/bench2drive/pdm_lite/merged.json"]).output().unwrap();
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(text.contains("Driving Score  97.0158") && text.contains("Overtaking       0.9333"), "{text}");
    assert_eq!(pdd().args(["b2d", "score", "no/such/file.json"]).output().unwrap().status.code(), Some(2));
}

#[test]
fn split_cluster_validate_and_align_from_the_command_line() {
    let tmp = tempfile::tempdir().unwrap();
    let (raw, ds) = (tmp.path().join("raw"), tmp.path().join("ds"));
    let run = |args: &[&std::ffi::OsStr]| pdd().args(args).output().unwrap();
    let os = |s: &str| std::ffi::OsString::from(s);
    assert_eq!(
        run(&[
            &os("synth"),
            &os("--drivers"),
            &os("5"),
            &os("--duration-scale"),
            &os("0.2"),
            &os("--image-size"),
            &os("32x16"),
            &os("--out"),
            raw.as_os_str()
        ])
        .status
        .code(),
        Some(0)
    );
    assert_eq!(run(&[&os("convert"), raw.as_os_str(), &os("--out"), ds.as_os_str()]).status.code(), Some(0));
    let splits = tmp.path().join("splits.json");
    let s = run(&[&os("split"), ds.as_os_str(), &os("--out"), splits.as_os_str(), &os("--ood-drivers"), &os("D02"), &os("--json")]);
    assert_eq!(s.status.code(), Some(0), "{}", String::from_utf8_lossy(&s.stderr));
    let v: serde_json::Value = serde_json::from_slice(&s.stdout).unwrap();
    assert_eq!(v["ood_drivers"], serde_json::json!(["D02"]));
    let cl = tmp.path().join("cl");
    let c = run(&[&os("cluster"), ds.as_os_str(), &os("--splits"), splits.as_os_str(), &os("--out"), cl.as_os_str(), &os("--k-range"), &os("2..3")]);
    assert_eq!(c.status.code(), Some(0), "{}", String::from_utf8_lossy(&c.stderr));
    assert!(String::from_utf8_lossy(&c.stdout).contains("5 drivers in"));
    assert!(cl.join("pca.svg").exists());
    assert_eq!(run(&[&os("validate"), cl.as_os_str()]).status.code(), Some(0));
    // An artifact that names a split it was not made with: exit code 1.
    let mut meta: serde_json::Value = serde_json::from_slice(&std::fs::read(cl.join("artifact.json")).unwrap()).unwrap();
    meta["trained_routes"].as_array_mut().unwrap().push(v["test_routes"][0].clone());
    std::fs::write(cl.join("artifact.json"), serde_json::to_vec(&meta).unwrap()).unwrap();
    let bad = run(&[&os("validate"), cl.as_os_str()]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stdout).contains("trained on test routes"));
    let al = tmp.path().join("al");
    let a = run(&[&os("align-score"), &os("--clusters"), cl.as_os_str(), &os("--out"), al.as_os_str()]);
    assert_eq!(a.status.code(), Some(0), "{}", String::from_utf8_lossy(&a.stderr));
    assert!(String::from_utf8_lossy(&a.stdout).contains("human logs"));
    assert!(al.join("align_score.html").exists());
    assert_eq!(
        run(&[
            &os("cluster"),
            ds.as_os_str(),
            &os("--splits"),
            splits.as_os_str(),
            &os("--out"),
            tmp.path().join("x").as_os_str(),
            &os("--k-range"),
            &os("3..9x")
        ])
        .status
        .code(),
        Some(2)
    );

    // The encoders: a small config file, train, validate the artifact, eval, embed; a bad field fails with its name.
    let cfg = tmp.path().join("enc.toml");
    std::fs::write(&cfg, "embedding_dim = 8\n[text]\nd_model = 8\nlayers = 1\nheads = 2\nff = 16\n[route]\nd_model = 8\nlayers = 1\nheads = 2\nff = 16\nwindow = 4\n[train]\nepochs = 1\n").unwrap();
    let enc = tmp.path().join("enc");
    let t = run(&[
        &os("encoders"),
        &os("train"),
        ds.as_os_str(),
        &os("--splits"),
        splits.as_os_str(),
        &os("--config"),
        cfg.as_os_str(),
        &os("--out"),
        enc.as_os_str(),
        &os("--json"),
    ]);
    assert_eq!(t.status.code(), Some(0), "{}", String::from_utf8_lossy(&t.stderr));
    let v: serde_json::Value = serde_json::from_slice(&t.stdout).unwrap();
    assert_eq!((v["finished"].as_bool(), v["history"].as_array().unwrap().len()), (Some(true), 1));
    assert_eq!(v["history"][0]["heldout"]["candidates"], 4);
    assert_eq!(run(&[&os("validate"), enc.as_os_str()]).status.code(), Some(0));
    let e = run(&[&os("encoders"), &os("eval"), enc.as_os_str(), ds.as_os_str()]);
    assert_eq!(e.status.code(), Some(0), "{}", String::from_utf8_lossy(&e.stderr));
    assert!(String::from_utf8_lossy(&e.stdout).contains("chance 0.250"));
    let emb = tmp.path().join("emb");
    let m = run(&[&os("encoders"), &os("embed"), enc.as_os_str(), ds.as_os_str(), &os("--out"), emb.as_os_str()]);
    assert_eq!(m.status.code(), Some(0), "{}", String::from_utf8_lossy(&m.stderr));
    assert!(String::from_utf8_lossy(&m.stdout).contains("of 5 drivers (4 ID, 1 OOD)"));
    std::fs::write(&cfg, "[route]\nwindoww = 4\n").unwrap();
    let bad =
        run(&[&os("encoders"), &os("train"), ds.as_os_str(), &os("--config"), cfg.as_os_str(), &os("--out"), tmp.path().join("enc2").as_os_str()]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("windoww"));
    lerobot_videos_from_the_command_line(tmp.path(), &ds, &splits);
}

/// `pdd export --format lerobot --images video`: without an ffmpeg a clear error and nothing
/// left behind; for a shard format a refusal; with one (Debian's, as .ci/run installs; where
/// none is found and PDD_REQUIRE_FFMPEG is unset, only the errors are checked) one MP4 per
/// bound, the same bytes twice.
fn lerobot_videos_from_the_command_line(tmp: &Path, ds: &Path, splits: &Path) {
    let export = |out: &Path, fmt: &str, ffmpeg: Option<&Path>| {
        let mut c = pdd();
        c.args(["export".as_ref(), ds.as_os_str(), "--splits".as_ref(), splits.as_os_str(), "--out".as_ref(), out.as_os_str()]);
        c.args(["--format", fmt, "--images", "video", "--json"]);
        if let Some(f) = ffmpeg {
            c.env("PDD_FFMPEG", f);
        }
        c.output().unwrap()
    };
    let none = export(&tmp.join("v0"), "lerobot", Some(&tmp.join("no-ffmpeg")));
    let err = String::from_utf8_lossy(&none.stderr);
    assert_eq!(none.status.code(), Some(2), "{err}");
    assert!(err.contains("apt-get install ffmpeg") && err.contains("PDD_FFMPEG") && err.contains("images"), "{err}");
    assert!(!tmp.join("v0").exists() && !tmp.join("v0.partial").exists());
    let shards = export(&tmp.join("v1"), "webdataset", None);
    assert_eq!(shards.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&shards.stderr).contains("video is written for --format lerobot only, got --format webdataset"));
    if pdd::export::lerobot::video::find_ffmpeg().is_err() && std::env::var_os("PDD_REQUIRE_FFMPEG").is_none() {
        eprintln!("no ffmpeg with libx264: the video export itself is not checked");
        return;
    }
    let (a, b) = (tmp.join("va"), tmp.join("vb"));
    for out in [&a, &b] {
        let o = export(out, "lerobot", None);
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let info: serde_json::Value = serde_json::from_slice(&std::fs::read(a.join("meta/info.json")).unwrap()).unwrap();
    let image = &info["features"]["observation.images.front"];
    assert_eq!(
        (image["dtype"].as_str(), image["info"]["video.codec"].as_str(), image["info"]["video.fps"].as_u64()),
        (Some("video"), Some("h264"), Some(5))
    );
    let video = a.join("videos/observation.images.front/chunk-000/file-000.mp4");
    assert!(std::fs::read(&video).unwrap().windows(4).any(|w| w == b"ftyp"), "an MP4");
    assert_eq!(common::tree_bytes(&a), common::tree_bytes(&b), "the same inputs, the same bytes");
}

#[test]
fn pipeline_init_writes_a_config_that_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("pdd.toml");
    assert_eq!(pdd().args(["pipeline", "init", "--out"]).arg(&cfg).output().unwrap().status.code(), Some(0));
    assert_eq!(pdd().args(["pipeline", "init", "--out"]).arg(&cfg).output().unwrap().status.code(), Some(2), "exists");
    let text = std::fs::read_to_string(&cfg).unwrap();
    let run = tmp.path().join("run");
    let small = text
        .replace("run_dir = \"pdd-run\"", &format!("run_dir = {:?}", run.display().to_string()))
        .replace("drivers = 30", "drivers = 3")
        .replace("duration_scale = 1.0", "duration_scale = 0.2")
        .replace("image_width = 256", "image_width = 32")
        .replace("image_height = 128", "image_height = 16")
        .replace("ood = 5", "ood = 1")
        .replace("k_max = 6", "k_max = 2")
        .replace("epochs = 20", "epochs = 1")
        .replace("epochs = 6", "epochs = 1")
        .replace("steps = 1500", "steps = 10")
        .replace("eval_every = 250", "eval_every = 5")
        .replace("variants = [\"dmw\", \"vanilla\", \"no-profile\", \"style-label\", \"pref-vector\"]", "variants = [\"dmw\"]");
    std::fs::write(&cfg, small).unwrap();
    let out = pdd().args(["pipeline", "run", "--json", "--config"]).arg(&cfg).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let st: Vec<(&str, &str)> =
        r["stages"].as_array().unwrap().iter().map(|s| (s["stage"].as_str().unwrap(), s["status"].as_str().unwrap())).collect();
    assert_eq!(st.iter().filter(|s| s.1 == "ran").count(), 14, "{st:?}");
    assert!(st.contains(&("export", "disabled")));
    let rep = pdd().arg("report").arg(&run).arg("--json").output().unwrap();
    assert_eq!(rep.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&rep.stdout).unwrap();
    assert!(std::path::Path::new(v["report"].as_str().unwrap()).exists());
    std::fs::write(&cfg, "[synth]\ndriverz = 3\n").unwrap();
    let bad = pdd().args(["pipeline", "run", "--config"]).arg(&cfg).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("driverz"));
}

#[test]
fn policy_instructions_and_train_config_errors_from_the_command_line() {
    let out = pdd().args(["policy", "instructions", "--json"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["instructions"], 180);
    let confusion: u64 = v["confusion"].as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_u64().unwrap())).sum();
    assert_eq!(confusion, 180);
    assert!(v["accuracy"].as_f64().unwrap() > 0.6);
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("policy.toml");
    std::fs::write(&cfg, "[grpo]\nstepz = 3\n").unwrap();
    let bad = pdd().args(["policy", "train", "nowhere", "--embeddings", "e", "--augment", "a", "--config"]).arg(&cfg).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("stepz") && err.contains("policy.toml"), "{err}");
    std::fs::write(&cfg, "[grpo]\ngroup = 1\n").unwrap();
    let bad = pdd().args(["policy", "train", "nowhere", "--embeddings", "e", "--augment", "a", "--config"]).arg(&cfg).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("grpo.group"), "{}", String::from_utf8_lossy(&bad.stderr));
    // policy eval: a bad parameter and a folder that is no policy fail with exit 2, named.
    let bad = pdd().args(["policy", "eval", "nowhere", "nowhere", "--directness", "5", "--out"]).arg(tmp.path().join("ev")).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("directness"), "{}", String::from_utf8_lossy(&bad.stderr));
    let bad = pdd().args(["policy", "eval"]).arg(tmp.path()).arg("nowhere").arg("--out").arg(tmp.path().join("ev")).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("holds no config.json") && err.contains("`pdd policy train`"), "{err}");
    assert!(!tmp.path().join("ev").exists() && !tmp.path().join("ev.partial").exists(), "no output left behind");
}

#[test]
fn sim_replays_a_route_from_the_command_line() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = tmp.path().join("raw");
    assert_eq!(
        pdd()
            .args(["synth", "--drivers", "1", "--duration-scale", "0.2", "--image-size", "32x16", "--out"])
            .arg(&raw)
            .output()
            .unwrap()
            .status
            .code(),
        Some(0)
    );
    let ds = tmp.path().join("ds");
    assert_eq!(pdd().arg("convert").arg(&raw).arg("--out").arg(&ds).output().unwrap().status.code(), Some(0));
    let ep = tmp.path().join("episode.json");
    let out = pdd().arg("sim").arg(&ds).args(["--driver", "D01", "--route", "R06", "--json", "--out"]).arg(&ep).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (v["driven_by"].as_str(), v["end"].as_str(), v["scenario"].as_str()),
        (Some("human replay"), Some("completed"), Some("CrossingBicycleFlow"))
    );
    let e: serde_json::Value = serde_json::from_slice(&std::fs::read(&ep).unwrap()).unwrap();
    let n = e["trace"].as_array().unwrap().len();
    // The trace holds the initial state and every simulated frame.
    assert!((e["sim_time_s"].as_f64().unwrap() - 0.2 * (n - 1) as f64).abs() < 1e-9);
    // A route the dataset lacks, or a policy folder that is none: exit 2, named.
    let bad = pdd().arg("sim").arg(&ds).args(["--driver", "D09", "--route", "R06"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("D09: no such driver") && err.contains("there are: D01"), "{err}");
    let bad = pdd().arg("sim").arg(&ds).args(["--driver", "D01", "--route", "R06", "--policy"]).arg(tmp.path()).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("config.json"), "{}", String::from_utf8_lossy(&bad.stderr));
}

mod common;

/// Runs `pdd ARGS` in `cwd`; (exit code, stdout, stderr).
fn pdd_in(cwd: &Path, args: &[&std::ffi::OsStr], env: Option<(&str, &Path)>) -> (Option<i32>, String, String) {
    let mut c = pdd();
    c.current_dir(cwd).args(args).env_remove(pdd::convert::source_root::ENV);
    if let Some((k, v)) = env {
        c.env(k, v);
    }
    let out = c.output().unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn a_dataset_works_from_any_directory_after_moves_and_with_source_root() {
    use pdd::policy::{params::ObsInput, PolicyConfig, Variant};
    use std::ffi::OsStr;
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().canonicalize().unwrap();
    let (a, elsewhere) = (base.join("a"), base.join("elsewhere"));
    std::fs::create_dir_all(&elsewhere).unwrap();
    common::make_raw(&a, 3);
    // Converted from `a` with relative paths, as a user types them.
    let (code, _, err) = pdd_in(&a, &["convert", "raw", "--out", "ds", "--json"].map(OsStr::new), None);
    assert_eq!(code, Some(0), "{err}");
    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(a.join("ds/manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["source_root"].as_str(), Some(a.join("raw").to_str().unwrap()));
    assert_eq!(manifest["source_root_relative"].as_str(), Some("../raw"));
    assert!(a.join("ds").join(pdd::synth::TRUTH_FILE).is_file(), "convert copies synth's ground truth into the dataset");

    // The downstream artifacts, made by the library from absolute paths.
    let d = |s: &str| a.join(s);
    let h = common::hidden();
    let config = pdd::split::SplitConfig { ood: 1, ..Default::default() };
    pdd::split::run(&pdd::split::SplitParams { dataset: d("ds"), out: d("splits.json"), config, ..Default::default() }, &h).unwrap();
    let mut e = pdd::encoders::EncoderConfig::default();
    (e.text.d_model, e.text.layers, e.text.heads, e.text.ff, e.text.vocab_size) = (16, 1, 2, 32, 300);
    (e.route.d_model, e.route.layers, e.route.heads, e.route.ff, e.route.window, e.route.stride) = (16, 1, 2, 32, 4, 4);
    (e.embedding_dim, e.train.epochs, e.train.warmup_steps) = (16, 1, 2);
    let train = pdd::encoders::TrainParams {
        dataset: d("ds"),
        out: d("enc"),
        config: e.clone(),
        splits: Some(d("splits.json")),
        resume: false,
        stop_after: None,
        force: false,
        source_root: None,
        composed_kernels: false,
    };
    pdd::encoders::run_train(&train, &h, &mut |_| {}).unwrap();
    let embed = pdd::encoders::EmbedParams { model: d("enc"), dataset: d("ds"), out: d("emb"), windows: false, force: false, source_root: None };
    pdd::encoders::run_embed(&embed, &h).unwrap();
    pdd::stats::run(&pdd::stats::StatsParams { dataset: d("ds"), out: d("stats"), ..Default::default() }, &h).unwrap();
    let aug = pdd::augment::AugmentParams {
        dataset: d("ds"),
        embeddings: d("emb"),
        stats: d("stats"),
        out: d("aug"),
        splits: Some(d("splits.json")),
        ..Default::default()
    };
    pdd::augment::run(&aug, &h).unwrap();
    let mut pc = PolicyConfig { variants: vec![Variant::Dmw], hidden: 16, ..PolicyConfig::default() };
    pc.inputs = vec![ObsInput::State, ObsInput::Image];
    (pc.bc.epochs, pc.bc.batch_size, pc.grpo.steps, pc.grpo.eval_every) = (1, 128, 10, 10);
    let policy = pdd::policy::TrainParams {
        dataset: d("ds"),
        embeddings: d("emb"),
        augment: d("aug"),
        out: d("pol"),
        config: pc,
        splits: Some(d("splits.json")),
        resume: false,
        stop_after: None,
        force: false,
        source_root: None,
    };
    pdd::policy::run_train(&policy, &h).unwrap();
    let splits = pdd::dataset::Splits::read(&d("splits.json")).unwrap();
    let (driver, route) = (splits.id_drivers[0].clone(), splits.test_routes[0].clone());
    let mut image_encoder = e;
    image_encoder.route.inputs = vec![pdd::encoders::Input::State, pdd::encoders::Input::Image];
    image_encoder.route.image_size = [16, 8];
    std::fs::write(base.join("enc-image.json"), serde_json::to_vec(&image_encoder).unwrap()).unwrap();

    // Export with the source JPEGs, the encoders with the image input, and the simulator with
    // an image policy in the logged world (its camera reads the logged JPEGs) and in the
    // synthetic one (re-rendered from synth's ground truth), all from another directory.
    let run_all = |root: &Path, extra: &[&OsStr], env: Option<(&str, &Path)>| -> Vec<(Option<i32>, String)> {
        let p = |s: &str| root.join(s).into_os_string();
        let ds = p("ds");
        let mut runs: Vec<Vec<std::ffi::OsString>> = vec![
            vec!["export".into(), ds.clone(), "--splits".into(), p("splits.json"), "--images".into(), "jpeg".into(), "--force".into()],
            vec![
                "encoders".into(),
                "train".into(),
                ds.clone(),
                "--splits".into(),
                p("splits.json"),
                "--config".into(),
                base.join("enc-image.json").into(),
            ],
        ];
        runs[0].extend(["--out".into(), base.join("shards").into()]);
        runs[1].extend(["--out".into(), base.join("enc-image").into(), "--force".into(), "--json".into()]);
        for world in ["replay", "synthetic"] {
            let mut r: Vec<std::ffi::OsString> = vec!["sim".into(), ds.clone(), "--driver".into(), driver.clone().into()];
            r.extend(["--route".into(), route.clone().into(), "--policy".into(), p("pol"), "--embeddings".into(), p("emb")]);
            r.extend(["--world".into(), world.into(), "--json".into()]);
            runs.push(r);
        }
        runs.into_iter()
            .map(|mut r| {
                r.extend(extra.iter().map(|s| s.to_os_string()));
                let args: Vec<&OsStr> = r.iter().map(|s| s.as_os_str()).collect();
                let (code, out, err) = pdd_in(&elsewhere, &args, env);
                if r[0] == "encoders" && code == Some(0) {
                    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
                    assert_eq!(report["missing_images"], 0, "the image input found every frame");
                }
                (code, err)
            })
            .collect()
    };
    for (code, err) in run_all(&a, &[], None) {
        assert_eq!(code, Some(0), "{err}");
    }
    // The dataset moved together with its raw folder: found through the relative path.
    let b = base.join("moved").join("b");
    std::fs::create_dir_all(b.parent().unwrap()).unwrap();
    std::fs::rename(&a, &b).unwrap();
    for (code, err) in run_all(&b, &[], None) {
        assert_eq!(code, Some(0), "{err}");
    }
    // The raw folder moved alone: the stages that read it fail naming every folder tried
    // and the option; --source-root or PDD_SOURCE_ROOT makes them work.
    let raw = base.join("c").join("raw-moved");
    std::fs::create_dir_all(raw.parent().unwrap()).unwrap();
    std::fs::rename(b.join("raw"), &raw).unwrap();
    let results = run_all(&b, &[], None);
    // On a synthetic PDD the simulator's camera re-renders the scene in either world: it
    // needs only the dataset (its copy of the ground truth).
    for (code, err) in &results[2..] {
        assert_eq!(*code, Some(0), "{err}");
    }
    for (code, err) in &results[..2] {
        assert_eq!(*code, Some(2), "{err}");
        for needle in [a.join("raw").to_str().unwrap(), b.join("raw").to_str().unwrap(), "--source-root", "PDD_SOURCE_ROOT"] {
            assert!(err.contains(needle), "the error lacks {needle}: {err}");
        }
    }
    for (code, err) in run_all(&b, &[OsStr::new("--source-root"), raw.as_os_str()], None) {
        assert_eq!(code, Some(0), "{err}");
    }
    for (code, err) in run_all(&b, &[], Some((pdd::convert::source_root::ENV, &raw))) {
        assert_eq!(code, Some(0), "{err}");
    }
    // A stage that reads no source file never looks for it.
    let (code, _, err) =
        pdd_in(&elsewhere, &[OsStr::new("stats"), b.join("ds").as_os_str(), OsStr::new("--out"), base.join("stats2").as_os_str()], None);
    assert_eq!(code, Some(0), "{err}");
    // validate says where it looked instead of reporting every image missing.
    let (code, out, _) = pdd_in(&elsewhere, &[OsStr::new("validate"), b.join("ds").as_os_str(), OsStr::new("--json")], None);
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    let diags = report["diagnostics"].as_array().unwrap();
    assert_eq!((code, diags.len()), (Some(1), 1), "{diags:?}");
    assert_eq!(diags[0]["field"], "source_root");
    let (code, out, _) = pdd_in(
        &elsewhere,
        &[OsStr::new("validate"), b.join("ds").as_os_str(), OsStr::new("--source-root"), raw.as_os_str(), OsStr::new("--json")],
        None,
    );
    assert_eq!(code, Some(0), "{out}");
}

/// One bad input: the arguments (`{DS}`, `{RAW}`, `{EMPTY}`, `{MISSING}`, `{SPLITS}`, `{STATS}`
/// (a folder that `pdd stats` wrote), `{TMP}` stand for the fixture's paths), the exit code,
/// and the words the message must contain.
const BAD_INPUTS: &[(&str, i32, &[&str])] = &[
    ("encoders train {DS} --out {TMP}/e --epochs 0", 2, &["`train.epochs`", "positive", "got 0"]),
    ("synth --out {TMP}/r --fps 0", 2, &["`fps`", "must be in [1, 50], got 0"]),
    ("export {DS} --splits {SPLITS} --out {TMP}/x --window 0", 2, &["`window`", "must be positive, got 0"]),
    ("split {DS} --out {TMP}/s.json --ood 40", 2, &["--ood 40", "has 3 drivers", "at most 2"]),
    ("split {DS} --out {TMP}/s.json --ood-drivers D01,D0X", 2, &["D0X", "there are: D01"]),
    ("cluster {DS} --splits {MISSING}/splits.json --out {TMP}/c", 2, &["`splits`", "does not exist", "pdd split"]),
    ("align-score --clusters {DS} --out {TMP}/a", 2, &["is a converted pdd dataset", "`pdd cluster`"]),
    ("align-score --clusters {MISSING} --out {TMP}/a", 2, &["does not exist", "`pdd cluster`"]),
    ("b2d score {TMP}/other.json", 2, &["not a Bench2Drive", "_checkpoint"]),
    ("sim {DS} --driver D99 --route R01", 2, &["`driver`", "D99", "there are: D01, D02, D03"]),
    ("sim {DS} --driver D01 --route R1", 2, &["`route`", "did you mean R01?"]),
    ("profiles {EMPTY}", 2, &["holds no profiles/", "raw PDD root", "converted dataset"]),
    ("profiles {MISSING}", 2, &["does not exist"]),
    ("export {DS} --splits {MISSING}/s.json --out {TMP}/x", 2, &["`splits`", "does not exist"]),
    ("stats {MISSING}", 2, &["not a pdd dataset", "does not exist"]),
    ("stats {EMPTY}", 2, &["not a pdd dataset", "manifest.json", "pdd convert"]),
    ("stats {RAW}", 2, &["is a raw PDD root", "expected a converted dataset"]),
    ("split {MISSING} --out {TMP}/s.json", 2, &["not a pdd dataset", "does not exist"]),
    ("split {RAW} --out {TMP}/s.json", 2, &["is a raw PDD root"]),
    ("cluster {RAW} --splits {SPLITS} --out {TMP}/c", 2, &["is a raw PDD root"]),
    ("cluster {EMPTY} --splits {SPLITS} --out {TMP}/c", 2, &["not a pdd dataset", "manifest.json"]),
    ("encoders train {RAW} --out {TMP}/e", 2, &["is a raw PDD root"]),
    ("encoders train {MISSING} --out {TMP}/e", 2, &["does not exist"]),
    ("sim {RAW} --driver D01 --route R01", 2, &["is a raw PDD root"]),
    ("export {EMPTY} --splits {SPLITS} --out {TMP}/x", 2, &["not a pdd dataset"]),
    ("export {RAW} --splits {SPLITS} --out {TMP}/x", 2, &["is a raw PDD root"]),
    ("convert {EMPTY} --out {TMP}/d", 2, &["holds no routes/ folder", "expected a raw PDD root"]),
    ("convert {MISSING} --out {TMP}/d", 2, &["does not exist", "expected a raw PDD root"]),
    ("convert {DS} --out {TMP}/d", 2, &["is a converted pdd dataset", "expected a raw PDD root"]),
    ("convert {EMPTY} --out {TMP}/d --source dmw-metric", 2, &["holds no recordings", "`--source dmw-metric` reads", "metric_info.json"]),
    ("convert {DS} --out {TMP}/d --source dmw-metric", 2, &["is a converted pdd dataset", "`--source dmw-metric` reads"]),
    ("convert {RAW} --out {TMP}/d --source pdd-release", 2, &["is a raw PDD root", "`--source pdd-raw`", "driver_XX/data"]),
    ("inspect {MISSING}", 2, &["does not exist", "expected a folder of recordings"]),
    ("inspect {EMPTY}", 2, &["holds none of the layouts pdd reads", "pdd-raw: routes/", "dmw-metric: roll-out folders"]),
    ("inspect {DS}", 2, &["is a converted pdd dataset", "expected a folder of recordings"]),
    ("validate {MISSING}", 2, &["does not exist", "expected a raw PDD root or a converted dataset"]),
    ("validate {EMPTY}", 2, &["holds no routes/ folder or manifest.json"]),
    ("validate {STATS}", 2, &["is the output folder of `pdd stats`", "expected a raw PDD root"]),
    ("merge {MISSING} --out {TMP}/m", 2, &["does not exist", "`pdd convert --shard K/N`"]),
    ("merge {EMPTY} --out {TMP}/m", 2, &["holds no manifest.json", "`pdd convert --shard K/N`"]),
    ("merge {RAW} --out {TMP}/m", 2, &["is a raw PDD root", "`pdd convert --shard K/N`"]),
    ("merge {DS} --out {TMP}/m", 2, &["is not a shard"]),
    ("report {MISSING}", 2, &["does not exist", "expected a pipeline run directory"]),
    ("report {EMPTY}", 2, &["holds no .fingerprints/", "expected a pipeline run directory"]),
    ("report {DS}", 2, &["is a converted pdd dataset", "expected a pipeline run directory"]),
    ("b2d score {MISSING}.json", 2, &["does not exist", "Bench2Drive"]),
    ("b2d score {EMPTY}", 2, &["is a folder", "Bench2Drive"]),
    ("split {EMPTY} --out {TMP}/s.json", 2, &["not a pdd dataset", "manifest.json"]),
    ("cluster {MISSING} --splits {SPLITS} --out {TMP}/c", 2, &["not a pdd dataset", "does not exist"]),
    ("cluster {DS} --splits {STATS}/stats.json --out {TMP}/c", 2, &["not the splits.json of `pdd split`"]),
    ("align-score --clusters {EMPTY} --out {TMP}/a", 2, &["holds no clusters.json", "`pdd cluster`"]),
    ("augment {MISSING} --embeddings {DS} --stats {DS}", 2, &["not a pdd dataset", "does not exist"]),
    ("augment {EMPTY} --embeddings {DS} --stats {DS}", 2, &["not a pdd dataset", "manifest.json"]),
    ("augment {RAW} --embeddings {DS} --stats {DS}", 2, &["is a raw PDD root"]),
    ("augment {DS} --embeddings {DS} --stats {DS} --splits {MISSING}/s.json", 2, &["`splits`", "does not exist"]),
    ("augment {DS} --embeddings {DS} --stats {MISSING}", 2, &["does not exist", "`pdd stats`"]),
    ("augment {DS} --embeddings {DS} --stats {DS}", 2, &["is a converted pdd dataset", "`pdd stats`"]),
    ("augment {DS} --embeddings {DS} --stats {EMPTY}", 2, &["holds no route_stats.parquet", "`pdd stats`"]),
    ("augment {DS} --embeddings {EMPTY} --stats {STATS}", 2, &["holds no user_embeddings.parquet", "`pdd encoders embed`"]),
    ("encoders train {EMPTY} --out {TMP}/e", 2, &["not a pdd dataset", "manifest.json"]),
    ("encoders train {DS} --out {TMP}/e --splits {MISSING}/s.json", 2, &["`splits`", "does not exist"]),
    ("encoders train {DS} --out {TMP}/e --splits {DS}", 2, &["`splits`", "is a folder", "`pdd split`"]),
    ("encoders embed {EMPTY} {DS} --out {TMP}/z", 2, &["holds no model.safetensors", "`pdd encoders train`"]),
    ("encoders eval {DS} {DS}", 2, &["is a converted pdd dataset", "`pdd encoders train`"]),
    ("encoders eval {MISSING} {DS}", 2, &["does not exist", "`pdd encoders train`"]),
    ("encoders eval {EMPTY} {DS}", 2, &["holds no model.safetensors"]),
    ("export {MISSING} --splits {SPLITS} --out {TMP}/x", 2, &["not a pdd dataset", "does not exist"]),
    ("export {DS} --splits {SPLITS} --augment {MISSING} --out {TMP}/x", 2, &["does not exist", "`pdd augment`"]),
    ("export {DS} --splits {SPLITS} --embeddings {EMPTY} --out {TMP}/x", 2, &["holds no user_embeddings.parquet"]),
    ("policy train {MISSING} --splits {SPLITS} --embeddings {DS} --augment {DS} --out {TMP}/p", 2, &["not a pdd dataset", "does not exist"]),
    ("policy train {EMPTY} --splits {SPLITS} --embeddings {DS} --augment {DS} --out {TMP}/p", 2, &["not a pdd dataset", "manifest.json"]),
    ("policy train {RAW} --splits {SPLITS} --embeddings {DS} --augment {DS} --out {TMP}/p", 2, &["is a raw PDD root"]),
    ("policy train {DS} --splits {MISSING}/s.json --embeddings {DS} --augment {DS} --out {TMP}/p", 2, &["`splits`", "does not exist"]),
    ("policy eval {MISSING} {DS} --out {TMP}/p", 2, &["does not exist", "`pdd policy train`"]),
    ("policy eval {EMPTY} {DS} --out {TMP}/p", 2, &["holds no config.json", "`pdd policy train`"]),
    ("sim {MISSING} --driver D01 --route R01", 2, &["not a pdd dataset", "does not exist"]),
    ("sim {EMPTY} --driver D01 --route R01", 2, &["not a pdd dataset", "manifest.json"]),
    ("sim {DS} --driver D01 --route R01 --policy {DS}", 2, &["is a converted pdd dataset", "`pdd policy train`"]),
    ("pipeline run --config {MISSING}.toml", 2, &["`config`", "does not exist", "`pdd pipeline init`"]),
    ("pipeline run --config {SPLITS}", 2, &["not a pipeline config in TOML", "line 1, column 1"]),
    ("pipeline run --config {TMP}/typo.toml", 2, &["field `cluster.restart`", "unknown field", "(did you mean `restarts`?)"]),
    ("profiles {STATS}", 2, &["is the output folder of `pdd stats`"]),
    ("encoders embed {DS} {DS} --out {TMP}/z", 2, &["is a converted pdd dataset", "`pdd encoders train`"]),
    ("encoders embed {MISSING} {DS} --out {TMP}/z", 2, &["does not exist", "`pdd encoders train`"]),
    ("policy eval {DS} {DS} --out {TMP}/p", 2, &["is a converted pdd dataset", "`pdd policy train`"]),
    (
        "policy train {DS} --splits {SPLITS} --embeddings {DS} --augment {DS} --out {TMP}/p",
        2,
        &["is a converted pdd dataset", "`pdd encoders embed`"],
    ),
    ("study clips {MISSING} --out {TMP}/st", 2, &["`input`", "does not exist", "`pdd policy eval`"]),
    ("study clips {EMPTY} --out {TMP}/st", 2, &["holds no manifest.json", "`pdd policy eval`"]),
    ("study clips {RAW} --out {TMP}/st", 2, &["is a raw PDD root", "converted dataset"]),
    ("study clips {DS} --out {TMP}/st --design {MISSING}.toml", 2, &["`design`", "does not exist"]),
    ("study clips {DS} --out {TMP}/st --design {TMP}/typo.toml", 2, &["unknown field `cluster`"]),
    ("study simulate {DS}", 2, &["is a converted pdd dataset", "`pdd study clips`"]),
    ("study simulate {MISSING}", 2, &["does not exist", "`pdd study clips`"]),
    ("study score {EMPTY}", 2, &["holds no key.json", "`pdd study clips`"]),
    ("study score {STATS}", 2, &["is the output folder of `pdd stats`"]),
    ("profiles {DS}", 0, &[]),
];

#[test]
fn bad_inputs_get_a_message_that_names_the_right_thing() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().canonicalize().unwrap();
    let raw = common::make_raw(&base, 3);
    let ds = base.join("ds");
    pdd::convert::run(&pdd::convert::ConvertParams { raw: raw.clone(), out: ds.clone(), ..Default::default() }, &common::hidden()).unwrap();
    let splits = base.join("splits.json");
    let config = pdd::split::SplitConfig { ood: 1, ..Default::default() };
    pdd::split::run(&pdd::split::SplitParams { dataset: ds.clone(), out: splits.clone(), config, ..Default::default() }, &common::hidden()).unwrap();
    std::fs::create_dir_all(base.join("empty")).unwrap();
    std::fs::write(base.join("other.json"), "{\"records\": []}").unwrap();
    std::fs::write(base.join("typo.toml"), "[cluster]\nrestart = 3\n").unwrap();
    let stats = base.join("stats");
    pdd::stats::run(&pdd::stats::StatsParams { dataset: ds.clone(), out: stats.clone(), ..Default::default() }, &common::hidden()).unwrap();
    let fill = |s: &str| {
        s.replace("{DS}", ds.to_str().unwrap())
            .replace("{RAW}", raw.to_str().unwrap())
            .replace("{EMPTY}", base.join("empty").to_str().unwrap())
            .replace("{MISSING}", base.join("missing").to_str().unwrap())
            .replace("{SPLITS}", splits.to_str().unwrap())
            .replace("{STATS}", stats.to_str().unwrap())
            .replace("{TMP}", base.to_str().unwrap())
    };
    let mut failures = Vec::new();
    for (args, code, words) in BAD_INPUTS {
        let args = fill(args);
        let out = pdd().args(args.split(' ')).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
        if out.status.code() != Some(*code) {
            failures.push(format!("pdd {args}: exit {:?}, expected {code}: {err}", out.status.code()));
            continue;
        }
        if *code == 0 {
            continue;
        }
        let line = err.lines().last().unwrap_or_default();
        for w in words.iter().map(|w| fill(w)) {
            if !line.contains(&w) {
                failures.push(format!("pdd {args}: the message lacks {w:?}: {line}"));
            }
        }
        // No cause twice: no part of the chain repeats.
        let parts: Vec<&str> = line.trim_start_matches("error: ").split(": ").filter(|p| p.len() > 12).collect();
        for (i, p) in parts.iter().enumerate() {
            if parts[i + 1..].contains(p) {
                failures.push(format!("pdd {args}: {p:?} is printed twice: {line}"));
            }
        }
        // With --json, the same error as one JSON object on stderr.
        let out = pdd().args(args.split(' ')).arg("--json").output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        match serde_json::from_str::<serde_json::Value>(stderr.trim().lines().last().unwrap_or_default()) {
            Ok(v) if out.status.code() == Some(2) && v["error"].as_str().is_some_and(|m| line.ends_with(m)) => {}
            other => failures.push(format!("pdd {args} --json: exit {:?}, stderr {stderr:?} ({other:?})", out.status.code())),
        }
    }
    assert!(failures.is_empty(), "{} of {} rows fail:\n{}", failures.len(), BAD_INPUTS.len(), failures.join("\n"));
    // A refused input leaves no output behind, not even a partial one.
    let mut left: Vec<String> = std::fs::read_dir(&base).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    left.sort();
    assert_eq!(left, ["ds", "empty", "other.json", "raw", "splits.json", "stats", "typo.toml"], "outputs left by refused commands");
    // The JSON object names the parameter and the path where the error carries them.
    let out = pdd().args(fill("cluster {DS} --splits {MISSING}/splits.json --out {TMP}/c --json").split(' ')).output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stderr).unwrap();
    assert_eq!(v["field"], "splits");
    assert_eq!(v["path"].as_str(), Some(fill("{MISSING}/splits.json").as_str()));
    let out = pdd().args(fill("stats {RAW} --json").split(' ')).output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stderr).unwrap();
    assert_eq!(v["path"].as_str(), Some(raw.to_str().unwrap()));
}

/// Runs `pdd inspect DIR --json`: (exit code, the report or null, stderr).
fn inspect(dir: &Path) -> (Option<i32>, serde_json::Value, String) {
    let out = pdd().arg("inspect").arg(dir).arg("--json").output().unwrap();
    let report = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    (out.status.code(), report, String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Runs the convert command an inspect report printed (its leading `pdd` is this build's).
fn run_printed(command: &str) -> Option<i32> {
    let mut words = command.split(' ');
    assert_eq!(words.next(), Some("pdd"), "{command}");
    pdd().args(words).output().unwrap().status.code()
}

#[test]
fn inspect_names_the_layout_and_prints_a_convert_command_that_works() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path();
    // A raw PDD root.
    let raw = common::make_raw(base, 2);
    let (code, r, err) = inspect(&raw);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(r["layout"], "pdd-raw");
    assert_eq!(r["drivers"], serde_json::json!(["D01", "D02"]));
    assert_eq!((r["routes"].as_u64(), r["fps"]["5"].as_u64()), (Some(40), Some(40)));
    assert_eq!(r["image_size"], serde_json::json!([32, 16]));
    let anno = &r["files"]["anno"];
    assert_eq!(anno["sampled"], 80, "the first and last step file of each route");
    assert_eq!(anno["fields"]["control"], anno["sampled"]);
    assert_eq!(r["profiles"]["files"], 2);
    let frames = r["steps"]["total"].as_u64().unwrap();
    assert_eq!(run_printed(r["convert_command"].as_str().unwrap()), Some(0));
    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(base.join("raw-dataset/manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["counts"]["frames"].as_u64(), Some(frames), "inspect counts the frames convert converts");

    // A release-shaped folder: a 20 Hz metric log keyed from "1", an image every 5th step.
    let rel = base.join("release");
    let (steps, _) = common::metric_steps(&raw, "D01", "R13");
    let run = rel.join("driver_07/data/ParkingCutIn");
    std::fs::create_dir_all(run.join("metric")).unwrap();
    std::fs::create_dir_all(run.join("images")).unwrap();
    let mut ordered: Vec<(usize, serde_json::Value)> = steps.into_iter().map(|(k, v)| (k.parse().unwrap(), v)).collect();
    ordered.sort_by_key(|(k, _)| *k);
    let keyed: serde_json::Map<String, serde_json::Value> = ordered.into_iter().map(|(i, v)| ((i + 1).to_string(), v)).collect();
    let n = keyed.len();
    std::fs::write(run.join("metric/metric_info.json"), serde_json::to_vec(&keyed).unwrap()).unwrap();
    let jpeg = std::fs::read(raw.join("routes/D01/R13/rgb/0000.jpg")).unwrap();
    for step in (5..=n).step_by(5) {
        std::fs::write(run.join(format!("images/{step}.jpg")), &jpeg).unwrap();
    }
    let (code, r, err) = inspect(&rel);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!((r["layout"].as_str(), r["drivers"][0].as_str()), (Some("pdd-release"), Some("driver_07")));
    assert_eq!(r["scenarios"], serde_json::json!({"ParkingCutIn": 1}));
    assert_eq!(r["steps"]["total"].as_u64(), Some(n as u64));
    let per_image = r["steps_per_image"].as_f64().unwrap();
    assert!((per_image - n as f64 / (n / 5) as f64).abs() < 1e-9, "{per_image}");
    assert_eq!(r["files"]["metric step"]["fields"]["location"], 2);
    assert!(r["files"]["metric step"]["fields"].get("control").is_none());
    assert!(r["convert_command"].as_str().unwrap().contains("--source pdd-release"));
    assert!(matches!(run_printed(r["convert_command"].as_str().unwrap()), Some(0 | 1)));
    let manifest =
        |dir: &str| -> serde_json::Value { serde_json::from_slice(&std::fs::read(base.join(dir).join("manifest.json")).unwrap()).unwrap() };
    // `convert --source auto` detects the same layout and converts the same frames.
    let out = pdd().arg("convert").arg(&rel).args(["--source", "auto", "--out"]).arg(base.join("release-auto")).output().unwrap();
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(manifest("release-auto")["source_kind"], "pdd-release");
    assert_eq!(manifest("release-auto")["counts"], manifest("release-dataset")["counts"]);

    // The release's inferred rate and strides, and PDM-Lite training data.
    assert_eq!(r["inferred_fps"], serde_json::json!({"5": 1}), "the synthetic 5 Hz frames, keyed from 1");
    assert_eq!(r["image_stride"], serde_json::json!({"1": 1}), "images named by step");
    let pdm = base.join("pdm");
    common::pdm_lite::write(&pdm.join("Town12_Rep0_ParkingCutIn_route0"), 12, 8);
    let (code, r, err) = inspect(&pdm);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!((r["layout"].as_str(), r["routes"].as_u64(), r["steps"]["total"].as_u64()), (Some("pdm-lite"), Some(1), Some(12)));
    assert_eq!(r["files"]["results.json.gz"]["files"], 1);
    let command = r["convert_command"].as_str().unwrap();
    assert!(command.contains("--source pdm-lite"), "{command}");
    assert!(matches!(run_printed(command), Some(0 | 1)));
    assert_eq!(manifest("pdm-dataset")["counts"]["frames"], 12);

    // Nothing pdd reads: exit 2 with what each layout looks for; a dataset says what it is.
    std::fs::create_dir_all(base.join("unrelated/notes")).unwrap();
    let (code, r, err) = inspect(&base.join("unrelated"));
    assert_eq!((code, r), (Some(2), serde_json::Value::Null));
    assert!(err.contains("holds none of the layouts pdd reads") && err.contains("metric_info.json"), "{err}");
    let (code, _, err) = inspect(&base.join("raw-dataset"));
    assert_eq!(code, Some(2));
    assert!(err.contains("is a converted pdd dataset"), "{err}");
    let out = pdd().arg("convert").arg(base.join("unrelated")).args(["--source", "auto", "--out"]).arg(base.join("x")).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(!base.join("x").exists() && !base.join("x.partial").exists());
}

/// A reader that leaves early (`pdd ... --json | head`) ends the process as it ends other
/// command-line tools, by SIGPIPE, once the work is done: no panic and no backtrace.
#[cfg(unix)]
#[test]
fn a_closed_stdout_ends_the_process_by_sigpipe_without_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("pdd.toml");
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = pdd().args(["pipeline", "init", "--json", "--out"]).arg(&config).stdout(writer).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.signal(), Some(13), "{:?}: {stderr}", out.status);
    assert!(config.is_file(), "the config was written before the report was printed");
}
