//! The encoders on a small synthetic PDD: retrieval above chance, determinism and exact
//! resume, save/load, AAP masking through the whole profile encoder, gradients into both
//! encoders, and the pretrained-BERT loader on a tiny random BERT written here.

mod common;

use common::{hidden, make_raw, read_parquet, strs};
use pdd::convert::{self, params::ImageMode, ConvertParams};
use pdd::encoders::model::{Model, TextSource, Windows};
use pdd::encoders::{self, tokenizer, EmbedParams, EncoderConfig, Input, Pooling, TrainParams};
use pdd::split::{self, SplitParams};
use std::path::PathBuf;
use std::sync::OnceLock;

struct Fixture {
    dir: tempfile::TempDir,
    dataset: PathBuf,
    splits: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let raw = make_raw(dir.path(), 6);
        let dataset = dir.path().join("ds");
        let config = pdd::convert::ConvertConfig { images: ImageMode::Thumbnails, ..Default::default() };
        let cp = ConvertParams { raw, out: dataset.clone(), config, ..ConvertParams::default() };
        convert::run(&cp, &hidden()).unwrap();
        let splits = dir.path().join("splits.json");
        let config = pdd::split::SplitConfig { ood: 1, ..Default::default() };
        split::run(&SplitParams { dataset: dataset.clone(), out: splits.clone(), config, ..SplitParams::default() }, &hidden()).unwrap();
        Fixture { dir, dataset, splits }
    })
}

/// A small, fast configuration.
fn small() -> EncoderConfig {
    let mut c = EncoderConfig::default();
    (c.text.d_model, c.text.layers, c.text.heads, c.text.ff, c.text.vocab_size) = (32, 1, 2, 64, 400);
    (c.route.d_model, c.route.layers, c.route.heads, c.route.ff) = (32, 1, 2, 64);
    (c.route.window, c.route.stride, c.route.eval_stride) = (6, 2, 3);
    c.embedding_dim = 32;
    (c.train.lr, c.train.warmup_steps, c.train.batch_size, c.train.epochs) = (2e-3, 10, 32, 6);
    c
}

fn params(out: &str, cfg: EncoderConfig) -> TrainParams {
    let f = fixture();
    TrainParams {
        dataset: f.dataset.clone(),
        out: f.dir.path().join(out),
        config: cfg,
        splits: Some(f.splits.clone()),
        resume: false,
        stop_after: None,
        force: true,
        source_root: None,
        composed_kernels: false,
    }
}

fn train(p: &TrainParams) -> encoders::TrainReport {
    encoders::run_train(p, &hidden(), &mut |_| {}).unwrap()
}

