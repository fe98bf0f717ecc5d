#!/usr/bin/env python3
"""The README's measured figures of the demo, printed from one run with the machine and the
build they came from. Rerun it whenever a change moves them, and copy what it prints:

    python3 benches/demo_figures.py [--pdd target/release/pdd] [--out DIR]
    python3 benches/demo_figures.py --from pdd-demo        # an existing demo folder, no timings

It runs `pdd demo --out DIR --json` (timed: wall clock and the peak RSS of the run), then reads
what the stages wrote: the pipeline's per-stage seconds, the encoders' last epoch
(`encoders/metrics.json`), the clusters (`clusters/clusters.json`: k, sizes, silhouette and
stability of each k, feature weights), the Alignment Score of the human logs
(`align/align_score.json`), the lane changes per driver against the latent aggressiveness (the raw
logs and `synth_truth.json`) and the closed-loop table (`policy-eval/episodes.jsonl` and
`eval.json`: DS, SR, collisions, speed, AS and the balanced AS per method without an
instruction). Standard library only.
"""

import argparse
import collections
import json
import os
import pathlib
import platform
import resource
import subprocess
import sys
import time


def machine():
    cpu = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(next(l for l in open("/proc/meminfo") if l.startswith("MemTotal")).split()[1])
        mem = f", {kb / 2**20:.0f} GiB"
    except (OSError, StopIteration):
        pass
    return f"{os.cpu_count()} cores ({cpu}){mem}, {platform.system()} {platform.release()}"


def build(pdd):
    version = subprocess.run([pdd, "--version"], capture_output=True, text=True).stdout.strip()
    profile = "release" if "/release/" in str(pdd) else ("dev" if "/debug/" in str(pdd) else "unknown profile")
    try:
        commit = subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    return f"{version}, {profile} build ({pdd}), commit {commit or '?'}"


def f(v, fmt="{:.2f}"):
    return "–" if v is None else fmt.format(v)


def pearson(xs, ys):
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    cov = sum((x - mx) * (y - my) for x, y in zip(xs, ys))
    vx, vy = sum((x - mx) ** 2 for x in xs), sum((y - my) ** 2 for y in ys)
    return cov / (vx * vy) ** 0.5 if vx and vy else float("nan")


