//! The downstream policy on a small synthetic PDD: behaviour cloning beats a constant
//! action, GRPO raises every style's reward on held-out states and aggressive instructions
//! choose larger speed scales than conservative ones, every variant trains, and training is
//! deterministic and resumes exactly.

mod common;

use common::{hidden, make_raw};
use pdd::augment::{self, AugmentParams};
use pdd::convert::{self, ConvertParams};
use pdd::dataset::embeddings::UserEmbeddings;
use pdd::encoders::{self, EmbedParams, EncoderConfig};
use pdd::policy::load::LoadedPolicy;
use pdd::policy::residual::Pursuit;
use pdd::policy::{self, PolicyConfig, Style, TrainParams, Variant};
use pdd::split::{self, SplitParams};
use pdd::stats::{self, StatsParams};
use std::path::PathBuf;
use std::sync::OnceLock;

struct Fixture {
    dir: tempfile::TempDir,
    dataset: PathBuf,
    splits: PathBuf,
    embeddings: PathBuf,
    augment: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let d = |s: &str| dir.path().join(s);
        let raw = make_raw(dir.path(), 5);
        convert::run(&ConvertParams { raw, out: d("ds"), ..ConvertParams::default() }, &hidden()).unwrap();
        let config = pdd::split::SplitConfig { ood: 1, ..Default::default() };
        split::run(&SplitParams { dataset: d("ds"), out: d("splits.json"), config, ..SplitParams::default() }, &hidden()).unwrap();
        let mut e = EncoderConfig::default();
        (e.text.d_model, e.text.layers, e.text.heads, e.text.ff, e.text.vocab_size) = (16, 1, 2, 32, 300);
        (e.route.d_model, e.route.layers, e.route.heads, e.route.ff, e.route.window, e.route.stride) = (16, 1, 2, 32, 4, 4);
        (e.embedding_dim, e.train.epochs, e.train.warmup_steps) = (16, 1, 2);
        let tp = encoders::TrainParams {
            dataset: d("ds"),
            out: d("enc"),
            config: e,
            splits: Some(d("splits.json")),
            resume: false,
            stop_after: None,
            force: false,
            source_root: None,
            composed_kernels: false,
        };
        encoders::run_train(&tp, &hidden(), &mut |_| {}).unwrap();
        encoders::run_embed(
            &EmbedParams { model: d("enc"), dataset: d("ds"), out: d("emb"), windows: false, force: false, source_root: None },
            &hidden(),
        )
        .unwrap();
        stats::run(&StatsParams { dataset: d("ds"), out: d("stats"), ..StatsParams::default() }, &hidden()).unwrap();
        augment::run(
            &AugmentParams {
                dataset: d("ds"),
                embeddings: d("emb"),
                stats: d("stats"),
                out: d("aug"),
                splits: Some(d("splits.json")),
                ..AugmentParams::default()
            },
            &hidden(),
        )
        .unwrap();
        Fixture { dataset: d("ds"), splits: d("splits.json"), embeddings: d("emb"), augment: d("aug"), dir }
    })
}

fn small(variants: &[Variant]) -> PolicyConfig {
    let mut c = PolicyConfig { variants: variants.to_vec(), hidden: 64, ..PolicyConfig::default() };
    c.grpo.align_weight = 0.1;
    (c.bc.epochs, c.bc.batch_size) = (4, 128);
    (c.grpo.steps, c.grpo.eval_every, c.grpo.batch_states) = (1000, 250, 64);
    c
}

fn params(out: &str, config: PolicyConfig) -> TrainParams {
    let f = fixture();
    TrainParams {
        dataset: f.dataset.clone(),
        embeddings: f.embeddings.clone(),
        augment: f.augment.clone(),
        out: f.dir.path().join(out),
        config,
        splits: Some(f.splits.clone()),
        resume: false,
        stop_after: None,
        force: true,
        source_root: None,
    }
}

#[test]
fn bc_beats_a_constant_action_and_grpo_follows_the_style_instructions() {
    let mut cfg = small(&[Variant::Dmw]);
    cfg.bc.epochs = 10;
    cfg.demonstrations.dagger_rounds = 1;
    let p = params("pol-dmw", cfg);
    let r = policy::run_train(&p, &hidden()).unwrap();
    assert!(r.finished);
    // The base is cloned on the expert's demonstrations and on its own roll-outs relabelled
    // by the expert (one DAgger round here).
    assert!(r.dagger_frames > 0 && r.demo_frames > r.dagger_frames, "{} demonstration frames, {} of DAgger", r.demo_frames, r.dagger_frames);
    let v = &r.variants[0];
    let (bc, last) = (v.after_bc.as_ref().unwrap(), v.last.as_ref().unwrap());
    // The base label follows the expert's hard braking (its pedals, not its one-step target),
    // so a constant is beaten by less than the target alone would be (measured on the default
    // PDD: 1.50 against 3.52); the learned steer correction beats the constant steer.
    assert!(bc.speed_rmse_mps < 0.6 * bc.baseline_speed_rmse_mps, "BC speed RMSE {} vs constant {}", bc.speed_rmse_mps, bc.baseline_speed_rmse_mps);
    assert!(bc.steer_rmse < 0.8 * bc.baseline_steer_rmse, "BC steer RMSE {} vs constant {}", bc.steer_rmse, bc.baseline_steer_rmse);
    assert!(bc.frames > 100 && last.step == 1000);
    for s in Style::ALL {
        assert!(last.style[&s].reward > bc.style[&s].reward, "{s}: reward {} after GRPO vs {} after BC", last.style[&s].reward, bc.style[&s].reward);
    }
    let (agg, cons) = (last.style[&Style::Aggressive].speed_scale, last.style[&Style::Conservative].speed_scale);
    assert!(agg > cons + 0.05, "aggressive speed scale {agg} vs conservative {cons}");
    // After BC alone the instruction has not been trained on: the scales barely differ.
    assert!((bc.style[&Style::Aggressive].speed_scale - bc.style[&Style::Conservative].speed_scale).abs() < agg - cons);
    // After GRPO (its alignment reward is minus this distance) the chosen action is nearer
    // the driver's own than the base action alone. (After BC alone, on this tiny set, the
    // most likely cell is not always nearer in L1: measured 0.290 against 0.285.)
    assert!(last.own_action_distance < last.base_action_distance, "{} vs {}", last.own_action_distance, last.base_action_distance);
    for f in [
        "config.json",
        "normalization.json",
        "preferences.json",
        "instruction_classifier.json",
        "rewards.json",
        "splits.json",
        "artifact.json",
        "report.json",
        "profile_reference.json",
        "dmw/model.safetensors",
        "dmw/bc.safetensors",
        "dmw/metrics.json",
        "dmw/curves.svg",
    ] {
        assert!(p.out.join(f).is_file(), "{f}");
    }
    assert!(!p.out.join("dmw/optimizer.safetensors").exists());
    let (meta, leaks) = pdd::dataset::artifact::validate_artifact(&p.out).unwrap();
    assert_eq!(meta.kind, "policy");
    assert!(leaks.is_empty(), "{leaks:?}");
    let ood: Vec<String> = pdd::dataset::Splits::read(&fixture().splits).unwrap().ood_drivers;
    assert!(meta.trained_drivers.iter().all(|d| !ood.contains(d)));
}