#[test]
fn retrieval_beats_chance_and_training_is_deterministic_and_resumable() {
    let a = params("enc-a", small());
    let ra = train(&a);
    assert!(ra.finished && ra.history.len() == 6);
    let last = ra.history.last().unwrap();
    let h = last.heldout.as_ref().unwrap();
    assert_eq!((h.candidates, h.chance_top1), (5, 0.2));
    // About 1000 held-out windows and 60 routes: chance +0.07 is over 5 standard errors (window),
    // chance +0.15 about 3 (route).
    assert!(h.top1 > h.chance_top1 + 0.07, "held-out top-1 {} vs chance {}", h.top1, h.chance_top1);
    assert!(h.route_top1 > h.chance_top1 + 0.15, "held-out route top-1 {} vs chance {}", h.route_top1, h.chance_top1);
    assert!(
        last.train_info_nce < ra.history[0].train_info_nce,
        "training loss did not fall: {:?}",
        ra.history.iter().map(|m| m.train_info_nce).collect::<Vec<_>>()
    );
    let o = last.ood.as_ref().unwrap();
    assert_eq!((o.candidates, o.chance_top1), (1, 1.0));
    for f in [
        "config.json",
        "tokenizer.json",
        "normalization.json",
        "model.safetensors",
        "metrics.json",
        "metrics.csv",
        "loss.svg",
        "splits.json",
        "artifact.json",
    ] {
        assert!(a.out.join(f).is_file(), "{f}");
    }
    assert!(!a.out.join("optimizer.safetensors").exists() && !encoders_partial(&a).exists());
    let csv = std::fs::read_to_string(a.out.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7);
    let width = csv.lines().next().unwrap().split(',').count();
    assert!(csv.lines().all(|l| l.split(',').count() == width), "{csv}");
    assert!(csv.lines().last().unwrap().starts_with("6,"));
    // The artifact names the split and what it learned from; validate finds no leak.
    let (meta, leaks) = pdd::dataset::artifact::validate_artifact(&a.out).unwrap();
    assert_eq!(meta.kind, "encoders");
    assert!(leaks.is_empty(), "{leaks:?}");
    // Same seed, same bytes.
    let b = params("enc-b", small());
    train(&b);
    for f in ["model.safetensors", "tokenizer.json", "normalization.json", "config.json"] {
        assert_eq!(std::fs::read(a.out.join(f)).unwrap(), std::fs::read(b.out.join(f)).unwrap(), "{f} differs between two runs");
    }
    // Two epochs, stop, resume: the same weights as the uninterrupted run.
    let mut c = params("enc-c", small());
    c.stop_after = Some(2);
    let rc = train(&c);
    assert!(!rc.finished && !c.out.exists() && encoders_partial(&c).join("state.json").is_file());
    c.stop_after = None;
    c.resume = true;
    let rc = train(&c);
    assert!(rc.finished && rc.history.len() == 6);
    assert_eq!(
        std::fs::read(a.out.join("model.safetensors")).unwrap(),
        std::fs::read(c.out.join("model.safetensors")).unwrap(),
        "resumed run differs"
    );
    assert_eq!(rc.history.last().unwrap().heldout, ra.history.last().unwrap().heldout);
    // Resuming with another config is refused.
    let mut d = params("enc-d", small());
    d.stop_after = Some(1);
    train(&d);
    d.resume = true;
    d.config.train.lr = 1e-3;
    assert!(encoders::run_train(&d, &hidden(), &mut |_| {}).unwrap_err().to_string().contains("config"));
    // And with another split.
    d.config.train.lr = small().train.lr;
    let other = fixture().dir.path().join("other-splits.json");
    let config = pdd::split::SplitConfig { ood: 2, ..Default::default() };
    split::run(&SplitParams { dataset: fixture().dataset.clone(), out: other.clone(), force: true, config }, &hidden()).unwrap();
    d.splits = Some(other);
    assert!(encoders::run_train(&d, &hidden(), &mut |_| {}).unwrap_err().to_string().contains("splits"));

    // eval recomputes the last epoch's metrics from the saved model.
    let e = encoders::run_eval(&a.out, &fixture().dataset, None).unwrap();
    assert_eq!(e.heldout.as_ref().unwrap().top1, h.top1);
    // embed: every driver, OOD included, from the saved model; z_b per window on request.
    let emb = fixture().dir.path().join("emb");
    let r = encoders::run_embed(
        &EmbedParams { model: a.out.clone(), dataset: fixture().dataset.clone(), out: emb.clone(), windows: true, force: true, source_root: None },
        &hidden(),
    )
    .unwrap();
    assert_eq!((r.drivers, r.id_drivers, r.ood_drivers), (6, 5, 1));
    let z = pdd::dataset::embeddings::read(&emb).unwrap();
    assert_eq!(z.len(), 6);
    assert!(z.values().all(|v| v.len() == 32 && v.iter().all(|x| x.is_finite())));
    let loaded = encoders::load_model(&a.out).unwrap();
    let ds = pdd::dataset::Dataset::open(&fixture().dataset).unwrap();
    let drivers: Vec<String> = z.keys().cloned().collect();
    let texts = encoders::batch::Profiles::read(&ds).unwrap().texts(&drivers).unwrap();
    let again = loaded
        .model
        .profiles(&tokenizer::encode(&loaded.tokenizer, &texts, loaded.config.text.max_tokens).unwrap())
        .unwrap()
        .to_vec2::<f32>()
        .unwrap();
    for (d, row) in drivers.iter().zip(&again) {
        let got: Vec<f64> = row.iter().map(|x| *x as f64).collect();
        assert_eq!(&got, &z[d], "z_p of {d} after reloading");
    }
    let wb = read_parquet(&emb.join("window_embeddings.parquet"));
    assert_eq!(wb.num_rows(), r.windows);
    assert!(strs(&wb, "split").iter().any(|s| s.as_deref() == Some("ood")));
}

