//! The evaluation protocol: `pdd split`, `pdd cluster` (clusters recover the synthetic
//! drivers' latent style), the leakage check of artifacts, and `pdd align-score`.

use pdd::align::{self, AlignParams};
use pdd::artifact::{self, ArtifactMeta, Splits, ARTIFACT_FILE};
use pdd::cluster::{self, ClusterParams, Clusters};
use pdd::convert::{self, ConvertParams};
use pdd::split::{self, SplitParams};
use std::path::PathBuf;
use std::sync::OnceLock;

mod common;
use common::{hidden, make_raw};

struct Fixture {
    dir: tempfile::TempDir,
    raw: PathBuf,
    dataset: PathBuf,
    splits: PathBuf,
    clusters: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let raw = make_raw(dir.path(), 10);
        let dataset = dir.path().join("ds");
        convert::run(&ConvertParams { raw: raw.clone(), out: dataset.clone(), ..ConvertParams::default() }, &hidden()).unwrap();
        let splits = dir.path().join("splits.json");
        split::run(&SplitParams { dataset: dataset.clone(), out: splits.clone(), ood: 2, ..SplitParams::default() }).unwrap();
        let clusters = dir.path().join("clusters");
        cluster::run(ClusterParams { dataset: dataset.clone(), splits: splits.clone(), out: clusters.clone(), k: Some(2), ..ClusterParams::default() }).unwrap();
        Fixture { dir, raw, dataset, splits, clusters }
    })
}

#[test]
fn split_is_deterministic_and_disjoint() {
    let f = fixture();
    let s = Splits::read(&f.splits).unwrap();
    assert_eq!((s.id_drivers.len(), s.ood_drivers.len()), (8, 2));
    assert_eq!((s.train_routes.len(), s.test_routes.len()), (8, 12));
    assert!(s.id_drivers.iter().all(|d| !s.ood_drivers.contains(d)));
    assert!(s.train_routes.iter().all(|r| !s.test_routes.contains(r)));
    let again = f.dir.path().join("again.json");
    split::run(&SplitParams { dataset: f.dataset.clone(), out: again.clone(), ood: 2, ..SplitParams::default() }).unwrap();
    assert_eq!(std::fs::read(&again).unwrap(), std::fs::read(&f.splits).unwrap());
    assert!(matches!(
        split::run(&SplitParams { dataset: f.dataset.clone(), out: again, ..SplitParams::default() }),
        Err(split::SplitError::OutputExists(_))
    ));
}

#[test]
fn clusters_follow_the_latent_style_and_reassign_consistently() {
    let f = fixture();
    let c = Clusters::read(&f.clusters).unwrap();
    assert_eq!((c.k, c.drivers.len(), c.cluster_sizes.iter().sum::<usize>()), (2, 10, 10));
    // The saved scaler and centroids reproduce every driver's assignment from its raw features.
    let raw = ndarray::Array2::from_shape_fn((10, c.features.len()), |(i, j)| c.drivers[i].features[j].unwrap_or(f64::NAN));
    for (d, (cl, _)) in c.drivers.iter().zip(c.assign(&raw)) {
        assert_eq!(d.cluster, cl, "{}", d.driver_id);
    }
    // Ground truth of the synthetic drivers: the two clusters differ in mean aggressiveness
    // by more than the spread within them.
    let truth: serde_json::Value = serde_json::from_slice(&std::fs::read(f.raw.join("synth_truth.json")).unwrap()).unwrap();
    let agg = |id: &str| {
        truth["drivers"].as_array().unwrap().iter().find(|d| d["driver_id"] == id).unwrap()["style"]["aggressiveness"].as_f64().unwrap()
    };
    let groups: Vec<Vec<f64>> = (0..2).map(|k| c.drivers.iter().filter(|d| d.cluster == k).map(|d| agg(&d.driver_id)).collect()).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (a, b) = (mean(&groups[0]), mean(&groups[1]));
    let spread = |v: &[f64], m: f64| (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
    assert!((a - b).abs() > spread(&groups[0], a).max(spread(&groups[1], b)), "cluster means {a} {b}: {groups:?}");
    // Same inputs, same bytes.
    let again = f.dir.path().join("clusters-again");
    cluster::run(ClusterParams { dataset: f.dataset.clone(), splits: f.splits.clone(), out: again.clone(), k: Some(2), ..ClusterParams::default() }).unwrap();
    assert_eq!(std::fs::read(again.join("clusters.json")).unwrap(), std::fs::read(f.clusters.join("clusters.json")).unwrap());
}

#[test]
fn validate_reports_leakage_of_an_artifact() {
    let f = fixture();
    let (_, leaks) = artifact::validate_artifact(&f.clusters).unwrap();
    assert!(leaks.is_empty(), "{leaks:?}");
    let tampered = f.dir.path().join("tampered");
    std::fs::create_dir_all(&tampered).unwrap();
    let mut meta = ArtifactMeta::read(&f.clusters).unwrap();
    let s = Splits::read(&f.splits).unwrap();
    meta.kind = "encoder".into();
    meta.ood_drivers_allowed = false;
    meta.trained_routes.push(s.test_routes[0].clone());
    std::fs::write(tampered.join(ARTIFACT_FILE), serde_json::to_vec(&meta).unwrap()).unwrap();
    let (_, leaks) = artifact::validate_artifact(&tampered).unwrap();
    let whats: Vec<&str> = leaks.iter().map(|l| l.what.as_str()).collect();
    assert_eq!(whats, ["trained on test routes", "trained on out-of-distribution drivers"]);
    assert_eq!(leaks[0].items, vec![s.test_routes[0].clone()]);
    assert_eq!(leaks[1].items, s.ood_drivers);
}

#[test]
fn alignment_score_of_human_replay_beats_chance() {
    let f = fixture();
    let out = f.dir.path().join("align");
    // The dataset itself as "roll-outs": identical to the human replay on test routes, and
    // every training-route log is left out.
    let p = AlignParams { clusters: f.clusters.clone(), rollouts: Some(f.dataset.clone()), out: out.clone(), ..AlignParams::default() };
    let r = align::run(&p).unwrap();
    let (human, policy) = (&r.sources[0], &r.sources[1]);
    assert_eq!(human.source, "human replay");
    assert_eq!(human.drivers, policy.drivers);
    let s = Splits::read(&f.splits).unwrap();
    assert_eq!(policy.excluded.len(), 10 * s.train_routes.len());
    assert!(human.excluded.is_empty());
    // Scores are the hits of the listed roll-outs.
    let rows = &r.rollouts["human replay"];
    for d in &human.drivers {
        let mine: Vec<_> = rows.iter().filter(|x| x.driver_id == d.driver_id).collect();
        assert_eq!(mine.len(), 12);
        assert_eq!(d.aligned, mine.iter().filter(|x| x.hit()).count());
        for v in d.by_type.values() {
            assert!(((v * 3.0) - (v * 3.0).round()).abs() < 1e-12, "three routes per type: {v}");
        }
    }
    let all = human.drivers.iter().map(|d| d.score).sum::<f64>() / human.drivers.len() as f64;
    assert!(all > r.chance_by_size + 0.15, "human replay {all} vs chance {}", r.chance_by_size);
    for name in ["align_score.json", "align_score.md", "align_score.html"] {
        assert!(out.join(name).exists(), "{name}");
    }
    let md = std::fs::read_to_string(out.join("align_score.md")).unwrap();
    assert!(md.contains("## human replay") && md.contains("mean ID") && md.contains("mean OOD"));
}
