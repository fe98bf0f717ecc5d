#!/usr/bin/env python3
"""What would lift a policy's Alignment Score: the AS recomputed after counterfactual edits of
its roll-outs' feature rows, each edit undoing one way the roll-outs differ from the drivers'
own logs of the same routes.

    python benches/policy_counterfactuals.py EVAL_DIR [CLUSTERS_DIR] [HUMAN_STATS_DIR] [--source S]
        [--skip-routes R01,R03]

Arguments as `benches/policy_features.py` (EVAL_DIR is `pdd policy eval --out`; the defaults
are `clusters` and `stats` beside it); the source defaults to `dmw`; `--skip-routes` leaves
those routes out of everything (the AS then rests on the other test routes). Each (driver, route)
roll-out is route-normalized, standardized with the clusters' scaler (missing values imputed
with its mean, as `pdd cluster` does) and given its nearest centroid, as `pdd align` assigns
it; the AS of a split is the mean over its drivers of the share of their routes assigned their
own cluster, the balanced AS the mean over clusters of that. The first line recomputes the
reported AS (collisions included). Then, with the roll-out rows that have the driver's own log
on that route:
- the group offset (the mean over rows of roll-out − human, per feature) removed, in all
  features and in each alone: whether the roll-outs sit off the humans as a group;
- the per-route offset (that mean on each route) removed: whether the policy drives some
  routes unlike the humans whatever the driver; and the same mean per scenario type (the
  splits' `test_routes_by_type`): how much of it a residual that knew only the route's
  scenario type could remove at best; and the base alone's per-route offset (its roll-outs
  against the same logs, source `base`) removed, or replaced by the expert's (source `expert`):
  how much a base that drove each route as the humans do, or as the expert does, would move
  the score, the residual unchanged;
- the roll-outs mapped affinely onto the humans' mean and standard deviation over rows;
- every value clipped to 3 route standard deviations (a blocked or cut-short roll-out sits
  5 to 10 below the humans on the speed);
- the human value put in one feature at a time: which feature's fidelity costs most;
- every route given the roll-outs' mean over the driver's routes (the per-route noise gone),
  and the same for the human logs (what a policy as faithful as the driver's own mean scores);
- each driver's own part (its mean deviation from the routes' means) stretched, feature by
  feature, to the humans' spread of it, alone and with the per-route offset removed: whether
  the roll-outs order the drivers right but too close together;
- only the roll-outs that completed their route (from `episodes.jsonl`; a blocked or
  collided one leaves its features off the humans' on that route).
It also prints, per feature, the roll-outs' standard deviation over rows as a share of the
humans' and the correlation with the human value row by row and driver by driver; the
variance over rows split into the routes' means, the drivers' means and the (driver, route)
interaction, for the roll-outs and the logs; and, on the speed over the expert's target, that
interaction route by route. Needs pyarrow.
"""

import json
import math
import sys

import pyarrow.parquet as pq

from policy_features import arguments, corr, mean, rollout_stats, std


def rows(path, names, refs):
    """(driver, route) -> route-normalized values (NaN where missing)."""
    t = pq.read_table(path, columns=["driver_id", "route_id"] + names).to_pydict()
    out = {}
    for i, (d, r) in enumerate(zip(t["driver_id"], t["route_id"])):
        if r not in refs:
            continue
        v = []
        for j, n in enumerate(names):
            x, m, s = t[n][i], refs[r]["mean"][j], refs[r]["std"][j]
            ok = x is not None and m is not None and s is not None and math.isfinite(x) and s > 1e-12
            v.append((x - m) / s if ok else float("nan"))
        out[(d, r)] = v
    return out


