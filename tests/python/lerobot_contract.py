"""The LeRobot v3.0 contract of `pdd export --format lerobot`, checked with pyarrow alone (no
lerobot install): every meta file has the fields LeRobot reads, the episode index ranges
tile the data, every row's timestamp is frame_index / fps. `problems(root)` lists what is
wrong (empty when the export is sound); run as a script to check a folder:
`python tests/python/lerobot_contract.py DIR`."""
import json
import math
import pathlib
import sys

import pyarrow.parquet as pq

INFO_FIELDS = {
    "codebase_version": str, "fps": int, "features": dict, "total_episodes": int, "total_frames": int,
    "total_tasks": int, "chunks_size": int, "data_files_size_in_mb": int, "video_files_size_in_mb": int,
    "data_path": str, "robot_type": str, "splits": dict,
}
EPISODE_COLUMNS = ["episode_index", "tasks", "length", "data/chunk_index", "data/file_index", "dataset_from_index", "dataset_to_index"]
STATS_KEYS = ["min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"]
BOOKKEEPING = ["timestamp", "frame_index", "episode_index", "index", "task_index"]


def problems(root):
    root = pathlib.Path(root)
    out = []
    try:
        info = json.loads((root / "meta/info.json").read_text())
    except (OSError, ValueError) as e:
        return [f"meta/info.json: {e}"]
    for k, t in INFO_FIELDS.items():
        if k not in info:
            out.append(f"meta/info.json: no `{k}`")
        elif not isinstance(info[k], t) or isinstance(info[k], bool):
            out.append(f"meta/info.json: `{k}` is {type(info[k]).__name__}, not {t.__name__}")
    if "video_path" not in info:
        out.append("meta/info.json: no `video_path`")
    if out:
        return out
    if info["codebase_version"] != "v3.0":
        out.append(f"meta/info.json: codebase_version {info['codebase_version']!r}, not 'v3.0'")
    if info["data_path"] != "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet":
        out.append(f"meta/info.json: data_path {info['data_path']!r}")
    features, fps = info["features"], info["fps"]
    for k in BOOKKEEPING:
        if k not in features:
            out.append(f"meta/info.json: no feature `{k}`")
    for k, f in features.items():
        if not {"dtype", "shape", "names"} <= set(f):
            out.append(f"meta/info.json: feature `{k}` lacks dtype, shape or names")
        elif f["names"] is not None and f["dtype"] not in ("image", "video") and len(f["names"]) != math.prod(f["shape"]):
            out.append(f"meta/info.json: feature `{k}` has {len(f['names'])} names for shape {f['shape']}")

    tasks = pq.read_table(root / "meta/tasks.parquet")
    meta = json.loads(tasks.schema.metadata.get(b"pandas", b"{}"))
    index_cols = meta.get("index_columns", [])
    if len(index_cols) != 1 or not isinstance(index_cols[0], str) or index_cols[0] not in tasks.column_names:
        out.append("meta/tasks.parquet: the task strings are not the pandas index")
        task_names = []
    else:
        task_names = tasks.column(index_cols[0]).to_pylist()
        if tasks.column("task_index").to_pylist() != list(range(tasks.num_rows)):
            out.append("meta/tasks.parquet: task_index is not 0..n in row order")
    if tasks.num_rows != info["total_tasks"]:
        out.append(f"meta/tasks.parquet: {tasks.num_rows} tasks, info says {info['total_tasks']}")

    ep_files = sorted((root / "meta/episodes").glob("*/*.parquet"))
    if not ep_files:
        return out + ["meta/episodes: no episodes file"]
    episodes = [row for f in ep_files for row in pq.read_table(f).to_pylist()]
    missing = [c for c in EPISODE_COLUMNS if c not in episodes[0]] if episodes else []
    if missing:
        return out + [f"meta/episodes: no column {', '.join(missing)}"]
    if len(episodes) != info["total_episodes"]:
        out.append(f"meta/episodes: {len(episodes)} episodes, info says {info['total_episodes']}")
    start = 0
    for i, e in enumerate(episodes):
        if e["episode_index"] != i:
            out.append(f"meta/episodes: row {i} has episode_index {e['episode_index']}")
        if e["dataset_from_index"] != start or e["dataset_to_index"] - e["dataset_from_index"] != e["length"]:
            out.append(f"meta/episodes: episode {i}: [{e['dataset_from_index']}, {e['dataset_to_index']}) does not follow {start} with length {e['length']}")
        start = e["dataset_to_index"]
        if any(t not in task_names for t in e["tasks"]):
            out.append(f"meta/episodes: episode {i}: a task not in tasks.parquet")
    if start != info["total_frames"]:
        out.append(f"meta/episodes: the episodes hold {start} frames, info says {info['total_frames']}")
    covered = 0
    for name, r in sorted(info["splits"].items()):
        a, b = (int(x) for x in r.split(":"))
        covered += b - a
        if not 0 <= a <= b <= len(episodes):
            out.append(f"meta/info.json: split {name} {r} outside the episodes")
    if covered != len(episodes):
        out.append(f"meta/info.json: the splits cover {covered} of {len(episodes)} episodes")

    by_file = {}
    for e in episodes:
        by_file.setdefault((e["data/chunk_index"], e["data/file_index"]), []).append(e)
    frames = 0
    for (c, f), eps in sorted(by_file.items()):
        rel = info["data_path"].format(chunk_index=c, file_index=f)
        path = root / rel
        if not path.exists():
            out.append(f"{rel}: missing")
            continue
        t = pq.read_table(path)
        frames += t.num_rows
        for k, feat in features.items():
            if feat["dtype"] != "video" and k not in t.column_names:
                out.append(f"{rel}: no column `{k}`")
        for k in t.column_names:
            if k not in features:
                out.append(f"{rel}: column `{k}` is not in info.json's features")
        cols = {k: t.column(k).to_pylist() for k in BOOKKEEPING if k in t.column_names}
        if len(cols) < len(BOOKKEEPING):
            continue
        pos = {e["episode_index"]: e for e in eps}
        for row in range(t.num_rows):
            ep = pos.get(cols["episode_index"][row])
            fi, ts = cols["frame_index"][row], cols["timestamp"][row]
            if ep is None:
                out.append(f"{rel}: row {row}: episode {cols['episode_index'][row]} is not listed in this file")
                break
            if cols["index"][row] != ep["dataset_from_index"] + fi:
                out.append(f"{rel}: row {row}: index {cols['index'][row]}, not dataset_from_index + frame_index")
                break
            if abs(ts - fi / fps) > 1e-4:
                out.append(f"{rel}: row {row}: timestamp {ts} is not frame_index / fps = {fi / fps}")
                break
    if frames != info["total_frames"]:
        out.append(f"data: {frames} rows, info says {info['total_frames']}")
    out += video_problems(root, info, episodes)

    stats = json.loads((root / "meta/stats.json").read_text())
    for k, f in features.items():
        if f["dtype"] == "string":
            continue
        if k not in stats:
            out.append(f"meta/stats.json: no statistics of `{k}`")
            continue
        for s in STATS_KEYS:
            v = stats[k].get(s)
            if f["dtype"] in ("image", "video") and s != "count":
                # Per channel, shaped (3, 1, 1), in [0, 1].
                ok = isinstance(v, list) and len(v) == 3 and all(isinstance(c, list) and len(c) == 1 and isinstance(c[0], list) and len(c[0]) == 1 and 0 <= c[0][0] <= 1 for c in v)
                if not ok:
                    out.append(f"meta/stats.json: `{k}`.{s} is not 3 channels of [[value]] in [0, 1]")
                continue
            want = 1 if s == "count" else math.prod(f["shape"])
            if not isinstance(v, list) or len(v) != want:
                out.append(f"meta/stats.json: `{k}`.{s} is not a list of {want}")
    return out