#[test]
fn every_variant_trains_deterministically_and_resumes_exactly() {
    let mut cfg = small(&Variant::ALL);
    (cfg.bc.epochs, cfg.grpo.steps, cfg.grpo.eval_every) = (2, 60, 30);
    let a = params("pol-all-a", cfg.clone());
    let ra = policy::run_train(&a, &hidden()).unwrap();
    assert_eq!(ra.variants.iter().map(|v| v.variant).collect::<Vec<_>>(), Variant::ALL.to_vec());
    for v in &ra.variants {
        let h: serde_json::Value = serde_json::from_slice(&std::fs::read(a.out.join(v.variant.as_str()).join("metrics.json")).unwrap()).unwrap();
        let grpo = h["grpo"].as_array().unwrap().len();
        assert_eq!(grpo, if v.variant == Variant::NoProfile { 0 } else { 2 }, "{:?}", v.variant);
        assert_eq!(h["bc"].as_array().unwrap().len(), 2);
    }
    // Interrupted after 5 checkpoints (dmw's 2 BC epochs and 2 GRPO chunks, vanilla's first
    // epoch), then resumed: the same weights as the uninterrupted run.
    let mut b = params("pol-all-b", cfg);
    b.stop_after = Some(5);
    assert!(!policy::run_train(&b, &hidden()).unwrap().finished);
    assert!(!b.out.exists());
    b.stop_after = None;
    b.resume = true;
    assert!(policy::run_train(&b, &hidden()).unwrap().finished);
    for v in Variant::ALL {
        let m = |dir: &PathBuf| std::fs::read(dir.join(v.as_str()).join("model.safetensors")).unwrap();
        assert!(m(&a.out) == m(&b.out), "{} differs after resume", v.as_str());
    }
    // Every variant drives with the same base: its weights are equal across variants (GRPO
    // trains the residual only).
    let load = |v: Variant| candle_core::safetensors::load(a.out.join(v.as_str()).join("model.safetensors"), &candle_core::Device::Cpu).unwrap();
    let first = load(Variant::Dmw);
    for v in Variant::ALL {
        let w = load(v);
        for (name, t) in first.iter().filter(|(n, _)| n.starts_with("base.")) {
            let diff = (t - &w[name]).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
            assert_eq!(diff, 0.0, "{name} of {} differs from dmw's", v.as_str());
        }
    }
    // A second uninterrupted run gives the same bytes.
    let c = params("pol-all-c", a.config.clone());
    policy::run_train(&c, &hidden()).unwrap();
    assert_eq!(std::fs::read(a.out.join("dmw/model.safetensors")).unwrap(), std::fs::read(c.out.join("dmw/model.safetensors")).unwrap());
}

#[test]
fn the_route_target_clones_the_residual_towards_the_drivers_route_scales() {
    // The route target is one speed row per (driver, route) (the driver's speed over the base
    // label there), the steer column per frame: after BC the residual is nearer it on the
    // held-out routes than the identity cell, for both variants, measured around one shared
    // base. (Whether the profile brings DMW nearer than no-profile is not asserted: on this
    // 5-driver set it does not, 0.1954 against 0.1949; the demo's figures are in the README.)
    let mut cfg = small(&[Variant::Dmw, Variant::NoProfile]);
    cfg.residual_target = pdd::policy::params::ResidualTarget::Route;
    (cfg.bc.epochs, cfg.grpo.steps) = (6, 0);
    // The base cloned on the expert's demonstrations alone: a DAgger round's states follow the
    // safety layer's rules, and the base it gives left no-profile here at 0.1989 against the
    // identity's 0.1983 once the shield yielded to crossing flows (without it: 0.195 against
    // 0.292, for both variants).
    cfg.demonstrations.dagger_rounds = 0;
    let r = policy::run_train(&params("pol-route", cfg), &hidden()).unwrap();
    let held = |v: Variant| r.variants.iter().find(|x| x.variant == v).unwrap().after_bc.clone().unwrap();
    let (dmw, none) = (held(Variant::Dmw), held(Variant::NoProfile));
    for (name, h) in [("dmw", &dmw), ("no-profile", &none)] {
        assert!(h.own_action_distance < h.base_action_distance, "{name}: {} vs the identity's {}", h.own_action_distance, h.base_action_distance);
    }
    assert_eq!(dmw.base_action_distance, none.base_action_distance, "one base, one target");
}

/// DMW trained for one behaviour-cloning epoch (no GRPO, no DAgger) under `set`, and loaded.
fn profile_policy(out: &str, set: impl FnOnce(&mut PolicyConfig)) -> (TrainParams, LoadedPolicy) {
    let mut cfg = small(&[Variant::Dmw]);
    (cfg.bc.epochs, cfg.grpo.steps, cfg.demonstrations.dagger_rounds) = (1, 0, 0);
    set(&mut cfg);
    let p = params(out, cfg);
    policy::run_train(&p, &hidden()).unwrap();
    let pol = LoadedPolicy::load(&p.out, Variant::Dmw).unwrap();
    (p, pol)
}

/// The fixture's user embeddings and splits.
fn embeddings_and_splits() -> (UserEmbeddings, pdd::dataset::Splits) {
    let f = fixture();
    (pdd::dataset::embeddings::read(&f.embeddings).unwrap(), pdd::dataset::Splits::read(&f.splits).unwrap())
}

/// The first two values of the conditioning `pol` gives `driver` without an instruction.
fn profile_part(pol: &LoadedPolicy, z: &UserEmbeddings, driver: &str) -> Vec<f32> {
    use pdd::policy::context::Condition;
    pol.condition(z, &Condition { driver: driver.to_string(), instruction: None }).unwrap()[..2].to_vec()
}

#[test]
fn dmw_can_read_z_p_through_its_leading_components_standardised_over_the_training_drivers() {
    let (p, pol) = profile_policy("pol-components", |c| c.profile_components = 2);
    assert_eq!((pol.embedding_dim, pol.config.profile_components), (2, 2));
    let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(p.out.join("profile_projection.json")).unwrap()).unwrap();
    let vec = |v: &serde_json::Value| v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect::<Vec<f64>>();
    let (mean, scale) = (vec(&fit["mean"]), vec(&fit["scale"]));
    let comps: Vec<Vec<f64>> = fit["components"].as_array().unwrap().iter().map(vec).collect();
    let (z, splits) = embeddings_and_splits();
    // The conditioning's profile part is the projection of the driver's z_p, recomputed here
    // from the written fit; over the training drivers each component has mean 0 and spread 1,
    // and the axes are orthonormal.
    let profile = |d: &str| profile_part(&pol, &z, d);
    for d in splits.id_drivers.iter().chain(&splits.ood_drivers) {
        let got = profile(d);
        for c in 0..2 {
            let want = z[d].iter().zip(&mean).zip(&comps[c]).map(|((v, m), a)| (v - m) * a).sum::<f64>() / scale[c];
            assert!((f64::from(got[c]) - want).abs() < 1e-5, "{d} component {c}: {} vs {want}", got[c]);
        }
    }
    let fitted: Vec<&str> = fit["drivers"].as_array().unwrap().iter().map(|d| d.as_str().unwrap()).collect();
    assert!(fitted.len() > 2 && fitted.iter().all(|d| splits.id_drivers.iter().any(|i| i == d)), "fitted on training drivers: {fitted:?}");
    let n = fitted.len() as f64;
    for c in 0..2 {
        let xs: Vec<f64> = fitted.iter().map(|d| f64::from(profile(d)[c])).collect();
        let m = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
        assert!(m.abs() < 1e-5 && (var - 1.0).abs() < 1e-4, "component {c}: mean {m}, variance {var}");
        for k in 0..2 {
            let dot: f64 = comps[c].iter().zip(&comps[k]).map(|(a, b)| a * b).sum();
            assert!((dot - f64::from(u8::from(c == k))).abs() < 1e-9, "axes {c}, {k}: {dot}");
        }
    }
    // Without the fit the policy cannot be read as trained.
    std::fs::remove_file(p.out.join("profile_projection.json")).unwrap();
    let err = LoadedPolicy::load(&p.out, Variant::Dmw).err().expect("no policy without its projection").to_string();
    assert!(err.contains("profile_projection.json"), "{err}");
}

