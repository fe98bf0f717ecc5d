"""`pdd export` shards read back with the example loader (examples/pytorch_loader.py,
without torch): sample counts, checksums, and every window's values against the dataset."""
import hashlib
import importlib.util
import json

import numpy as np

from conftest import GROUPS, ROOT, export, frames_by_route


def loader():
    spec = importlib.util.spec_from_file_location("pytorch_loader", ROOT / "examples" / "pytorch_loader.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


import pytest


@pytest.mark.parametrize("fmt", ["webdataset", "parquet"])
def test_shards_round_trip_through_the_example_loader(tmp_path, fmt):
    raw, ds, split, shards = export(tmp_path, fmt)
    index = json.loads((shards / "index.json").read_text())
    by_key = frames_by_route(ds)

    L = loader()
    total = {}
    for shard in index["shards"]:
        path = shards / shard["file"]
        data = path.read_bytes()
        assert hashlib.sha256(data).hexdigest() == shard["sha256"]
        assert len(data) == shard["bytes"]
        if fmt == "webdataset":
            assert len(data) <= 200 * 1024
        samples = list(L.iter_shard(str(shards), shard, index))
        assert len(samples) == shard["samples"]
        total[shard["split"]] = total.get(shard["split"], 0) + len(samples)
        for s in samples:
            m = s["meta"]
            d, r = m["driver_id"], m["route_id"]
            # No sample crosses its split.
            expect = "ood_test" if d in split["ood_drivers"] else ("id_test" if r in split["test_routes"] else "train")
            assert m["split"] == shard["split"] == expect
            assert len(m["frames"]) == 3 and m["frames"] == list(range(m["frames"][0], m["frames"][0] + 3))
            rows = by_key[(d, r)].loc[m["frames"]]
            for name, cols in GROUPS.items():
                want = rows[cols].to_numpy(dtype=np.float64).astype(np.float32)
                assert s[name].shape == (3, len(cols)) and s[name].dtype == np.float32
                np.testing.assert_array_equal(s[name], want)
            for i, jpeg in enumerate(s["images"]):
                assert jpeg == (raw / rows["image_path"].iloc[i]).read_bytes()
    assert total == {k: v for k, v in index["samples"].items() if v}
    assert set(index["samples"]) == {"train", "id_test", "ood_test"}
    assert index["samples"]["ood_test"] > 0 and index["samples"]["train"] > 0