class Scorer:
    def __init__(self, clusters):
        self.sc, self.c = clusters["scaler"], clusters["centroids"]
        self.own = {d["driver_id"]: d["cluster"] for d in clusters["drivers"]}
        self.split = {d["driver_id"]: d["split"] for d in clusters["drivers"]}

    def assign(self, v):
        m, s, w = self.sc["mean"], self.sc["std"], self.sc["weight"]
        z = [0.0 if not math.isfinite(x) or s[j] <= 0 else (x - m[j]) / s[j] * w[j] for j, x in enumerate(v)]
        return min(range(len(self.c)), key=lambda c: sum((a - b) ** 2 for a, b in zip(z, self.c[c])))

    def score(self, table):
        """split -> (AS, balanced AS) of rows {(driver, route): values}."""
        out = {}
        for sp in ("id", "ood"):
            hits = {}
            for (d, r), v in table.items():
                if self.split.get(d) == sp:
                    hits.setdefault(d, []).append(self.assign(v) == self.own[d])
            per = {d: mean(h) for d, h in hits.items()}
            by = {}
            for d, x in per.items():
                by.setdefault(self.own[d], []).append(x)
            out[sp] = (mean(list(per.values())), mean([mean(v) for v in by.values()]))
        return out


def main():
    skip = set()
    if "--skip-routes" in sys.argv:
        i = sys.argv.index("--skip-routes")
        skip = set(sys.argv[i + 1].split(","))
        del sys.argv[i : i + 2]
    sources, ev, hs, clusters = arguments(__doc__)
    source = sources[0] if sources else "dmw"
    names, refs = clusters["features"], clusters.get("route_reference") or {}
    stats = rollout_stats(ev, source)
    if stats is None:
        sys.exit(f"no roll-out statistics for {source} under {ev / 'rollouts'}")
    s = Scorer(clusters)
    rolled = {k: v for k, v in rows(stats, names, refs).items() if k[0] in s.own and k[1] not in skip}
    human = rows(hs / "route_stats.parquet", names, refs)
    keys = sorted(k for k in rolled if k in human)
    n = len(names)

    def line(label, table):
        r = s.score(table)
        print(f"{label:<46} {r['id'][0]:>5.2f} / {r['ood'][0]:.2f}   {r['id'][1]:>5.2f} / {r['ood'][1]:.2f}")

    def both(j, k, table=rolled):
        return math.isfinite(table[k][j]) and math.isfinite(human[k][j])

    def offset(ks, table=rolled):
        """The mean over rows `ks` of `table` - human, per feature (0 where none has both)."""
        return [mean([table[k][j] - human[k][j] for k in ks if both(j, k, table)]) if any(both(j, k, table) for k in ks) else 0.0 for j in range(n)]

    def route_offsets(table):
        ks = [k for k in table if k in human]
        return {r: offset([k for k in ks if k[1] == r], table) for r in {k[1] for k in ks}}

    def shifted(by_key, only=None):
        return {k: [rolled[k][j] - (by_key(k)[j] if only in (None, j) else 0.0) for j in range(n)] for k in keys}

    print(f"{source}: {len(rolled)} roll-out rows, {len(keys)} with the driver's own log of the route")
    print(f"{'counterfactual':<46} {'AS ID / OOD':>12}   {'balanced ID / OOD':>17}")
    line("as reported (every roll-out)", rolled)
    line("as is (rows with a human log)", {k: rolled[k] for k in keys})
    group = offset(keys)
    line("group offset removed", shifted(lambda k: group))
    for j in range(n):
        line(f"  ... on {names[j]} alone", shifted(lambda k: group, j))
    by_route = route_offsets({k: rolled[k] for k in keys})
    line("per-route offset removed", shifted(lambda k: by_route[k[1]]))
    for j in range(n):
        line(f"  ... on {names[j]} alone", shifted(lambda k: by_route[k[1]], j))
    zero = [0.0] * n
    for r in sorted(by_route):
        line(f"  ... on route {r} alone", shifted(lambda k: by_route[k[1]] if k[1] == r else zero))
    # The base's share of them: its own per-route offsets (the base alone's roll-outs against
    # the same logs) removed, or replaced by the expert's (a base that drove each route as the
    # expert does, the residual unchanged).
    def source_offsets(src):
        path = rollout_stats(ev, src)
        return route_offsets({k: v for k, v in rows(path, names, refs).items() if k[1] not in skip}) if path else None

    base, expert = source_offsets("base"), source_offsets("expert")
    if base is not None and source != "base":
        line("the base alone's per-route offset removed", shifted(lambda k: base.get(k[1], zero)))
        if expert is not None:
            swap = {r: [b - e for b, e in zip(base[r], expert.get(r, base[r]))] for r in base}
            line("  ... replaced by the expert's", shifted(lambda k: swap.get(k[1], zero)))
    kinds = scenario_types(ev)
    if kinds:
        by_kind = {t: offset([k for k in keys if kinds.get(k[1]) == t]) for t in set(kinds.values())}
        line("per-scenario-type offset removed", shifted(lambda k: by_kind[kinds[k[1]]] if k[1] in kinds else zero))
    fin = [[k for k in keys if both(j, k)] for j in range(n)]
    mr = [(mean([rolled[k][j] for k in fin[j]]), std([rolled[k][j] for k in fin[j]])) for j in range(n)]
    mh = [(mean([human[k][j] for k in fin[j]]), std([human[k][j] for k in fin[j]])) for j in range(n)]
    affine = {k: [mh[j][0] + (x - mr[j][0]) * mh[j][1] / mr[j][1] if mr[j][1] > 0 else x for j, x in enumerate(rolled[k])] for k in keys}
    line("mapped onto the humans' mean and std", affine)
    line("clipped to +-3 route standard deviations", {k: [max(-3.0, min(3.0, x)) if math.isfinite(x) else x for x in rolled[k]] for k in keys})
    for j in range(n):
        line(f"human value on {names[j]}", {k: [human[k][i] if i == j else rolled[k][i] for i in range(n)] for k in keys})
    drivers = sorted({k[0] for k in keys})

    def driver_means(t):
        out = {}
        for d in drivers:
            ks = [k for k in keys if k[0] == d]
            out[d] = [mean([t[k][j] for k in ks if math.isfinite(t[k][j])]) if any(math.isfinite(t[k][j]) for k in ks) else float("nan") for j in range(n)]
        return out

    dr, dh = driver_means(rolled), driver_means(human)
    line("roll-outs' driver mean on every route", {k: dr[k[0]] for k in keys})
    line("human driver mean on every route", {k: dh[k[0]] for k in keys})
    # Each driver's own part (its mean deviation from the routes' means) stretched to the
    # humans' spread of it, feature by feature, with and without the per-route offset.
    gains, devs = [], []
    for j in range(n):
        (_, dev_r), (_, dev_h) = route_and_driver(rolled, fin[j], j), route_and_driver(human, fin[j], j)
        sr, sh = std(list(dev_r.values())), std(list(dev_h.values()))
        gains.append(sh / sr if sr > 0 else 1.0)
        devs.append(dev_r)
    stretched = {k: [x + (gains[j] - 1.0) * devs[j].get(k[0], 0.0) if math.isfinite(x) else x for j, x in enumerate(rolled[k])] for k in keys}
    line("driver part stretched to the humans' spread", stretched)
    line("  ... and the per-route offset removed", {k: [x - by_route[k[1]][j] for j, x in enumerate(v)] for k, v in stretched.items()})
    print("  stretch per feature: " + ", ".join(f"{names[j]} {gains[j]:.2f}" for j in range(n)))
    line("human logs (same rows)", {k: human[k] for k in keys})
    ends = episode_ends(ev, source)
    if ends:
        done = {k: v for k, v in rolled.items() if ends.get(k) == "completed"}
        counts = {}
        for k in rolled:
            counts[ends.get(k, "?")] = counts.get(ends.get(k, "?"), 0) + 1
        line("only roll-outs that completed the route", done)
        print("  roll-outs by end: " + ", ".join(f"{e} {c}" for e, c in sorted(counts.items())))
    print(f"\n{'feature':<26} {'offset':>6} {'row std ratio':>13} {'row r':>6} {'driver r':>8}")
    for j in range(n):
        ds = [d for d in drivers if math.isfinite(dr[d][j]) and math.isfinite(dh[d][j])]
        ratio = mr[j][1] / mh[j][1] if mh[j][1] > 0 else float("nan")
        row_r = corr([rolled[k][j] for k in fin[j]], [human[k][j] for k in fin[j]])
        print(f"{names[j]:<26} {group[j]:>+6.2f} {ratio:>13.2f} {row_r:>+6.2f} {corr([dr[d][j] for d in ds], [dh[d][j] for d in ds]):>+8.2f}")
    print(f"\nvariance over rows, split into route + driver + interaction (route-normalized units)")
    print(f"{'feature':<26} {'rows':>5} {'roll-outs':>24} {'human logs':>24}")
    for j in range(n):
        parts = [variance_parts(t, fin[j], j) for t in (rolled, human)]
        cells = ["{:.2f} + {:.2f} + {:.2f}".format(*p) for p in parts]
        print(f"{names[j]:<26} {len(fin[j]):>5} {cells[0]:>24} {cells[1]:>24}")
    rm, dm0 = route_and_driver(rolled, fin[0], 0)
    print(f"\n{names[0]} per route: the roll-outs' interaction variance, their min / median / max, the humans' min / max")
    for r in sorted(rm):
        v = sorted(rolled[k][0] for k in fin[0] if k[1] == r)
        h = [human[k][0] for k in fin[0] if k[1] == r]
        inter = mean([(rolled[k][0] - rm[r] - dm0[k[0]]) ** 2 for k in fin[0] if k[1] == r])
        print(f"{r:<8} {inter:>6.2f}   {v[0]:+6.2f} {v[len(v) // 2]:+6.2f} {v[-1]:+6.2f}   {min(h):+6.2f} {max(h):+6.2f}")