#[test]
fn dmw_can_read_z_p_through_a_ridge_readout_of_the_training_drivers_preferences() {
    use pdd::policy::profile::ProfileProjection;
    let (p, pol) = profile_policy("pol-readout", |c| c.profile_readout = policy::params::ProfileReadout::Preferences);
    assert_eq!(pol.embedding_dim, 2);
    let fit: ProfileProjection = serde_json::from_slice(&std::fs::read(p.out.join("profile_projection.json")).unwrap()).unwrap();
    let prefs: serde_json::Value = serde_json::from_slice(&std::fs::read(p.out.join("preferences.json")).unwrap()).unwrap();
    assert_eq!(serde_json::to_value(&fit.predicts).unwrap(), prefs["names"]);
    let (z, splits) = embeddings_and_splits();
    // The conditioning is the readout of the driver's z_p, recomputed here from the written
    // weights and intercepts, for every driver.
    let read = |d: &str| profile_part(&pol, &z, d);
    for d in splits.id_drivers.iter().chain(&splits.ood_drivers) {
        let got = read(d);
        for c in 0..2 {
            let want = z[d].iter().zip(&fit.mean).zip(&fit.components[c]).map(|((v, m), w)| (v - m) * w).sum::<f64>() + fit.offset[c];
            assert!((f64::from(got[c]) - want).abs() < 1e-5, "{d} feature {c}: {} vs {want}", got[c]);
        }
    }
    // Ridge minimises the squared error plus a penalty that is 0 at the zero weights, so on
    // the drivers it was fitted on it predicts each feature at least as well as their mean.
    let standardised =
        |d: &str, c: usize| (prefs["raw"][d][c].as_f64().unwrap() - prefs["mean"][c].as_f64().unwrap()) / prefs["std"][c].as_f64().unwrap();
    assert!(fit.drivers.len() >= 3 && fit.ridge_penalty.is_some());
    for c in 0..2 {
        let ys: Vec<f64> = fit.drivers.iter().map(|d| standardised(d, c)).collect();
        let mean = ys.iter().sum::<f64>() / ys.len() as f64;
        let sse: f64 = fit.drivers.iter().zip(&ys).map(|(d, y)| (f64::from(read(d)[c]) - y).powi(2)).sum();
        let sst: f64 = ys.iter().map(|y| (y - mean).powi(2)).sum();
        assert!(sse <= sst + 1e-6 && fit.explained[c] <= 1.0, "feature {c}: {sse} against the mean's {sst}");
    }
    std::fs::remove_file(p.out.join("profile_projection.json")).unwrap();
    let err = LoadedPolicy::load(&p.out, Variant::Dmw).err().expect("no policy without its readout").to_string();
    assert!(err.contains("profile_projection.json"), "{err}");
}

#[test]
fn the_image_input_adds_a_thumbnail_cnn_to_the_base() {
    let mut cfg = small(&[Variant::Dmw]);
    cfg.inputs = vec![policy::params::ObsInput::State, policy::params::ObsInput::Image];
    (cfg.bc.epochs, cfg.grpo.steps, cfg.grpo.eval_every) = (1, 10, 10);
    let p = params("pol-image", cfg);
    let r = policy::run_train(&p, &hidden()).unwrap();
    assert!(r.finished);
    let w = candle_core::safetensors::load(p.out.join("dmw/model.safetensors"), &candle_core::Device::Cpu).unwrap();
    assert!(w.contains_key("base.cnn.conv1.weight") && w.contains_key("residual.l2.weight"), "{:?}", w.keys().collect::<Vec<_>>());
    // The CNN's features feed the trunk: its first layer is as wide as the state features
    // and the 16 image features.
    assert_eq!(w["base.trunk1.weight"].dims(), &[64, policy::data::N_STATE + 16]);
    // In the simulator it sees the logged frame nearest along the path.
    use pdd::policy::sim_driver::PolicyDriver;
    use pdd::sim::camera::Camera;
    use pdd::sim::{simulate_with_camera, world, SimParams};
    let f = fixture();
    let pol = pdd::policy::load::LoadedPolicy::load(&p.out, Variant::Dmw).unwrap();
    assert_eq!(pol.image_size(), Some([32, 16]));
    let ds = pdd::dataset::Dataset::open(&f.dataset).unwrap();
    let splits = pdd::dataset::Splits::read(&f.splits).unwrap();
    let driver = splits.id_drivers[0].clone();
    let r = world::load(&ds, &driver, &splits.test_routes[0]).unwrap();
    let camera = Camera::for_route(&ds, &r, [32, 16]).unwrap();
    let t = pdd::sim::camera::logged_thumbnails(&ds, &r, [32, 16]).unwrap();
    assert_eq!((t.pixels.len(), t.missing), (r.frames.len() * 32 * 16 * 3, 0));
    assert!(t.frame(0).iter().any(|&b| b > 0), "a rendered frame is not black");
    // On a synthetic PDD the scene is re-rendered: from the logged pose with the logged
    // actors, it looks like the logged frame (JPEG and downscaling apart).
    let cam = &camera;
    assert!(matches!(cam, Camera::Synth(_)));
    for k in [0, r.frames.len() / 2, r.frames.len() - 1] {
        let lf = r.frames[k];
        let state = pdd::kinematics::VehicleState { pos: lf.pos, yaw_rad: lf.yaw_rad, speed_mps: lf.speed_mps };
        let img = cam.image(&r, &state, lf.s_m, k, k, lf.t_s - r.frames[0].t_s);
        let diff = img.iter().zip(t.frame(k)).map(|(a, b)| (*a as f64 - *b as f64).abs()).sum::<f64>() / img.len() as f64;
        // Measured: 3.3 to 3.4 (JPEG and downscaling apart).
        assert!(diff < 6.0, "frame {k}: re-rendered differs from the log by {diff:.1} / 255 on average");
    }
    let z = pdd::dataset::embeddings::read(&f.embeddings).unwrap();
    let cond = pol.condition(&z, &pdd::policy::context::Condition { driver, instruction: None }).unwrap();
    let mut d = PolicyDriver::new(&pol, cond.clone());
    let e = simulate_with_camera(&r, Some(&camera), &mut d, &SimParams::default(), &pdd::kinematics::VehicleParams::default());
    assert!(d.error.is_none() && e.trace.len() > 1, "{:?}", d.error);
    // The image reaches the network: a black frame gives another base speed.
    let mut state = [0.0; policy::data::N_STATE];
    state[..15].copy_from_slice(&[10.0, 0.3, 0.0, 0.0, 0.0, 0.0, 30.0, 10.0, 0.0, 10.0, 100.0, 0.0, 10.0, 0.0, 0.0]);
    state[15..].copy_from_slice(&pdd::policy::surroundings::row(10.0, 0.0, &[], None, None));
    let logged = pol.decide(&state, Pursuit::along(0.0), &cond, Some(t.frame(0))).unwrap();
    let black = pol.decide(&state, Pursuit::along(0.0), &cond, Some(&vec![0u8; 32 * 16 * 3])).unwrap();
    assert_ne!(logged.base_speed_mps, black.base_speed_mps);
    // The decision says what the residual commanded (the base's speed at the cell's scale)
    // and the safety layer's bound on it.
    let (k, _) = pdd::policy::residual::decode(logged.cell);
    assert_eq!(logged.command_mps, (k * logged.base_speed_mps).max(0.0));
    assert!(logged.bound_mps >= 0.0, "{logged:?}");
    // Without a camera frame it refuses, naming the input.
    let err = pol.decide(&state, Pursuit::along(0.0), &cond, None).unwrap_err().to_string();
    assert!(err.contains("thumbnails"), "{err}");
    // pdd policy eval gives it the logged camera too.
    let ep = pdd::policy::eval::EvalParams {
        policy: p.out.clone(),
        dataset: f.dataset.clone(),
        embeddings: Some(f.embeddings.clone()),
        out: f.dir.path().join("eval-image"),
        force: true,
        config: pdd::policy::eval::EvalConfig {
            drivers: vec![splits.id_drivers[0].clone()],
            styles: vec![Style::Aggressive],
            human_replay: false,
            ..Default::default()
        },
        ..Default::default()
    };
    let r = pdd::policy::eval::run(&ep, &hidden()).unwrap();
    let names: Vec<&str> = r.sources.iter().map(|s| s.source.as_str()).collect();
    assert_eq!(names, ["expert", "own-model", "base", "dmw/none", "dmw/aggressive"]);
    // Its roll-out datasets record where their sources are once EVAL.partial is renamed.
    let rollouts = pdd::policy::eval::rollout_datasets(&ep.out).unwrap();
    assert!(!rollouts.is_empty());
    for n in rollouts {
        let m = pdd::dataset::Dataset::open(&n.dataset).unwrap().manifest;
        assert!(m.source_root.starts_with(&*ep.out.canonicalize().unwrap().to_string_lossy()), "{}", m.source_root);
        assert!(!m.source_root.contains(".partial") && m.source_root_relative.as_deref() == Some("../raw"), "{m:?}");
    }
    assert_eq!(r.sources.iter().map(|s| s.episodes).collect::<Vec<_>>(), [splits.test_routes.len(); 5]);
}

