"""`pdd export --format lerobot` opened by the real client: `LeRobotDataset(repo_id, root=DIR)`
of lerobot 0.6.1 (Python >= 3.12 and torch; .ci/run installs it in its own environment, see
requirements-lerobot.txt; skipped where lerobot is not installed). Its length is
total_frames, its items carry the state, actions, image and task of the dataset's rows,
every timestamp is frame_index / fps, and it finds the stats. The export carries style
instructions (`--instructions behaviour`), so the tasks are the scenario and an instruction."""
import json
import os

import numpy as np
import pytest

lerobot_dataset = pytest.importorskip("lerobot.datasets.lerobot_dataset")

from conftest import GROUPS, LEROBOT_KEYS, export, export_video, frames_by_route, lerobot_episodes, lerobot_rows, needs_ffmpeg  # noqa: E402


def test_lerobot_dataset_loads_the_export(tmp_path):
    os.environ["HF_HUB_OFFLINE"] = "1"
    raw, ds, _, out = export(tmp_path, "lerobot", extra=["--instructions", "behaviour", "--directness", "mixed"])
    info = json.loads((out / "meta/info.json").read_text())
    lr = lerobot_dataset.LeRobotDataset("pdd/synthetic", root=out)
    assert len(lr) == info["total_frames"] and lr.num_episodes == info["total_episodes"] and lr.fps == info["fps"] == 5
    item = lr[0]
    for key in ["observation.state", "action", "observation.expert_action", "observation.images.front", "task"]:
        assert key in item, key
    assert tuple(item["observation.images.front"].shape) == (3, 16, 32)
    # Every timestamp is frame_index / fps.
    hf = lr.hf_dataset.with_format(None)
    np.testing.assert_allclose(np.asarray(hf["timestamp"]), np.asarray(hf["frame_index"]) / lr.fps, atol=1e-6)
    # Items equal the dataset's rows: the first and last frame of every episode.
    by_key = frames_by_route(ds)
    for e in lerobot_episodes(out):
        rows = by_key[(e["driver_id"], e["route_id"])]
        for i in (e["dataset_from_index"], e["dataset_to_index"] - 1):
            x = lr[i]
            row = rows.loc[int(x["pdd.frame"])]
            for key, group in LEROBOT_KEYS.items():
                want = row[GROUPS[group]].to_numpy(dtype=np.float64).astype(np.float32)
                np.testing.assert_array_equal(x[key].numpy(), want, err_msg=key)
            assert x["task"] == e["tasks"][0] and int(x["episode_index"]) == e["episode_index"]
        # Every route has the 3 drivers, so every episode has a style and its instruction.
        assert e["style"] in ("conservative", "neutral", "aggressive") and f"{e['scenario']} (" in e["tasks"][0] and "): " in e["tasks"][0], e
    stats = lr.meta.stats
    assert stats["observation.state"]["mean"].shape == (9,) and stats["action"]["q99"].shape == (3,)
    # The camera's stats equal LeRobot's own: compute_episode_stats over each episode's
    # images (its sampling, its decoder), aggregate_stats over the episodes.
    from lerobot.datasets.compute_stats import aggregate_stats, compute_episode_stats

    image_feature = {"observation.images.front": lr.meta.features["observation.images.front"]}
    per_episode = []
    for e in lerobot_episodes(out):
        files = []
        for i, image in enumerate(lerobot_rows(out, e).column("observation.images.front").to_pylist()):
            f = tmp_path / "frames" / f"{e['dataset_from_index'] + i:06}.jpg"
            f.parent.mkdir(exist_ok=True)
            f.write_bytes(image["bytes"])
            files.append(str(f))
        per_episode.append(compute_episode_stats({"observation.images.front": files}, image_feature))
    theirs = aggregate_stats(per_episode)["observation.images.front"]
    ours = stats["observation.images.front"]
    assert ours["mean"].shape == (3, 1, 1) and int(ours["count"][0]) == int(theirs["count"][0])
    for k in ["min", "max", "mean", "std"]:
        np.testing.assert_allclose(np.asarray(ours[k]), np.asarray(theirs[k]), atol=2 / 255, err_msg=k)


def test_lerobot_decodes_the_video_export(tmp_path):
    """`--images video`: LeRobot decodes each queried frame from the MP4 (pyav or torchcodec),
    close to the source JPEG of that frame and farther from another route's."""
    from PIL import Image

    needs_ffmpeg()
    os.environ["HF_HUB_OFFLINE"] = "1"
    raw, ds, _, video = export_video(tmp_path)
    lr = lerobot_dataset.LeRobotDataset("pdd/synthetic-video", root=video)
    by_key = frames_by_route(ds)
    episodes = lerobot_episodes(video)
    assert len(lr) == sum(e["length"] for e in episodes)
    for e in episodes[:: max(1, len(episodes) // 6)]:
        other = episodes[(e["episode_index"] + len(episodes) // 2) % len(episodes)]
        for i in (e["dataset_from_index"], (e["dataset_from_index"] + e["dataset_to_index"]) // 2, e["dataset_to_index"] - 1):
            x = lr[i]
            got = x["observation.images.front"].permute(1, 2, 0).numpy() * 255
            jpeg = lambda k, f: np.asarray(Image.open(raw / by_key[k].loc[f, "image_path"]).convert("RGB"), dtype=np.float64)  # noqa: E731
            own = np.abs(got - jpeg((e["driver_id"], e["route_id"]), int(x["pdd.frame"]))).mean()
            okey = (other["driver_id"], other["route_id"])
            far = np.abs(got - jpeg(okey, by_key[okey].index[0])).mean()
            assert own < 8 and own < far, (i, own, far)
