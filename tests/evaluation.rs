//! The evaluation protocol: `pdd split`, `pdd cluster` (clusters recover the synthetic
//! drivers' latent style), the leakage check of artifacts, and `pdd align-score`.

use pdd::align::{self, AlignParams};
use pdd::cluster::{self, ClusterConfig, ClusterParams, Clusters};
use pdd::convert::{self, ConvertParams};
use pdd::dataset::artifact::{self, ArtifactMeta, ARTIFACT_FILE};
use pdd::dataset::Splits;
use pdd::split::{self, SplitConfig, SplitParams};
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
        split::run(
            &SplitParams {
                dataset: dataset.clone(),
                out: splits.clone(),
                config: SplitConfig { ood: 2, ..SplitConfig::default() },
                ..SplitParams::default()
            },
            &hidden(),
        )
        .unwrap();
        let clusters = dir.path().join("clusters");
        let config = ClusterConfig { k: Some(2), ..ClusterConfig::default() };
        cluster::run(
            &ClusterParams { dataset: dataset.clone(), splits: splits.clone(), out: clusters.clone(), config, ..ClusterParams::default() },
            &hidden(),
        )
        .unwrap();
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
    split::run(
        &SplitParams {
            dataset: f.dataset.clone(),
            out: again.clone(),
            config: SplitConfig { ood: 2, ..SplitConfig::default() },
            ..SplitParams::default()
        },
        &hidden(),
    )
    .unwrap();
    assert_eq!(std::fs::read(&again).unwrap(), std::fs::read(&f.splits).unwrap());
    assert!(matches!(
        split::run(&SplitParams { dataset: f.dataset.clone(), out: again, ..SplitParams::default() }, &hidden()),
        Err(split::SplitError::Common(pdd::error::CommonError::Exists(_)))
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
    let agg =
        |id: &str| truth["drivers"].as_array().unwrap().iter().find(|d| d["driver_id"] == id).unwrap()["style"]["aggressiveness"].as_f64().unwrap();
    let groups: Vec<Vec<f64>> = (0..2).map(|k| c.drivers.iter().filter(|d| d.cluster == k).map(|d| agg(&d.driver_id)).collect()).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (a, b) = (mean(&groups[0]), mean(&groups[1]));
    let spread = |v: &[f64], m: f64| (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
    assert!((a - b).abs() > spread(&groups[0], a).max(spread(&groups[1], b)), "cluster means {a} {b}: {groups:?}");
    // Same inputs, same bytes.
    let again = f.dir.path().join("clusters-again");
    let config = ClusterConfig { k: Some(2), ..ClusterConfig::default() };
    cluster::run(
        &ClusterParams { dataset: f.dataset.clone(), splits: f.splits.clone(), out: again.clone(), config, ..ClusterParams::default() },
        &hidden(),
    )
    .unwrap();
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
    let config = pdd::align::AlignConfig { rollouts: Some(f.dataset.clone()), ..Default::default() };
    let p = AlignParams { clusters: f.clusters.clone(), out: out.clone(), config, ..AlignParams::default() };
    let r = align::run(&p, &hidden()).unwrap();
    let (human, policy) = (&r.sources[0], &r.sources[1]);
    assert_eq!(human.source, "human logs");
    assert_eq!(human.drivers, policy.drivers);
    let s = Splits::read(&f.splits).unwrap();
    assert_eq!(policy.excluded.len(), 10 * s.train_routes.len());
    assert!(human.excluded.is_empty());
    // Scores are the hits of the listed roll-outs.
    let rows = &r.rollouts["human logs"];
    for d in &human.drivers {
        let mine: Vec<_> = rows.iter().filter(|x| x.driver_id == d.driver_id).collect();
        assert_eq!(mine.len(), 12);
        assert_eq!(d.aligned, mine.iter().filter(|x| x.hit()).count());
        for v in d.by_type.values() {
            assert!(((v * 3.0) - (v * 3.0).round()).abs() < 1e-12, "three routes per type: {v}");
        }
    }
    let all = human.drivers.iter().map(|d| d.score).sum::<f64>() / human.drivers.len() as f64;
    assert!(all > r.chance_by_size + 0.15, "human logs {all} vs chance {}", r.chance_by_size);
    for name in ["align_score.json", "align_score.md", "align_score.html"] {
        assert!(out.join(name).exists(), "{name}");
    }
    let md = std::fs::read_to_string(out.join("align_score.md")).unwrap();
    assert!(md.contains("## human logs") && md.contains("mean ID") && md.contains("mean OOD"));

    // The summaries at the chosen k and at k = 3 (the default `also_k`) when it differs.
    let clusters = pdd::cluster::Clusters::read(&f.clusters).unwrap();
    let ks: Vec<usize> = r.at_k.iter().map(|a| a.k).collect();
    assert_eq!(ks[0], clusters.k);
    assert_eq!(ks.contains(&3), true, "{ks:?}");
    for a in &r.at_k {
        // The dataset scored as roll-outs is the human replay: the same summary.
        assert_eq!(a.rows[0].id, a.rows[1].id);
        assert_eq!(a.rows[0].balanced_ood, a.rows[1].balanced_ood);
        // The best constant: no driver's drives given to all beat it, and its balanced AS
        // is 1/k over a split that holds every cluster.
        let refs = &a.references;
        let constant = refs.constant.as_ref().unwrap();
        let view = clusters.views().into_iter().find(|v| v.k == a.k).unwrap();
        let id_clusters: std::collections::BTreeSet<usize> = view.drivers.iter().filter(|d| d.split == "id").map(|d| d.cluster).collect();
        if id_clusters.len() == a.k {
            assert!((constant.id.balanced.unwrap() - 1.0 / a.k as f64).abs() < 1e-9, "{:?}", constant.id.balanced);
        }
        let overall = |s: &pdd::align::score::SourceScore| s.drivers.iter().map(|d| d.score).sum::<f64>() / s.drivers.len() as f64;
        let human_rows = &r.rollouts["human logs"];
        for c in &view.drivers {
            let own: Vec<_> = human_rows.iter().filter(|x| x.driver_id == c.driver_id).collect();
            if a.k == clusters.k {
                // At the chosen k: c's drives given to every driver d score the share landing in d's cluster.
                let mean = view
                    .drivers
                    .iter()
                    .map(|d| own.iter().filter(|x| x.assigned_cluster == d.cluster).count() as f64 / own.len() as f64)
                    .sum::<f64>()
                    / view.drivers.len() as f64;
                assert!(mean <= overall(constant) + 1e-12, "{} beats the best constant", c.driver_id);
            }
        }
        // The profile bound gives each driver another driver's drives, from the cluster predicted.
        let bound = refs.profile_bound.as_ref().expect("the synthetic PDD has questionnaires");
        assert_eq!(bound.drivers.len(), view.drivers.len());
        for (m, (predicted, given)) in &refs.profile_reference {
            assert_ne!(m, given);
            assert_eq!(view.cluster_of(given), Some(*predicted));
        }
        assert!(refs.profile_accuracy.is_some() && refs.answer_columns > 5);
    }
    assert!(md.contains("best constant (") && md.contains("profile bound"));
}

/// Writes user_embeddings.parquet with the given vectors.
fn write_embeddings(dir: &std::path::Path, z: &[(String, Vec<f32>)]) {
    use arrow::array::{Float32Builder, ListBuilder, StringArray};
    std::fs::create_dir_all(dir).unwrap();
    let ids: StringArray = z.iter().map(|(d, _)| Some(d.as_str())).collect();
    let mut zs = ListBuilder::new(Float32Builder::new());
    for (_, v) in z {
        zs.append_value(v.iter().map(|x| Some(*x)));
    }
    let batch = arrow::record_batch::RecordBatch::try_from_iter([
        ("driver_id", std::sync::Arc::new(ids) as arrow::array::ArrayRef),
        ("z_p", std::sync::Arc::new(zs.finish()) as arrow::array::ArrayRef),
    ])
    .unwrap();
    let f = std::fs::File::create(dir.join(pdd::dataset::embeddings::EMBEDDINGS_FILE)).unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(f, batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
}

#[test]
fn augmentation_scales_towards_the_counter_driver() {
    use common::{f64s, i64s, read_parquet, strs};
    use pdd::augment::{self, AugmentParams, Ratio};
    let f = fixture();
    let stats = f.dir.path().join("aug-stats");
    pdd::stats::run(
        &pdd::stats::StatsParams { dataset: f.dataset.clone(), out: stats.clone(), write_dataset_stats: false, ..Default::default() },
        &hidden(),
    )
    .unwrap();
    // Embeddings on a circle: each driver's least similar one is known.
    let s = Splits::read(&f.splits).unwrap();
    let z: Vec<(String, Vec<f32>)> = s
        .id_drivers
        .iter()
        .chain(&s.ood_drivers)
        .enumerate()
        .map(|(i, d)| {
            let a = i as f32 * 0.7;
            (d.clone(), vec![a.cos(), a.sin(), 0.1])
        })
        .collect();
    let emb = f.dir.path().join("emb");
    write_embeddings(&emb, &z);
    let out = f.dir.path().join("aug");
    let p = AugmentParams {
        dataset: f.dataset.clone(),
        embeddings: emb,
        stats: stats.clone(),
        out: out.clone(),
        splits: Some(f.splits.clone()),
        ..Default::default()
    };
    let r = augment::run(&p, &hidden()).unwrap();
    assert_eq!(r.counter_drivers.len(), s.id_drivers.len(), "in-distribution drivers only");
    let zmap: std::collections::BTreeMap<&str, &Vec<f32>> = z.iter().map(|(d, v)| (d.as_str(), v)).collect();
    let cos = |a: &[f32], b: &[f32]| {
        let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
        dot / (a.iter().map(|x| x * x).sum::<f32>().sqrt() * b.iter().map(|x| x * x).sum::<f32>().sqrt())
    };
    for c in &r.counter_drivers {
        assert_ne!(c.driver_id, c.counter_driver_id);
        assert!(s.id_drivers.contains(&c.counter_driver_id));
        let mine = zmap[c.driver_id.as_str()];
        let best = s.id_drivers.iter().filter(|d| **d != c.driver_id).map(|d| cos(mine, zmap[d.as_str()])).fold(f32::INFINITY, f32::min);
        assert!((cos(mine, zmap[c.counter_driver_id.as_str()]) - best).abs() < 1e-6);
    }

    let aug = read_parquet(&out.join("augmented.parquet"));
    let rs = read_parquet(&stats.join("route_stats.parquet"));
    let (rd, rr) = (strs(&rs, "driver_id"), strs(&rs, "route_id"));
    let mean_of = |d: &str, route: &str, col: &str| {
        let i = (0..rs.num_rows()).find(|&i| rd[i].as_deref() == Some(d) && rr[i].as_deref() == Some(route)).unwrap();
        f64s(&rs, col)[i].unwrap()
    };
    let (ad, au, ar) = (strs(&aug, "driver_id"), strs(&aug, "counter_driver_id"), strs(&aug, "route_id"));
    let cols = ["throttle", "brake", "steer"];
    let (orig, augd, scale) =
        (cols.map(|c| f64s(&aug, c)), cols.map(|c| f64s(&aug, &format!("aug_{c}"))), cols.map(|c| f64s(&aug, &format!("scale_{c}"))));
    assert_eq!(aug.num_rows(), r.frames);
    assert!(i64s(&aug, "frame").iter().all(Option::is_some));
    let mut groups: std::collections::BTreeMap<(String, String), Vec<usize>> = std::collections::BTreeMap::new();
    for i in 0..aug.num_rows() {
        let (d, route) = (ad[i].clone().unwrap(), ar[i].clone().unwrap());
        assert!(!s.is_test_route(&route) && !s.is_ood(&d), "training data only");
        groups.entry((d, route)).or_default().push(i);
        for c in 0..3 {
            let (a, x, k) = (orig[c][i].unwrap(), augd[c][i].unwrap(), scale[c][i].unwrap());
            let (lo, hi) = if c == 2 { (-1.0, 1.0) } else { (0.0, 1.0) };
            assert_eq!(x, (k * a).clamp(lo, hi), "clip(scale * a)");
        }
    }
    // Before clipping, m's route means become u's: mean(s * a) = ā^u (|steer| for steering).
    let mut checked = 0;
    for ((d, route), idx) in &groups {
        let u = au[idx[0]].clone().unwrap();
        for (c, stat) in [(0, "throttle_mean"), (1, "brake_mean"), (2, "abs_steer_mean")] {
            if mean_of(d, route, stat) < pdd::augment::MIN_AVERAGE {
                continue;
            }
            let m: f64 = idx.iter().map(|&i| (scale[c][i].unwrap() * orig[c][i].unwrap()).abs()).sum::<f64>() / idx.len() as f64;
            let want = mean_of(&u, route, stat);
            assert!((m - want).abs() < 1e-9 * (1.0 + want), "{d}/{route} {stat}: {m} vs {want}");
            checked += 1;
        }
    }
    assert!(checked > 50, "{checked}");
    // Export carries the embedding and the augmented actions into the samples.
    let shards = f.dir.path().join("shards-aug");
    let ep = pdd::export::ExportParams {
        dataset: f.dataset.clone(),
        splits: f.splits.clone(),
        out: shards.clone(),
        config: pdd::export::ExportConfig { format: pdd::export::ShardFormat::Parquet, ..Default::default() },
        embeddings: Some(f.dir.path().join("emb")),
        augment: Some(out.clone()),
        ..Default::default()
    };
    let index = pdd::export::run(&ep, &hidden()).unwrap().into_shards().unwrap();
    assert!(index.features.iter().any(|x| x.name == "z_p") && index.features.iter().any(|x| x.name == "aug_action"));
    let aug_of: std::collections::BTreeMap<(String, String, i64), f64> = (0..aug.num_rows())
        .map(|i| ((ad[i].clone().unwrap(), ar[i].clone().unwrap(), i64s(&aug, "frame")[i].unwrap()), augd[0][i].unwrap()))
        .collect();
    let mut seen = 0;
    for sh in &index.shards {
        let b = read_parquet(&shards.join(&sh.file));
        let (sd, sr) = (strs(&b, "driver_id"), strs(&b, "route_id"));
        let lists = |name: &str| b.column_by_name(name).unwrap().as_any().downcast_ref::<arrow::array::ListArray>().unwrap().clone();
        let (zl, al, fl) = (lists("z_p"), lists("aug_action"), lists("frames"));
        for i in 0..b.num_rows() {
            let d = sd[i].clone().unwrap();
            let zv = zl.value(i);
            let zv = zv.as_any().downcast_ref::<arrow::array::Float32Array>().unwrap();
            assert_eq!(zv.values().to_vec(), *zmap[d.as_str()]);
            let av = al.value(i);
            let av = av.as_any().downcast_ref::<arrow::array::Float32Array>().unwrap();
            let fv = fl.value(i);
            let fv = fv.as_any().downcast_ref::<arrow::array::Int64Array>().unwrap();
            for (k, fr) in fv.values().iter().enumerate() {
                match aug_of.get(&(d.clone(), sr[i].clone().unwrap(), *fr)) {
                    Some(v) => {
                        assert_eq!(av.value(3 * k), *v as f32);
                        seen += 1;
                    }
                    None => assert!(av.value(3 * k).is_nan(), "test routes are not augmented"),
                }
            }
        }
    }
    assert!(seen > 0);
    lerobot_export_carries_the_embedding_and_augmented_actions(&ep, &zmap, &aug_of);

    // The paper's literal ratio is the reciprocal.
    let paper =
        augment::run(&AugmentParams { out: f.dir.path().join("aug-paper"), config: augment::AugmentConfig { ratio: Ratio::Paper }, ..p }, &hidden())
            .unwrap();
    assert_eq!(paper.frames, r.frames);
    let sp = f64s(&read_parquet(&f.dir.path().join("aug-paper/augmented.parquet")), "scale_throttle");
    for i in 0..aug.num_rows() {
        let (a, b) = (scale[0][i].unwrap(), sp[i].unwrap());
        if a != 1.0 || b != 1.0 {
            assert!((a * b - 1.0).abs() < 1e-9, "{a} {b}");
        }
    }
}

/// Feature rows of `groups` x `per_group` drivers on `routes` routes: `informative` features
/// (`groups - 1` of them) put each group at its own corner (plus a per-driver jitter and per-route noise, and a
/// route effect that route normalization removes), the last feature is pure noise: as large
/// between a driver's own routes as the informative ones, with no driver effect.
fn planted(seed: u64, groups: usize, per_group: usize, routes: usize, informative: usize) -> (cluster::features::FeatureTable, Vec<usize>) {
    let mut rng = pdd::rng::Rng::stream(seed, &[]);
    let names: Vec<String> = (0..=informative).map(|j| if j < informative { format!("signal_{j}") } else { "noise".into() }).collect();
    let route_effect: Vec<Vec<f64>> = (0..routes).map(|_| (0..=informative).map(|_| 3.0 * rng.normal()).collect()).collect();
    let (mut keys, mut values, mut truth) = (Vec::new(), Vec::new(), Vec::new());
    for g in 0..groups {
        for i in 0..per_group {
            let driver = format!("D{:02}", g * per_group + i);
            truth.push(g);
            let jitter: Vec<f64> = (0..informative).map(|_| 0.1 * rng.normal()).collect();
            for (r, effect) in route_effect.iter().enumerate() {
                keys.push(vec![driver.clone(), format!("R{r:02}")]);
                for j in 0..=informative {
                    // The groups at the corners of a simplex: group g > 0 high on feature g - 1.
                    let level = if j < informative { 1.5 * f64::from(u8::from(g == j + 1)) + jitter[j] } else { 0.0 };
                    values.push(level + effect[j] + 0.6 * rng.normal());
                }
            }
        }
    }
    let n = keys.len();
    (cluster::features::FeatureTable { keys, names, values: ndarray::Array2::from_shape_vec((n, informative + 1), values).unwrap() }, truth)
}

#[test]
fn reliability_weighting_keeps_a_noise_feature_from_breaking_the_clusters() {
    use pdd::cluster::algorithm::adjusted_rand;
    let drivers: Vec<String> = (0..24).map(|i| format!("D{i:02}")).collect();
    let routes: Vec<String> = (0..10).map(|r| format!("R{r:02}")).collect();
    let mut unweighted = Vec::new();
    for seed in 1..=8 {
        let (table, truth) = planted(seed, 3, 8, 10, 2);
        let c = ClusterConfig::default();
        let ks = c.ks(drivers.len()).unwrap();
        let f = cluster::fit(table.clone(), &drivers, &routes, &drivers, &c, &ks).unwrap();
        let ari = adjusted_rand(&truth, &f.fitted.labels);
        assert!(f.k == 3 && ari >= 0.95, "seed {seed}: k {} ARI {ari:.2} {:?}", f.k, f.k_selection);
        let noise = f.reliability.iter().find(|r| r.feature == "noise").unwrap();
        assert!(noise.icc.unwrap() < 0.05 && noise.weight == 0.0, "{noise:?}");
        assert!(f.reliability[..2].iter().all(|r| r.icc.unwrap() > 0.3 && r.weight > 0.9), "{:?}", f.reliability);
        assert!(f.warnings.len() == 1 && f.warnings[0].contains("`noise`"), "{:?}", f.warnings);
        assert_eq!(f.k_selection.stability_by_k.len(), ks.len());
        // The old behaviour: the noise feature weighs as much as the others.
        let none = ClusterConfig { feature_weighting: cluster::FeatureWeighting::None, ..ClusterConfig::default() };
        let g = cluster::fit(table, &drivers, &routes, &drivers, &none, &ks).unwrap();
        assert!(g.warnings.iter().any(|w| w.contains("`noise`")), "{:?}", g.warnings);
        unweighted.push(adjusted_rand(&truth, &g.fitted.labels));
    }
    // Measured: 0.57 to 1.00, mean 0.76.
    let failed = unweighted.iter().filter(|&&a| a < 0.95).count();
    assert!(failed >= 6, "without weighting the groups are recovered too often: {unweighted:?}");
}

#[test]
fn align_score_says_why_it_cannot_score_a_roll_out_of_unknown_scenario() {
    let f = fixture();
    // A metric log of a conditioning driver's test route in a folder that names no scenario.
    let s = Splits::read(&f.splits).unwrap();
    let (driver, route) = (&s.id_drivers[0], &s.test_routes[0]);
    let (steps, _) = common::metric_steps(&f.raw, driver, route);
    let run = f.dir.path().join("unknown-runs").join(driver).join("run-42");
    std::fs::create_dir_all(run.join("metric")).unwrap();
    std::fs::write(run.join("metric/metric_info.json"), serde_json::to_vec(&serde_json::Value::Object(steps)).unwrap()).unwrap();
    let config = pdd::align::AlignConfig {
        rollouts: Some(f.dir.path().join("unknown-runs")),
        rollout_source: pdd::convert::SourceKind::DmwMetric,
        ..Default::default()
    };
    let p = AlignParams { clusters: f.clusters.clone(), out: f.dir.path().join("align-unknown"), config, ..AlignParams::default() };
    let r = align::run(&p, &hidden()).unwrap();
    let excluded = &r.sources[1].excluded;
    assert!(
        excluded.len() == 1
            && excluded[0].contains(&format!("{driver}/run-42"))
            && excluded[0].contains("scenario is unknown")
            && excluded[0].contains("--routes"),
        "{excluded:?}"
    );
}

/// The LeRobot export of the same inputs: each frame's `observation.user_embedding` is its
/// driver's z_p, its `action.augmented` the augmented actions of its frame (NaN off the
/// augmented routes).
fn lerobot_export_carries_the_embedding_and_augmented_actions(
    shards: &pdd::export::ExportParams,
    zmap: &std::collections::BTreeMap<&str, &Vec<f32>>,
    aug_of: &std::collections::BTreeMap<(String, String, i64), f64>,
) {
    use arrow::array::{Array, FixedSizeListArray, Float32Array};
    use common::{i64s, read_parquet, strs};
    let out = shards.out.with_file_name("lerobot-aug");
    let config = pdd::export::ExportConfig { format: pdd::export::ShardFormat::Lerobot, ..Default::default() };
    let r = pdd::export::run(&pdd::export::ExportParams { out: out.clone(), config, ..shards.clone() }, &hidden()).unwrap();
    let pdd::export::ExportReport::Lerobot(summary) = r else { panic!("a LeRobot summary") };
    let eps = read_parquet(&out.join("meta/episodes/chunk-000/file-000.parquet"));
    let (ed, er) = (strs(&eps, "driver_id"), strs(&eps, "route_id"));
    let (mut frames, mut augmented) = (0, 0);
    for f in &summary.data_files {
        let b = read_parquet(&out.join(&f.file));
        let fixed = |name: &str| b.column_by_name(name).unwrap().as_any().downcast_ref::<FixedSizeListArray>().unwrap().clone();
        let (z, a) = (fixed("observation.user_embedding"), fixed("action.augmented"));
        let (ep, fr) = (i64s(&b, "episode_index"), i64s(&b, "pdd.frame"));
        for i in 0..b.num_rows() {
            let e = ep[i].unwrap() as usize;
            let (d, route) = (ed[e].clone().unwrap(), er[e].clone().unwrap());
            let zv = z.value(i);
            assert_eq!(zv.as_any().downcast_ref::<Float32Array>().unwrap().values().to_vec(), *zmap[d.as_str()]);
            let av = a.value(i);
            let throttle = av.as_any().downcast_ref::<Float32Array>().unwrap().value(0);
            match aug_of.get(&(d, route, fr[i].unwrap())) {
                Some(v) => {
                    assert_eq!(throttle, *v as f32);
                    augmented += 1;
                }
                None => assert!(throttle.is_nan()),
            }
            frames += 1;
        }
    }
    assert_eq!(frames, summary.total_frames);
    assert!(augmented > 0 && augmented < frames, "{augmented} of {frames}");
}
