"""`pdd export --format lerobot` against the LeRobot v3.0 contract, with pyarrow and pandas
alone (the real `lerobot` client is test_lerobot_client.py): the contract holds and each
corruption of it is found; every episode's rows equal the dataset's (JPEG bytes the source
files); episodes by split are the split file's pairs; tasks read the way LeRobot reads them;
stats.json equals numpy's statistics of the data (the camera's over the frames LeRobot samples);
the same inputs give the same bytes; a
`--images video` export keeps the contract too."""
import json
import shutil
import subprocess

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import lerobot_contract
from conftest import GROUPS, LEROBOT_KEYS, PDD, expected_split, export, export_video, frames_by_route, lerobot_episodes, lerobot_rows, needs_ffmpeg


@pytest.fixture(scope="module")
def lerobot_export(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lerobot")
    return (tmp,) + export(tmp, "lerobot")


def corrupt_copy(src, dst, edit):
    shutil.copytree(src, dst)
    edit(dst)
    return lerobot_contract.problems(dst)


def edit_json(path, change):
    d = json.loads(path.read_text())
    change(d)
    path.write_text(json.dumps(d))


def edit_table(path, change):
    t = pq.read_table(path)
    rows = t.to_pylist()
    change(rows)
    pq.write_table(pa.Table.from_pylist(rows, schema=t.schema), path)


def test_the_contract_holds_and_each_corruption_is_found(lerobot_export):
    tmp, _, _, _, out = lerobot_export
    assert lerobot_contract.problems(out) == []
    info = out / "meta/info.json"
    cases = {
        "no `total_frames`": lambda d: edit_json(d / "meta/info.json", lambda j: j.pop("total_frames")),
        "codebase_version 'v2.1'": lambda d: edit_json(d / "meta/info.json", lambda j: j.update(codebase_version="v2.1")),
        "does not follow": lambda d: edit_table(d / "meta/episodes/chunk-000/file-000.parquet", lambda rows: rows[3].update(dataset_to_index=rows[3]["dataset_to_index"] + 1)),
        "is not frame_index / fps": lambda d: edit_table(d / "data/chunk-000/file-001.parquet", lambda rows: rows[5].update(timestamp=rows[5]["timestamp"] + 0.1)),
        "is not 3 channels": lambda d: edit_json(d / "meta/stats.json", lambda j: j["observation.images.front"].update(mean=[0.5, 0.5, 0.5])),
    }
    assert (out / "data/chunk-000/file-001.parquet").exists(), "several data files"
    for i, (want, edit) in enumerate(cases.items()):
        found = corrupt_copy(out, tmp / f"bad{i}", edit)
        assert any(want in p for p in found), (want, found)
    assert json.loads(info.read_text())["codebase_version"] == "v3.0"


def test_every_episode_holds_its_logs_rows_and_source_jpegs(lerobot_export):
    _, raw, ds, split, out = lerobot_export
    info = json.loads((out / "meta/info.json").read_text())
    by_key = frames_by_route(ds)
    episodes = lerobot_episodes(out)
    assert {(e["driver_id"], e["route_id"]) for e in episodes} == {k for k in by_key if expected_split(split, *k)}
    for e in episodes:
        t = lerobot_rows(out, e).to_pydict()
        rows = by_key[(e["driver_id"], e["route_id"])].loc[t["pdd.frame"]]
        assert len(rows) == e["length"] and t["frame_index"] == list(range(e["length"]))
        for key, group in LEROBOT_KEYS.items():
            want = rows[GROUPS[group]].to_numpy(dtype=np.float64).astype(np.float32)
            np.testing.assert_array_equal(np.asarray(t[key], dtype=np.float32), want, err_msg=key)
        np.testing.assert_array_equal(t["pdd.timestamp_s"], rows["timestamp_s"].to_numpy())
        assert [im["bytes"] for im in t["observation.images.front"]] == [(raw / p).read_bytes() for p in rows["image_path"]]
        assert set(t["task_index"]) == {t["task_index"][0]}
    h, w, c = info["features"]["observation.images.front"]["shape"]
    assert (w, h, c) == (32, 16, 3), "the synthetic camera is 32x16"


def test_episodes_by_split_are_the_split_files_pairs(lerobot_export):
    _, _, ds, split, out = lerobot_export
    info = json.loads((out / "meta/info.json").read_text())
    episodes = lerobot_episodes(out)
    for name, r in info["splits"].items():
        a, b = (int(x) for x in r.split(":"))
        assert all(e["split"] == name == expected_split(split, e["driver_id"], e["route_id"]) for e in episodes[a:b])
    assert set(info["splits"]) == {"train", "id_test", "ood_test"}
    assert sum(e["split"] == "ood_test" for e in episodes) > 0


def test_tasks_read_the_way_lerobot_reads_them(lerobot_export):
    _, _, ds, _, out = lerobot_export
    tasks = pd.read_parquet(out / "meta/tasks.parquet")
    routes = pq.read_table(ds / "routes.parquet").to_pandas().set_index(["driver_id", "route_id"])
    for e in lerobot_episodes(out):
        ti = lerobot_rows(out, e).column("task_index")[0].as_py()
        assert tasks.iloc[ti].name == e["tasks"][0]
        assert tasks.loc[e["tasks"][0], "task_index"] == ti
        assert routes.loc[(e["driver_id"], e["route_id"]), "scenario"] in e["tasks"][0]


def test_stats_equal_numpys_over_the_exported_frames(lerobot_export):
    _, _, _, _, out = lerobot_export
    info = json.loads((out / "meta/info.json").read_text())
    stats = json.loads((out / "meta/stats.json").read_text())
    data = pa.concat_tables([pq.read_table(f) for f in sorted((out / "data").glob("*/*.parquet"))])
    for key, f in info["features"].items():
        if f["dtype"] == "image":
            continue
        # Moments over the values as stored, quantiles over the float32 values pdd pools.
        x = np.asarray(data.column(key).to_pylist(), dtype=np.float64).reshape(data.num_rows, -1)
        x = x[np.isfinite(x).all(axis=1)]
        s = stats[key]
        assert s["count"] == [len(x)], key
        np.testing.assert_allclose(s["mean"], x.mean(axis=0), rtol=1e-9, atol=1e-9, err_msg=key)
        np.testing.assert_allclose(s["std"], x.std(axis=0), rtol=1e-7, atol=1e-7, err_msg=key)
        np.testing.assert_array_equal(s["min"], x.min(axis=0))
        np.testing.assert_array_equal(s["max"], x.max(axis=0))
        for q in ["q01", "q10", "q50", "q90", "q99"]:
            want = np.quantile(x.astype(np.float32).astype(np.float64), int(q[1:]) / 100, axis=0)
            np.testing.assert_allclose(s[q], want, rtol=1e-9, atol=1e-9, err_msg=f"{key} {q}")


def lerobot_sample_indices(n):
    """LeRobot's compute_stats.sample_indices, restated."""
    k = max(min(n, 100), min(int(n**0.75), 10_000))
    return np.round(np.linspace(0, n - 1, k)).astype(int).tolist()


def test_image_stats_are_per_channel_over_the_frames_lerobot_samples(lerobot_export):
    """The camera's statistics: per channel over the pixels of the frames LeRobot's
    sample_indices picks from each episode, in [0, 1], count the sampled frames. Decoded here
    with PIL (libjpeg), pdd with zune-jpeg: pixels may differ by a unit or two."""
    import io

    from PIL import Image

    _, _, _, _, out = lerobot_export
    stats = json.loads((out / "meta/stats.json").read_text())["observation.images.front"]
    pixels, count = [], 0
    for e in lerobot_episodes(out):
        rows = lerobot_rows(out, e)
        images = rows.column("observation.images.front").to_pylist()
        for i in lerobot_sample_indices(len(images)):
            img = np.asarray(Image.open(io.BytesIO(images[i]["bytes"])).convert("RGB"), dtype=np.float64) / 255
            pixels.append(img.reshape(-1, 3))  # 32x16: under 300 pixels, no stride
            count += 1
    x = np.concatenate(pixels)
    assert stats["count"] == [count]
    got = {k: np.asarray(stats[k]).reshape(3) for k in ["min", "max", "mean", "std", "q01", "q50", "q99"]}
    np.testing.assert_allclose(got["mean"], x.mean(axis=0), atol=1.5 / 255)
    np.testing.assert_allclose(got["std"], x.std(axis=0), atol=1.5 / 255)
    for q in ["q01", "q50", "q99"]:
        np.testing.assert_allclose(got[q], np.quantile(x, int(q[1:]) / 100, axis=0), atol=3 / 255, err_msg=q)
    assert (got["min"] <= got["q01"]).all() and (got["q99"] <= got["max"]).all()


def test_the_same_inputs_give_the_same_bytes(lerobot_export, tmp_path):
    tmp, _, ds, _, out = lerobot_export
    again = tmp_path / "again"
    subprocess.run([PDD, "export", str(ds), "--splits", str(tmp / "splits.json"), "--out", str(again), "--shard-size", "200kB", "--format", "lerobot"], check=True, capture_output=True)
    files = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    for f in files:
        assert (out / f).read_bytes() == (again / f).read_bytes(), f


def test_a_video_export_keeps_the_contract_and_a_wrong_span_is_found(tmp_path):
    needs_ffmpeg()
    _, _, _, video = export_video(tmp_path)
    assert lerobot_contract.problems(video) == []
    info = json.loads((video / "meta/info.json").read_text())
    assert info["features"]["observation.images.front"]["dtype"] == "video"
    data = pq.read_table(sorted((video / "data").glob("*/*.parquet"))[0])
    assert "observation.images.front" not in data.column_names, "videos are not in the data files"
    key = "videos/observation.images.front/from_timestamp"
    found = corrupt_copy(video, tmp_path / "bad", lambda d: edit_table(d / "meta/episodes/chunk-000/file-000.parquet", lambda rows: rows[2].update({key: rows[2][key] + 0.2})))
    assert any("video span" in p for p in found), found
