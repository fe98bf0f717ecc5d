"""`pdd export` shards read back with the example loader (examples/pytorch_loader.py,
without torch): sample counts, checksums, and every window's values against the dataset."""
import hashlib
import importlib.util
import json
import subprocess

import numpy as np
import pyarrow.dataset as pads

from conftest import PDD, ROOT, make_dataset


def loader():
    spec = importlib.util.spec_from_file_location("pytorch_loader", ROOT / "examples" / "pytorch_loader.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GROUPS = {
    "ego": ["x_m", "y_m", "yaw_deg", "speed_mps", "vx_mps", "vy_mps", "accel_lon_mps2", "accel_lat_mps2", "yaw_rate_dps"],
    "action": ["throttle", "brake", "steer"],
    "expert": ["expert_throttle", "expert_brake", "expert_steer", "expert_target_speed_mps"],
    "target": ["target_point_x_m", "target_point_y_m", "target_point_next_x_m", "target_point_next_y_m"],
}


import pytest


@pytest.mark.parametrize("fmt", ["webdataset", "parquet"])
def test_shards_round_trip_through_the_example_loader(tmp_path, fmt):
    raw, ds = make_dataset(tmp_path, drivers=3)
    splits = tmp_path / "splits.json"
    subprocess.run([PDD, "split", str(ds), "--out", str(splits), "--ood", "1"], check=True, capture_output=True)
    shards = tmp_path / "shards"
    subprocess.run([PDD, "export", str(ds), "--splits", str(splits), "--out", str(shards), "--window", "3", "--stride", "2", "--shard-size", "200kB", "--format", fmt], check=True, capture_output=True)
    split = json.loads(splits.read_text())
    index = json.loads((shards / "index.json").read_text())
    frames = pads.dataset(str(ds / "frames"), format="parquet", partitioning="hive").to_table().to_pandas()
    frames["driver_id"] = frames["driver_id"].astype(str)
    frames["route_id"] = frames["route_id"].astype(str)
    by_key = {k: g.set_index("frame") for k, g in frames.groupby(["driver_id", "route_id"])}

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