#[test]
fn a_trained_policy_drives_the_simulator_from_the_features_it_learned_on() {
    use pdd::policy::context::Condition;
    use pdd::policy::sim_driver::{state_of, PolicyDriver};
    use pdd::sim::{simulate, world, SimParams};
    let f = fixture();
    let mut cfg = small(&[Variant::Dmw]);
    (cfg.bc.epochs, cfg.grpo.steps, cfg.grpo.eval_every) = (2, 200, 100);
    let p = params("pol-sim", cfg);
    policy::run_train(&p, &hidden()).unwrap();
    let pol = LoadedPolicy::load(&p.out, Variant::Dmw).unwrap();
    assert_eq!(pol.embedding_dim, 16);
    let ds = pdd::dataset::Dataset::open(&f.dataset).unwrap();
    let splits = pdd::dataset::Splits::read(&f.splits).unwrap();
    // A junction route of the test split (no obstacle to pass on the way).
    let (driver, route) = (splits.id_drivers[0].clone(), splits.test_routes_by_type["traffic_sign"][0].clone());
    let r = world::load(&ds, &driver, &route).unwrap();
    // At the first frame the simulated ego stands where the log does: the features the
    // driver builds equal the dataset's (accelerations and yaw rate start at 0; the front
    // vehicle comes from the replayed boxes).
    let frames = policy::data::load(&ds, std::slice::from_ref(&driver), None, policy::data::BaseLabel::Plan, 1.0).unwrap();
    let i0 = (0..frames.len()).find(|&i| frames.routes[frames.route_of[i]].route == route).unwrap();
    let n = policy::data::N_STATE;
    let logged = &frames.raw_state[i0 * n..(i0 + 1) * n];
    let (sp, veh) = (SimParams::default(), pdd::kinematics::VehicleParams::default());
    let runner = pdd::sim::Runner::replay(&r, &sp, &veh);
    let obs = runner.observation().unwrap();
    let built = state_of(&obs, &mut Default::default());
    // The target point is taken on the logged path rather than the route: centimetres apart.
    for (j, tol) in [(0, 1e-3), (1, 1e-3), (2, 1e-3), (6, 1e-3), (7, 0.05), (8, 0.05), (9, 1e-3), (14, 1e-3)] {
        assert!((built[j] - logged[j] as f64).abs() < tol || (built[j].is_nan() && logged[j].is_nan()), "feature {j}: {} vs {}", built[j], logged[j]);
    }
    // The surroundings: the same actors in the same slots at the same places (the replayed
    // boxes are the logged ones), the same signals (the simulator measures to the stop
    // line's point on the logged path, the log to the line's own point: within a metre).
    let names = policy::data::state_names();
    for j in 15..policy::data::N_STATE {
        let (b, l) = (built[j], logged[j] as f64);
        let tol = if names[j].ends_with("distance_m") {
            1.0
        } else if names[j].ends_with("_m") {
            0.05
        } else if names[j].contains("rel_vel") {
            0.5
        } else {
            1e-6
        };
        assert!((b - l).abs() <= tol, "{}: {b} built vs {l} logged", names[j]);
    }
    let z = pdd::dataset::embeddings::read(&f.embeddings).unwrap();
    let cond_of = |style: Option<Style>| {
        let instruction = style.and_then(|s| pdd::instructions::InstructionSet::builtin().of(&r.scenario, s).first().map(|i| (s, i.text.clone())));
        pol.condition(&z, &Condition { driver: driver.clone(), instruction }).unwrap()
    };
    profile_guidance_extrapolates_from_the_training_drivers_mean_profile(&p.out, &frames, &z, &splits);
    let mut singles = Vec::new();
    let mut run = |style: Option<Style>| {
        let mut d = PolicyDriver::new(&pol, cond_of(style));
        let e = simulate(&r, &mut d, &SimParams::default(), &pdd::kinematics::VehicleParams::default());
        assert!(d.error.is_none(), "{:?}", d.error);
        assert_eq!(d.cells.len() + 1, e.trace.len());
        singles.push((e.clone(), d.cells.clone()));
        e
    };
    let e = run(None);
    assert!(e.sim_time_s >= 5.0, "{:?} after {} s at {:.2} of the route", e.end, e.sim_time_s, e.route_completion);
    // The safety layer (on by default) only ever lowers the commanded speed: without it the
    // same policy on the same route runs at least as many lights and stop signs, and is
    // never slower where both drove.
    let mut bare = LoadedPolicy::load(&p.out, Variant::Dmw).unwrap();
    assert!(pol.shield.is_some());
    bare.shield = None;
    let mut d = PolicyDriver::new(&bare, cond_of(None));
    let e_bare = simulate(&r, &mut d, &SimParams::default(), &pdd::kinematics::VehicleParams::default());
    let signals = |e: &pdd::sim::Episode| {
        e.infractions
            .iter()
            .filter(|i| matches!(i.kind, pdd::sim::score::InfractionKind::RedLight | pdd::sim::score::InfractionKind::StopSign))
            .count()
    };
    assert!(signals(&e) <= signals(&e_bare), "{} signal infractions with the shield, {} without", signals(&e), signals(&e_bare));
    let first_speed_frames = e.trace.iter().zip(&e_bare.trace).take_while(|(a, b)| (a.speed_mps - b.speed_mps).abs() < 1e-9).count();
    if let (Some(a), Some(b)) = (e.trace.get(first_speed_frames), e_bare.trace.get(first_speed_frames)) {
        assert!(a.speed_mps < b.speed_mps, "where they part the shielded ego is the slower: {} vs {}", a.speed_mps, b.speed_mps);
    }
    // The instruction reaches the wheel: over the frames both episodes drove, the aggressive
    // one is faster.
    let (agg, cons) = (run(Some(Style::Aggressive)), run(Some(Style::Conservative)));
    let n = agg.trace.len().min(cons.trace.len());
    let mean = |e: &pdd::sim::Episode| e.trace[..n].iter().map(|r| r.speed_mps).sum::<f64>() / n as f64;
    assert!(mean(&agg) > mean(&cons), "aggressive {} vs conservative {} m/s over {n} frames", mean(&agg), mean(&cons));
    // Batched in lock step (one network call per frame for all three), each episode makes
    // the decisions it makes alone.
    let job = |cond: Vec<f32>| pdd::policy::sim_driver::Job {
        world: pdd::sim::WorldRoute::Replay { route: &r, camera: None },
        driver: r.driver.clone(),
        cond,
    };
    let jobs = vec![job(cond_of(None)), job(cond_of(Some(Style::Aggressive))), job(cond_of(Some(Style::Conservative)))];
    let batched = pdd::policy::sim_driver::drive_many(&pol, &jobs, &SimParams::default(), &pdd::kinematics::VehicleParams::default()).unwrap();
    for ((e1, c1), (e2, c2)) in singles.iter().zip(&batched) {
        assert_eq!(c1, c2);
        assert_eq!((e1.end, e1.trace.len()), (e2.end, e2.trace.len()));
        assert!(e1.trace.iter().zip(&e2.trace).all(|(a, b)| (a.x_m - b.x_m).abs() < 1e-6 && (a.speed_mps - b.speed_mps).abs() < 1e-6));
    }
    // A merge in the synthetic world (R10): the ego's lane ends where the route goes on a
    // lane to the left, beside a slow flow. Whatever the tiny policy commands, the safety
    // layer keeps it from driving on in the ended lane: no part of the route is driven
    // outside its lanes. Without the lane end in the observation the same policy drives on.
    let source = pdd::sim::synthetic::SyntheticSource::of(&ds).unwrap().expect("a synthetic PDD");
    let merge = source.route("R10").unwrap();
    let outside = |e: &pdd::sim::Episode| e.infractions.iter().any(|i| i.kind == pdd::sim::score::InfractionKind::OutsideRouteLanes);
    let world = pdd::sim::WorldRoute::Synthetic { route: &merge, log: None, camera: None };
    let mut d = PolicyDriver::new(&pol, cond_of(None));
    let e = pdd::sim::run_episode(world.scene(&sp), &driver, &mut d, &sp, &veh);
    assert!(d.error.is_none(), "{:?}", d.error);
    assert!(!outside(&e), "{:?} at {:.2} of R10: {:?}", e.end, e.route_completion, e.infractions);
    let mut blind = BlindToLaneEnds(PolicyDriver::new(&pol, cond_of(None)));
    let e_blind = pdd::sim::run_episode(world.scene(&sp), &driver, &mut blind, &sp, &veh);
    assert!(outside(&e_blind), "without the lane end: {:?} at {:.2}, {:?}", e_blind.end, e_blind.route_completion, e_blind.infractions);
}