fn encoders_partial(p: &TrainParams) -> PathBuf {
    pdd::staging::Staging::partial_path(&p.out)
}

/// A model over the fixture's tokenizer, and a tokenized pair of profiles.
fn tiny_model(cfg: &EncoderConfig) -> (Model, tokenizers::Tokenizer, Vec<String>) {
    let ds = pdd::dataset::Dataset::open(&fixture().dataset).unwrap();
    let texts: Vec<String> = ds.profile_texts().unwrap().into_values().flatten().collect();
    let tok = tokenizer::train(&texts, 400).unwrap();
    let n = pdd::encoders::data::feature_names(&cfg.route.inputs).len();
    (Model::new(cfg, TextSource::Scratch, tok.get_vocab_size(true), n, &candle_core::Device::Cpu).unwrap(), tok, texts)
}

#[test]
fn padding_never_changes_z_p_with_aap_but_does_with_the_global_mean() {
    for pooling in [Pooling::Aap, Pooling::Mean] {
        let mut cfg = small();
        cfg.pooling = pooling;
        let (model, tok, texts) = tiny_model(&cfg);
        let mut by_len = texts.clone();
        by_len.sort_by_key(|t| t.len());
        let (short, long) = (by_len[0].clone(), by_len.last().unwrap().clone());
        let alone = model.profiles(&tokenizer::encode(&tok, &[short.clone()], 256).unwrap()).unwrap().to_vec2::<f32>().unwrap();
        let batch = tokenizer::encode(&tok, &[short, long], 256).unwrap();
        assert!(batch.lengths[0] < batch.t, "the short profile is padded");
        let padded = model.profiles(&batch).unwrap().to_vec2::<f32>().unwrap();
        let diff = alone[0].iter().zip(&padded[0]).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
        match pooling {
            Pooling::Aap => assert!(diff < 1e-5, "AAP: padding changed z_p by {diff}"),
            Pooling::Mean => assert!(diff > 1e-3, "the unmasked mean should see the padding ({diff})"),
        }
    }
}

#[test]
fn gradients_reach_both_encoders_and_a_few_steps_lower_the_loss() {
    let cfg = small();
    let (model, tok, texts) = tiny_model(&cfg);
    let profiles = tokenizer::encode(&tok, &texts[..4], 256).unwrap();
    // A fixed batch: 8 windows, two per driver, with driver-dependent inputs.
    let (windows, labels) = fixed_windows(&cfg, 8);
    let step_loss = |m: &Model| {
        encoders::loss::info_nce(&m.windows(&windows).unwrap(), &m.profiles(&profiles).unwrap(), &labels, &m.temperature().unwrap()).unwrap()
    };
    let first = step_loss(&model);
    let grads = first.backward().unwrap();
    for prefix in ["text.", "route."] {
        let norm: f32 = model
            .trainable()
            .iter()
            .filter(|(k, _)| k.starts_with(prefix))
            .filter_map(|(_, v)| grads.get(v.as_tensor()))
            .map(|g| g.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap())
            .sum();
        assert!(norm > 0.0, "no gradient reaches {prefix}*");
    }
    let mut opt = encoders::optim::AdamW::new(model.trainable(), &cfg.train).unwrap();
    let before = first.to_scalar::<f32>().unwrap();
    for _ in 0..15 {
        let l = step_loss(&model);
        opt.step(&l.backward().unwrap(), 3e-3).unwrap();
    }
    let after = step_loss(&model).to_scalar::<f32>().unwrap();
    assert!(after < before - 0.1, "loss {before} -> {after}");
}

