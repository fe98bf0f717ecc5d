#!/usr/bin/env python3
"""Issue 19's targets, measured on a `pdd policy eval` folder: prints each target, the
measured value and whether it holds.

    python benches/policy_targets.py EVAL_DIR [DATASET]

EVAL_DIR is `pdd policy eval --out` (the pipeline's `policy-eval/`); DATASET (default: the
`dataset` folder beside EVAL_DIR) gives the humans' accelerations on the same test routes.
Needs pyarrow. The base alone (identity residual) is the `base` source; the balanced AS,
the best constant and the profile bound come from the evaluation's alignment summary.
"""

import collections
import json
import pathlib
import sys

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as pads


def frames(root, routes=None):
    t = pads.dataset(root / "frames", format="parquet", partitioning="hive").to_table(columns=["accel_lon_mps2", "route_id"])
    if routes is not None:
        t = t.filter(pc.is_in(t["route_id"], value_set=pa.array(sorted(routes))))
    return t


def p95_abs(t):
    a = pc.abs(t["accel_lon_mps2"]).drop_null()
    return pc.quantile(a, q=0.95)[0].as_py() if len(a) else float("nan")


class Evaluation:
    """The figures of one `pdd policy eval` folder that the targets read, per source
    (`dmw/none`, `base`, ...): DS, SR, infraction counts, speed, the paper's AS per split,
    the balanced AS and the best constant per k (the first k: the silhouette's), the
    residual's 0.7-cell share."""

    def __init__(self, ev):
        self.ev = pathlib.Path(ev)
        eps = [json.loads(l) for l in open(self.ev / "episodes.jsonl")]
        self.by = collections.defaultdict(list)
        for e in eps:
            self.by[e["source"]].append(e)
        self.report = json.load(open(self.ev / "eval.json"))
        self.test_routes = {e["route_id"] for e in eps}
        self.summary = {}
        for at in self.report["tables"].get("alignment") or []:
            self.summary[at["k"]] = {r["source"]: r for r in at["rows"]}
        self.k0 = (self.report["tables"].get("alignment") or [{}])[0].get("k")

    def ds_of(self, src):
        return 100 * sum(e["driving_score"] for e in self.by[src]) / max(1, len(self.by[src]))

    def sr_of(self, src):
        return 100 * sum(e["success"] for e in self.by[src]) / max(1, len(self.by[src]))

    def count(self, src, kind):
        return sum(1 for e in self.by[src] for i in e["infractions"] if i["kind"].startswith(kind))

    def speed(self, src):
        for row in self.report["tables"]["table2"]:
            if row["source"] == src:
                return row["summary"]["metrics"].get("speed_mps") or float("nan")
        return float("nan")

    def as_mean(self, src, split):
        t3 = self.report["tables"].get("table3") or {}
        mean = (t3.get("id_mean") if split == "id" else t3.get("ood_mean")) or {}
        return mean.get(src, float("nan")) if isinstance(mean, dict) else float("nan")

    def cell07(self, src):
        tot = low = 0
        for e in self.by[src]:
            for c, n in e["cells"].items():
                tot += n
                low += n if int(c) // 7 == 0 else 0
        return low / max(1, tot)

    def bal(self, src, k=None, split="id"):
        row = self.summary.get(k or self.k0, {}).get(src) or {}
        v = row.get("balanced_" + split)
        return v if v is not None else float("nan")

    def constant(self, k=None):
        rows_k = self.summary.get(k or self.k0, {})
        return next((r for name, r in rows_k.items() if name.startswith("best constant")), {})


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    ev = pathlib.Path(sys.argv[1])
    ds = pathlib.Path(sys.argv[2]) if len(sys.argv) > 2 else ev.parent / "dataset"
    m = Evaluation(ev)
    by, summary, k0 = m.by, m.summary, m.k0
    ds_of, sr_of, count, speed, as_mean, cell07, bal, constant = m.ds_of, m.sr_of, m.count, m.speed, m.as_mean, m.cell07, m.bal, m.constant
    test_routes = m.test_routes

    human_p95 = p95_abs(frames(ds, test_routes))
    rows = []
    if "base" in by:
        rows += [
            ("base alone: DS >= 85", f"{ds_of('base'):.1f}", ds_of("base") >= 85),
            (f"base alone: collisions <= 25 (of {len(by['base'])})", str(count("base", "collision")), count("base", "collision") <= 25),
            ("base alone: stop-sign infractions", str(count("base", "stop_sign")), count("base", "stop_sign") == 0),
        ]
    for src in ["base", "no-profile/none", "dmw/none"]:
        if src not in by:
            continue
        roll = ev / "rollouts" / src / "dataset"
        p95 = p95_abs(frames(roll)) if roll.is_dir() else float("nan")
        rows.append((f"{src}: p95 |a_lon| within 0.5 of the humans' {human_p95:.2f}", f"{p95:.2f}", abs(p95 - human_p95) <= 0.5))
    if "dmw/none" in by:
        n = len(by["dmw/none"])
        rows += [
            ("dmw/none: DS >= 90", f"{ds_of('dmw/none'):.1f}", ds_of("dmw/none") >= 90),
            ("dmw/none: SR >= 80 %", f"{sr_of('dmw/none'):.1f}", sr_of("dmw/none") >= 80),
            (f"dmw/none: collisions (of {n})", str(count("dmw/none", "collision")), None),
            ("dmw/none: stop-sign infractions", str(count("dmw/none", "stop_sign")), count("dmw/none", "stop_sign") == 0),
            ("dmw/none: red lights", str(count("dmw/none", "red_light")), count("dmw/none", "red_light") == 0),
            ("dmw/none: AS ID >= 0.78", f"{as_mean('dmw/none', 'id'):.2f}", as_mean("dmw/none", "id") >= 0.78),
            ("dmw/none: residual 0.7 cell share < 30 %", f"{100 * cell07('dmw/none'):.1f} %", cell07("dmw/none") < 0.3),
        ]
        if k0 is not None:
            b = bal("dmw/none")
            c = constant()
            rows += [
                ("dmw/none: balanced AS ID >= 0.70", f"{b:.2f}", b >= 0.70),
                ("dmw/none: balanced AS >= no-profile's + 0.15", f"{b:.2f} vs {bal('no-profile/none'):.2f}", b >= bal("no-profile/none") + 0.15),
                ("dmw/none: balanced AS >= MORL-PD-like's + 0.10", f"{b:.2f} vs {bal('pref-vector/none'):.2f}", b >= bal("pref-vector/none") + 0.10),
                (
                    f"dmw/none: AS ID above the {c.get('source', 'best constant')}",
                    f"{as_mean('dmw/none', 'id'):.2f} vs {c.get('id') or float('nan'):.2f}",
                    as_mean("dmw/none", "id") > (c.get("id") or float("nan")),
                ),
            ]
            for k, rows_k in sorted(summary.items()):
                for name in ["dmw/none", "no-profile/none", "pref-vector/none", "profile bound"]:
                    r = rows_k.get(name)
                    if r:
                        rows.append((f"k = {k}: {name} AS ID / OOD, balanced ID / OOD", f"{r['id'] or float('nan'):.2f} / {r['ood'] or float('nan'):.2f}, {r['balanced_id'] or float('nan'):.2f} / {r['balanced_ood'] or float('nan'):.2f}", None))
    if "dmw/aggressive" in by and "dmw/conservative" in by:
        ratio = speed("dmw/aggressive") / speed("dmw/conservative")
        rows.append(("dmw: speed aggressive >= 1.15 x conservative", f"{ratio:.2f}", ratio >= 1.15))
        for st in ["conservative", "neutral", "aggressive"]:
            rows.append((f"dmw/{st}: DS >= 85", f"{ds_of('dmw/' + st):.1f}", ds_of("dmw/" + st) >= 85))
    for src in sorted(by):
        if src.endswith("/none") or "/" not in src:
            rows.append((f"{src}: DS, SR, collisions", f"{ds_of(src):.1f}, {sr_of(src):.1f} %, {count(src, 'collision')}", None))
    w = max(len(r[0]) for r in rows)
    for name, val, ok in rows:
        mark = "" if ok is None else ("holds" if ok else "MISSED")
        print(f"{name:<{w}}  {val:>18}  {mark}")


if __name__ == "__main__":
    main()