/// A policy driver that does not read the observation's lane end (as on recorded data).
struct BlindToLaneEnds<'a>(pdd::policy::sim_driver::PolicyDriver<'a>);

impl pdd::sim::Driver for BlindToLaneEnds<'_> {
    fn act(&mut self, o: &pdd::sim::Observation<'_>) -> pdd::kinematics::Pedals {
        let mut o = *o;
        o.situation.lane_end_m = f64::NAN;
        self.0.act(&o)
    }
}

/// Profile guidance: the logits decoded at weight w are l_ref + w·(l − l_ref), l_ref
/// conditioned on the mean z_p of the training drivers (recomputed here from the embeddings
/// and the split); at w = 0 the driver no longer matters.
fn profile_guidance_extrapolates_from_the_training_drivers_mean_profile(
    dir: &std::path::Path,
    frames: &policy::data::Frames,
    z: &std::collections::BTreeMap<String, Vec<f64>>,
    splits: &pdd::dataset::Splits,
) {
    use pdd::policy::context::Condition;
    let n = policy::data::N_STATE;
    let states: Vec<[f64; policy::data::N_STATE]> =
        (0..frames.len()).step_by(7).take(40).map(|i| std::array::from_fn(|j| frames.raw_state[i * n + j] as f64)).collect();
    let at = |w: f64| {
        let mut p = LoadedPolicy::load(dir, Variant::Dmw).unwrap();
        p.config.profile_guidance = w;
        p
    };
    let plain = at(1.0);
    let rows = |driver: &str| {
        let c = plain.condition(z, &Condition { driver: driver.to_string(), instruction: None }).unwrap();
        states.iter().flat_map(|_| c.clone()).collect::<Vec<f32>>()
    };
    let (a, b) = (&splits.id_drivers[0], &splits.id_drivers[1]);
    let dim = plain.embedding_dim;
    let mut mean = vec![0.0f64; dim];
    for d in &splits.id_drivers {
        mean.iter_mut().zip(&z[d]).for_each(|(m, x)| *m += x / splits.id_drivers.len() as f64);
    }
    let mut reference = rows(a);
    reference.chunks_mut(dim + 3).for_each(|r| r[..dim].iter_mut().zip(&mean).for_each(|(x, m)| *x = *m as f32));
    let l_ref = plain.residual_logits(&states, &reference, None).unwrap();
    let l_a = plain.residual_logits(&states, &rows(a), None).unwrap();
    let gap = |x: &[Vec<f32>], y: &[Vec<f32>]| x.iter().flatten().zip(y.iter().flatten()).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
    assert!(gap(&l_a, &l_ref) > 1e-3, "the profile moves the logits");
    let none = at(0.0);
    let (a0, b0) = (none.residual_logits(&states, &rows(a), None).unwrap(), none.residual_logits(&states, &rows(b), None).unwrap());
    assert!(gap(&a0, &b0) < 1e-5 && gap(&a0, &l_ref) < 1e-4, "w = 0: the reference for every driver ({}, {})", gap(&a0, &b0), gap(&a0, &l_ref));
    let expected: Vec<Vec<f32>> = l_ref.iter().zip(&l_a).map(|(r, l)| r.iter().zip(l).map(|(r, l)| r + 2.5 * (l - r)).collect()).collect();
    assert!(gap(&at(2.5).residual_logits(&states, &rows(a), None).unwrap(), &expected) < 1e-3);
}