def lane_changes(run):
    """Each driver's lane changes over its routes (the last frame's `lane_change_count` in the
    raw logs), against the latent aggressiveness of `synth_truth.json`."""
    raw = run / "raw"
    truth = json.load(open(raw / "synth_truth.json"))
    per_driver, per_route = {}, collections.defaultdict(list)
    for d in sorted((raw / "routes").iterdir()):
        for r in sorted(d.iterdir()):
            last = max((raw / "routes" / d.name / r.name / "anno").iterdir())
            opener = __import__("gzip").open if last.suffix == ".gz" else open
            n = json.load(opener(last))["lane_change_count"]
            per_driver[d.name] = per_driver.get(d.name, 0) + n
            per_route[r.name].append(n)
    drivers = [t["driver_id"] for t in truth["drivers"] if t["driver_id"] in per_driver]
    counts = [per_driver[d] for d in drivers]
    aggr = [next(t["style"]["aggressiveness"] for t in truth["drivers"] if t["driver_id"] == d) for d in drivers]
    routes = len(per_route)
    print(f"\nlane changes: {min(counts)} to {max(counts)} per driver over {routes} routes "
          f"(LC {min(counts) / routes:.2f} to {max(counts) / routes:.2f} per route), r = {pearson(aggr, counts):.2f} with the latent aggressiveness")
    varying = {r: sorted(set(v)) for r, v in sorted(per_route.items()) if len(set(v)) > 1}
    print("  routes where drivers differ: " + (", ".join(f"{r} {v}" for r, v in varying.items()) or "none"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pdd", default="target/release/pdd", help="the pdd binary [target/release/pdd]")
    ap.add_argument("--out", default="/tmp/pdd-demo-figures", help="the demo's folder [/tmp/pdd-demo-figures]")
    ap.add_argument("--from", dest="existing", help="read this demo folder instead of running one")
    a = ap.parse_args()
    pdd = pathlib.Path(a.pdd).resolve()
    print(f"machine: {machine()}")
    print(f"build:   {build(pdd)}")
    stages = None
    if a.existing:
        run = pathlib.Path(a.existing)
    else:
        run = pathlib.Path(a.out)
        if run.exists():
            sys.exit(f"{run} exists; remove it or pass --out")
        t0 = time.monotonic()
        p = subprocess.run([str(pdd), "demo", "--out", str(run), "--json"], capture_output=True, text=True)
        wall = time.monotonic() - t0
        if p.returncode != 0:
            sys.exit(f"pdd demo failed ({p.returncode}):\n{p.stderr[-3000:]}")
        rss_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        stages = json.loads(p.stdout)["stages"]
        print(f"\npdd demo: {wall // 60:.0f} min {wall % 60:.0f} s wall, peak RSS {rss_mb:.0f} MB")
        print("  " + ", ".join(f"{s['stage']} {s['seconds']:.1f} s" for s in stages if s["status"] == "ran"))

    metrics = json.load(open(run / "encoders" / "metrics.json"))
    m = metrics[-1]
    h, o = m.get("heldout") or {}, m.get("ood") or {}
    print(f"\nencoders: {len(metrics)} epochs, {m.get('steps_per_s', 0):.1f} steps/s, {m.get('windows_per_s', 0):.0f} windows/s")
    print(f"  held-out top-1 {f(h.get('top1'), '{:.3f}')} (chance {f(h.get('chance_top1'), '{:.3f}')}), top-5 {f(h.get('top5'), '{:.3f}')}; "
          f"zero-shot OOD top-1 {f(o.get('top1'), '{:.3f}')} (chance {f(o.get('chance_top1'), '{:.3f}')})")

    c = json.load(open(run / "clusters" / "clusters.json"))
    ks = c["k_selection"]
    print(f"\nclusters: k = {c['k']} ({ks['method']}), sizes {c['cluster_sizes']}")
    for k in sorted(set(ks["silhouette_by_k"]) | set(ks.get("stability_by_k", {})), key=int):
        print(f"  k = {k}: silhouette {f(ks['silhouette_by_k'].get(k), '{:.3f}')}, stability {f(ks.get('stability_by_k', {}).get(k))}")
    for r in c.get("feature_reliability", []):
        print(f"  {r['feature']}: weight {r['weight']:.2f}, ICC(1) {f(r['icc'])}, reliability of means {f(r['mean_reliability'])}")
    for w in c.get("warnings", []) + ([ks["disagreement"]] if ks.get("disagreement") else []):
        print(f"  note: {w}")

    lane_changes(run)

    al = json.load(open(run / "align" / "align_score.json"))
    hu = al["sources"][0]
    print(f"\n{hu['source']}: AS {f(hu['id']['score'])} ID / {f(hu['ood']['score'])} OOD, chance {al['chance_by_size']:.2f} by size, {al['chance_uniform']:.2f} uniform")

    ev = run / "policy-eval"
    report = json.load(open(ev / "eval.json"))
    by = collections.defaultdict(list)
    for line in open(ev / "episodes.jsonl"):
        e = json.loads(line)
        by[e["source"]].append(e)
    speed = {row["source"]: row["summary"]["metrics"].get("speed_mps") for row in report["tables"]["table2"]}
    alignment = {s["source"]: s.get("alignment") for s in report["sources"]}
    print(f"\nclosed loop ({report['world']} world, {len(report['drivers'])} drivers x {len(report['test_routes'])} test routes):")
    print("| method (no instruction) | DS | SR % | collisions | speed m/s | AS ID / OOD | balanced AS ID / OOD |")
    print("|---|---|---|---|---|---|---|")
    for src, eps in by.items():
        if "/" in src and not src.endswith("/none"):
            continue
        n = len(eps)
        ds = 100 * sum(e["driving_score"] for e in eps) / n
        sr = 100 * sum(e["success"] for e in eps) / n
        coll = sum(1 for e in eps for i in e["infractions"] if i["kind"].startswith("collision"))
        s = alignment.get(src) or {}
        i, oo = s.get("id") or {}, s.get("ood") or {}
        print(f"| {src} | {ds:.1f} | {sr:.1f} | {coll} | {f(speed.get(src))} | {f(i.get('score'))} / {f(oo.get('score'))} | "
              f"{f(i.get('balanced'))} / {f(oo.get('balanced'))} |")
    for at in report["tables"].get("alignment") or []:
        refs = [r for r in at["rows"] if r["source"].startswith(("best constant", "profile bound"))]
        for r in refs:
            print(f"| {r['source']} (k = {at['k']}) | – | – | – | – | {f(r.get('id'))} / {f(r.get('ood'))} | {f(r.get('balanced_id'))} / {f(r.get('balanced_ood'))} |")
    if stages is None:
        print("\n(read from an existing folder: no timings)")


if __name__ == "__main__":
    main()
