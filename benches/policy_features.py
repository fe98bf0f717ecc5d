#!/usr/bin/env python3
"""Where a policy's roll-outs sit in the clusters' feature space, driver by driver, beside
the drivers' own logs of the same test routes: the cause behind an Alignment Score.

    python benches/policy_features.py EVAL_DIR [CLUSTERS_DIR] [HUMAN_STATS_DIR] [--source S ...]

EVAL_DIR is `pdd policy eval --out` (the pipeline's `policy-eval/`); CLUSTERS_DIR (default:
`clusters` beside it) is `pdd cluster --out`; HUMAN_STATS_DIR (default: `stats` beside it)
is `pdd stats` of the dataset. Every value is route-normalized as `pdd cluster` does (the
standard score against the in-distribution drivers on that route, `route_reference` of
clusters.json) and averaged over a driver's test routes. Per source and feature it prints
the feature's clustering weight, the mean over drivers (the humans' beside it), the spread
across drivers (standard deviation; its ratio to the humans'), and the correlation across
drivers of the source's value with the driver's own. A policy that drives alike for every
profile has a spread near 0 whatever its mean. Then, per source with residual cells in
`episodes.jsonl`, the residual's speed scale: each conditioning driver's mean over its
roll-outs of their mean scale over frames, its spread across drivers beside the spread of the drivers' own
`speed_over_expert_ratio` on the same routes (not route-normalized), and their correlation.
Needs pyarrow.
"""

import math
import json
import pathlib
import sys

import pyarrow.parquet as pq


def per_driver(table, names, refs, routes):
    """driver -> feature -> mean of route-normalized values over `routes`."""
    cols = table.to_pydict()
    sums = {}
    for i, (d, r) in enumerate(zip(cols["driver_id"], cols["route_id"])):
        if r not in routes or r not in refs:
            continue
        ref = refs[r]
        for j, n in enumerate(names):
            v, m, s = cols[n][i], ref["mean"][j], ref["std"][j]
            if v is None or m is None or s is None or not math.isfinite(v) or s <= 1e-12:
                continue
            acc = sums.setdefault(d, {}).setdefault(n, [0.0, 0])
            acc[0] += (v - m) / s
            acc[1] += 1
    return {d: {n: a[0] / a[1] for n, a in f.items()} for d, f in sums.items()}


def mean(xs):
    return sum(xs) / len(xs) if xs else float("nan")


def std(xs):
    m = mean(xs)
    return math.sqrt(mean([(x - m) ** 2 for x in xs])) if len(xs) > 1 else float("nan")


def corr(xs, ys):
    mx, my, sx, sy = mean(xs), mean(ys), std(xs), std(ys)
    if not (sx > 0 and sy > 0):
        return float("nan")
    return mean([(x - mx) * (y - my) for x, y in zip(xs, ys)]) / (sx * sy)


def source_options(doc):
    """The `--source S` options of the command line and the other arguments (exits with `doc`
    when there are none)."""
    args = list(sys.argv[1:])
    sources = []
    while "--source" in args:
        i = args.index("--source")
        sources.append(args[i + 1])
        del args[i : i + 2]
    if not args:
        sys.exit(doc)
    return sources, args


def arguments(doc):
    """EVAL_DIR [CLUSTERS_DIR] [HUMAN_STATS_DIR] [--source S ...] from the command line:
    (sources, eval dir, human stats dir, clusters.json read)."""
    sources, args = source_options(doc)
    ev = pathlib.Path(args[0])
    cl = pathlib.Path(args[1]) if len(args) > 1 else ev.parent / "clusters"
    hs = pathlib.Path(args[2]) if len(args) > 2 else ev.parent / "stats"
    return sources, ev, hs, json.load(open(cl / "clusters.json"))


def rollout_folder(ev, source, name, probe):
    """A folder of a source's roll-outs without an instruction: rollouts/SOURCE/NAME, or
    rollouts/SOURCE/none/NAME for the variants that read instructions, where NAME/PROBE
    exists (None if neither)."""
    for p in (ev / "rollouts" / source / name, ev / "rollouts" / source / "none" / name):
        if (p / probe).exists():
            return p
    return None