#[test]
fn policy_eval_rolls_out_converts_and_scores_every_variant_driver_and_style() {
    use pdd::align::{self, AlignParams};
    use pdd::cluster::{self, ClusterParams};
    use pdd::policy::eval::{self, EvalParams};
    let f = fixture();
    let d = |s: &str| f.dir.path().join(s);
    let mut cfg = small(&[Variant::Dmw, Variant::NoProfile, Variant::PrefVector]);
    (cfg.bc.epochs, cfg.grpo.steps, cfg.grpo.eval_every) = (2, 200, 100);
    let p = params("pol-eval", cfg);
    policy::run_train(&p, &hidden()).unwrap();
    cluster::run(
        &ClusterParams {
            dataset: f.dataset.clone(),
            splits: f.splits.clone(),
            out: d("eval-clusters"),
            config: pdd::cluster::ClusterConfig { k: Some(2), ..Default::default() },
            ..ClusterParams::default()
        },
        &hidden(),
    )
    .unwrap();
    let splits = pdd::dataset::Splits::read(&f.splits).unwrap();
    let drivers = vec![splits.id_drivers[0].clone(), splits.ood_drivers[0].clone()];
    let ep = EvalParams {
        policy: p.out.clone(),
        dataset: f.dataset.clone(),
        embeddings: Some(f.embeddings.clone()),
        clusters: Some(d("eval-clusters")),
        out: d("eval"),
        force: true,
        config: pdd::policy::eval::EvalConfig {
            drivers: drivers.clone(),
            styles: vec![Style::Aggressive, Style::Conservative],
            keep_raw: true,
            ..Default::default()
        },
        ..EvalParams::default()
    };
    let r = eval::run(&ep, &hidden()).unwrap();
    let names: Vec<&str> = r.sources.iter().map(|s| s.source.as_str()).collect();
    assert_eq!(
        names,
        ["human-replay", "expert", "own-model", "base", "dmw/none", "dmw/aggressive", "dmw/conservative", "no-profile/none", "pref-vector/none"]
    );
    assert_eq!(r.world, pdd::sim::WorldKind::Synthetic);
    let n_routes = splits.test_routes.len();
    assert!(r.missing.is_empty(), "{:?}", r.missing);
    assert_eq!(r.ood_drivers, [splits.ood_drivers[0].clone()]);
    assert!(r.sources.iter().all(|s| s.episodes == 2 * n_routes && s.convert_diagnostics == 0), "{:?}", r.sources);

    // Every episode is a line of episodes.jsonl; Table 2's DS and SR are their means.
    let lines: Vec<serde_json::Value> =
        std::fs::read_to_string(d("eval/episodes.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 9 * 2 * n_routes);
    assert!(lines.iter().all(|l| l["world"] == "synthetic"));
    // Each driver's own model drives its logged episode again, and the logged controls
    // replayed in the same world nearly so (they are logged to 4 decimals): the same ends.
    let end_of = |src: &str| -> std::collections::BTreeMap<(String, String), String> {
        lines.iter().filter(|l| l["source"] == src).map(|l| ((l["driver_id"].to_string(), l["route_id"].to_string()), l["end"].to_string())).collect()
    };
    let (own, human) = (end_of("own-model"), end_of("human-replay"));
    let same = own.iter().filter(|(k, v)| human.get(*k) == Some(v)).count();
    assert!(same as f64 >= 0.9 * own.len() as f64, "{same} of {} episodes end alike", own.len());
    for row in &r.tables.table2 {
        let mine: Vec<&serde_json::Value> = lines.iter().filter(|l| l["source"] == row.source.as_str()).collect();
        let ds = 100.0 * mine.iter().map(|l| l["driving_score"].as_f64().unwrap()).sum::<f64>() / mine.len() as f64;
        let sr = 100.0 * mine.iter().filter(|l| l["success"].as_bool().unwrap()).count() as f64 / mine.len() as f64;
        assert!(
            (row.summary.driving_score.unwrap() - ds).abs() < 1e-9 && (row.summary.success_rate_pct.unwrap() - sr).abs() < 1e-9,
            "{}",
            row.source
        );
        // Speed: the mean over routes of each converted roll-out's mean speed.
        let mut per_route = Vec::new();
        for l in &mine {
            let part = d(&format!(
                "eval/rollouts/{}/dataset/frames/driver_id={}/route_id={}/part-0.parquet",
                row.source,
                l["driver_id"].as_str().unwrap(),
                l["route_id"].as_str().unwrap()
            ));
            let v: Vec<f64> = common::f64s(&common::read_parquet(&part), "speed_mps").into_iter().flatten().collect();
            per_route.push(v.iter().sum::<f64>() / v.len() as f64);
        }
        let speed = per_route.iter().sum::<f64>() / per_route.len() as f64;
        assert!(
            (row.summary.metrics["speed_mps"].unwrap() - speed).abs() < 1e-6,
            "{}: {:?} vs {speed}",
            row.source,
            row.summary.metrics["speed_mps"]
        );
    }
    // The aggressive instruction drives faster than the conservative one.
    let speed = |src: &str| r.tables.table2.iter().find(|t| t.source == src).unwrap().summary.metrics["speed_mps"].unwrap();
    assert!(speed("dmw/aggressive") > speed("dmw/conservative"), "{} vs {}", speed("dmw/aggressive"), speed("dmw/conservative"));

    // The raw roll-outs carry their tags; the instruction is the instruction set's.
    let (d0, r0) = (&drivers[0], &splits.test_routes[0]);
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d(&format!("eval/rollouts/dmw/aggressive/raw/routes/{d0}/{r0}/route.json"))).unwrap()).unwrap();
    assert_eq!((meta["driver_id"].as_str(), meta["has_images"].as_bool()), (Some(d0.as_str()), Some(false)));
    let tag = &meta["rollout"];
    assert_eq!(
        (tag["variant"].as_str(), tag["style"].as_str(), tag["conditioning_driver"].as_str()),
        (Some("dmw"), Some("aggressive"), Some(d0.as_str()))
    );
    let scenario = meta["scenario"].as_str().unwrap();
    assert_eq!(tag["instruction"].as_str(), Some(pdd::instructions::InstructionSet::builtin().of(scenario, Style::Aggressive)[0].text.as_str()));

    // The human replay through simulate -> raw -> convert lands where the logs do (the
    // simulator's front-vehicle rule follows the logged path, the logger's the lanes: a
    // route's headway can differ, so agreement, not identity).
    let logs = align::run(
        &AlignParams {
            clusters: d("eval-clusters"),
            dataset: Some(f.dataset.clone()),
            scored: eval::rollout_datasets(&d("eval")).unwrap(),
            out: d("eval-align"),
            force: true,
            ..AlignParams::default()
        },
        &hidden(),
    )
    .unwrap();
    let clusters = pdd::cluster::Clusters::read(&d("eval-clusters")).unwrap();
    let replay = pdd::dataset::Dataset::open(&d("eval/rollouts/human-replay/dataset")).unwrap();
    let no_flags = |_: &str, _: &str| false;
    let (_, replayed) = align::score_dataset(&replay, "replay", &clusters.views(), &splits, None, &no_flags).unwrap().swap_remove(0);
    let logged: std::collections::BTreeMap<(String, String), usize> =
        logs.rollouts["human logs"].iter().map(|a| ((a.driver_id.clone(), a.route_id.clone()), a.assigned_cluster)).collect();
    let agree = replayed.iter().filter(|a| logged.get(&(a.driver_id.clone(), a.route_id.clone())) == Some(&a.assigned_cluster)).count();
    assert_eq!(replayed.len(), 2 * n_routes);
    assert!(agree as f64 >= 0.75 * replayed.len() as f64, "{agree} of {} replayed routes in the logs' cluster", replayed.len());
    let t3 = r.tables.table3.as_ref().unwrap();
    assert_eq!(t3.columns, ["human-replay", "expert", "own-model", "base", "dmw/none", "no-profile/none", "pref-vector/none"]);
    // align-score reads the evaluation's roll-outs and gives the same scores.
    let dmw = logs.sources.iter().find(|s| s.source == "dmw").unwrap();
    assert_eq!(dmw.id.score, t3.id_mean["dmw/none"]);
    assert_eq!(logs.sources.len(), 4);
    // The summaries: the chosen k first, every scored source, then the two references; the
    // evaluation's and align-score's agree on a source they both score.
    let (at, logs_at) = (&r.tables.alignment[0], &logs.at_k[0]);
    assert_eq!((at.k, logs_at.k), (clusters.k, clusters.k));
    assert_eq!(r.tables.alignment.len(), clusters.views().len());
    let names: Vec<&str> = at.rows.iter().map(|a| a.source.as_str()).collect();
    assert_eq!(names[..7], ["human-replay", "expert", "own-model", "base", "dmw/none", "no-profile/none", "pref-vector/none"]);
    assert!(names.iter().any(|n| n.starts_with("best constant (")), "{names:?}");
    let dmw_row = at.rows.iter().find(|a| a.source == "dmw/none").unwrap();
    assert_eq!(dmw_row.balanced_id, logs_at.rows.iter().find(|a| a.source == "dmw").unwrap().balanced_id);
    // Collisions are flagged as the episodes ended.
    let collided = r.tables.table2.iter().find(|t| t.source == "dmw/none").unwrap().summary.collisions;
    assert_eq!(dmw_row.collided, collided);

    // The same inputs give the same outputs.
    let again = eval::run(
        &EvalParams { out: d("eval2"), config: pdd::policy::eval::EvalConfig { keep_raw: false, ..ep.config.clone() }, ..ep.clone() },
        &hidden(),
    )
    .unwrap();
    for file in ["eval.json", "eval.md", "eval.html", "episodes.jsonl", "plots/speed_profiles.svg", "plots/alignment_by_driver.svg"] {
        assert_eq!(std::fs::read(d("eval").join(file)).unwrap(), std::fs::read(d("eval2").join(file)).unwrap(), "{file}");
    }
    assert!(!d("eval2/rollouts/dmw/none/raw").exists() && d("eval2/rollouts/dmw/none/dataset/manifest.json").is_file());
    assert_eq!(again.tables, r.tables);

    let studies = study_of_the_evaluation(&d("eval"), &drivers, n_routes);
    // The studies' ratings fill the Ratings columns of the evaluation's tables, marked simulated.
    let rated = eval::run(&EvalParams { out: d("eval-rated"), ratings: studies.to_vec(), ..ep.clone() }, &hidden()).unwrap();
    assert_eq!(rated.tables, r.tables, "the ratings change no number of the evaluation");
    let md = std::fs::read_to_string(d("eval-rated/eval.md")).unwrap();
    let ratings = pdd::dataset::ratings::Ratings::read(&studies[0]).unwrap();
    let hr = ratings.of("alignment", "human-replay").unwrap();
    assert!(md.contains("Ratings (SIMULATED)") && md.contains("SIMULATED by `pdd study simulate`"), "{md}");
    let row = md.lines().find(|l| l.starts_with("| Human (logged controls) | none |")).unwrap_or_else(|| panic!("{md}"));
    assert!(row.ends_with(&format!("| {:.1} (n {}) |", hr.mean, hr.n)), "{row}");
    let instructed = pdd::dataset::ratings::Ratings::read(&studies[1]).unwrap();
    let aggressive = instructed.criteria[0].by_style.iter().find(|g| g.method == "dmw" && g.style.as_deref() == Some("aggressive")).unwrap();
    let row = md.lines().find(|l| l.starts_with("| DMW | aggressive |")).unwrap_or_else(|| panic!("{md}"));
    assert!(row.ends_with(&format!("| {:.1} (n {}) |", aggressive.mean, aggressive.n)), "{row}");

    // Folds: the same split twice holds its drivers out twice, refused; a second fold that
    // held out another driver (written as its evaluation would be) merges into one score per
    // driver, taken from the fold that held it out.
    use pdd::policy::eval::folds::{self, FoldsParams};
    let fp = |evals: Vec<std::path::PathBuf>| FoldsParams { evals, out: d("folds"), force: true };
    let e = folds::run(&fp(vec![d("eval"), d("eval2")])).unwrap_err().to_string();
    assert!(e.contains("out of distribution in both"), "{e}");
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(d("eval/eval.json")).unwrap()).unwrap();
    let (old_ood, new_ood) = (r.ood_drivers.clone(), splits.id_drivers[0].clone());
    v["ood_drivers"] = serde_json::json!([new_ood]);
    for src in v["sources"].as_array_mut().unwrap() {
        if src["alignment"].is_null() {
            continue;
        }
        for dr in src["alignment"]["drivers"].as_array_mut().unwrap() {
            let id = dr["driver_id"].as_str().unwrap().to_string();
            dr["split"] = serde_json::json!(if id == new_ood { "ood" } else { "id" });
            dr["score"] = serde_json::json!(if id == new_ood { 0.25 } else { 1.0 });
        }
        src["alignment"]["id"]["score"] = serde_json::json!(1.0);
    }
    std::fs::create_dir_all(d("fold-b")).unwrap();
    std::fs::write(d("fold-b/eval.json"), serde_json::to_vec(&v).unwrap()).unwrap();
    let merged = folds::run(&fp(vec![d("eval"), d("fold-b")])).unwrap();
    let dmw_fold = merged.sources.iter().find(|s| s.source == "dmw/none").unwrap();
    let a = r.sources.iter().find(|s| s.source == "dmw/none").unwrap().alignment.as_ref().unwrap();
    let held: Vec<f64> = a.drivers.iter().filter(|x| old_ood.contains(&x.driver_id)).map(|x| x.score).collect();
    assert_eq!(dmw_fold.ood_drivers, held.len() + 1);
    let want = (held.iter().sum::<f64>() + 0.25) / (held.len() + 1) as f64;
    assert!((dmw_fold.ood.unwrap() - want).abs() < 1e-12, "{:?} vs {want}", dmw_fold.ood);
    assert!((dmw_fold.id.unwrap() - (a.id.score.unwrap() + 1.0) / 2.0).abs() < 1e-12);
    assert!(d("folds/folds.md").is_file());
}

