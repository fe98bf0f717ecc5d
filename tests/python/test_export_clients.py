"""`pdd export` read by the clients its users load it with: the WebDataset shards by the
`webdataset` package (`wds.WebDataset(...).decode()`), the Parquet shards by Hugging Face
`datasets` (`load_dataset("parquet", data_dir=EXPORT_DIR)`: the export folder itself, whose
`data/{split}-NNNNN-of-NNNNN.parquet` names give the three splits; pointed at `data/`, datasets
would fold id_test and ood_test into one `test` split by its file-name keywords). Every sample's values equal the
dataset's rows, its JPEG bytes the source files, and the splits the split file's."""
import json

import datasets
import numpy as np
import webdataset as wds

from conftest import GROUPS, expected_split, export, frames_by_route


def check_window(rows, sample, images, raw):
    """`sample[name]` (window x columns) against the dataset rows, and the window's images."""
    for name, cols in GROUPS.items():
        want = rows[cols].to_numpy(dtype=np.float64).astype(np.float32)
        got = np.asarray(sample[name], dtype=np.float32).reshape(want.shape)
        np.testing.assert_array_equal(got, want, err_msg=name)
    assert [bytes(j) for j in images] == [(raw / p).read_bytes() for p in rows["image_path"]]


def test_webdataset_reads_every_shard(tmp_path):
    raw, ds, split, shards = export(tmp_path, "webdataset")
    index = json.loads((shards / "index.json").read_text())
    by_key = frames_by_route(ds)
    counts = {}
    for shard in index["shards"]:
        for s in wds.WebDataset(str(shards / shard["file"]), shardshuffle=False).decode():
            meta = s["json"]
            d, r = meta["driver_id"], meta["route_id"]
            assert s["__key__"].startswith(f"{d}_{r}_")
            assert expected_split(split, d, r) == shard["split"] == meta["split"]
            images = [s[f"{i}.jpg"] for i in range(len(meta["frames"]))]
            sample = {name: s[f"{name}.npy"] for name in GROUPS}
            assert all(a.dtype == np.float32 for a in sample.values())
            check_window(by_key[(d, r)].loc[meta["frames"]], sample, images, raw)
            counts[shard["split"]] = counts.get(shard["split"], 0) + 1
    assert counts == {k: v for k, v in index["samples"].items() if v}


def test_hugging_face_datasets_loads_the_parquet_shards_with_their_splits(tmp_path):
    raw, ds, split, shards = export(tmp_path, "parquet")
    index = json.loads((shards / "index.json").read_text())
    by_key = frames_by_route(ds)
    dd = datasets.load_dataset("parquet", data_dir=str(shards), cache_dir=str(tmp_path / "hf-cache"))
    assert {k: len(v) for k, v in dd.items()} == {k: v for k, v in index["samples"].items() if v}
    pairs = {}
    for name, part in dd.items():
        for s in part:
            d, r = s["driver_id"], s["route_id"]
            assert expected_split(split, d, r) == name == s["split"]
            check_window(by_key[(d, r)].loc[s["frames"]], s, s["images"], raw)
            pairs.setdefault(name, set()).add((d, r))
    # Every (driver, route) pair of the split file is in its split, and no other.
    routes = {r for d, r in by_key}
    for name in pairs:
        want = {(d, r) for d in split["id_drivers"] + split["ood_drivers"] for r in routes if expected_split(split, d, r) == name}
        assert pairs[name] == want & set(by_key), name