def scenario_types(ev):
    """Route -> scenario type of the test routes, from the splits the evaluation read ({} when
    they cannot be read)."""
    try:
        splits = json.load(open(json.load(open(ev / "eval.json"))["splits"]))
    except (OSError, KeyError, ValueError):
        return {}
    return {r: t for t, rs in (splits.get("test_routes_by_type") or {}).items() for r in rs}


def episode_ends(ev, source):
    """(driver, route) -> how the source's roll-out without instruction ended (`completed`,
    `blocked`, `collision`, ...), from `episodes.jsonl`."""
    path = ev / "episodes.jsonl"
    out = {}
    if path.exists():
        for line in open(path):
            e = json.loads(line)
            if e.get("source") in (source, source + "/none") and e.get("style") in (None, "none"):
                out[(e["driver_id"], e["route_id"])] = e.get("end")
    return out


def route_and_driver(table, keys, j):
    """Feature j over `keys`: each route's mean, and each driver's mean deviation from them."""
    rm = {r: mean([table[k][j] for k in keys if k[1] == r]) for r in {k[1] for k in keys}}
    dm = {d: mean([table[k][j] - rm[k[1]] for k in keys if k[0] == d]) for d in {k[0] for k in keys}}
    return rm, dm


def variance_parts(table, keys, j):
    """Feature j over `keys`: the mean squares over rows of the route means' deviation from
    the grand mean, of the drivers' mean deviation from their routes' means, and of what is
    left ((driver, route) interaction)."""
    g = mean([table[k][j] for k in keys])
    rm, dm = route_and_driver(table, keys, j)
    return (
        mean([(rm[r] - g) ** 2 for _, r in keys]),
        mean([dm[d] ** 2 for d, _ in keys]),
        mean([(table[(d, r)][j] - rm[r] - dm[d]) ** 2 for d, r in keys]),
    )


if __name__ == "__main__":
    main()