/// `pdd study` on an evaluation: the alignment design (the human replay, dmw and another
/// driver's log) and the instruction design (dmw under the evaluated styles), answered by the
/// simulated panel.
fn study_of_the_evaluation(eval_dir: &std::path::Path, drivers: &[String], n_routes: usize) -> [std::path::PathBuf; 2] {
    use pdd::study::design::{Assignment, Key};
    use pdd::study::{self, ClipConfig, ClipsParams, Design, ScoreParams, SimulateParams, StudyConfig};
    let clip = ClipConfig { fps: 2, max_seconds: 5.0, width_px: 64, view_height_px: 64, strip_height_px: 40, px_per_m: 2.0, ..ClipConfig::default() };
    let config = StudyConfig { evaluators: 5, raters_per_trial: 3, secret: "s".into(), clip, ..StudyConfig::default() };
    let dir = eval_dir.with_file_name("study-alignment");
    let c = StudyConfig { methods: vec!["human-replay".into(), "dmw".into(), "other-driver".into()], ..config.clone() };
    let p = ClipsParams { input: eval_dir.to_path_buf(), out: dir.clone(), config: c, base_dir: ".".into(), force: true };
    let r = study::run_clips(&p, &hidden()).unwrap();
    assert_eq!((r.trials, r.drivers, r.routes), (drivers.len() * n_routes, drivers.len(), n_routes), "{:?}", r.skipped);
    let key: Key = serde_json::from_slice(&std::fs::read(dir.join("key.json")).unwrap()).unwrap();
    let dmw = key.clips.iter().find(|c| c.method.as_deref() == Some("dmw")).unwrap();
    assert!(dmw.dataset.ends_with("rollouts/dmw/none/dataset"), "{}", dmw.dataset);
    study::simulate::run(&SimulateParams::new(dir.clone())).unwrap();
    let ratings = study::score::run(&ScoreParams { study: dir.clone(), answers: vec![] }).unwrap();
    let mean = |m: &str| ratings.of("alignment", m).unwrap().mean;
    assert!(mean("human-replay") > mean("other-driver"), "human replay {} vs another driver {}", mean("human-replay"), mean("other-driver"));

    let alignment = dir.clone();
    let dir = eval_dir.with_file_name("study-instruction");
    let c = StudyConfig { design: Design::Instruction, styles: vec![Style::Aggressive, Style::Conservative], ..config };
    let p = ClipsParams { input: eval_dir.to_path_buf(), out: dir.clone(), config: c, base_dir: ".".into(), force: true };
    let r = study::run_clips(&p, &hidden()).unwrap();
    assert_eq!((r.methods.clone(), r.trials), (vec!["dmw".to_string()], drivers.len() * n_routes));
    let plan: Assignment = serde_json::from_slice(&std::fs::read(dir.join("assignment.json")).unwrap()).unwrap();
    let shown: Vec<Option<String>> = plan.evaluators[0].trials[0].clips.iter().map(|c| c.instruction.clone()).collect();
    assert!(shown.contains(&Some("aggressive".into())) && shown.contains(&Some("conservative".into())), "{shown:?}");
    let s = study::simulate::run(&SimulateParams::new(dir.clone())).unwrap();
    assert_eq!(s.answers, r.trials * 3 * 2 * 3, "3 raters, 2 clips, 3 criteria");
    let ratings = study::score::run(&ScoreParams { study: dir.clone(), answers: vec![] }).unwrap();
    assert_eq!(ratings.criteria.iter().map(|c| c.criterion.as_str()).collect::<Vec<_>>(), ["instruction", "efficiency", "safety"]);
    let instruction = &ratings.criteria[0];
    assert_eq!(instruction.by_style.len(), 2);
    // The aggressive instruction drives faster than the conservative one (asserted above), so
    // the panel finds the instructions followed.
    assert!(instruction.methods[0].mean > 5.0, "{:?}", instruction.methods);
    [alignment, dir]
}

