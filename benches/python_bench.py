"""Benchmark of `import pdd`: Policy.decide and decide_batch per call, and Dataset.frames() of a
whole synthetic PDD against pyarrow reading the same files. Prints the medians and ratios of
one run.

    pip install ./python            # the release build (the figures are meaningless on a dev build)
    PDD_BIN=target/debug/pdd python benches/python_bench.py [--drivers 30] [--work DIR]

It writes the default synthetic PDD (30 drivers) and trains the policy of a short pipeline on
it (default network width, short training: the decision's cost depends on the network's
shape, not on how long it trained)."""
import argparse
import json
import os
import pathlib
import shutil
import statistics
import subprocess
import tempfile
import time

import pyarrow.dataset as pads
import pyarrow.parquet as pq

import pdd

CONFIG = """
run_dir = "{run}"
[synth]
drivers = {drivers}
[split]
ood = {ood}
[encoders.model]
embedding_dim = 64
[encoders.model.train]
epochs = 1
[policy.model]
variants = ["dmw", "no-profile"]
[policy.model.bc]
epochs = 1
[policy.model.grpo]
steps = 50
eval_every = 50
[policy_eval]
enabled = false
[study]
enabled = false
"""


def median_s(f, n):
    out = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--drivers", type=int, default=30)
    ap.add_argument("--work", type=pathlib.Path, default=None)
    a = ap.parse_args()
    work = a.work or pathlib.Path(tempfile.mkdtemp(prefix="pdd-pybench-"))
    work.mkdir(parents=True, exist_ok=True)
    run = work / "run"
    cfg = work / "pdd.toml"
    cfg.write_text(CONFIG.format(run=run, drivers=a.drivers, ood=5 if a.drivers >= 12 else 1))
    t = time.perf_counter()
    pdd.pipeline_run(config=cfg)
    print(f"pipeline (synth .. policy-train) {time.perf_counter() - t:.0f} s in {work}")

    ds_dir = run / "dataset"
    ds = pdd.Dataset(ds_dir)
    frames_dir = str(ds_dir / "frames")
    # Warm the page cache, then interleave the readers.
    ds.frames()
    pads.dataset(frames_dir, format="parquet", partitioning="hive").to_table()
    ours, theirs_ds, theirs_pq = [], [], []
    for _ in range(7):
        ours.append(median_s(ds.frames, 1))
        theirs_ds.append(median_s(lambda: pads.dataset(frames_dir, format="parquet", partitioning="hive").to_table(), 1))
        theirs_pq.append(median_s(lambda: pq.read_table(frames_dir), 1))
    rows = ds.frames().num_rows
    m_ours, m_ds, m_pq = statistics.median(ours), statistics.median(theirs_ds), statistics.median(theirs_pq)
    print(f"Dataset.frames(): {rows} rows of {len(ds.driver_ids())} drivers")
    print(f"  pdd.Dataset.frames()           {m_ours * 1e3:8.1f} ms")
    print(f"  pyarrow.dataset (hive) to_table {m_ds * 1e3:8.1f} ms   ratio pdd/pyarrow {m_ours / m_ds:.2f}")
    print(f"  pyarrow.parquet.read_table      {m_pq * 1e3:8.1f} ms   ratio pdd/pyarrow {m_ours / m_pq:.2f}")

    splits = json.loads((run / "split" / "splits.json").read_text())
    driver, route = splits["id_drivers"][0], splits["test_routes"][0]
    trace = work / "trace.json"
    binary = os.environ.get("PDD_BIN") or shutil.which("pdd")
    if binary is None:
        raise SystemExit("the benchmark reads observations from `pdd sim --trace`: set PDD_BIN or put pdd on PATH (any build: it only writes the observations)")
    subprocess.run([binary, "sim", str(ds_dir), "--driver", driver, "--route", route, "--policy", str(run / "policy"), "--variant", "dmw",
                    "--embeddings", str(run / "embeddings"), "--trace", str(trace)], check=True, capture_output=True)
    obs = [s["observation"] for s in json.loads(trace.read_text())["steps"]]
    for variant in ["dmw", "no-profile"]:
        policy = pdd.Policy.load(run / "policy", variant=variant, embeddings=run / "embeddings")
        k = [0]

        def one():
            policy.decide(obs[k[0] % len(obs)], driver)
            k[0] += 1

        for _ in range(50):
            one()
        single = median_s(one, 2000)
        batch = (obs * (64 // len(obs) + 1))[:64]
        for _ in range(10):
            policy.decide_batch(batch, driver)
        many = median_s(lambda: policy.decide_batch(batch, driver), 300)
        print(f"Policy {variant}: decide {single * 1e3:.3f} ms (median of 2000), decide_batch(64) {many * 1e3:.3f} ms (median of 300)")


if __name__ == "__main__":
    main()
