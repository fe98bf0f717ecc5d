#!/usr/bin/env python3
"""Where a policy's time headway comes from, beside the drivers' own logs of the same test
routes: how it follows a moving vehicle, and how long it drives slowly with one ahead.

    python benches/policy_following.py EVAL_DIR [DATASET] [--source S ...]

EVAL_DIR is `pdd policy eval --out` (the pipeline's `policy-eval/`); DATASET (default: the
`dataset` folder beside EVAL_DIR) is the converted PDD, whose frames on the roll-outs' routes
are the humans'; the sources default to `dmw`. The clusters' `headway_mean_s` is the mean of
`headway_s` (distance to the front vehicle over the ego's speed, above 0.5 m/s) over a
route's frames, so it mixes two things this script prints apart:
- following: frames with a front vehicle within 40 m moving faster than 1 m/s and the ego
  faster than 1 m/s. Per driver (cluster from `clusters/clusters.json` beside EVAL_DIR, where
  there is one), the median headway there and the mean of the ego's speed over the
  leader's, the humans' beside each source's roll-outs conditioned on that driver, and the
  correlation across drivers of the two medians. A speed scale below 1 applied to the base's
  target leaves the ego slower than its leader, and the gap opens without end.
- slow frames: the share of the frames with a headway at each band of the ego's speed and
  their mean headway (a creep at 1 m/s 10 m behind a car reads 10 s), then per route the
  share of those frames below 2 m/s and, of these, the share behind a standing vehicle
  (slower than 0.5 m/s): waiting behind an obstacle rather than following.
Needs pyarrow.
"""

import json
import pathlib
import statistics
import sys

import pyarrow.dataset as pads

from policy_features import corr, mean, rollout_folder, source_options

COLUMNS = ["driver_id", "route_id", "speed_mps", "headway_s", "front_vehicle_distance_m", "front_vehicle_speed_mps"]
BANDS = [(0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, float("inf"))]


def rows(dataset, routes=None):
    """(driver, route, speed, headway, distance, leader speed) of every frame with a headway."""
    t = pads.dataset(pathlib.Path(dataset) / "frames", format="parquet", partitioning="hive").to_table(columns=COLUMNS).to_pydict()
    return [r for r in zip(*(t[c] for c in COLUMNS)) if r[3] is not None and (routes is None or r[1] in routes)]


def rollout_dataset(ev, source):
    """A source's roll-outs without an instruction (None if it has none)."""
    return rollout_folder(ev, source, "dataset", "frames")


def following(frames):
    """driver -> (median headway, mean speed over the leader's) while following."""
    per = {}
    for d, _, v, h, dist, vf in frames:
        if dist is not None and dist < 40.0 and vf is not None and vf > 1.0 and v > 1.0:
            per.setdefault(d, []).append((h, v / vf))
    return {d: (statistics.median(h for h, _ in xs), mean([r for _, r in xs])) for d, xs in per.items()}


def bands(frames):
    out = []
    for lo, hi in BANDS:
        hs = [h for _, _, v, h, _, _ in frames if lo <= v < hi]
        out.append(f"[{lo:g},{hi:g}) {len(hs) / max(1, len(frames)):.2f} {mean(hs) if hs else float('nan'):5.2f}")
    return " | ".join(out)


def slow_by_route(frames):
    """route -> (frames with a headway, share below 2 m/s, share of those behind a standing car)."""
    per = {}
    for _, r, v, _, _, vf in frames:
        n, slow, standing = per.get(r, (0, 0, 0))
        per[r] = (n + 1, slow + (v < 2.0), standing + (v < 2.0 and vf is not None and vf < 0.5))
    return {r: (n, slow / n, standing / slow if slow else float("nan")) for r, (n, slow, standing) in per.items()}


def main():
    sources, args = source_options(__doc__)
    ev = pathlib.Path(args[0])
    dataset = pathlib.Path(args[1]) if len(args) > 1 else ev.parent / "dataset"
    sources = sources or ["dmw"]
    missing = [s for s in sources if rollout_dataset(ev, s) is None]
    if missing:
        sys.exit(f"no roll-out dataset for {', '.join(missing)} under {ev / 'rollouts'}")
    clusters = ev.parent / "clusters" / "clusters.json"
    cluster = {d["driver_id"]: d["cluster"] for d in json.load(open(clusters))["drivers"]} if clusters.exists() else {}
    got = {s: rows(rollout_dataset(ev, s)) for s in sources}
    routes = {r[1] for fs in got.values() for r in fs}
    human = rows(dataset, routes)
    print(f"{len(routes)} routes with a front vehicle in the roll-outs; following: a front vehicle within 40 m faster than 1 m/s, the ego faster than 1 m/s")

    hf = following(human)
    sf = {s: following(fs) for s, fs in got.items()}
    print(f"{'driver':<7} {'cluster':>7} {'human headway s':>15} {'speed/leader':>12}" + "".join(f" {s + ' headway s':>16} {'speed/leader':>12}" for s in sources))
    for d in sorted(hf):
        line = f"{d:<7} {cluster.get(d, '-'):>7} {hf[d][0]:>15.2f} {hf[d][1]:>12.2f}"
        for s in sources:
            h, r = sf[s].get(d, (float("nan"), float("nan")))
            line += f" {h:>16.2f} {r:>12.2f}"
        print(line)
    for s in sources:
        ds = sorted(d for d in hf if d in sf[s])
        print(f"{s}: correlation across drivers of the following headway with the driver's own {corr([sf[s][d][0] for d in ds], [hf[d][0] for d in ds]):+.2f}")

    print("\nframes with a headway by the ego's speed (m/s): share, mean headway (s)")
    print(f"{'human':<14} {len(human):>7} frames  {bands(human)}")
    for s in sources:
        print(f"{s:<14} {len(got[s]):>7} frames  {bands(got[s])}")

    print("\nper route: frames with a headway, the share below 2 m/s, of those the share behind a standing vehicle")
    hr = slow_by_route(human)
    sr = {s: slow_by_route(fs) for s, fs in got.items()}
    print(f"{'route':<6} {'human':>22}" + "".join(f" {s:>22}" for s in sources))
    for r in sorted(routes):
        cells = [hr.get(r)] + [sr[s].get(r) for s in sources]
        print(f"{r:<6} " + " ".join(f"{c[0]:>8} {c[1]:>6.2f} {c[2]:>6.2f}" if c else f"{'-':>22}" for c in cells))


if __name__ == "__main__":
    main()
