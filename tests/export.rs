//! `pdd export`: deterministic shards for a seed, bounded shard sizes, split grouping,
//! thumbnails, and index.json agreeing with the files.

use pdd::convert::{self, ConvertConfig, ConvertParams, ImageMode};
use pdd::export::{self, ExportConfig, ExportImages, ExportParams, ShardFormat};
use pdd::split::{self, SplitConfig, SplitParams};

mod common;
use common::{hidden, make_raw, tree_bytes};

#[test]
fn shards_are_deterministic_bounded_and_grouped_by_split() {
    let tmp = tempfile::tempdir().unwrap();
    let raw = make_raw(tmp.path(), 3);
    let ds = tmp.path().join("ds");
    let config = ConvertConfig { images: ImageMode::Thumbnails, ..ConvertConfig::default() };
    convert::run(&ConvertParams { raw, out: ds.clone(), config, ..ConvertParams::default() }, &hidden()).unwrap();
    let splits = tmp.path().join("splits.json");
    let config = SplitConfig { ood: 1, ..SplitConfig::default() };
    split::run(&SplitParams { dataset: ds.clone(), out: splits.clone(), config, ..SplitParams::default() }, &hidden()).unwrap();
    let config = ExportConfig { shard_size_bytes: 64 << 10, window: 3, stride: 2, images: ExportImages::Thumbnails, ..ExportConfig::default() };
    let base = ExportParams { dataset: ds.clone(), splits: splits.clone(), config, ..ExportParams::default() };
    let with = |c: ExportConfig| ExportParams { config: c, ..base.clone() };

    let a = tmp.path().join("a");
    let ia = export::run(&ExportParams { out: a.clone(), ..base.clone() }, &hidden()).unwrap();
    let b = tmp.path().join("b");
    export::run(&ExportParams { out: b.clone(), ..base.clone() }, &hidden()).unwrap();
    let (ta, tb) = (tree_bytes(&a), tree_bytes(&b));
    assert_eq!(ta.len(), tb.len());
    for ((na, ba), (nb, bb)) in ta.iter().zip(&tb) {
        assert_eq!(na, nb);
        assert_eq!(ba, bb, "{na} differs between runs with the same seed");
    }
    let c = tmp.path().join("c");
    export::run(&ExportParams { out: c.clone(), ..with(ExportConfig { seed: 8, ..base.config.clone() }) }, &hidden()).unwrap();
    assert_ne!(std::fs::read(a.join("train-000000.tar")).unwrap(), std::fs::read(c.join("train-000000.tar")).unwrap(), "another seed, another order");

    // Every shard is listed with its true size and checksum, and stays under the bound.
    for s in &ia.shards {
        let bytes = std::fs::read(a.join(&s.file)).unwrap();
        assert_eq!(bytes.len() as u64, s.bytes);
        assert_eq!(pdd::checksum::sha256_hex(&bytes), s.sha256);
        assert!(s.bytes <= 64 << 10, "{} is {} bytes", s.file, s.bytes);
        assert!(s.file.starts_with(&s.split));
    }
    assert!(ia.shards.len() > 3, "small shards: several per split");
    // Windows: 3 drivers x their routes, starts every 2 frames while 3 fit.
    let total: u64 = ia.samples.values().sum();
    assert_eq!(total, ia.shards.iter().map(|s| s.samples).sum::<u64>());
    let img = ia.features.iter().find(|f| f.name == "image").unwrap();
    assert_eq!((img.dtype.as_str(), img.shape.len()), ("uint8", 4));

    // Parquet shards: the same samples, named {split}-{i}-of-{n}, each closed once it passes
    // the bound (so at most one row group of 64 samples over it).
    let pq = tmp.path().join("pq");
    let ip = export::run(&ExportParams { out: pq.clone(), ..with(ExportConfig { format: ShardFormat::Parquet, ..base.config.clone() }) }, &hidden())
        .unwrap();
    assert_eq!(ip.samples, ia.samples);
    for split in ["train", "id_test", "ood_test"] {
        let mine: Vec<_> = ip.shards.iter().filter(|s| s.split == split).collect();
        for (i, s) in mine.iter().enumerate() {
            assert_eq!(s.file, format!("data/{split}-{i:05}-of-{:05}.parquet", mine.len()));
            assert_eq!(pdd::checksum::sha256_hex(&std::fs::read(pq.join(&s.file)).unwrap()), s.sha256);
            assert!(s.samples <= 64 || mine.len() == 1 || s.samples % 64 == 0);
        }
    }
    assert!(ip.shards.len() > 3);

    // Thumbnails need a dataset that has them; JPEGs are read from the source.
    let ref_ds = tmp.path().join("ref");
    convert::run(&ConvertParams { raw: tmp.path().join("raw"), out: ref_ds.clone(), ..ConvertParams::default() }, &hidden()).unwrap();
    let e = export::run(&ExportParams { dataset: ref_ds.clone(), out: tmp.path().join("x"), ..base.clone() }, &hidden()).unwrap_err();
    assert!(e.to_string().contains("--images thumbnails"), "{e}");
    assert!(!tmp.path().join("x").exists() && !tmp.path().join("x.partial").exists());
    let j = export::run(
        &ExportParams { dataset: ref_ds, out: tmp.path().join("j"), ..with(ExportConfig { images: ExportImages::Jpeg, ..base.config.clone() }) },
        &hidden(),
    )
    .unwrap();
    assert_eq!(j.samples, ia.samples, "same windows whatever the images");
}
