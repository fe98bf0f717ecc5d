#!/usr/bin/env python3
"""Issue 19's alignment targets over several policy seeds of one PDD: retraining alone moves
DMW's AS by more than the targets' margins (README: −0.05 on the default demo, +0.13 on seed
11 for one code change), so one seed cannot say whether a target holds.

    python benches/policy_seeds.py RUN_DIR SEED [SEED ...] [--pdd PDD] [--out DIR]

RUN_DIR is a pipeline run (`pdd demo --out`, a config's `run_dir`) with `dataset/`,
`embeddings/`, `augment/`, `split/splits.json`, `clusters/`, `policy/` and `policy-eval/`.
The seed of `policy/config.json` is that run's own policy and evaluation; every other seed is
trained with the same config (`pdd policy train --seed S`) into OUT/policy-seed-S and
evaluated as `pdd policy eval` does by default into OUT/eval-seed-S (OUT defaults to
RUN_DIR/seeds; folders already there are reused, and pdd publishes a folder only when it is
complete). PDD is the `pdd` binary (default: `pdd` on PATH). Needs pyarrow (through
`policy_targets`).

Prints one row per seed (DMW without instruction: DS, SR, collisions, AS ID / OOD, balanced
ID / OOD; no profile's and MORL-PD-like's balanced ID), then the median and the range over the
seeds, and in how many seeds each alignment target holds.
"""

import json
import pathlib
import statistics
import subprocess
import sys

from policy_targets import Evaluation


def arguments():
    args = sys.argv[1:]
    opts = {"--pdd": "pdd", "--out": None}
    for name in list(opts):
        while name in args:
            i = args.index(name)
            opts[name] = args[i + 1]
            del args[i : i + 2]
    if len(args) < 2:
        sys.exit(__doc__)
    run = pathlib.Path(args[0])
    try:
        seeds = [int(s) for s in args[1:]]
    except ValueError:
        sys.exit(f"error: the seeds must be integers, got {args[1:]}")
    out = pathlib.Path(opts["--out"]) if opts["--out"] else run / "seeds"
    return run, seeds, opts["--pdd"], out


def run_pdd(cmd):
    print("$ " + " ".join(str(c) for c in cmd), file=sys.stderr, flush=True)
    done = subprocess.run([str(c) for c in cmd], stdout=subprocess.DEVNULL)
    if done.returncode != 0:
        sys.exit(f"error: {cmd[0]} {cmd[1]} {cmd[2]} failed with exit code {done.returncode}")


def eval_dir(run, seed, own_seed, pdd, out):
    """The evaluation of policy seed `seed`: the run's own, or trained and evaluated here."""
    if seed == own_seed:
        return run / "policy-eval"
    policy, ev = out / f"policy-seed-{seed}", out / f"eval-seed-{seed}"
    out.mkdir(parents=True, exist_ok=True)
    if not (policy / "artifact.json").is_file():
        run_pdd([pdd, "policy", "train", run / "dataset", "--embeddings", run / "embeddings", "--augment", run / "augment",
                 "--splits", run / "split" / "splits.json", "--config", run / "policy" / "config.json", "--seed", seed,
                 "--out", policy, "--force"])
    if not (ev / "eval.json").is_file():
        run_pdd([pdd, "policy", "eval", policy, run / "dataset", "--embeddings", run / "embeddings",
                 "--clusters", run / "clusters", "--out", ev, "--force"])
    return ev


def figures(ev):
    m = Evaluation(ev)
    d = "dmw/none"
    return {
        "DS": m.ds_of(d),
        "SR %": m.sr_of(d),
        "collisions": m.count(d, "collision"),
        "AS ID": m.as_mean(d, "id"),
        "AS OOD": m.as_mean(d, "ood"),
        "bal ID": m.bal(d),
        "bal OOD": m.bal(d, split="ood"),
        "no-profile bal": m.bal("no-profile/none"),
        "MORL bal": m.bal("pref-vector/none"),
        "k": m.k0,
    }


TARGETS = [
    ("AS ID >= 0.78", lambda f: f["AS ID"] >= 0.78),
    ("balanced ID >= 0.70", lambda f: f["bal ID"] >= 0.70),
    ("balanced >= no-profile's + 0.15", lambda f: f["bal ID"] >= f["no-profile bal"] + 0.15),
    ("balanced >= MORL-PD-like's + 0.10", lambda f: f["bal ID"] >= f["MORL bal"] + 0.10),
]


def main():
    run, seeds, pdd, out = arguments()
    own_seed = json.load(open(run / "policy" / "config.json")).get("seed")
    rows = [(s, figures(eval_dir(run, s, own_seed, pdd, out))) for s in seeds]
    cols = [c for c in rows[0][1] if c != "k"]
    fmt = lambda c, v: f"{v:g}" if c == "collisions" else (f"{v:.1f}" if c in ("DS", "SR %") else f"{v:.2f}")
    print(f"{run}: DMW without instruction, k = {rows[0][1]['k']}")
    print("| seed | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for s, f in rows:
        print(f"| {s}{' (the run)' if s == own_seed else ''} | " + " | ".join(fmt(c, f[c]) for c in cols) + " |")
    for name, agg in [("median", statistics.median), ("min", min), ("max", max)]:
        print(f"| {name} | " + " | ".join(fmt(c, agg([f[c] for _, f in rows])) for c in cols) + " |")
    for name, test in TARGETS:
        print(f"{name}: holds in {sum(1 for _, f in rows if test(f))} of {len(rows)} seeds")


if __name__ == "__main__":
    main()
