#!/usr/bin/env python3
"""Where a `pdd policy eval` folder's collisions happen: per source, the collisions by route
(with its scenario and the share of that route's episodes that collided), by what was hit
(the actor's kind and type, read from the dataset's actors table of the episode's driver and
route) and the median time of the collision.

    python benches/policy_collisions.py EVAL_DIR [DATASET] [--source NAME]

EVAL_DIR is `pdd policy eval --out` (the pipeline's `policy-eval/`); DATASET (default: the
`dataset` folder beside EVAL_DIR). Needs pyarrow. An actor the driver's log never saw (one
the simulator spawned on another schedule) is counted as `unlogged`.
"""

import collections
import json
import pathlib
import statistics
import sys

import pyarrow.parquet as pq


def actor_types(ds, driver, route, cache):
    """{actor_id: "kind:type"} of one logged route."""
    key = (driver, route)
    if key not in cache:
        f = ds / "actors" / f"driver_id={driver}" / f"route_id={route}" / "part-0.parquet"
        rows = pq.read_table(f, columns=["actor_id", "kind", "type"]).to_pylist() if f.exists() else []
        cache[key] = {r["actor_id"]: f"{r['kind']}:{r['type']}" for r in rows}
    return cache[key]


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    only = sys.argv[sys.argv.index("--source") + 1] if "--source" in sys.argv else None
    if only is not None:
        args.remove(only)
    if not args:
        sys.exit(__doc__)
    ev = pathlib.Path(args[0])
    ds = pathlib.Path(args[1]) if len(args) > 1 else ev.parent / "dataset"
    eps = [json.loads(line) for line in open(ev / "episodes.jsonl")]
    by = collections.defaultdict(list)
    for e in eps:
        by[e["source"]].append(e)
    cache = {}
    for source, es in by.items():
        if only is not None and source != only:
            continue
        per_route, hit, times = collections.Counter(), collections.Counter(), collections.defaultdict(list)
        episodes = collections.Counter(e["route_id"] for e in es)
        scenario = {e["route_id"]: e["scenario"] for e in es}
        collided = 0
        for e in es:
            hits = [i for i in e["infractions"] if i["kind"].startswith("collision")]
            collided += bool(hits)
            for i in hits:
                per_route[e["route_id"]] += 1
                times[e["route_id"]].append(i.get("time_s") or float("nan"))
                aid = i.get("with_id")
                hit[actor_types(ds, e["driver_id"], e["route_id"], cache).get(aid, "unlogged") if aid is not None else i["kind"]] += 1
        print(f"{source}: {len(es)} episodes, {collided} with a collision, {sum(per_route.values())} collisions")
        for route, n in per_route.most_common():
            print(f"  {route} {scenario[route]}: {n} in {episodes[route]} episodes, median time {statistics.median(times[route]):.1f} s")
        for what, n in hit.most_common():
            print(f"  hit {what}: {n}")


if __name__ == "__main__":
    main()