def rollout_stats(ev, source):
    """A source's roll-outs' route_stats.parquet without an instruction (None if none)."""
    p = rollout_folder(ev, source, "stats", "route_stats.parquet")
    return p / "route_stats.parquet" if p else None


def main():
    sources, ev, hs, clusters = arguments(__doc__)
    names, refs = clusters["features"], clusters.get("route_reference") or {}
    weight = {f["feature"]: f["weight"] for f in clusters.get("feature_reliability", [])}
    roll = ev / "rollouts"

    if not sources:
        sources = sorted(p.name for p in roll.iterdir() if rollout_stats(ev, p.name))
    missing = [s for s in sources if not rollout_stats(ev, s)]
    if missing:
        sys.exit(f"no roll-out statistics for {', '.join(missing)} under {roll}")
    tables = {s: pq.read_table(rollout_stats(ev, s), columns=["driver_id", "route_id"] + names) for s in sources}
    routes = set()
    for t in tables.values():
        routes |= set(t.column("route_id").to_pylist())
    human = per_driver(pq.read_table(hs / "route_stats.parquet", columns=["driver_id", "route_id"] + names), names, refs, routes)
    print(f"{len(routes)} test routes; features route-normalized; spread = std across drivers (ratio to the humans'), r = correlation with the driver's own logs")
    print(f"{'source':<22} {'feature':<26} {'weight':>6} {'mean':>6} {'human':>6} {'spread':>6} {'ratio':>6} {'r':>6}")
    for s in sources:
        got = per_driver(tables[s], names, refs, routes)
        for n in names:
            ds = sorted(d for d in got if n in got[d] and d in human and n in human[d])
            xs, ys = [got[d][n] for d in ds], [human[d][n] for d in ds]
            if not ds:
                continue
            sh, sx = std(ys), std(xs)
            ratio = sx / sh if sh > 0 else float("nan")
            print(f"{s:<22} {n:<26} {weight.get(n, float('nan')):>6.2f} {mean(xs):>+6.2f} {mean(ys):>+6.2f} {sx:>6.2f} {ratio:>6.2f} {corr(xs, ys):>+6.2f}")
    speed_scales(ev, sources, hs)


def speed_scales(ev, sources, hs):
    """Per source: the spread across drivers of the residual's mean speed scale in closed loop
    against the spread of the drivers' own speed over the expert's target, and their correlation."""
    episodes = ev / "episodes.jsonl"
    if not episodes.exists():
        return
    own = {}
    t = pq.read_table(hs / "route_stats.parquet", columns=["driver_id", "route_id", "speed_over_expert_ratio"]).to_pydict()
    for d, r, v in zip(t["driver_id"], t["route_id"], t["speed_over_expert_ratio"]):
        if v is not None and math.isfinite(v):
            own[(d, r)] = v
    printed = False
    rollouts = [json.loads(line) for line in open(episodes)]
    for s in sources:
        frames, routes = {}, {}
        for e in rollouts:
            if e.get("source") not in (s, s + "/none") or not e.get("cells"):
                continue
            n = sum(e["cells"].values())
            if n == 0:
                continue
            # Each roll-out counts once, as each (driver, route) does in the AS.
            acc = frames.setdefault(e["driver_id"], [0.0, 0])
            acc[0] += sum((0.7 + (int(c) // 7) / 10) * k for c, k in e["cells"].items()) / n
            acc[1] += 1
            routes.setdefault(e["driver_id"], []).append(e["route_id"])
        ds = sorted(d for d in frames if any((d, r) in own for r in routes[d]))
        if len(ds) < 2:
            continue
        if not printed:
            print(f"\n{'source':<22} {'drivers':>7} {'scale spread':>12} {'own ratio spread':>16} {'r':>6}")
            printed = True
        xs = [frames[d][0] / frames[d][1] for d in ds]
        ys = [mean([own[(d, r)] for r in routes[d] if (d, r) in own]) for d in ds]
        print(f"{s:<22} {len(ds):>7} {std(xs):>12.3f} {std(ys):>16.3f} {corr(xs, ys):>+6.2f}")


if __name__ == "__main__":
    main()