#[test]
fn the_observer_sees_in_world_frames_what_the_simulator_sees() {
    use pdd::policy::observer::{Observer, WorldFrame};
    use pdd::policy::sim_driver::{observation_of, Memory};
    use pdd::sim::{world, Runner, SimParams};
    let f = fixture();
    let ds = pdd::dataset::Dataset::open(&f.dataset).unwrap();
    let (sp, veh) = (SimParams::default(), pdd::kinematics::VehicleParams::default());
    let (mut frames, mut lights, mut stops, mut fronts) = (0, 0, 0, 0);
    let keys = ds.route_keys().unwrap();
    for (driver, route) in keys.iter().filter(|k| k.0 == keys[0].0).cloned() {
        let r = world::load(&ds, &driver, &route).unwrap();
        let points: Vec<[f64; 2]> = r.frames.iter().map(|f| f.pos).collect();
        let mut observer = Observer::new(&points);
        let mut memory = Memory::default();
        let mut runner = Runner::replay(&r, &sp, &veh);
        // The logged controls, then a slower drive (so the simulated ego leaves the log's places).
        while let Some(o) = runner.observation() {
            let seen = observation_of(&o, &mut memory);
            let rebuilt = observer.observe(&WorldFrame::of(&o));
            // Equal but for the stop lines' round trip through the path (1e-8 m).
            let (a, b) = (seen.state(), rebuilt.state());
            for j in 0..a.len() {
                assert!(
                    (a[j] - b[j]).abs() <= 1e-6 || (a[j].is_nan() && b[j].is_nan()),
                    "{driver}/{route} step {}: feature {j}: {} vs {}",
                    o.step,
                    a[j],
                    b[j]
                );
            }
            assert_eq!(seen.light.map(|l| l.state), rebuilt.light.map(|l| l.state));
            // The hold points (the safety layer's lane held) alike.
            for (p, q) in [(seen.hold_point, rebuilt.hold_point), (seen.hold_point_next, rebuilt.hold_point_next)] {
                assert!(p.iter().all(|v| v.is_finite()), "{driver}/{route} step {}: hold point {p:?}", o.step);
                assert!((p[0] - q[0]).abs() <= 1e-6 && (p[1] - q[1]).abs() <= 1e-6, "{driver}/{route} step {}: {p:?} vs {q:?}", o.step);
            }
            (frames, lights, stops, fronts) = (
                frames + 1,
                lights + usize::from(seen.light.is_some()),
                stops + usize::from(seen.stop_sign_m.is_some()),
                fronts + usize::from(seen.front_vehicle.is_some()),
            );
            let mut pedals = o.scene.logged_pedals(o.step).unwrap_or_default();
            pedals.throttle *= 0.8;
            runner.advance(pedals);
        }
    }
    // The check covered every part of the observation.
    assert!(
        frames > 200 && lights > 0 && stops > 0 && fronts > 0,
        "{frames} frames, {lights} with a light, {stops} with a stop sign, {fronts} with a front vehicle"
    );
}