#[test]
fn saved_weights_load_into_a_fresh_model_with_identical_embeddings() {
    let cfg = small();
    let (model, tok, texts) = tiny_model(&cfg);
    let batch = tokenizer::encode(&tok, &texts, 256).unwrap();
    let path = fixture().dir.path().join("w.safetensors");
    model.save(&path).unwrap();
    let mut other_cfg = cfg.clone();
    other_cfg.train.seed = 99;
    let (other, _, _) = tiny_model(&other_cfg);
    let a = model.profiles(&batch).unwrap().to_vec2::<f32>().unwrap();
    assert_ne!(a, other.profiles(&batch).unwrap().to_vec2::<f32>().unwrap(), "another seed, other weights");
    other.load(&path).unwrap();
    assert_eq!(a, other.profiles(&batch).unwrap().to_vec2::<f32>().unwrap());
    // A file of another configuration is refused with the tensor's name.
    let mut wide = cfg.clone();
    wide.embedding_dim = 16;
    let (narrow, _, _) = tiny_model(&wide);
    let err = narrow.load(&path).unwrap_err().to_string();
    assert!(err.contains("shape") && err.contains("head"), "{err}");
}

#[test]
fn the_image_input_trains_on_thumbnails() {
    let mut cfg = small();
    cfg.route.inputs = vec![Input::State, Input::Action, Input::Image];
    cfg.route.image_size = [16, 8];
    cfg.train.epochs = 1;
    let p = params("enc-img", cfg);
    let r = train(&p);
    assert!(r.finished && r.missing_images == 0);
    let loaded = encoders::load_model(&p.out).unwrap();
    assert!(loaded.model.weights.vars.keys().any(|k| k.starts_with("route.cnn.")));
    let e = encoders::run_eval(&p.out, &fixture().dataset, None).unwrap();
    assert_eq!(e.heldout, r.history[0].heldout);
}