def video_problems(root, info, episodes):
    """Video features: video_path, the files, and each episode's span in its file."""
    out = []
    keys = [k for k, f in info["features"].items() if f["dtype"] == "video"]
    if keys and info["video_path"] != "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4":
        out.append(f"meta/info.json: video_path {info['video_path']!r}")
    for k in keys:
        f = info["features"][k]
        if "video.fps" not in f.get("info", {}) or f["info"]["video.fps"] != info["fps"]:
            out.append(f"meta/info.json: feature `{k}` has no info.video.fps equal to fps")
        cols = [f"videos/{k}/{c}" for c in ("chunk_index", "file_index", "from_timestamp", "to_timestamp")]
        if episodes and any(c not in episodes[0] for c in cols):
            out.append(f"meta/episodes: no {', '.join(cols)}")
            continue
        ends = {}
        for e in episodes:
            c, fi, a, b = (e[c] for c in cols)
            rel = info["video_path"].format(video_key=k, chunk_index=c, file_index=fi)
            if not (root / rel).exists():
                out.append(f"{rel}: missing (episode {e['episode_index']})")
            if abs((b - a) - e["length"] / info["fps"]) > 1e-6 or abs(a - ends.get(rel, 0.0)) > 1e-6:
                out.append(f"meta/episodes: episode {e['episode_index']}: video span [{a}, {b}) is not its {e['length']} frames after the file's previous episode")
            ends[rel] = b
    return out


if __name__ == "__main__":
    found = problems(sys.argv[1])
    print("\n".join(found) or "the export keeps the LeRobot v3.0 contract")
    sys.exit(1 if found else 0)
