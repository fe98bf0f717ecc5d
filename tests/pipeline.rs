//! `pdd pipeline`: every stage end to end on a tiny synthetic PDD, outputs that agree with
//! each other, unchanged stages skipped, a changed parameter rerunning exactly the stages
//! downstream of it, and `--from` / `--only`.

use pdd::align::AlignReport;
use pdd::cluster::Clusters;
use pdd::dataset::Splits;
use pdd::pipeline::{self, PipelineConfig, Selection};

mod common;
use common::{hidden, read_parquet, tiny_pipeline_config};

fn config(run_dir: &std::path::Path) -> PipelineConfig {
    let mut c = tiny_pipeline_config(run_dir);
    c.export.enabled = true;
    c
}

fn statuses(r: &pipeline::PipelineReport) -> Vec<(String, String)> {
    r.stages.iter().map(|s| (s.stage.clone(), s.status.clone())).collect()
}

fn ran(r: &pipeline::PipelineReport) -> Vec<String> {
    r.stages.iter().filter(|s| s.status == "ran").map(|s| s.stage.clone()).collect()
}

#[test]
fn the_pipeline_runs_caches_and_reruns_what_changed() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let mut cfg = config(&run);
    let first = pipeline::run(&cfg, &Selection::default(), &hidden()).unwrap();
    assert!(first.stages.iter().all(|s| s.status == "ran"), "{:?}", statuses(&first));

    // The stages' outputs agree with each other.
    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(run.join("dataset/manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["counts"]["routes"], 80);
    let rs = read_parquet(&run.join("stats/route_stats.parquet"));
    assert_eq!(rs.num_rows(), 80);
    let splits = Splits::read(&run.join("split/splits.json")).unwrap();
    assert_eq!((splits.id_drivers.len(), splits.ood_drivers.len()), (3, 1));
    let clusters = Clusters::read(&run.join("clusters")).unwrap();
    assert_eq!(clusters.drivers.len(), 4);
    assert_eq!(clusters.trained_routes, splits.train_routes);
    let align: AlignReport = serde_json::from_slice(&std::fs::read(run.join("align/align_score.json")).unwrap()).unwrap();
    assert_eq!(align.sources[0].drivers.len(), 4);
    assert!(align.sources[0].drivers.iter().all(|d| d.rollouts == splits.test_routes.len()));
    let index: serde_json::Value = serde_json::from_slice(&std::fs::read(run.join("export/index.json")).unwrap()).unwrap();
    for s in index["shards"].as_array().unwrap() {
        assert!(["train", "id_test", "ood_test"].contains(&s["split"].as_str().unwrap()));
    }
    // The encoders trained on the split's in-distribution drivers; every driver has a z_p,
    // augmentation paired the ID drivers, and the shards carry both.
    let meta = pdd::dataset::artifact::ArtifactMeta::read(&run.join("encoders")).unwrap();
    assert_eq!(meta.trained_drivers, splits.id_drivers);
    assert_eq!(pdd::dataset::embeddings::read(&run.join("embeddings")).unwrap().len(), 4);
    let aug: serde_json::Value = serde_json::from_slice(&std::fs::read(run.join("augment/summary.json")).unwrap()).unwrap();
    assert_eq!(aug["counter_drivers"].as_array().unwrap().len(), 3);
    let names: Vec<&str> = index["features"].as_array().unwrap().iter().map(|f| f["name"].as_str().unwrap()).collect();
    assert!(names.contains(&"z_p") && names.contains(&"aug_action"), "{names:?}");
    // The policy trained its variants on the same in-distribution drivers.
    let pmeta = pdd::dataset::artifact::ArtifactMeta::read(&run.join("policy")).unwrap();
    assert_eq!((pmeta.kind.as_str(), &pmeta.trained_drivers), ("policy", &splits.id_drivers));
    assert_eq!(pmeta.trained_routes, splits.train_routes);
    assert!(run.join("policy/dmw/model.safetensors").is_file() && run.join("policy/no-profile/model.safetensors").is_file());
    let preport: serde_json::Value = serde_json::from_slice(&std::fs::read(run.join("policy/report.json")).unwrap()).unwrap();
    let accuracy = format!("{:.3}", preport["classifier"]["accuracy"].as_f64().unwrap());
    let history: Vec<pdd::encoders::EpochMetrics> = serde_json::from_slice(&std::fs::read(run.join("encoders/metrics.json")).unwrap()).unwrap();
    let held = history.last().unwrap().heldout.clone().unwrap();
    let html = std::fs::read_to_string(run.join("report/report.html")).unwrap();
    let md = std::fs::read_to_string(run.join("report/report.md")).unwrap();
    for text in [&html, &md] {
        assert!(text.contains("4 drivers, 80 routes"), "dataset summary");
        assert!(text.contains(&format!("{} frames", manifest["counts"]["frames"])));
        assert!(text.contains("k = 2"));
        assert!(text.contains(&format!("{:.2}", align.chance_by_size)));
        assert!(text.contains(&format!("{:.2}", align.sources[0].id.score.unwrap())));
        assert!(text.contains(&held.line()), "encoders' retrieval in the report");
        assert!(text.contains("counter-driver") || text.contains("Counter-drivers"));
        assert!(text.contains("Personalized policy") && text.contains(&format!("held-out accuracy {accuracy}")), "policy section");
    }
    assert!(html.contains("<svg") && !html.contains("src=\"http"), "self-contained, plots inline");
    // The policy evaluation: every variant and style on every driver's test routes, its
    // tables in the report, and align-score scoring its roll-outs beside the human replay.
    let eval: pdd::policy::eval::EvalReport = serde_json::from_slice(&std::fs::read(run.join("policy-eval/eval.json")).unwrap()).unwrap();
    let sources: Vec<&str> = eval.sources.iter().map(|s| s.source.as_str()).collect();
    // On a synthetic PDD the evaluation runs in the synthetic world, with the expert and each
    // driver's own model as reference rows.
    assert_eq!(eval.world, pdd::sim::WorldKind::Synthetic);
    assert_eq!(
        sources,
        ["human-replay", "expert", "own-model", "base", "dmw/none", "dmw/conservative", "dmw/neutral", "dmw/aggressive", "no-profile/none"]
    );
    assert!(eval.sources.iter().all(|s| s.episodes == 4 * splits.test_routes.len()));
    assert_eq!(align.sources.iter().map(|s| s.source.as_str()).collect::<Vec<_>>(), ["human logs", "dmw", "no-profile"]);
    for text in [&html, &md] {
        assert!(text.contains("Table 2") && text.contains("Table 1") && text.contains("Table 3"), "policy-eval tables in the report");
    }
    assert!(html.contains("id=\"policy-eval\"") && html.contains("Speed profiles"));
    // The study stage: both designs answered by the simulated panel; the report's tables carry
    // their ratings, marked simulated.
    let rated = pdd::dataset::ratings::Ratings::read(&run.join("study/alignment")).unwrap();
    assert!(rated.ratings > 0 && rated.simulated == rated.ratings);
    assert!(run.join("study/instruction/ratings.json").is_file());
    for text in [&html, &md] {
        assert!(text.contains("Ratings (SIMULATED)"), "the report's Ratings column");
    }

    // Unchanged: everything skipped.
    let again = pipeline::run(&cfg, &Selection::default(), &hidden()).unwrap();
    assert!(ran(&again).is_empty(), "{:?}", statuses(&again));
    // A stats parameter: stats and the report only.
    cfg.stats.stop_speed_mps = 0.5;
    assert_eq!(
        ran(&pipeline::run(&cfg, &Selection::default(), &hidden()).unwrap()),
        ["stats", "augment", "policy-train", "policy-eval", "align-score", "study", "export", "report"]
    );
    // The split's seed: everything downstream of the split.
    cfg.split.seed = 8;
    assert_eq!(
        ran(&pipeline::run(&cfg, &Selection::default(), &hidden()).unwrap()),
        ["split", "cluster", "encoders", "embed", "augment", "policy-train", "policy-eval", "align-score", "study", "export", "report"]
    );
    // --only and --from.
    let only = Selection { only: Some("stats".into()), from: None };
    assert_eq!(ran(&pipeline::run(&cfg, &only, &hidden()).unwrap()), ["stats"]);
    let from = Selection { from: Some("cluster".into()), only: None };
    assert_eq!(
        ran(&pipeline::run(&cfg, &from, &hidden()).unwrap()),
        ["cluster", "encoders", "embed", "augment", "policy-train", "policy-eval", "align-score", "study", "export", "report"]
    );
    let bad = Selection { from: Some("nope".into()), only: None };
    assert!(pipeline::run(&cfg, &bad, &hidden()).unwrap_err().to_string().contains("stages: synth, convert"));
}