/// A tiny random BERT in Hugging Face's layout (with the `bert.` prefix and an unused
/// pooler), written to `dir`.
fn write_tiny_bert(dir: &std::path::Path, vocab: usize) -> std::collections::HashMap<String, Vec<f32>> {
    use candle_core::{Device, Tensor};
    std::fs::create_dir_all(dir).unwrap();
    let (h, i, layers, pos) = (16usize, 32usize, 2usize, 300usize);
    let config = serde_json::json!({"vocab_size": vocab, "hidden_size": h, "num_hidden_layers": layers, "num_attention_heads": 2,
        "intermediate_size": i, "hidden_act": "gelu", "max_position_embeddings": pos, "type_vocab_size": 2,
        "layer_norm_eps": 1e-12, "model_type": "bert", "hidden_dropout_prob": 0.1});
    std::fs::write(dir.join("config.json"), config.to_string()).unwrap();
    let mut state = 12345u64;
    let mut rnd = |n: usize, scale: f32| -> Vec<f32> {
        (0..n)
            .map(|_| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((state >> 33) as f32 / (1u64 << 31) as f32 - 0.5) * 2.0 * scale
            })
            .collect()
    };
    let mut shapes: Vec<(String, Vec<usize>)> = vec![
        ("embeddings.word_embeddings.weight".into(), vec![vocab, h]),
        ("embeddings.position_embeddings.weight".into(), vec![pos, h]),
        ("embeddings.token_type_embeddings.weight".into(), vec![2, h]),
        ("embeddings.LayerNorm.weight".into(), vec![h]),
        ("embeddings.LayerNorm.bias".into(), vec![h]),
        ("pooler.dense.weight".into(), vec![h, h]),
    ];
    for l in 0..layers {
        let p = format!("encoder.layer.{l}");
        for (n, s) in [
            ("attention.self.query", vec![h, h]),
            ("attention.self.key", vec![h, h]),
            ("attention.self.value", vec![h, h]),
            ("attention.output.dense", vec![h, h]),
            ("intermediate.dense", vec![i, h]),
            ("output.dense", vec![h, i]),
        ] {
            shapes.push((format!("{p}.{n}.bias"), vec![s[0]]));
            shapes.push((format!("{p}.{n}.weight"), s));
        }
        for n in ["attention.output.LayerNorm", "output.LayerNorm"] {
            shapes.push((format!("{p}.{n}.weight"), vec![h]));
            shapes.push((format!("{p}.{n}.bias"), vec![h]));
        }
    }
    let mut values = std::collections::HashMap::new();
    let mut tensors = std::collections::HashMap::new();
    for (name, shape) in shapes {
        let n: usize = shape.iter().product();
        let v: Vec<f32> = if name.ends_with("LayerNorm.weight") { rnd(n, 0.2).iter().map(|x| 1.0 + x).collect() } else { rnd(n, 0.5) };
        tensors.insert(format!("bert.{name}"), Tensor::from_vec(v.clone(), shape, &Device::Cpu).unwrap());
        values.insert(name, v);
    }
    candle_core::safetensors::save(&tensors, dir.join("model.safetensors")).unwrap();
    values
}

/// erf, Abramowitz and Stegun 7.1.26 (|error| < 1.5e-7).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.3275911 * x.abs());
    let y = 1.0 - (((((1.061405429 * t - 1.453152027) * t) + 1.421413741) * t - 0.284496736) * t + 0.254829592) * t * (-x * x).exp();
    y.copysign(x)
}

/// BERT's forward pass for one unpadded sequence, in plain f64 loops.
fn reference_bert(w: &std::collections::HashMap<String, Vec<f32>>, ids: &[u32], h: usize, heads: usize, layers: usize) -> Vec<Vec<f64>> {
    let g = |n: &str| w[n].iter().map(|x| *x as f64).collect::<Vec<f64>>();
    let ln = |x: &mut Vec<f64>, p: &str| {
        let (wt, b) = (g(&format!("{p}.weight")), g(&format!("{p}.bias")));
        let m = x.iter().sum::<f64>() / h as f64;
        let v = x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / h as f64;
        for j in 0..h {
            x[j] = (x[j] - m) / (v + 1e-12).sqrt() * wt[j] + b[j];
        }
    };
    let lin = |x: &[f64], p: &str| -> Vec<f64> {
        let (wt, b) = (g(&format!("{p}.weight")), g(&format!("{p}.bias")));
        let (dout, din) = (b.len(), x.len());
        (0..dout).map(|o| b[o] + (0..din).map(|k| wt[o * din + k] * x[k]).sum::<f64>()).collect()
    };
    let (we, pe, te) =
        (g("embeddings.word_embeddings.weight"), g("embeddings.position_embeddings.weight"), g("embeddings.token_type_embeddings.weight"));
    let mut x: Vec<Vec<f64>> = ids
        .iter()
        .enumerate()
        .map(|(t, &id)| {
            let mut e: Vec<f64> = (0..h).map(|j| we[id as usize * h + j] + pe[t * h + j] + te[j]).collect();
            ln(&mut e, "embeddings.LayerNorm");
            e
        })
        .collect();
    let hd = h / heads;
    for l in 0..layers {
        let p = format!("encoder.layer.{l}");
        let q: Vec<Vec<f64>> = x.iter().map(|r| lin(r, &format!("{p}.attention.self.query"))).collect();
        let k: Vec<Vec<f64>> = x.iter().map(|r| lin(r, &format!("{p}.attention.self.key"))).collect();
        let v: Vec<Vec<f64>> = x.iter().map(|r| lin(r, &format!("{p}.attention.self.value"))).collect();
        let n = x.len();
        let mut ctx = vec![vec![0f64; h]; n];
        for hh in 0..heads {
            for a in 0..n {
                let s: Vec<f64> = (0..n).map(|b| (0..hd).map(|d| q[a][hh * hd + d] * k[b][hh * hd + d]).sum::<f64>() / (hd as f64).sqrt()).collect();
                let mx = s.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let e: Vec<f64> = s.iter().map(|v| (v - mx).exp()).collect();
                let z: f64 = e.iter().sum();
                for d in 0..hd {
                    ctx[a][hh * hd + d] = (0..n).map(|b| e[b] / z * v[b][hh * hd + d]).sum();
                }
            }
        }
        for a in 0..n {
            let o = lin(&ctx[a], &format!("{p}.attention.output.dense"));
            let mut y: Vec<f64> = (0..h).map(|j| o[j] + x[a][j]).collect();
            ln(&mut y, &format!("{p}.attention.output.LayerNorm"));
            let inter: Vec<f64> = lin(&y, &format!("{p}.intermediate.dense")).iter().map(|u| 0.5 * u * (1.0 + erf(u / 2f64.sqrt()))).collect();
            let out = lin(&inter, &format!("{p}.output.dense"));
            let mut z: Vec<f64> = (0..h).map(|j| out[j] + y[j]).collect();
            ln(&mut z, &format!("{p}.output.LayerNorm"));
            x[a] = z;
        }
    }
    x
}

