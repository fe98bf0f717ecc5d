"""Read `pdd export` shards into a PyTorch DataLoader.

WebDataset tar shards are plain tar files: the files of one sample share a key
(`<key>.json`, `<key>.ego.npy`, `<key>.action.npy`, `<key>.expert.npy`, `<key>.target.npy`,
and `<key>.<i>.jpg` or `<key>.thumbs.npy`). This script needs only the standard library and
NumPy to read them; torch (and Pillow, to decode JPEGs) only for the DataLoader part.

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


def shard_paths(shards_dir, split):
    index = read_index(shards_dir)
    return [os.path.join(shards_dir, s["file"]) for s in index["shards"] if s["split"] == split]


def make_loader(shards_dir, split="train", batch_size=8):
    """A torch DataLoader over the split's shards (one shard per worker at a time)."""
    import torch
    from torch.utils.data import DataLoader, IterableDataset, get_worker_info

    class Shards(IterableDataset):
        def __init__(self, paths):
            self.paths = paths

        def __iter__(self):
            info = get_worker_info()
            mine = self.paths if info is None else self.paths[info.id :: info.num_workers]
            for p in mine:
                for s in iter_samples(p):
                    x = {k: torch.from_numpy(s[k]) for k in ("ego", "action", "expert", "target")}
                    if isinstance(s["images"], np.ndarray):
                        x["images"] = torch.from_numpy(s["images"])
                    else:
                        from PIL import Image
                        x["images"] = torch.stack([torch.from_numpy(np.array(Image.open(io.BytesIO(b)).convert("RGB"))) for b in s["images"]])
                    x["driver_id"] = s["meta"]["driver_id"]
                    yield x

    return DataLoader(Shards(shard_paths(shards_dir, split)), batch_size=batch_size)


if __name__ == "__main__":
    shards, split = sys.argv[1], (sys.argv[2] if len(sys.argv) > 2 else "train")
    try:
        loader = make_loader(shards, split)
        batch = next(iter(loader))
        print({k: tuple(v.shape) if hasattr(v, "shape") else v[:2] for k, v in batch.items()})
    except ImportError:
        first = next(iter_samples(shard_paths(shards, split)[0]))
        print("torch not installed; first sample:", first["key"], {k: v.shape for k, v in first.items() if hasattr(v, "shape")})
