"""Read `pdd export` shards into a PyTorch DataLoader.

WebDataset tar shards are plain tar files: the files of one sample share a key
(`<key>.json`, `<key>.ego.npy`, `<key>.action.npy`, `<key>.expert.npy`, `<key>.target.npy`,
and `<key>.<i>.jpg` or `<key>.thumbs.npy`). Parquet shards (`--format parquet`) hold one row
per sample, the arrays flattened (their shapes are in index.json). Reading needs NumPy (and
pyarrow for Parquet); torch (and Pillow, to decode JPEGs) only for the DataLoader part.

usage: python examples/pytorch_loader.py SHARDS_DIR [SPLIT=train]
"""
import io
import json
import os
import sys
import tarfile

import numpy as np


def read_index(shards_dir):
    with open(os.path.join(shards_dir, "index.json")) as f:
        return json.load(f)


def iter_samples(tar_path):
    """Yields one dict per sample: meta (the JSON), the feature arrays, and `images` (a list
    of JPEG bytes, or a uint8 array of thumbnails)."""
    current, sample = None, None
    with tarfile.open(tar_path) as tar:
        for member in tar:
            key, _, ext = member.name.partition(".")
            if key != current:
                if sample is not None:
                    yield finish(sample)
                current, sample = key, {"key": key, "jpegs": {}}
            data = tar.extractfile(member).read()
            if ext == "json":
                sample["meta"] = json.loads(data)
            elif ext.endswith(".jpg"):
                sample["jpegs"][int(ext.split(".")[0])] = data
            elif ext.endswith(".npy"):
                sample[ext[: -len(".npy")]] = np.load(io.BytesIO(data))
    if sample is not None:
        yield finish(sample)


def finish(sample):
    jpegs = sample.pop("jpegs")
    sample["images"] = sample.pop("thumbs") if "thumbs" in sample else [jpegs[i] for i in sorted(jpegs)]
    return sample


GROUPS = ("ego", "action", "expert", "target")


def iter_parquet_samples(path, index):
    """The same dicts as iter_samples, from a Parquet shard."""
    import pyarrow.parquet as pq

    shapes = {f["name"]: [int(d) for d in f["shape"]] for f in index["features"] if f["dtype"] in ("float32", "uint8")}
    for batch in pq.ParquetFile(path).iter_batches():
        for row in batch.to_pylist():
            s = {"key": row["key"], "meta": {k: row[k] for k in ("driver_id", "route_id", "split", "scenario", "scenario_type", "frames", "timestamps_s", "profile_text")}}
            for g in GROUPS:
                s[g] = np.asarray(row[g], dtype=np.float32).reshape(shapes[g])
            s["images"] = row["images"] if "images" in row else np.frombuffer(row["thumbs"], dtype=np.uint8).reshape(shapes["image"])
            yield s


def iter_shard(shards_dir, shard, index):
    path = os.path.join(shards_dir, shard["file"])
    return iter_parquet_samples(path, index) if index["shard_format"] == "parquet" else iter_samples(path)


def shard_paths(shards_dir, split):
    index = read_index(shards_dir)
    return [os.path.join(shards_dir, s["file"]) for s in index["shards"] if s["split"] == split]


def make_loader(shards_dir, split="train", batch_size=8):
    """A torch DataLoader over the split's shards (one shard per worker at a time)."""
    import torch
    from torch.utils.data import DataLoader, IterableDataset, get_worker_info

    index = read_index(shards_dir)

    class Shards(IterableDataset):
        def __init__(self, shards):
            self.shards = shards

        def __iter__(self):
            info = get_worker_info()
            mine = self.shards if info is None else self.shards[info.id :: info.num_workers]
            for shard in mine:
                for s in iter_shard(shards_dir, shard, index):
                    x = {k: torch.from_numpy(s[k]) for k in ("ego", "action", "expert", "target")}
                    if isinstance(s["images"], np.ndarray):
                        x["images"] = torch.from_numpy(s["images"])
                    else:
                        from PIL import Image
                        x["images"] = torch.stack([torch.from_numpy(np.array(Image.open(io.BytesIO(b)).convert("RGB"))) for b in s["images"]])
                    x["driver_id"] = s["meta"]["driver_id"]
                    yield x

    return DataLoader(Shards([s for s in index["shards"] if s["split"] == split]), batch_size=batch_size)


if __name__ == "__main__":
    shards, split = sys.argv[1], (sys.argv[2] if len(sys.argv) > 2 else "train")
    try:
        loader = make_loader(shards, split)
        batch = next(iter(loader))
        print({k: tuple(v.shape) if hasattr(v, "shape") else v[:2] for k, v in batch.items()})
    except ImportError:
        index = read_index(shards)
        first = next(iter_shard(shards, [s for s in index["shards"] if s["split"] == split][0], index))
        print("torch not installed; first sample:", first["key"], {k: v.shape for k, v in first.items() if hasattr(v, "shape")})