#[test]
fn a_tiny_pretrained_bert_loads_matches_a_reference_forward_and_trains_frozen_or_fine_tuned() {
    use pdd::encoders::bert::{self, Bert};
    let f = fixture();
    let dir = f.dir.path().join("tiny-bert");
    let ds = pdd::dataset::Dataset::open(&f.dataset).unwrap();
    let texts: Vec<String> = ds.profile_texts().unwrap().into_values().flatten().collect();
    let tok = tokenizer::train(&texts, 300).unwrap();
    std::fs::create_dir_all(&dir).unwrap();
    tokenizer::save(&tok, &dir.join("tokenizer.json")).unwrap();
    let values = write_tiny_bert(&dir, tok.get_vocab_size(true));

    // The forward pass against plain loops, on a sequence padded inside a batch.
    let dev = candle_core::Device::Cpu;
    let config = bert::read_config(&dir.join("config.json")).unwrap();
    let mut w = pdd::encoders::weights::Weights::new(1, dev.clone());
    let model = Bert::new(config, bert::read_tensors(&dir.join("model.safetensors"), &dev).unwrap(), &mut w, &dir).unwrap();
    let batch = tokenizer::encode(&tok, &[texts[0].clone(), texts[1].clone() + " " + &texts[2]], 64).unwrap();
    let ids = candle_core::Tensor::from_vec(batch.ids.clone(), (2, batch.t), &dev).unwrap();
    let n0 = batch.lengths[0];
    let want = reference_bert(&values, &batch.ids[..n0], 16, 2, 2);
    // With the fused kernels and with candle's composed operations.
    for fused in [true, false] {
        let got = model.forward(&ids, &batch.lengths, fused).unwrap().to_vec3::<f32>().unwrap();
        let mut max_err = 0f64;
        for t in 0..n0 {
            for j in 0..16 {
                max_err = max_err.max((got[0][t][j] as f64 - want[t][j]).abs());
            }
        }
        assert!(max_err < 1e-4, "BERT forward (fused {fused}) differs from the reference by {max_err}");
    }

    // A missing tensor is named.
    let broken = f.dir.path().join("broken-bert");
    std::fs::create_dir_all(&broken).unwrap();
    for name in ["config.json", "tokenizer.json"] {
        std::fs::copy(dir.join(name), broken.join(name)).unwrap();
    }
    let mut t = candle_core::safetensors::load(dir.join("model.safetensors"), &dev).unwrap();
    t.remove("bert.encoder.layer.1.output.dense.weight");
    candle_core::safetensors::save(&t, broken.join("model.safetensors")).unwrap();
    let err = Bert::new(
        bert::read_config(&broken.join("config.json")).unwrap(),
        bert::read_tensors(&broken.join("model.safetensors"), &dev).unwrap(),
        &mut pdd::encoders::weights::Weights::new(1, dev.clone()),
        &broken,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(err.contains("encoder.layer.1.output.dense.weight"), "{err}");

    // Frozen: the backbone's weights come out unchanged; fine-tuned: they move.
    let word = "backbone.embeddings.word_embeddings.weight";
    for fine_tune in [false, true] {
        let mut cfg = small();
        cfg.text.pretrained = Some(dir.clone());
        cfg.text.fine_tune = fine_tune;
        cfg.text.max_tokens = 300;
        cfg.train.epochs = 1;
        let p = params(if fine_tune { "enc-bert-ft" } else { "enc-bert-frozen" }, cfg);
        let r = train(&p);
        assert_eq!(r.parameters > r.trainable_parameters, !fine_tune);
        let saved = candle_core::safetensors::load(p.out.join("model.safetensors"), &dev).unwrap();
        let after = saved[word].flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(after == values["embeddings.word_embeddings.weight"], !fine_tune, "fine_tune {fine_tune}");
        let e = encoders::run_eval(&p.out, &f.dataset, None).unwrap();
        assert_eq!(e.heldout, r.history[0].heldout, "reloaded pretrained model, fine_tune {fine_tune}");
    }
}

/// The fixed batch of `gradients_reach_both_encoders…`' kind: `n` windows, two per driver.
fn fixed_windows(cfg: &EncoderConfig, n: usize) -> (Windows, Vec<u32>) {
    let f = pdd::encoders::data::feature_names(&cfg.route.inputs).len();
    let mut v = Vec::new();
    for i in 0..n {
        for t in 0..cfg.route.window {
            for j in 0..f {
                v.push(((i / 2) as f32 - 1.5) * 0.7 + ((t * 31 + j * 7 + i) % 11) as f32 * 0.05);
            }
        }
    }
    let features = candle_core::Tensor::from_vec(v, (n, cfg.route.window, f), &candle_core::Device::Cpu).unwrap();
    (Windows { features, images: None }, (0..n as u32).map(|i| i / 2).collect())
}

/// Every trainable tensor's gradient of one step's loss, by name.
fn step_gradients(m: &Model, profiles: &tokenizer::Batch, w: &Windows, labels: &[u32]) -> (f32, Vec<(String, Vec<f32>)>) {
    let l = encoders::loss::info_nce(&m.windows(w).unwrap(), &m.profiles(profiles).unwrap(), labels, &m.temperature().unwrap()).unwrap();
    let grads = l.backward().unwrap();
    let g = m
        .trainable()
        .iter()
        .map(|(k, v)| (k.clone(), grads.get(v.as_tensor()).map_or(vec![0.0; v.elem_count()], |g| g.flatten_all().unwrap().to_vec1::<f32>().unwrap())))
        .collect();
    (l.to_scalar::<f32>().unwrap(), g)
}

#[test]
fn the_fused_kernels_give_the_composed_operations_gradients_and_finite_differences() {
    let mut cfg = small();
    (cfg.text.layers, cfg.route.layers) = (2, 2);
    let (fused, tok, texts) = tiny_model(&cfg);
    let (composed, _, _) = tiny_model(&cfg);
    composed.use_fused_kernels(false);
    // Profiles of different lengths, so that the key mask and the masked pooling matter.
    let mut profiles = tokenizer::encode(&tok, &texts[..4], 96).unwrap();
    profiles.lengths = vec![96, 70, 41, 12];
    let (windows, labels) = fixed_windows(&cfg, 8);
    let (lf, gf) = step_gradients(&fused, &profiles, &windows, &labels);
    let (lc, gc) = step_gradients(&composed, &profiles, &windows, &labels);
    assert!((lf - lc).abs() < 1e-5, "loss: fused {lf}, composed {lc}");
    // Every parameter's gradient equals the composed implementation's to 1e-4 of its largest entry.
    for ((name, a), (_, b)) in gf.iter().zip(&gc) {
        let scale = b.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-6);
        let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
        assert!(worst <= 1e-4 * scale + 1e-7, "{name}: gradients differ by {worst} (largest entry {scale})");
    }
    // Central finite differences of the fused model's loss (f32, step 5e-3) at each tensor's
    // largest-gradient entry: within 2e-3 + 5% of the gradient.
    let loss_at = |m: &Model| {
        encoders::loss::info_nce(&m.windows(&windows).unwrap(), &m.profiles(&profiles).unwrap(), &labels, &m.temperature().unwrap())
            .unwrap()
            .to_scalar::<f32>()
            .unwrap() as f64
    };
    let eps = 5e-3f32;
    for ((name, var), (_, g)) in fused.trainable().iter().zip(&gf) {
        let i = (0..g.len()).max_by(|&a, &b| g[a].abs().total_cmp(&g[b].abs())).unwrap();
        let base = var.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let shape = var.as_tensor().shape().clone();
        let at = |delta: f32| {
            let mut v = base.clone();
            v[i] += delta;
            var.set(&candle_core::Tensor::from_vec(v, &shape, &candle_core::Device::Cpu).unwrap()).unwrap();
            loss_at(&fused)
        };
        let fd = (at(eps) - at(-eps)) / (2.0 * eps as f64);
        var.set(&candle_core::Tensor::from_vec(base, &shape, &candle_core::Device::Cpu).unwrap()).unwrap();
        assert!((fd - g[i] as f64).abs() <= 2e-3 + 0.05 * fd.abs(), "{name}[{i}]: finite difference {fd}, gradient {}", g[i]);
    }
}

