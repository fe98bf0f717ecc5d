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
    assert!(String::from_utf8_lossy(&a.stdout).contains("human replay"));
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
    assert_eq!(st.iter().filter(|s| s.1 == "ran").count(), 13, "{st:?}");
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
    assert!(String::from_utf8_lossy(&bad.stderr).contains("splits.json"), "{}", String::from_utf8_lossy(&bad.stderr));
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
    assert!(String::from_utf8_lossy(&bad.stderr).contains("D09/R06"));
    let bad = pdd().arg("sim").arg(&ds).args(["--driver", "D01", "--route", "R06", "--policy"]).arg(tmp.path()).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("config.json"), "{}", String::from_utf8_lossy(&bad.stderr));
}
