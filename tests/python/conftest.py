"""Shared helpers of the Python tests: the `pdd` binary (PDD_BIN, default target/debug/pdd),
a small converted synthetic dataset, its export, and its frames by (driver, route)."""
import json
import os
import pathlib
import subprocess

import pyarrow.dataset as pads

ROOT = pathlib.Path(__file__).resolve().parents[2]
PDD = os.environ.get("PDD_BIN", str(ROOT / "target" / "debug" / "pdd"))


def make_dataset(tmp, drivers=2):
    raw, out = tmp / "raw", tmp / "ds"
    subprocess.run([PDD, "synth", "--drivers", str(drivers), "--duration-scale", "0.2", "--image-size", "32x16", "--out", str(raw)], check=True, capture_output=True)
    subprocess.run([PDD, "convert", str(raw), "--out", str(out)], check=True, capture_output=True)
    return raw, out


# The feature groups of an export window and the dataset columns each holds, in order.
GROUPS = {
    "ego": ["x_m", "y_m", "yaw_deg", "speed_mps", "vx_mps", "vy_mps", "accel_lon_mps2", "accel_lat_mps2", "yaw_rate_dps"],
    "action": ["throttle", "brake", "steer"],
    "expert": ["expert_throttle", "expert_brake", "expert_steer", "expert_target_speed_mps"],
    "target": ["target_point_x_m", "target_point_y_m", "target_point_next_x_m", "target_point_next_y_m"],
}


def export(tmp, fmt, drivers=3, extra=()):
    """A 3-driver dataset split with one OOD driver and exported as `fmt` in 3-frame windows
    (with `extra` export flags): (raw root, dataset, the split file's content, the export
    folder)."""
    raw, ds = make_dataset(tmp, drivers=drivers)
    splits = tmp / "splits.json"
    subprocess.run([PDD, "split", str(ds), "--out", str(splits), "--ood", "1"], check=True, capture_output=True)
    shards = tmp / "shards"
    subprocess.run(
        [PDD, "export", str(ds), "--splits", str(splits), "--out", str(shards), "--window", "3", "--stride", "2", "--shard-size", "200kB", "--format", fmt, *extra],
        check=True,
        capture_output=True,
    )
    return raw, ds, json.loads(splits.read_text()), shards


def expected_split(split, driver, route):
    """The export split of a (driver, route) log: None for an OOD driver's training route,
    which no split holds."""
    test = route in split["test_routes"]
    if driver in split["ood_drivers"]:
        return "ood_test" if test else None
    return "id_test" if test else "train"


def frames_by_route(ds):
    """The dataset's frames as pandas frames indexed by frame, one per (driver, route)."""
    frames = pads.dataset(str(ds / "frames"), format="parquet", partitioning="hive").to_table().to_pandas()
    frames["driver_id"] = frames["driver_id"].astype(str)
    frames["route_id"] = frames["route_id"].astype(str)
    return {k: g.set_index("frame") for k, g in frames.groupby(["driver_id", "route_id"])}


# LeRobot's feature key of each feature group in `pdd export --format lerobot`.
LEROBOT_KEYS = {"observation.state": "ego", "action": "action", "observation.expert_action": "expert", "observation.target_point": "target"}


def lerobot_episodes(out):
    """The episodes table of a LeRobot export, as dicts in episode order."""
    import pyarrow.parquet as pq

    return [row for f in sorted((out / "meta/episodes").glob("*/*.parquet")) for row in pq.read_table(f).to_pylist()]


def lerobot_rows(out, episode):
    """The data rows of one episode of a LeRobot export, as a pyarrow table."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    info = json.loads((out / "meta/info.json").read_text())
    path = out / info["data_path"].format(chunk_index=episode["data/chunk_index"], file_index=episode["data/file_index"])
    t = pq.read_table(path)
    return t.filter(pc.equal(t.column("episode_index"), episode["episode_index"]))


def needs_ffmpeg():
    """Skips a test of `--images video` where no ffmpeg is found, unless PDD_REQUIRE_FFMPEG
    is set (as .ci/run does after installing Debian's)."""
    import shutil

    import pytest

    if not (os.environ.get("PDD_FFMPEG") or shutil.which("ffmpeg")) and not os.environ.get("PDD_REQUIRE_FFMPEG"):
        pytest.skip("no ffmpeg for --images video")


def export_video(tmp):
    """The 3-driver dataset of `export` as a LeRobot export with the camera as videos."""
    raw, ds, split, out = export(tmp, "lerobot")
    video = tmp / "lerobot-video"
    subprocess.run([PDD, "export", str(ds), "--splits", str(tmp / "splits.json"), "--out", str(video), "--format", "lerobot", "--images", "video"], check=True, capture_output=True)
    return raw, ds, split, video