#[test]
fn a_training_run_with_the_fused_kernels_gives_the_composed_runs_metrics() {
    let cfg = small();
    // Through `run_train`, as `pdd encoders train [--composed-kernels]` runs.
    let run = |fused: bool| {
        let mut p = params(if fused { "enc-fused" } else { "enc-composed" }, cfg.clone());
        p.composed_kernels = !fused;
        encoders::run_train(&p, &hidden(), &mut |_| {}).unwrap().history
    };
    let (a, b) = (run(true), run(false));
    assert_eq!(a.len(), b.len());
    // Tolerance: the training loss within 1e-3 (relative) in every epoch, the retrieval figures
    // within 0.01 (a window or two of the held-out set changing rank).
    for (x, y) in a.iter().zip(&b) {
        let rel = (x.train_info_nce - y.train_info_nce).abs() / y.train_info_nce;
        assert!(rel < 1e-3, "epoch {}: InfoNCE {} fused, {} composed", x.epoch, x.train_info_nce, y.train_info_nce);
        assert!((x.temperature - y.temperature).abs() < 1e-3, "epoch {}: τ {} vs {}", x.epoch, x.temperature, y.temperature);
        for (r, s) in [(&x.heldout, &y.heldout), (&x.ood, &y.ood)] {
            let (r, s) = (r.as_ref().unwrap(), s.as_ref().unwrap());
            for (u, v) in [(r.top1, s.top1), (r.top5, s.top5), (r.route_top1, s.route_top1)] {
                assert!((u - v).abs() <= 0.01, "epoch {}: retrieval {u} fused, {v} composed", x.epoch);
            }
        }
    }
}
